#pragma once

#include <cstdint>
#include <vector>

#include "perception/grid_index.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::perception {

// Clusters as index lists into a point set, stored flat: cluster k holds
// indices[offsets[k] .. offsets[k + 1]).
struct ClusterSet {
  std::vector<std::uint32_t> indices;
  std::vector<std::uint32_t> offsets{0};

  std::size_t size() const { return offsets.size() - 1; }
  std::size_t cluster_size(std::size_t k) const { return offsets[k + 1] - offsets[k]; }
  const std::uint32_t* begin(std::size_t k) const { return indices.data() + offsets[k]; }
  const std::uint32_t* end(std::size_t k) const { return indices.data() + offsets[k + 1]; }
  void clear() {
    indices.clear();
    offsets.assign(1, 0);
  }
};

// Clustering in the ground plane (x, y), reusing its buffers between scans.
class GridClusterer {
 public:
  // Single linkage: points closer than `tolerance_m` end in one cluster. Every point is in
  // exactly one cluster (a lone point is a cluster of one).
  void euclidean(const PointVector& points, float tolerance_m, ClusterSet& out);

  // DBSCAN (Ester et al. 1996) with a minimum neighbourhood per point: point i is a core point
  // when at least min_samples[i] points (itself included) lie within eps. Noise is left out.
  void dbscan(const PointVector& points, float eps_m, const std::vector<int>& min_samples,
              ClusterSet& out);

 private:
  std::uint32_t find(std::uint32_t i);
  void unite(std::uint32_t a, std::uint32_t b);
  void collect(std::size_t n, const std::vector<bool>* keep, ClusterSet& out);

  GridIndex2D grid_;
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> label_;
  std::vector<std::uint32_t> count_;
  std::vector<bool> core_;
  std::vector<bool> assigned_;
};

}  // namespace fsai::perception
