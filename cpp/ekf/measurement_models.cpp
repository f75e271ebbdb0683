#include "ekf/measurement_models.hpp"

#include <algorithm>
#include <cmath>

namespace fsai::ekf {

Linearized<2> gnss_position(const StateVector& x, const Eigen::Vector2d& z, double sigma_m,
                            const Eigen::Vector2d& lever) {
  const double c = std::cos(x(kYaw));
  const double s = std::sin(x(kYaw));
  Linearized<2> m;
  m.innovation << z.x() - (x(kX) + c * lever.x() - s * lever.y()),
      z.y() - (x(kY) + s * lever.x() + c * lever.y());
  m.H(0, kX) = 1.0;
  m.H(1, kY) = 1.0;
  m.H(0, kYaw) = -s * lever.x() - c * lever.y();
  m.H(1, kYaw) = c * lever.x() - s * lever.y();
  m.R = Eigen::Matrix2d::Identity() * (sigma_m * sigma_m);
  return m;
}

Linearized<2> gnss_velocity(const StateVector& x, double course_rad, double speed_mps,
                            double course_sigma_rad, double speed_sigma_mps,
                            const Eigen::Vector2d& lever) {
  const double u = x(kVx) - x(kR) * lever.y();  // antenna velocity in base_link axes
  const double v = x(kVy) + x(kR) * lever.x();
  const double n2 = std::max(u * u + v * v, 1e-6);
  const double n = std::sqrt(n2);
  Linearized<2> m;
  m.innovation << wrap_angle(course_rad - (x(kYaw) + std::atan2(v, u))), speed_mps - n;
  const double dc_du = -v / n2;
  const double dc_dv = u / n2;
  m.H(0, kYaw) = 1.0;
  m.H(0, kVx) = dc_du;
  m.H(0, kVy) = dc_dv;
  m.H(0, kR) = -dc_du * lever.y() + dc_dv * lever.x();
  m.H(1, kVx) = u / n;
  m.H(1, kVy) = v / n;
  m.H(1, kR) = -(u / n) * lever.y() + (v / n) * lever.x();
  m.R(0, 0) = course_sigma_rad * course_sigma_rad;
  m.R(1, 1) = speed_sigma_mps * speed_sigma_mps;
  return m;
}

Linearized<2> rear_wheels(const StateVector& x, const Eigen::Vector2d& z, double sigma_mps,
                          double track_m) {
  const double half = 0.5 * track_m;
  Linearized<2> m;
  m.innovation << z.x() - (x(kVx) - x(kR) * half), z.y() - (x(kVx) + x(kR) * half);
  m.H(0, kVx) = 1.0;
  m.H(0, kR) = -half;
  m.H(1, kVx) = 1.0;
  m.H(1, kR) = half;
  m.R = Eigen::Matrix2d::Identity() * (sigma_mps * sigma_mps);
  return m;
}

Linearized<2> steering_constraint(const StateVector& x, double steer_rad, double wheelbase_m,
                                  double vy_sigma_mps, double yaw_rate_sigma_rad_s,
                                  double rear_slip_rad_per_mps2, double understeer_rad_per_mps2) {
  const double vx = x(kVx);
  const double r = x(kR);
  const double ay = r * vx;
  const double ks = rear_slip_rad_per_mps2;
  const double ku = understeer_rad_per_mps2;
  const double t = std::tan(steer_rad - ku * ay);
  const double dt_day = -(1.0 + t * t) * ku;  // d tan(steer - ku ay) / d ay
  Linearized<2> m;
  m.innovation << -(x(kVy) + ks * ay * vx), -(r - vx * t / wheelbase_m);
  m.H(0, kVy) = 1.0;
  m.H(0, kVx) = 2.0 * ks * r * vx;
  m.H(0, kR) = ks * vx * vx;
  m.H(1, kR) = 1.0 - vx * dt_day * vx / wheelbase_m;
  m.H(1, kVx) = -(t + vx * dt_day * r) / wheelbase_m;
  m.R(0, 0) = vy_sigma_mps * vy_sigma_mps;
  m.R(1, 1) = yaw_rate_sigma_rad_s * yaw_rate_sigma_rad_s;
  return m;
}

Linearized<3> zero_velocity(const StateVector& x, double velocity_sigma_mps,
                            double yaw_rate_sigma_rad_s) {
  Linearized<3> m;
  m.innovation << -x(kVx), -x(kVy), -x(kR);
  m.H(0, kVx) = 1.0;
  m.H(1, kVy) = 1.0;
  m.H(2, kR) = 1.0;
  const double sv = velocity_sigma_mps * velocity_sigma_mps;
  m.R.diagonal() << sv, sv, yaw_rate_sigma_rad_s * yaw_rate_sigma_rad_s;
  return m;
}

}  // namespace fsai::ekf
