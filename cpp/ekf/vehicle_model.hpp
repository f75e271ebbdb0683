#pragma once

#include "ekf/ekf_config.hpp"
#include "ekf/state.hpp"

namespace fsai::ekf {

// Geometry the motion model needs: the IMU's lever arm in base_link.
struct ImuLever {
  double x_m = 0.0;
  double y_m = 0.0;
};

// The IMU-driven motion model over dt: x' = f(x, u, dt) and its Jacobian F = df/dx.
// Base_link's acceleration is the IMU's specific force (gravity-free on flat ground) minus bias,
// plus the lever arm's centripetal term and its tangential one (the yaw acceleration, taken as
// the step from the state's yaw rate to the sample's, so that a step of yaw rate moves the
// base's lateral velocity by -lx dr and not the IMU point's); body velocities turn with the yaw
// rate; position integrates with the mid-step heading.
void predict_state(const StateVector& x, const ImuInput& u, double dt, const ImuLever& lever,
                   StateVector* x_out, StateMatrix* F);

// Discrete process noise Q over dt.
StateMatrix process_noise(const ImuConfig& config, double dt);

}  // namespace fsai::ekf
