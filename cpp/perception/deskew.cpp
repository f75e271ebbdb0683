#include "perception/deskew.hpp"

#include <cmath>

namespace fsai::perception {

void deskew_scan(const ScanView& scan, const float* times_s, float reference_s,
                 const Twist2D& twist, const Eigen::Matrix4f& base_T_lidar, float* out) {
  const Eigen::Matrix3f rotation = base_T_lidar.topLeftCorner<3, 3>();
  const Eigen::Vector3f mount = base_T_lidar.topRightCorner<3, 1>();
  const Eigen::Matrix3f back = rotation.transpose();
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const float t = times_s[i];
    const float dt = std::isfinite(t) ? t - reference_s : 0.0F;  // the firing, after the reference
    // base_link at the firing, in base_link at the reference: a turn of yaw_rate * dt along an
    // arc whose mean heading is half of it
    const float half_yaw = 0.5F * twist.yaw_rate * dt;
    const float half_c = std::cos(half_yaw);
    const float half_s = std::sin(half_yaw);
    const float c = 1.0F - 2.0F * half_s * half_s;  // of the whole yaw, by the double angle
    const float s = 2.0F * half_s * half_c;
    const Eigen::Vector3f fired =
        rotation * Eigen::Vector3f(scan.x(i), scan.y(i), scan.z(i)) + mount;
    const Eigen::Vector3f moved(
        (c * fired.x() - s * fired.y()) + (half_c * twist.vx - half_s * twist.vy) * dt,
        (s * fired.x() + c * fired.y()) + (half_s * twist.vx + half_c * twist.vy) * dt, fired.z());
    const Eigen::Vector3f p = back * (moved - mount);
    float* row = out + 4 * i;
    row[0] = p.x();
    row[1] = p.y();
    row[2] = p.z();
    row[3] = scan.intensity(i);
  }
}

}  // namespace fsai::perception
