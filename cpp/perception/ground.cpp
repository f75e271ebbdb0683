#include "perception/ground.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "perception/pcl_adapters.hpp"

namespace fsai::perception {

namespace {

// A bound on the lowest-point grid, whatever the crop window.
constexpr double kMaxGroundCells = 1.0e6;

// Accumulates the normal equations of z = a + b x + c y as plain sums.
struct PlaneNormalEquations {
  double n = 0.0, sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0, syy = 0.0;
  double sz = 0.0, sxz = 0.0, syz = 0.0;
  std::size_t count = 0;

  void add(float xf, float yf, float zf) {
    const double x = xf;
    const double y = yf;
    const double z = zf;
    n += 1.0;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
    syy += y * y;
    sz += z;
    sxz += x * z;
    syz += y * z;
    ++count;
  }

  // Solves with a pull of `weight` towards the flat plane z = 0.
  GroundPlane solve(double weight, double prior_length_m) const {
    const double s2 = prior_length_m * prior_length_m;
    Eigen::Matrix3d m;
    m << n + weight, sx, sy, sx, sxx + weight * s2, sxy, sy, sxy, syy + weight * s2;
    const Eigen::Vector3d p = m.ldlt().solve(Eigen::Vector3d(sz, sxz, syz));
    return GroundPlane{static_cast<float>(p(0)), static_cast<float>(p(1)),
                       static_cast<float>(p(2))};
  }
};

}  // namespace

GroundEstimator::GroundEstimator(const GroundConfig& config) : config_(config) {}

GroundEstimate GroundEstimator::estimate(const PointVector& points) {
  collect_candidates(points);
  switch (config_.method) {
    case GroundMethod::kRansacPlane:
      return ransac_ground_plane(candidates_, config_);
    case GroundMethod::kLowestFlat:
      return fit_lowest_flat();
    case GroundMethod::kGridPlane:
    default:
      collect_cell_lowest();
      return fit_grid_plane();
  }
}

void GroundEstimator::collect_candidates(const PointVector& points) {
  candidates_.clear();
  for (const PointXYZI& p : points) {
    const float d = std::sqrt(p.x * p.x + p.y * p.y);
    if (std::abs(p.z) <= config_.candidate_base_m + config_.candidate_max_slope * d) {
      candidates_.push_back(p);
    }
  }
}

void GroundEstimator::collect_cell_lowest() {
  lowest_.clear();
  if (candidates_.empty()) return;
  float min_x = std::numeric_limits<float>::max();
  float min_y = min_x;
  float max_x = std::numeric_limits<float>::lowest();
  float max_y = max_x;
  for (const PointXYZI& p : candidates_) {
    min_x = std::min(min_x, p.x);
    max_x = std::max(max_x, p.x);
    min_y = std::min(min_y, p.y);
    max_y = std::max(max_y, p.y);
  }
  // Coarser cells for a very wide scan rather than a huge grid.
  const double area = static_cast<double>(max_x - min_x + config_.cell_size_m) *
                      static_cast<double>(max_y - min_y + config_.cell_size_m);
  const float cell_m =
      std::max({config_.cell_size_m, 1e-2F, static_cast<float>(std::sqrt(area / kMaxGroundCells))});
  const float inv = 1.0F / cell_m;
  const int nx = static_cast<int>((max_x - min_x) * inv) + 1;
  const int ny = static_cast<int>((max_y - min_y) * inv) + 1;
  const std::size_t cells = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny);
  cell_min_z_.assign(cells, std::numeric_limits<float>::max());
  cell_point_.assign(cells, -1);
  for (std::size_t i = 0; i < candidates_.size(); ++i) {
    const PointXYZI& p = candidates_[i];
    const int cx = static_cast<int>((p.x - min_x) * inv);
    const int cy = static_cast<int>((p.y - min_y) * inv);
    const std::size_t cell =
        static_cast<std::size_t>(cy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(cx);
    if (p.z < cell_min_z_[cell]) {
      cell_min_z_[cell] = p.z;
      cell_point_[cell] = static_cast<int>(i);
    }
  }
  for (const int i : cell_point_) {
    if (i < 0) continue;
    const PointXYZI& p = candidates_[static_cast<std::size_t>(i)];
    lowest_.push_back(CellLowest{p.x, p.y, p.z});
  }
}

GroundEstimate GroundEstimator::fit_grid_plane() const {
  GroundEstimate result;
  result.from_prior = true;
  GroundPlane plane;  // the prior: flat ground through base_link
  const int iterations = std::max(config_.iterations, 1);
  const float ratio = config_.fine_tolerance_m / config_.coarse_tolerance_m;
  for (int it = 0; it < iterations; ++it) {
    const float t =
        iterations == 1 ? 1.0F : static_cast<float>(it) / static_cast<float>(iterations - 1);
    const float tolerance = config_.coarse_tolerance_m * std::pow(ratio, t);
    PlaneNormalEquations eq;
    for (const CellLowest& c : lowest_) {
      if (std::abs(c.z - plane.height(c.x, c.y)) <= tolerance) eq.add(c.x, c.y, c.z);
    }
    if (eq.count < static_cast<std::size_t>(config_.min_cells)) break;
    plane = eq.solve(config_.prior_weight, config_.prior_length_m);
    result.support = eq.count;
    result.from_prior = false;
  }
  if (result.from_prior) return result;
  // A cell's lowest point sits below the mean ground by its noise, the more so the more points
  // the cell has (near cells more than far ones, which tilts the plane): refine on every point
  // near the plane, in bands narrowing to refine_band_m so that far ground rejoins the fit.
  for (int it = 0; it < config_.refine_iterations; ++it) {
    const float band = config_.refine_band_m * static_cast<float>(config_.refine_iterations - it);
    PlaneNormalEquations eq;
    for (const PointXYZI& p : candidates_) {
      if (std::abs(p.z - plane.height(p.x, p.y)) <= band) eq.add(p.x, p.y, p.z);
    }
    if (eq.count < static_cast<std::size_t>(config_.min_cells)) break;
    plane = eq.solve(config_.prior_weight, config_.prior_length_m);
    result.support = eq.count;
  }
  result.plane = plane;
  return result;
}

GroundEstimate GroundEstimator::fit_lowest_flat() {
  GroundEstimate result;
  scratch_.clear();
  for (const PointXYZI& p : candidates_) scratch_.push_back(p.z);
  if (scratch_.size() < static_cast<std::size_t>(config_.min_cells)) {
    result.from_prior = true;
    return result;
  }
  const float q = std::clamp(config_.lowest_percentile, 0.0F, 1.0F);
  const auto k = static_cast<std::size_t>(q * static_cast<float>(scratch_.size() - 1));
  std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k),
                   scratch_.end());
  result.plane.a = scratch_[k];
  result.support = scratch_.size();
  return result;
}

}  // namespace fsai::perception
