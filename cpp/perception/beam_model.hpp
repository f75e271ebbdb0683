#pragma once

#include <vector>

#include "perception/cone_geometry.hpp"
#include "perception/lidar_config.hpp"

namespace fsai::perception {

// Where the rings of a multi-beam LiDAR meet a cone: how many returns it should give at a
// range, and the ranges at which no ring can reach it at all.
class BeamModel {
 public:
  explicit BeamModel(const SensorModel& sensor);

  // Height above flat ground (m) at which ring `ring` crosses horizontal range `range_m`.
  // Throws std::out_of_range for a ring outside 0..channels() - 1.
  float ring_height(int ring, float range_m, float sensor_height_m) const;

  // Returns expected on a cone at `range_m` from rings crossing it between `min_height_m`
  // and its top, for a sensor `sensor_height_m` above the ground.
  float expected_returns(const ConeGeometry& cone, float range_m, float sensor_height_m,
                         float min_height_m) const;

  // Whether some ring crosses `range_m` between the two heights above the ground.
  bool ring_crosses(float range_m, float sensor_height_m, float low_m, float high_m) const;

  int channels() const { return static_cast<int>(tan_elevation_.size()); }

 private:
  std::vector<float> tan_elevation_;
  float azimuth_step_rad_;
};

}  // namespace fsai::perception
