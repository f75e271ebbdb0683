#pragma once

#include <cstddef>
#include <vector>

#include "perception/lidar_config.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::perception {

// The ground as a plane z = a + b x + c y in base_link: gentle slopes, one per scan.
struct GroundPlane {
  float a = 0.0F;
  float b = 0.0F;
  float c = 0.0F;
  float height(float x, float y) const { return a + b * x + c * y; }
};

struct GroundEstimate {
  GroundPlane plane;
  std::size_t support = 0;  // ground points behind the estimate
  bool from_prior = false;  // too little ground seen: flat ground under the car assumed
};

// Stage 2: estimates h_ground per scan. Robust to sectors with no ground return (the plane is
// fitted on the rest), to cones, walls and cars (lowest points only, shrinking inlier bands).
class GroundEstimator {
 public:
  explicit GroundEstimator(const GroundConfig& config);

  GroundEstimate estimate(const PointVector& points);

 private:
  struct CellLowest {
    float x;
    float y;
    float z;
  };

  void collect_candidates(const PointVector& points);
  void collect_cell_lowest();
  GroundEstimate fit_grid_plane() const;
  GroundEstimate fit_lowest_flat();

  GroundConfig config_;
  PointVector candidates_;
  std::vector<float> cell_min_z_;
  std::vector<int> cell_point_;
  std::vector<CellLowest> lowest_;
  std::vector<float> scratch_;
};

}  // namespace fsai::perception
