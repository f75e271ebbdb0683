#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "perception/beam_model.hpp"
#include "perception/grid_index.hpp"
#include "perception/ground.hpp"
#include "perception/lidar_cone.hpp"
#include "perception/lidar_config.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::perception {

// What stays fixed while the clusters of one scan are judged.
struct ScanContext {
  const PointVector& candidates;    // the cone-height band, base_link
  const GridIndex2D& column_index;  // the taller band above it
  const GroundPlane& ground;
  Eigen::Vector3f sensor;  // the sensor's position in base_link
  bool has_intensity;

  // The sensor's height over the ground at (x, y): what the rings' heights there are measured
  // against, slopes included.
  float sensor_height_over(float x, float y) const { return sensor.z() - ground.height(x, y); }
};

// Stages 4 and 5: size validation, size class, position and confidence of one cluster.
class ConeValidator {
 public:
  explicit ConeValidator(const LidarDetectorConfig& config);

  Rejection evaluate(const ScanContext& scan, const std::uint32_t* begin, const std::uint32_t* end,
                     LidarCone& cone) const;

  // The fewest returns a small cone at `range_m` must give to be reported.
  int min_points(float range_m, float sensor_height_m) const;

  const BeamModel& beam_model() const { return beam_; }

 private:
  struct Extent;
  struct Fit {
    Eigen::Vector2f centre = Eigen::Vector2f::Zero();
    float score = 0.0F;  // the confidence
  };

  Extent measure(const ScanContext& scan, const std::uint32_t* begin,
                 const std::uint32_t* end) const;
  ConeSize classify(const Extent& e, float sensor_height_m) const;
  float count_score(int n, float expected) const;
  // The cone's centre and the confidence, were the cluster a cone of this shape.
  Fit fit_shape(const ScanContext& scan, const Extent& e, const ConeGeometry& geometry,
                const std::uint32_t* begin, const std::uint32_t* end) const;
  float confidence(const ScanContext& scan, const Extent& e, const ConeGeometry& geometry,
                   const Eigen::Vector2f& centre, const std::uint32_t* begin,
                   const std::uint32_t* end) const;

  ValidationConfig validation_;
  ConfidenceConfig confidence_;
  ConeGeometry small_;
  ConeGeometry large_;
  float band_min_height_m_;
  int max_cluster_points_;
  BeamModel beam_;
};

}  // namespace fsai::perception
