#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/fusion_config.hpp"

namespace fsai::fusion {

// A point seen by the camera: its pixel and its depth (optical z).
struct Projection {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double depth_m = 0.0;
  bool in_front = false;  // depth above the near limit (else pixel is meaningless)
  bool in_image = false;  // in front and inside the image (with the margin asked for)
};

// Projects base_link points into the left camera's image: the rigid mount from the transform
// tree (base_link -> optical frame), then the pinhole with lens distortion.
class CameraProjector {
 public:
  // optical_T_base maps base_link coordinates into the optical frame (z forward, x right,
  // y down). Throws std::invalid_argument for a non-positive focal length or image size.
  CameraProjector(const CameraIntrinsics& intrinsics, const Eigen::Isometry3d& optical_T_base);

  Projection project(const Eigen::Vector3d& point_base, double margin_px = 0.0) const;

  // Normalised image coordinates (x/z, y/z) through the distortion model.
  Eigen::Vector2d distort(const Eigen::Vector2d& normalised) const;

  // The optical z of a base_link point.
  double depth_of(const Eigen::Vector3d& point_base) const;

  // The camera's optical centre in base_link.
  const Eigen::Vector3d& origin_base() const { return origin_base_; }
  const CameraIntrinsics& intrinsics() const { return intrinsics_; }

  static constexpr double kNearLimitM = 0.1;

 private:
  CameraIntrinsics intrinsics_;
  Eigen::Isometry3d optical_T_base_;
  Eigen::Vector3d origin_base_;
  bool distorted_ = false;
};

}  // namespace fsai::fusion
