#pragma once

#include <Eigen/Core>

namespace fsai::ekf {

// The planar vehicle state in odom: base_link's pose, its body velocities and yaw rate, and
// the IMU biases that matter on flat ground.
enum StateIndex : int {
  kX = 0,    // m, odom
  kY = 1,    // m, odom
  kYaw = 2,  // rad, odom (wrapped to [-pi, pi))
  kVx = 3,   // m/s, base_link
  kVy = 4,   // m/s, base_link
  kR = 5,    // yaw rate, rad/s
  kBg = 6,   // gyro z bias, rad/s
  kBax = 7,  // accelerometer x bias, m/s^2 (base_link axes)
  kBay = 8,  // accelerometer y bias, m/s^2
  kStateSize = 9
};

using StateVector = Eigen::Matrix<double, kStateSize, 1>;
using StateMatrix = Eigen::Matrix<double, kStateSize, kStateSize>;

// One IMU sample turned into base_link axes: specific force x, y at the IMU and yaw rate.
struct ImuInput {
  double fx = 0.0;
  double fy = 0.0;
  double wz = 0.0;
};

double wrap_angle(double a);

}  // namespace fsai::ekf
