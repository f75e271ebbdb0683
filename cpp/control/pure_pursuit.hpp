#pragma once

#include <Eigen/Core>

#include "control/control_config.hpp"

namespace fsai::control {

// A path as rows of (x, y), in base_link (rear axle centre, x forward, y left) unless named.
using PathXY = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
using PathRef = Eigen::Ref<const PathXY>;

// The lookahead point on a path.
struct Target {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  bool at_end = false;  // no crossing of the circle ahead: the path's last point
};

// One steering command and how it was found.
struct Steering {
  double steering_rad = 0.0;   // the command: angle- and rate-limited, positive left
  double geometric_rad = 0.0;  // atan(2 L sin(alpha) / L_d), before the limits
  double lookahead_m = 0.0;    // L_d
  Eigen::Vector2d target = Eigen::Vector2d::Zero();  // in base_link
  double alpha_rad = 0.0;                            // the target's bearing from the x axis
  bool at_end = false;  // the target is the path's end (the path is shorter than L_d)
  ControlStatus status = ControlStatus::kOk;
  bool valid() const { return status == ControlStatus::kOk; }
};

// L_d = k_ld v + l_fc, clamped to [lookahead_min_m, lookahead_max_m]; v below 0 counts as 0.
double lookahead_distance(const PurePursuitConfig& config, double speed_mps);

// The first exit of the polyline from the circle of radius `radius` about the origin, searched
// from the segment nearest the origin onwards and interpolated along the segment; the last point
// when the path never leaves the circle ahead. The path must not be empty.
Target find_target(const PathRef& path_xy, double radius);

// Pure pursuit's angle for a target at bearing alpha: atan(2 L sin(alpha) / L_d).
double pure_pursuit_angle(double wheelbase_m, double alpha_rad, double lookahead_m);

// Moves `previous` towards `wanted` by at most max_rate * dt, within +-limit.
double limit_steering(double wanted, double previous, double limit, double max_rate, double dt);

// Pure pursuit with the car's steering limit and rate limit; remembers the last command.
class PurePursuit {
 public:
  explicit PurePursuit(const PurePursuitConfig& config = PurePursuitConfig{});

  // Bad input (an empty path, NaN in it or in the speed, dt <= 0) holds the last command and
  // says why in the status; it never throws.
  Steering compute(const PathRef& path_xy, double speed_mps, double dt_s);

  // Forgets the last command; the next starts rate-limited from `steering_rad` (e.g. measured).
  void reset(double steering_rad = 0.0);

  double last_steering_rad() const { return last_; }
  const PurePursuitConfig& config() const { return config_; }

 private:
  Steering hold(ControlStatus status) const;

  PurePursuitConfig config_;
  double last_ = 0.0;
};

}  // namespace fsai::control
