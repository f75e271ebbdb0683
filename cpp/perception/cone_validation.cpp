#include "perception/cone_validation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace fsai::perception {

namespace {

// Mean depth of the visible half of a circle behind its silhouette's centre, for returns
// spread evenly across it: the centroid of a cone's returns lies this fraction of the radius
// in front of its axis.
constexpr float kVisibleSurfaceDepth = 3.14159265F / 4.0F;

}  // namespace

struct ConeValidator::Extent {
  int n = 0;
  Eigen::Vector2f centroid = Eigen::Vector2f::Zero();
  Eigen::Vector2f ray = Eigen::Vector2f::UnitX();  // unit, from the sensor to the centroid
  float range_m = 0.0F;
  float width_m = 0.0F;
  float depth_m = 0.0F;
  float top_m = 0.0F;  // above the ground
  float mean_intensity = 0.0F;
};

ConeValidator::ConeValidator(const LidarDetectorConfig& config)
    : validation_(config.validation),
      confidence_(config.confidence),
      small_(config.small_cone),
      large_(config.large_cone),
      band_min_height_m_(config.candidates.min_height_m),
      max_cluster_points_(config.cluster.max_cluster_points),
      beam_(config.sensor) {}

int ConeValidator::min_points(float range_m, float sensor_height_m) const {
  const float expected =
      beam_.expected_returns(small_, range_m, sensor_height_m, band_min_height_m_);
  const int wanted = static_cast<int>(std::lround(validation_.min_points_fraction * expected));
  return std::max(validation_.min_points_floor, std::min(wanted, validation_.min_points_cap));
}

ConeValidator::Extent ConeValidator::measure(const ScanContext& scan, const std::uint32_t* begin,
                                             const std::uint32_t* end) const {
  Extent e;
  e.n = static_cast<int>(end - begin);
  double sx = 0.0;
  double sy = 0.0;
  double si = 0.0;
  for (const std::uint32_t* it = begin; it != end; ++it) {
    const PointXYZI& p = scan.candidates[*it];
    sx += p.x;
    sy += p.y;
    si += p.intensity;
  }
  const double inv_n = 1.0 / e.n;
  e.centroid = Eigen::Vector2f(static_cast<float>(sx * inv_n), static_cast<float>(sy * inv_n));
  e.mean_intensity = static_cast<float>(si * inv_n);
  const Eigen::Vector2f offset = e.centroid - scan.sensor.head<2>();
  e.range_m = offset.norm();
  if (e.range_m > 1e-6F) e.ray = offset / e.range_m;
  const Eigen::Vector2f lateral(-e.ray.y(), e.ray.x());
  float lo_l = std::numeric_limits<float>::max();
  float hi_l = std::numeric_limits<float>::lowest();
  float lo_r = lo_l;
  float hi_r = hi_l;
  e.top_m = std::numeric_limits<float>::lowest();
  for (const std::uint32_t* it = begin; it != end; ++it) {
    const PointXYZI& p = scan.candidates[*it];
    const Eigen::Vector2f d(p.x - e.centroid.x(), p.y - e.centroid.y());
    const float l = d.dot(lateral);
    const float r = d.dot(e.ray);
    lo_l = std::min(lo_l, l);
    hi_l = std::max(hi_l, l);
    lo_r = std::min(lo_r, r);
    hi_r = std::max(hi_r, r);
    e.top_m = std::max(e.top_m, p.z - scan.ground.height(p.x, p.y));
  }
  e.width_m = hi_l - lo_l;
  e.depth_m = hi_r - lo_r;
  return e;
}

ConeSize ConeValidator::classify(const Extent& e, float sensor_height_m) const {
  const bool fits_small =
      e.width_m <= small_.body_bottom_diameter_m + validation_.width_tolerance_m &&
      e.top_m <= small_.height_m + validation_.height_tolerance_m;
  if (!fits_small) return ConeSize::kLarge;
  // A ring crossing the band where only a large cone has a body, and no return there: small.
  const float low = small_.height_m + validation_.height_tolerance_m;
  const float high = large_.height_m - 0.5F * validation_.height_tolerance_m;
  if (beam_.ring_crosses(e.range_m, sensor_height_m, low, high)) return ConeSize::kSmall;
  return ConeSize::kUnknown;
}

float ConeValidator::confidence(const ScanContext& scan, const Extent& e,
                                const ConeGeometry& geometry, const Eigen::Vector2f& centre,
                                const std::uint32_t* begin, const std::uint32_t* end) const {
  const float sensor_height = scan.sensor_height_over(centre.x(), centre.y());
  const float expected =
      beam_.expected_returns(geometry, e.range_m, sensor_height, band_min_height_m_);
  double sq = 0.0;
  for (const std::uint32_t* it = begin; it != end; ++it) {
    const PointXYZI& p = scan.candidates[*it];
    const float d = std::hypot(p.x - centre.x(), p.y - centre.y());
    const float r = geometry.radius_at(p.z - scan.ground.height(p.x, p.y));
    sq += static_cast<double>((d - r) * (d - r));
  }
  const auto rms = static_cast<float>(std::sqrt(sq / e.n));
  const float z = rms / confidence_.shape_sigma_m;
  const float shape_score = std::exp(-0.5F * z * z);
  float weighted = confidence_.count_weight * count_score(e.n, expected) +
                   confidence_.shape_weight * shape_score;
  float weights = confidence_.count_weight + confidence_.shape_weight;
  if (scan.has_intensity) {
    const float intensity_score =
        std::min(1.0F, e.mean_intensity / std::max(confidence_.intensity_reference, 1e-6F));
    weighted += confidence_.intensity_weight * intensity_score;
    weights += confidence_.intensity_weight;
  }
  return weights > 0.0F ? std::clamp(weighted / weights, 0.0F, 1.0F) : 0.0F;
}

ConeValidator::Fit ConeValidator::fit_shape(const ScanContext& scan, const Extent& e,
                                            const ConeGeometry& geometry,
                                            const std::uint32_t* begin,
                                            const std::uint32_t* end) const {
  float mean_radius = 0.0F;
  for (const std::uint32_t* it = begin; it != end; ++it) {
    const PointXYZI& p = scan.candidates[*it];
    mean_radius += geometry.radius_at(p.z - scan.ground.height(p.x, p.y));
  }
  mean_radius /= static_cast<float>(e.n);
  Fit fit;
  fit.centre = e.centroid + e.ray * (kVisibleSurfaceDepth * mean_radius);
  fit.score = confidence(scan, e, geometry, fit.centre, begin, end);
  return fit;
}

// Agreement of the returns with the returns expected at that range, 1 when equal: too few is
// a partly hidden object, too many is something larger, and any return where beam geometry
// expects none on a cone (between the rings) is most likely not a cone: with the expected
// count floored at min_expected_returns, n returns there score min_expected_returns / n.
float ConeValidator::count_score(int n, float expected) const {
  const float seen = static_cast<float>(n);
  const float wanted = std::max(expected, confidence_.min_expected_returns);
  return std::min(seen, wanted) / std::max(seen, wanted);
}

Rejection ConeValidator::evaluate(const ScanContext& scan, const std::uint32_t* begin,
                                  const std::uint32_t* end, LidarCone& cone) const {
  const auto n = static_cast<int>(end - begin);
  if (n > max_cluster_points_) return Rejection::kTooManyPoints;
  if (n <= 0) return Rejection::kTooFewPoints;
  const Extent e = measure(scan, begin, end);
  const float sensor_height = scan.sensor_height_over(e.centroid.x(), e.centroid.y());
  if (n < min_points(e.range_m, sensor_height)) return Rejection::kTooFewPoints;
  if (e.width_m > large_.body_bottom_diameter_m + validation_.width_tolerance_m) {
    return Rejection::kTooWide;
  }
  if (e.depth_m > large_.body_bottom_diameter_m + validation_.depth_tolerance_m) {
    return Rejection::kTooDeep;
  }
  if (e.top_m > large_.height_m + validation_.height_tolerance_m) return Rejection::kTooTall;

  const ConeSize size = classify(e, sensor_height);
  // A cone of unknown size is judged as whichever of the two shapes fits it better.
  Fit fit = fit_shape(scan, e, size == ConeSize::kLarge ? large_ : small_, begin, end);
  if (size == ConeSize::kUnknown) {
    const Fit as_large = fit_shape(scan, e, large_, begin, end);
    if (as_large.score > fit.score) fit = as_large;
  }
  const Eigen::Vector2f centre = fit.centre;

  bool under_tall_object = false;
  scan.column_index.for_each_within(centre.x(), centre.y(), validation_.column_radius_m,
                                    [&](std::uint32_t) { under_tall_object = true; });
  if (under_tall_object) return Rejection::kUnderTallObject;
  if (fit.score < confidence_.min_confidence) return Rejection::kLowConfidence;
  const float score = fit.score;

  cone.x = centre.x();
  cone.y = centre.y();
  cone.z = scan.ground.height(centre.x(), centre.y());
  cone.width_m = e.width_m;
  cone.height_m = e.top_m;
  cone.range_m = e.range_m;
  cone.num_points = n;
  cone.confidence = score;
  cone.size = size;
  return Rejection::kAccepted;
}

}  // namespace fsai::perception
