#pragma once

#include <Eigen/Core>

#include "ekf/state.hpp"

namespace fsai::ekf {

// A linearised measurement: innovation y = z - h(x) (angles wrapped), Jacobian H and noise R.
template <int M>
struct Linearized {
  Eigen::Matrix<double, M, 1> innovation = Eigen::Matrix<double, M, 1>::Zero();
  Eigen::Matrix<double, M, kStateSize> H = Eigen::Matrix<double, M, kStateSize>::Zero();
  Eigen::Matrix<double, M, M> R = Eigen::Matrix<double, M, M>::Zero();
};

// GNSS antenna position in odom (east, north of the local frame): p + R(yaw) * lever.
Linearized<2> gnss_position(const StateVector& x, const Eigen::Vector2d& z, double sigma_m,
                            const Eigen::Vector2d& lever);

// GNSS course (ENU, rad) and speed over ground of the antenna.
Linearized<2> gnss_velocity(const StateVector& x, double course_rad, double speed_mps,
                            double course_sigma_rad, double speed_sigma_mps,
                            const Eigen::Vector2d& lever);

// Rear-left and rear-right wheel speeds (m/s at the contact patch): vx -+ r * track / 2.
Linearized<2> rear_wheels(const StateVector& x, const Eigen::Vector2d& z, double sigma_mps,
                          double track_m);

// The single-track constraint at the rear axle, with linear tyres in steady cornering: with the
// lateral acceleration ay = r vx, the rear axle slides out at the slip angle ks ay and the front
// understeers by the gradient ku ay:  0 = vy + ks ay vx,  0 = r - vx tan(steer - ku ay) / L.
// ks = ku = 0 is the kinematic constraint vy = 0, r = vx tan(steer) / L.
Linearized<2> steering_constraint(const StateVector& x, double steer_rad, double wheelbase_m,
                                  double vy_sigma_mps, double yaw_rate_sigma_rad_s,
                                  double rear_slip_rad_per_mps2 = 0.0,
                                  double understeer_rad_per_mps2 = 0.0);

// Standstill: vx = vy = r = 0.
Linearized<3> zero_velocity(const StateVector& x, double velocity_sigma_mps,
                            double yaw_rate_sigma_rad_s);

}  // namespace fsai::ekf
