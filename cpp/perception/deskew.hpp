#pragma once

#include <Eigen/Core>

#include "perception/point_cloud.hpp"

namespace fsai::perception {

// The car's motion in base_link: body speeds (m/s) and yaw rate (rad/s), held constant over
// the short time a scan takes.
struct Twist2D {
  float vx = 0.0F;
  float vy = 0.0F;
  float yaw_rate = 0.0F;
};

// A spinning LiDAR fires its columns one after another while the car moves. Writes to `out`
// (scan.size() rows of x, y, z, intensity, lidar_link) each point of `scan` moved from where the
// sensor was when it fired (`times_s[i]` after the scan's stamp) to where the sensor is at
// `reference_s` (after the stamp), by `twist`; a non-finite time counts as the reference, a
// missing return (NaN) stays missing, the intensity is kept. `base_T_lidar` is rigid.
void deskew_scan(const ScanView& scan, const float* times_s, float reference_s,
                 const Twist2D& twist, const Eigen::Matrix4f& base_T_lidar, float* out);

}  // namespace fsai::perception
