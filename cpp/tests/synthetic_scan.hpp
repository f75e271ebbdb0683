#pragma once

// An analytic ray caster for the tests: one revolution of a multi-ring LiDAR (SensorModel, so
// 16 x 1800 = 28,800 rays by default) over a flat or sloped ground plane and simple objects.
// The scene is in base_link (z = 0 is the ground under the rear axle); the scan comes back in
// lidar_link as N x 4 float32 (x, y, z, intensity), only the rays that hit something.

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "perception/cone_geometry.hpp"
#include "perception/lidar_config.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::synth {

// A cone standing on the ground at (x, y): a square base plate and a truncated-cone body.
struct ConeObject {
  float x = 0.0F;
  float y = 0.0F;
  perception::ConeGeometry geometry = perception::kSmallCone;
};

// A vertical cylinder (post, barrel) standing on the ground at (x, y), with a top cap.
struct CylinderObject {
  float x = 0.0F;
  float y = 0.0F;
  float radius = 0.05F;
  float height = 2.0F;
};

// A box (wall) standing on the ground: centre (cx, cy), yaw about z, length along its x.
struct BoxObject {
  float cx = 0.0F;
  float cy = 0.0F;
  float yaw = 0.0F;
  float length = 1.0F;
  float width = 0.1F;
  float height = 1.0F;
};

struct Scene {
  bool has_ground = true;
  float slope_x = 0.0F;  // ground z = slope_x * x + slope_y * y in base_link
  float slope_y = 0.0F;
  // Ground returns nothing for lidar_link azimuths from `dropout_from_rad` counter-clockwise
  // to `dropout_to_rad`, when `ground_dropout` is set.
  bool ground_dropout = false;
  float dropout_from_rad = 0.0F;
  float dropout_to_rad = 0.0F;
  std::vector<ConeObject> cones;
  std::vector<CylinderObject> cylinders;
  std::vector<BoxObject> boxes;
  float range_noise_m = 0.0F;  // Gaussian noise on the range of every return
  unsigned seed = 1;           // of the std::mt19937 behind the noise
  float max_range_m = 100.0F;
  bool emit_no_return = false;  // a NaN row for every ray that hits nothing (organised cloud)

  float ground_z(float x, float y) const { return slope_x * x + slope_y * y; }
};

// lidar_link -> base_link of a sensor at (x, y, z) in base_link, R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix4f mount(float x = 1.2F, float y = 0.0F, float z = 0.8F, float yaw = 0.0F,
                      float pitch = 0.0F, float roll = 0.0F);

struct Scan {
  std::vector<float> data;  // N x 4, row-major

  std::size_t size() const { return data.size() / 4; }
  perception::ScanView view() const { return perception::ScanView(data.data(), size()); }
};

// Intensities of the returns: ground and objects, so a scan always "has intensity".
inline constexpr float kGroundIntensity = 0.1F;
inline constexpr float kObjectIntensity = 0.3F;

Scan cast_scan(const Scene& scene, const Eigen::Matrix4f& base_T_lidar,
               const perception::SensorModel& sensor = perception::SensorModel{});

}  // namespace fsai::synth
