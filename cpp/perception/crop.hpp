#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "perception/lidar_config.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::perception {

struct CropCounts {
  std::size_t non_finite = 0;
  std::size_t ego = 0;
  std::size_t out_of_window = 0;
};

// Stage 1: moves the scan into base_link and keeps the finite points outside the ego box whose
// horizontal range from the sensor lies in the window. `out` is overwritten (its capacity kept).
CropCounts crop_scan(const ScanView& scan, const Eigen::Matrix4f& base_T_lidar,
                     const CropConfig& config, PointVector& out);

}  // namespace fsai::perception
