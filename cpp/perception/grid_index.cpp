#include "perception/grid_index.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fsai::perception {

namespace {
// A bound on the grid's size: a wide, sparse point set gets coarser cells, never a huge grid.
constexpr double kMaxCells = 4.0e6;
constexpr std::uint32_t kNoCell = 0xFFFFFFFFu;
}  // namespace

void GridIndex2D::build(const PointVector& points, float cell_m) {
  points_ = &points;
  nx_ = ny_ = 0;
  float max_x = std::numeric_limits<float>::lowest();
  float max_y = max_x;
  min_x_ = min_y_ = std::numeric_limits<float>::max();
  std::size_t indexed = 0;
  for (const PointXYZI& p : points) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;  // never indexed
    min_x_ = std::min(min_x_, p.x);
    max_x = std::max(max_x, p.x);
    min_y_ = std::min(min_y_, p.y);
    max_y = std::max(max_y, p.y);
    ++indexed;
  }
  order_.clear();
  if (indexed == 0) return;
  double cell = std::max(static_cast<double>(cell_m), 1e-3);
  const double area =
      (static_cast<double>(max_x - min_x_) + cell) * (static_cast<double>(max_y - min_y_) + cell);
  cell = std::max(cell, std::sqrt(area / kMaxCells));
  inv_cell_ = static_cast<float>(1.0 / cell);
  nx_ = cell_x(max_x) + 1;
  ny_ = cell_y(max_y) + 1;
  const std::size_t cells = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);

  cell_start_.assign(cells + 1, 0);
  point_cell_.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const PointXYZI& p = points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) {
      point_cell_[i] = kNoCell;
      continue;
    }
    const auto c = static_cast<std::size_t>(cell_y(p.y)) * static_cast<std::size_t>(nx_) +
                   static_cast<std::size_t>(cell_x(p.x));
    point_cell_[i] = static_cast<std::uint32_t>(c);
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  order_.resize(indexed);
  // Place each point at the back of its cell: cell_start_[c + 1] walks down to cell c's start.
  for (std::size_t i = points.size(); i-- > 0;) {
    if (point_cell_[i] == kNoCell) continue;
    order_[--cell_start_[point_cell_[i] + 1]] = static_cast<std::uint32_t>(i);
  }
  // cell_start_[c + 1] now holds the start of cell c: shift down by one.
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c] = cell_start_[c + 1];
  cell_start_[cells] = static_cast<std::uint32_t>(indexed);
}

}  // namespace fsai::perception
