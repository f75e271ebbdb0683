#include "fusion/assignment.hpp"

#include <cmath>
#include <limits>

namespace fsai::fusion {

namespace {

// Rows <= columns. Potentials u, v; p[j]: the row matched to column j (1-based, 0 = none).
std::vector<int> assign_rows(const Eigen::MatrixXd& a) {
  const int n = static_cast<int>(a.rows());
  const int m = static_cast<int>(a.cols());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0);
  std::vector<int> p(m + 1, 0), way(m + 1, 0);
  for (int i = 1; i <= n; ++i) {
    p[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<char> used(m + 1, 0);
    do {
      used[j0] = 1;
      const int i0 = p[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used[j]) continue;
        const double cur = a(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used[j]) {
          u[p[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      }
      j0 = j1;
    } while (p[j0] != 0);
    do {
      const int j1 = way[j0];
      p[j0] = p[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> row_to_col(n, -1);
  for (int j = 1; j <= m; ++j) {
    if (p[j] != 0) row_to_col[p[j] - 1] = j - 1;
  }
  return row_to_col;
}

}  // namespace

std::vector<int> solve_assignment(const Eigen::MatrixXd& cost, double forbidden) {
  const int n = static_cast<int>(cost.rows());
  const int m = static_cast<int>(cost.cols());
  std::vector<int> result(n, -1);
  if (n == 0 || m == 0) return result;
  // Forbidden pairs cost more than any set of allowed ones, so they are taken only when a row
  // has nothing else, and then dropped.
  Eigen::MatrixXd a = cost;
  double max_allowed = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double c = a(i, j);
      if (std::isfinite(c) && c < forbidden) max_allowed = std::max(max_allowed, std::abs(c));
    }
  }
  const double big = (max_allowed + 1.0) * (std::min(n, m) + 1.0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      if (!std::isfinite(a(i, j)) || a(i, j) >= forbidden) a(i, j) = big;
    }
  }
  const bool transpose = n > m;
  const std::vector<int> assigned = transpose ? assign_rows(a.transpose()) : assign_rows(a);
  if (transpose) {
    for (int j = 0; j < m; ++j) {
      if (assigned[j] >= 0) result[assigned[j]] = j;
    }
  } else {
    result = assigned;
  }
  for (int i = 0; i < n; ++i) {
    if (result[i] >= 0 && a(i, result[i]) >= big) result[i] = -1;
  }
  return result;
}

}  // namespace fsai::fusion
