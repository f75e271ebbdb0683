#pragma once

#include <vector>

#include <Eigen/Core>

namespace fsai::fusion {

// The assignment of rows to columns of a cost matrix with the least total cost, each row to at
// most one column and each column to at most one row (the Hungarian method, in the
// shortest-augmenting-path form, O(n^2 m) for n <= m). Entries that are not finite, or at least
// `forbidden`, are never assigned. Returns, for each row, its column or -1.
std::vector<int> solve_assignment(const Eigen::MatrixXd& cost, double forbidden = 1e9);

}  // namespace fsai::fusion
