#include "perception/crop.hpp"

#include <cmath>

namespace fsai::perception {

namespace {

bool inside_ego_box(const PointXYZI& p, const CropConfig& c) {
  return p.x >= c.ego_min_x_m && p.x <= c.ego_max_x_m && p.y >= c.ego_min_y_m &&
         p.y <= c.ego_max_y_m && p.z >= c.ego_min_z_m && p.z <= c.ego_max_z_m;
}

}  // namespace

CropCounts crop_scan(const ScanView& scan, const Eigen::Matrix4f& base_T_lidar,
                     const CropConfig& config, PointVector& out) {
  out.clear();
  out.reserve(scan.size());
  CropCounts counts;
  const Eigen::Matrix3f rotation = base_T_lidar.topLeftCorner<3, 3>();
  const Eigen::Vector3f origin = base_T_lidar.topRightCorner<3, 1>();
  const float min_r2 = config.min_range_m * config.min_range_m;
  const float max_r2 = config.max_range_m * config.max_range_m;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector3f p = rotation * Eigen::Vector3f(scan.x(i), scan.y(i), scan.z(i)) + origin;
    if (!p.allFinite()) {  // NaN or inf input, or coordinates that overflowed in the transform
      ++counts.non_finite;
      continue;
    }
    const PointXYZI q{p.x(), p.y(), p.z(), scan.intensity(i)};
    if (inside_ego_box(q, config)) {
      ++counts.ego;
      continue;
    }
    const float dx = q.x - origin.x();
    const float dy = q.y - origin.y();
    const float r2 = dx * dx + dy * dy;
    if (!(r2 >= min_r2 && r2 <= max_r2) || std::abs(q.z) > config.max_abs_z_m) {
      ++counts.out_of_window;
      continue;
    }
    out.push_back(std::isfinite(q.intensity) ? q : PointXYZI{q.x, q.y, q.z, 0.0F});
  }
  return counts;
}

}  // namespace fsai::perception
