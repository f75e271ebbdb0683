#pragma once

#include <cstdint>
#include <vector>

#include "perception/point_cloud.hpp"

namespace fsai::perception {

// A dense 2-D grid over the (x, y) of a point set, built by a counting sort: the points of each
// cell are contiguous, so a radius query up to one cell size visits 3 x 3 cells. Rebuilding
// reuses the buffers, so a detector that keeps one allocates nothing in steady state.
class GridIndex2D {
 public:
  // Indexes `points` (kept by reference until the next build) with square cells of `cell_m`;
  // points with a non-finite x or y are left out.
  void build(const PointVector& points, float cell_m);

  // Calls f(index) for every point within `radius_m` (<= the cell size) of (x, y).
  template <typename F>
  void for_each_within(float x, float y, float radius_m, F&& f) const;

  // Calls f(i, j) once for every unordered pair of points closer than `radius_m` (<= the cell
  // size): each cell against itself and its four forward neighbours.
  template <typename F>
  void for_each_pair_within(float radius_m, F&& f) const;

  bool empty() const { return order_.empty(); }

 private:
  int cell_x(float x) const { return static_cast<int>((x - min_x_) * inv_cell_); }
  int cell_y(float y) const { return static_cast<int>((y - min_y_) * inv_cell_); }

  const PointVector* points_ = nullptr;
  float min_x_ = 0.0F;
  float min_y_ = 0.0F;
  float inv_cell_ = 1.0F;
  int nx_ = 0;
  int ny_ = 0;
  std::vector<std::uint32_t> cell_start_;  // nx * ny + 1 offsets into order_
  std::vector<std::uint32_t> order_;       // point indices sorted by cell
  std::vector<std::uint32_t> point_cell_;
};

template <typename F>
void GridIndex2D::for_each_within(float x, float y, float radius_m, F&& f) const {
  if (empty()) return;
  const float r2 = radius_m * radius_m;
  const int cx = cell_x(x);
  const int cy = cell_y(y);
  for (int gy = cy - 1; gy <= cy + 1; ++gy) {
    if (gy < 0 || gy >= ny_) continue;
    for (int gx = cx - 1; gx <= cx + 1; ++gx) {
      if (gx < 0 || gx >= nx_) continue;
      const auto cell = static_cast<std::size_t>(gy) * static_cast<std::size_t>(nx_) +
                        static_cast<std::size_t>(gx);
      for (std::uint32_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
        const std::uint32_t i = order_[k];
        const PointXYZI& p = (*points_)[i];
        const float dx = p.x - x;
        const float dy = p.y - y;
        if (dx * dx + dy * dy <= r2) f(i);
      }
    }
  }
}

template <typename F>
void GridIndex2D::for_each_pair_within(float radius_m, F&& f) const {
  if (empty()) return;
  const float r2 = radius_m * radius_m;
  const PointVector& pts = *points_;
  auto within = [&](std::uint32_t i, std::uint32_t j) {
    const float dx = pts[i].x - pts[j].x;
    const float dy = pts[i].y - pts[j].y;
    return dx * dx + dy * dy <= r2;
  };
  constexpr int kForward[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
  for (int gy = 0; gy < ny_; ++gy) {
    for (int gx = 0; gx < nx_; ++gx) {
      const std::size_t cell = static_cast<std::size_t>(gy) * static_cast<std::size_t>(nx_) +
                               static_cast<std::size_t>(gx);
      const std::uint32_t begin = cell_start_[cell];
      const std::uint32_t end = cell_start_[cell + 1];
      if (begin == end) continue;
      for (std::uint32_t a = begin; a < end; ++a) {
        for (std::uint32_t b = a + 1; b < end; ++b) {
          if (within(order_[a], order_[b])) f(order_[a], order_[b]);
        }
      }
      for (const auto& d : kForward) {
        const int nx = gx + d[0];
        const int ny = gy + d[1];
        if (nx < 0 || nx >= nx_ || ny >= ny_) continue;
        const std::size_t other = static_cast<std::size_t>(ny) * static_cast<std::size_t>(nx_) +
                                  static_cast<std::size_t>(nx);
        for (std::uint32_t a = begin; a < end; ++a) {
          for (std::uint32_t b = cell_start_[other]; b < cell_start_[other + 1]; ++b) {
            if (within(order_[a], order_[b])) f(order_[a], order_[b]);
          }
        }
      }
    }
  }
}

}  // namespace fsai::perception
