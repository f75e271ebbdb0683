#include "perception/beam_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace fsai::perception {

namespace {
constexpr float kDegToRad = 3.14159265358979F / 180.0F;
}  // namespace

BeamModel::BeamModel(const SensorModel& sensor)
    : azimuth_step_rad_(std::max(sensor.azimuth_step_deg, 1e-3F) * kDegToRad) {
  const int n = std::max(sensor.channels, 1);
  tan_elevation_.reserve(n);
  for (int i = 0; i < n; ++i) {
    const float t = n == 1 ? 0.0F : static_cast<float>(i) / static_cast<float>(n - 1);
    const float elevation_deg =
        sensor.elevation_min_deg + t * (sensor.elevation_max_deg - sensor.elevation_min_deg);
    tan_elevation_.push_back(std::tan(elevation_deg * kDegToRad));
  }
}

float BeamModel::ring_height(int ring, float range_m, float sensor_height_m) const {
  if (ring < 0 || ring >= channels()) {
    throw std::out_of_range("ring " + std::to_string(ring) + " outside 0.." +
                            std::to_string(channels() - 1));
  }
  return sensor_height_m + range_m * tan_elevation_[static_cast<std::size_t>(ring)];
}

float BeamModel::expected_returns(const ConeGeometry& cone, float range_m, float sensor_height_m,
                                  float min_height_m) const {
  if (range_m <= 0.0F) return 0.0F;
  const float arc_per_step = range_m * azimuth_step_rad_;  // lateral spacing of one ring's rays
  float total = 0.0F;
  for (const float tan_e : tan_elevation_) {
    // The ring meets the visible half of the surface between range - radius (in front) and
    // range (at the sides): take its height halfway, half a radius in front of the axis.
    const float h_axis = sensor_height_m + range_m * tan_e;
    const float front = range_m - 0.5F * cone.radius_at(std::clamp(h_axis, 0.0F, cone.height_m));
    const float h = sensor_height_m + front * tan_e;
    if (h < min_height_m || h > cone.height_m) continue;
    total += 2.0F * cone.radius_at(h) / arc_per_step;
  }
  return total;
}

bool BeamModel::ring_crosses(float range_m, float sensor_height_m, float low_m,
                             float high_m) const {
  return std::any_of(tan_elevation_.begin(), tan_elevation_.end(), [&](float tan_e) {
    const float h = sensor_height_m + range_m * tan_e;
    return h >= low_m && h <= high_m;
  });
}

}  // namespace fsai::perception
