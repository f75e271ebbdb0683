#include "control/pure_pursuit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fsai::control {

namespace {

// The squared distance from the origin to the segment a-b.
double distance2_to_segment(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp(-a.dot(d) / len2, 0.0, 1.0) : 0.0;
  return (a + t * d).squaredNorm();
}

// The index of the segment (i, i + 1) nearest the origin; 0 for a single point.
Eigen::Index nearest_segment(const PathRef& path) {
  Eigen::Index best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i + 1 < path.rows(); ++i) {
    const double d2 = distance2_to_segment(path.row(i).transpose(), path.row(i + 1).transpose());
    if (d2 < best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

// The larger root t in [0, 1] of |a + t (b - a)| = r: where the segment leaves the circle.
bool exit_parameter(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double r, double* t) {
  const Eigen::Vector2d d = b - a;
  const double qa = d.squaredNorm();
  if (qa <= 0.0) return false;
  const double qb = 2.0 * a.dot(d);
  const double qc = a.squaredNorm() - r * r;
  const double disc = qb * qb - 4.0 * qa * qc;
  if (disc < 0.0) return false;
  const double root = (-qb + std::sqrt(disc)) / (2.0 * qa);
  if (root < 0.0 || root > 1.0) return false;
  *t = root;
  return true;
}

}  // namespace

double lookahead_distance(const PurePursuitConfig& c, double speed_mps) {
  const double ld = c.k_ld_s * std::max(speed_mps, 0.0) + c.l_fc_m;
  return std::clamp(ld, c.lookahead_min_m, c.lookahead_max_m);
}

Target find_target(const PathRef& path, double radius) {
  Target target;
  for (Eigen::Index i = nearest_segment(path); i + 1 < path.rows(); ++i) {
    const Eigen::Vector2d a = path.row(i).transpose();
    const Eigen::Vector2d b = path.row(i + 1).transpose();
    double t = 0.0;
    if (exit_parameter(a, b, radius, &t)) {
      target.point = a + t * (b - a);
      return target;
    }
  }
  target.point = path.row(path.rows() - 1).transpose();
  target.at_end = true;
  return target;
}

double pure_pursuit_angle(double wheelbase_m, double alpha_rad, double lookahead_m) {
  return std::atan(2.0 * wheelbase_m * std::sin(alpha_rad) / lookahead_m);
}

double limit_steering(double wanted, double previous, double limit, double max_rate, double dt) {
  const double step = max_rate * dt;
  const double moved = std::clamp(wanted, previous - step, previous + step);
  return std::clamp(moved, -limit, limit);
}

PurePursuit::PurePursuit(const PurePursuitConfig& config) : config_(config) { validate(config_); }

void PurePursuit::reset(double steering_rad) {
  last_ = std::isfinite(steering_rad)
              ? std::clamp(steering_rad, -config_.steer_limit_rad, config_.steer_limit_rad)
              : 0.0;
}

Steering PurePursuit::hold(ControlStatus status) const {
  Steering out;
  out.steering_rad = last_;
  out.geometric_rad = last_;
  out.status = status;
  return out;
}

Steering PurePursuit::compute(const PathRef& path_xy, double speed_mps, double dt_s) {
  if (!std::isfinite(speed_mps)) return hold(ControlStatus::kNonFiniteInput);
  if (!std::isfinite(dt_s) || dt_s <= 0.0) return hold(ControlStatus::kBadTimeStep);
  if (path_xy.rows() == 0) return hold(ControlStatus::kEmptyPath);
  if (!path_xy.allFinite()) return hold(ControlStatus::kNonFiniteInput);

  Steering out;
  out.lookahead_m = lookahead_distance(config_, speed_mps);
  const Target target = find_target(path_xy, out.lookahead_m);
  out.target = target.point;
  out.at_end = target.at_end;
  out.alpha_rad = std::atan2(target.point.y(), target.point.x());
  out.geometric_rad = pure_pursuit_angle(config_.wheelbase_m, out.alpha_rad, out.lookahead_m);
  out.steering_rad = limit_steering(out.geometric_rad, last_, config_.steer_limit_rad,
                                    config_.steer_rate_rad_s, dt_s);
  last_ = out.steering_rad;
  return out;
}

}  // namespace fsai::control
