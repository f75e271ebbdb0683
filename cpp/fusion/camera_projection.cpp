#include "fusion/camera_projection.hpp"

#include <stdexcept>

namespace fsai::fusion {

CameraProjector::CameraProjector(const CameraIntrinsics& intrinsics,
                                 const Eigen::Isometry3d& optical_T_base)
    : intrinsics_(intrinsics),
      optical_T_base_(optical_T_base),
      origin_base_(optical_T_base.inverse().translation()) {
  if (!(intrinsics.fx > 0.0) || !(intrinsics.fy > 0.0)) {
    throw std::invalid_argument("camera intrinsics: fx and fy must be positive");
  }
  if (intrinsics.width_px <= 0 || intrinsics.height_px <= 0) {
    throw std::invalid_argument("camera intrinsics: width and height must be positive");
  }
  if (!optical_T_base.matrix().allFinite()) {
    throw std::invalid_argument("camera mount: optical_T_base must be finite");
  }
  for (const double k : intrinsics.distortion) distorted_ = distorted_ || k != 0.0;
}

Eigen::Vector2d CameraProjector::distort(const Eigen::Vector2d& n) const {
  if (!distorted_) return n;
  const auto& d = intrinsics_.distortion;
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  return {x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
          y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y};
}

double CameraProjector::depth_of(const Eigen::Vector3d& point_base) const {
  return (optical_T_base_ * point_base).z();
}

Projection CameraProjector::project(const Eigen::Vector3d& point_base, double margin_px) const {
  Projection out;
  const Eigen::Vector3d p = optical_T_base_ * point_base;
  out.depth_m = p.z();
  out.in_front = p.z() > kNearLimitM && p.allFinite();
  if (!out.in_front) return out;
  const Eigen::Vector2d n = distort(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  out.pixel = {intrinsics_.fx * n.x() + intrinsics_.cx, intrinsics_.fy * n.y() + intrinsics_.cy};
  // pixel centres at integers: the image spans [-0.5, size - 0.5)
  out.in_image =
      out.pixel.x() >= -0.5 - margin_px && out.pixel.x() < intrinsics_.width_px - 0.5 + margin_px &&
      out.pixel.y() >= -0.5 - margin_px && out.pixel.y() < intrinsics_.height_px - 0.5 + margin_px;
  return out;
}

}  // namespace fsai::fusion
