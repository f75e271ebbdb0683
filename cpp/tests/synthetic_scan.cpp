#include "tests/synthetic_scan.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Geometry>

namespace fsai::synth {

namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;
constexpr double kNoHit = std::numeric_limits<double>::infinity();
constexpr double kMinT = 1e-6;

// The nearer of the two roots of a t^2 + b t + c = 0 for which `valid(t)`, else kNoHit.
template <typename Valid>
double quadratic_hit(double a, double b, double c, Valid valid) {
  if (std::abs(a) < 1e-12) {
    if (std::abs(b) < 1e-12) return kNoHit;
    const double t = -c / b;
    return t > kMinT && valid(t) ? t : kNoHit;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return kNoHit;
  const double s = std::sqrt(disc);
  double t0 = (-b - s) / (2.0 * a);
  double t1 = (-b + s) / (2.0 * a);
  if (t0 > t1) std::swap(t0, t1);
  if (t0 > kMinT && valid(t0)) return t0;
  if (t1 > kMinT && valid(t1)) return t1;
  return kNoHit;
}

// A horizontal disc of `radius` around (cx, cy) at height z.
double disc_hit(const Vec3& o, const Vec3& d, double cx, double cy, double z, double radius) {
  if (std::abs(d.z()) < 1e-12) return kNoHit;
  const double t = (z - o.z()) / d.z();
  if (t <= kMinT) return kNoHit;
  const double x = o.x() + t * d.x() - cx;
  const double y = o.y() + t * d.y() - cy;
  return x * x + y * y <= radius * radius ? t : kNoHit;
}

// An axis-aligned box [lo, hi] (slab method), entered from outside.
double aabb_hit(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi) {
  double t_near = -kNoHit;
  double t_far = kNoHit;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (o[k] < lo[k] || o[k] > hi[k]) return kNoHit;
      continue;
    }
    double t0 = (lo[k] - o[k]) / d[k];
    double t1 = (hi[k] - o[k]) / d[k];
    if (t0 > t1) std::swap(t0, t1);
    t_near = std::max(t_near, t0);
    t_far = std::min(t_far, t1);
  }
  return t_near <= t_far && t_near > kMinT ? t_near : kNoHit;
}

// A vertical truncated cone around (cx, cy): radius r0 at z0 to r1 at z1, with a top cap.
double frustum_hit(const Vec3& o, const Vec3& d, double cx, double cy, double z0, double z1,
                   double r0, double r1) {
  const double k = (r1 - r0) / (z1 - z0);  // radius change per metre of height
  const double px = o.x() - cx;
  const double py = o.y() - cy;
  const double rho0 = r0 + k * (o.z() - z0);  // radius of the surface at the ray origin's height
  const double a = d.x() * d.x() + d.y() * d.y() - k * k * d.z() * d.z();
  const double b = 2.0 * (px * d.x() + py * d.y() - k * d.z() * rho0);
  const double c = px * px + py * py - rho0 * rho0;
  const double side = quadratic_hit(a, b, c, [&](double t) {
    const double z = o.z() + t * d.z();
    return z >= z0 && z <= z1;
  });
  return std::min(side, disc_hit(o, d, cx, cy, z1, r1));
}

double cone_hit(const Vec3& o, const Vec3& d, const ConeObject& cone, double ground) {
  const perception::ConeGeometry& g = cone.geometry;
  const double half = 0.5 * g.base_width_m;
  const double plate_top = ground + g.plate_height_m;
  const double plate = aabb_hit(o, d, Vec3(cone.x - half, cone.y - half, ground),
                                Vec3(cone.x + half, cone.y + half, plate_top));
  const double body = frustum_hit(o, d, cone.x, cone.y, plate_top, ground + g.height_m,
                                  0.5 * g.body_bottom_diameter_m, 0.5 * g.body_top_diameter_m);
  return std::min(plate, body);
}

double cylinder_hit(const Vec3& o, const Vec3& d, const CylinderObject& cyl, double ground) {
  return frustum_hit(o, d, cyl.x, cyl.y, ground, ground + cyl.height, cyl.radius, cyl.radius);
}

double box_hit(const Vec3& o, const Vec3& d, const BoxObject& box, double ground) {
  // Into the box's own frame: rotate by -yaw about its centre.
  const double c = std::cos(box.yaw);
  const double s = std::sin(box.yaw);
  const double ox = o.x() - box.cx;
  const double oy = o.y() - box.cy;
  const Vec3 lo(c * ox + s * oy, -s * ox + c * oy, o.z());
  const Vec3 ld(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  return aabb_hit(lo, ld, Vec3(-0.5 * box.length, -0.5 * box.width, ground),
                  Vec3(0.5 * box.length, 0.5 * box.width, ground + box.height));
}

bool in_sector(double azimuth, double from, double to) {
  const auto wrap = [](double a) { return a - 2.0 * kPi * std::floor(a / (2.0 * kPi)); };
  return wrap(azimuth - from) <= wrap(to - from);
}

}  // namespace

Eigen::Matrix4f mount(float x, float y, float z, float yaw, float pitch, float roll) {
  Eigen::Matrix4f t = Eigen::Matrix4f::Identity();
  t.topLeftCorner<3, 3>() = (Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitZ()) *
                             Eigen::AngleAxisf(pitch, Eigen::Vector3f::UnitY()) *
                             Eigen::AngleAxisf(roll, Eigen::Vector3f::UnitX()))
                                .toRotationMatrix();
  t.topRightCorner<3, 1>() = Eigen::Vector3f(x, y, z);
  return t;
}

Scan cast_scan(const Scene& scene, const Eigen::Matrix4f& base_T_lidar,
               const perception::SensorModel& sensor) {
  const Eigen::Matrix3d rotation = base_T_lidar.topLeftCorner<3, 3>().cast<double>();
  const Vec3 origin = base_T_lidar.topRightCorner<3, 1>().cast<double>();
  const Vec3 ground_normal(-scene.slope_x, -scene.slope_y, 1.0);
  const int channels = std::max(sensor.channels, 1);
  const int columns = static_cast<int>(std::lround(360.0 / sensor.azimuth_step_deg));
  std::mt19937 rng(scene.seed);
  std::normal_distribution<double> noise(0.0, std::max(0.0, double{scene.range_noise_m}));

  // Ground heights under the objects, once.
  std::vector<double> cone_ground;
  for (const ConeObject& c : scene.cones) cone_ground.push_back(scene.ground_z(c.x, c.y));
  std::vector<double> cylinder_ground;
  for (const CylinderObject& c : scene.cylinders) {
    cylinder_ground.push_back(scene.ground_z(c.x, c.y));
  }
  std::vector<double> box_ground;
  for (const BoxObject& b : scene.boxes) box_ground.push_back(scene.ground_z(b.cx, b.cy));

  Scan scan;
  scan.data.reserve(static_cast<std::size_t>(channels) * static_cast<std::size_t>(columns) * 4);
  for (int ring = 0; ring < channels; ++ring) {
    const double frac = channels == 1 ? 0.0 : static_cast<double>(ring) / (channels - 1);
    const double elevation =
        (sensor.elevation_min_deg + frac * (sensor.elevation_max_deg - sensor.elevation_min_deg)) *
        kPi / 180.0;
    for (int col = 0; col < columns; ++col) {
      const double azimuth = col * double{sensor.azimuth_step_deg} * kPi / 180.0;
      const Vec3 dir_lidar(std::cos(elevation) * std::cos(azimuth),
                           std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
      const Vec3 d = rotation * dir_lidar;
      double t = kNoHit;
      float intensity = kObjectIntensity;
      for (std::size_t i = 0; i < scene.cones.size(); ++i) {
        t = std::min(t, cone_hit(origin, d, scene.cones[i], cone_ground[i]));
      }
      for (std::size_t i = 0; i < scene.cylinders.size(); ++i) {
        t = std::min(t, cylinder_hit(origin, d, scene.cylinders[i], cylinder_ground[i]));
      }
      for (std::size_t i = 0; i < scene.boxes.size(); ++i) {
        t = std::min(t, box_hit(origin, d, scene.boxes[i], box_ground[i]));
      }
      const double denom = ground_normal.dot(d);
      if (scene.has_ground && denom < -1e-12) {
        const double t_ground = -ground_normal.dot(origin) / denom;
        if (t_ground > kMinT && t_ground < t) {
          t = scene.ground_dropout &&
                      in_sector(azimuth, scene.dropout_from_rad, scene.dropout_to_rad)
                  ? kNoHit
                  : t_ground;
          intensity = kGroundIntensity;
        }
      }
      if (!(t <= scene.max_range_m)) {
        if (scene.emit_no_return) {
          const float nan = std::numeric_limits<float>::quiet_NaN();
          scan.data.insert(scan.data.end(), {nan, nan, nan, 0.0F});
        }
        continue;
      }
      if (scene.range_noise_m > 0.0F) t += noise(rng);
      const Vec3 p = t * dir_lidar;
      scan.data.insert(scan.data.end(), {static_cast<float>(p.x()), static_cast<float>(p.y()),
                                         static_cast<float>(p.z()), intensity});
    }
  }
  return scan;
}

}  // namespace fsai::synth
