#include "ekf/vehicle_model.hpp"

#include <cmath>

namespace fsai::ekf {

double wrap_angle(double a) {
  constexpr double kPi = 3.14159265358979323846;
  if (a >= -kPi && a < kPi) return a;
  return a - 2.0 * kPi * std::floor((a + kPi) / (2.0 * kPi));
}

void predict_state(const StateVector& x, const ImuInput& u, double dt, const ImuLever& lever,
                   StateVector* x_out, StateMatrix* F) {
  const double w = u.wz - x(kBg);
  const double ax = u.fx - x(kBax) + w * w * lever.x_m;
  const double ay = u.fy - x(kBay) + w * w * lever.y_m;
  const double heading = x(kYaw) + 0.5 * w * dt;
  const double c = std::cos(heading);
  const double s = std::sin(heading);
  const double vx = x(kVx);
  const double vy = x(kVy);
  // The lever arm's tangential term (yaw acceleration x lever): integrated over the step it is
  // the change of yaw rate, from the state's rate (the last sample's) to this sample's.
  const double dw = w - x(kR);

  StateVector& n = *x_out;
  n = x;
  n(kX) = x(kX) + (vx * c - vy * s) * dt;
  n(kY) = x(kY) + (vx * s + vy * c) * dt;
  n(kYaw) = wrap_angle(x(kYaw) + w * dt);
  n(kVx) = vx + (ax + w * vy) * dt + dw * lever.y_m;
  n(kVy) = vy + (ay - w * vx) * dt - dw * lever.x_m;
  n(kR) = w;

  StateMatrix& J = *F;
  J.setIdentity();
  const double dx_dh = (-vx * s - vy * c) * dt;
  const double dy_dh = (vx * c - vy * s) * dt;
  J(kX, kYaw) = dx_dh;
  J(kX, kVx) = c * dt;
  J(kX, kVy) = -s * dt;
  J(kX, kBg) = dx_dh * (-0.5 * dt);
  J(kY, kYaw) = dy_dh;
  J(kY, kVx) = s * dt;
  J(kY, kVy) = c * dt;
  J(kY, kBg) = dy_dh * (-0.5 * dt);
  J(kYaw, kBg) = -dt;
  J(kVx, kVy) = w * dt;
  J(kVx, kR) = -lever.y_m;
  J(kVx, kBg) = (-2.0 * w * lever.x_m - vy) * dt - lever.y_m;
  J(kVx, kBax) = -dt;
  J(kVy, kVx) = -w * dt;
  J(kVy, kR) = lever.x_m;
  J(kVy, kBg) = (-2.0 * w * lever.y_m + vx) * dt + lever.x_m;
  J(kVy, kBay) = -dt;
  J(kR, kR) = 0.0;
  J(kR, kBg) = -1.0;
}

StateMatrix process_noise(const ImuConfig& config, double dt) {
  StateMatrix Q = StateMatrix::Zero();
  const double qp = config.position_noise_m_rts * config.position_noise_m_rts * dt;
  const double qa = config.accel_noise_mps2_rthz * config.accel_noise_mps2_rthz * dt;
  Q(kX, kX) = qp;
  Q(kY, kY) = qp;
  Q(kYaw, kYaw) = config.gyro_noise_rad_s_rthz * config.gyro_noise_rad_s_rthz * dt;
  Q(kVx, kVx) = qa;
  Q(kVy, kVy) = qa;
  Q(kR, kR) = config.yaw_rate_sigma_rad_s * config.yaw_rate_sigma_rad_s;
  Q(kBg, kBg) = config.gyro_bias_walk_rad_s_rts * config.gyro_bias_walk_rad_s_rts * dt;
  const double qb = config.accel_bias_walk_mps2_rts * config.accel_bias_walk_mps2_rts * dt;
  Q(kBax, kBax) = qb;
  Q(kBay, kBay) = qb;
  return Q;
}

}  // namespace fsai::ekf
