#include "perception/clustering.hpp"

#include <numeric>

namespace fsai::perception {

namespace {
constexpr std::uint32_t kNone = 0xFFFFFFFFu;
// The euclidean grid's cell over the tolerance: under 1 / sqrt(2), so that a cell's diagonal is
// within the tolerance by a margin (2e-5) that no rounding of the cell size reaches.
constexpr float kCellOfTolerance = 0.7071F;
}  // namespace

std::uint32_t GridClusterer::find(std::uint32_t i) {
  while (parent_[i] != i) {
    parent_[i] = parent_[parent_[i]];  // path halving
    i = parent_[i];
  }
  return i;
}

void GridClusterer::unite(std::uint32_t a, std::uint32_t b) {
  a = find(a);
  b = find(b);
  if (a == b) return;
  if (a < b) {
    parent_[b] = a;
  } else {
    parent_[a] = b;
  }
}

void GridClusterer::collect(std::size_t n, const std::vector<bool>* keep, ClusterSet& out) {
  out.clear();
  label_.assign(n, kNone);
  count_.clear();
  // Number the roots in order of first appearance and count their members.
  for (std::size_t i = 0; i < n; ++i) {
    if (keep != nullptr && !(*keep)[i]) continue;
    const std::uint32_t root = find(static_cast<std::uint32_t>(i));
    if (label_[root] == kNone) {
      label_[root] = static_cast<std::uint32_t>(count_.size());
      count_.push_back(0);
    }
    ++count_[label_[root]];
  }
  out.offsets.resize(count_.size() + 1);
  out.offsets[0] = 0;
  for (std::size_t k = 0; k < count_.size(); ++k) out.offsets[k + 1] = out.offsets[k] + count_[k];
  out.indices.resize(out.offsets.back());
  std::copy(out.offsets.begin(), out.offsets.end() - 1, count_.begin());  // write cursors
  for (std::size_t i = 0; i < n; ++i) {
    if (keep != nullptr && !(*keep)[i]) continue;
    const std::uint32_t k = label_[find(static_cast<std::uint32_t>(i))];
    out.indices[count_[k]++] = static_cast<std::uint32_t>(i);
  }
}

void GridClusterer::euclidean(const PointVector& points, float tolerance_m, ClusterSet& out) {
  const std::size_t n = points.size();
  // cells whose points are all within the tolerance of each other
  grid_.build(points, tolerance_m * kCellOfTolerance);
  parent_.resize(n);
  std::iota(parent_.begin(), parent_.end(), 0u);
  grid_.link_within(
      tolerance_m, [&](std::uint32_t i, std::uint32_t j) { unite(i, j); },
      [&](std::uint32_t i, std::uint32_t j) { return find(i) == find(j); });
  collect(n, nullptr, out);
}

void GridClusterer::dbscan(const PointVector& points, float eps_m,
                           const std::vector<int>& min_samples, ClusterSet& out) {
  const std::size_t n = points.size();
  grid_.build(points, eps_m);
  core_.assign(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    int neighbours = 0;
    grid_.for_each_within(points[i].x, points[i].y, eps_m, [&](std::uint32_t) { ++neighbours; });
    core_[i] = neighbours >= min_samples[i];
  }
  parent_.resize(n);
  std::iota(parent_.begin(), parent_.end(), 0u);
  assigned_.assign(n, false);
  // Core points within eps of each other share a cluster.
  for (std::size_t i = 0; i < n; ++i) {
    if (!core_[i]) continue;
    assigned_[i] = true;
    const auto self = static_cast<std::uint32_t>(i);
    grid_.for_each_within(points[i].x, points[i].y, eps_m, [&](std::uint32_t j) {
      if (j > self && core_[j]) unite(self, j);
    });
  }
  // A border point joins the cluster of the first core point within eps; the rest is noise.
  for (std::size_t i = 0; i < n; ++i) {
    if (core_[i]) continue;
    const auto self = static_cast<std::uint32_t>(i);
    grid_.for_each_within(points[i].x, points[i].y, eps_m, [&](std::uint32_t j) {
      if (!assigned_[i] && core_[j]) {
        parent_[self] = find(j);
        assigned_[i] = true;
      }
    });
  }
  collect(n, &assigned_, out);
}

}  // namespace fsai::perception
