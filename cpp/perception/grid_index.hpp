#pragma once

#include <cmath>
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

  // Single linkage: calls unite(i, j) for enough of the pairs closer than `radius_m` that the
  // connected components are those of all of them; same(i, j) says whether two points are
  // already joined. With cells no larger than radius / sqrt(2) (build's cell_m) a cell's points
  // are all within the radius, so each cell is joined as a chain, and two cells are compared
  // only while apart and only up to their first close pair: the work is linear in the points
  // however densely they fill a cell (a close obstacle), but for two dense cells near each
  // other with no pair within the radius. Coarser cells (a wide, sparse set) compare pairs.
  template <typename Unite, typename Same>
  void link_within(float radius_m, Unite&& unite, Same&& same) const;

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

template <typename Unite, typename Same>
void GridIndex2D::link_within(float radius_m, Unite&& unite, Same&& same) const {
  if (empty()) return;
  const float r2 = radius_m * radius_m;
  const PointVector& pts = *points_;
  auto within = [&](std::uint32_t i, std::uint32_t j) {
    const float dx = pts[i].x - pts[j].x;
    const float dy = pts[i].y - pts[j].y;
    return dx * dx + dy * dy <= r2;
  };
  const float cell = 1.0F / inv_cell_;
  const bool cliques = 2.0F * cell * cell <= r2;  // the cell's diagonal within the radius
  const int reach = static_cast<int>(std::ceil(radius_m * inv_cell_ - 1e-4F));
  // the cells that follow (gx, gy) in the grid, up to `reach` away
  auto link_cells = [&](std::uint32_t a0, std::uint32_t a1, std::uint32_t b0, std::uint32_t b1) {
    for (std::uint32_t a = a0; a < a1; ++a) {
      for (std::uint32_t b = b0; b < b1; ++b) {
        const std::uint32_t i = order_[a];
        const std::uint32_t j = order_[b];
        if (cliques && same(i, j)) return;  // the two cells are joined: nothing left to find
        if (within(i, j) && !same(i, j)) {
          unite(i, j);
          if (cliques) return;
        }
      }
    }
  };
  for (int gy = 0; gy < ny_; ++gy) {
    for (int gx = 0; gx < nx_; ++gx) {
      const std::size_t cell_index = static_cast<std::size_t>(gy) * static_cast<std::size_t>(nx_) +
                                     static_cast<std::size_t>(gx);
      const std::uint32_t begin = cell_start_[cell_index];
      const std::uint32_t end = cell_start_[cell_index + 1];
      if (begin == end) continue;
      if (cliques) {
        for (std::uint32_t k = begin + 1; k < end; ++k) unite(order_[k - 1], order_[k]);
      } else {
        for (std::uint32_t a = begin; a < end; ++a) {
          for (std::uint32_t b = a + 1; b < end; ++b) {
            if (within(order_[a], order_[b])) unite(order_[a], order_[b]);
          }
        }
      }
      for (int dy = 0; dy <= reach; ++dy) {
        const int ny = gy + dy;
        if (ny >= ny_) break;
        for (int dx = -reach; dx <= reach; ++dx) {
          const int nx = gx + dx;
          if ((dy == 0 && dx <= 0) || nx < 0 || nx >= nx_) continue;
          const std::size_t other = static_cast<std::size_t>(ny) * static_cast<std::size_t>(nx_) +
                                    static_cast<std::size_t>(nx);
          link_cells(begin, end, cell_start_[other], cell_start_[other + 1]);
        }
      }
    }
  }
}

}  // namespace fsai::perception
