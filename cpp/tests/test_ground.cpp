#include "perception/ground.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "perception/crop.hpp"
#include "tests/synthetic_scan.hpp"

namespace fsai::perception {
namespace {

constexpr float kPi = 3.14159265F;

// The cropped base_link points of a synthetic scene, as the detector hands them on.
PointVector cropped(const synth::Scene& scene) {
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  PointVector points;
  crop_scan(scan.view(), synth::mount(), CropConfig{}, points);
  return points;
}

GroundEstimate estimate(GroundMethod method, const PointVector& points) {
  GroundConfig config;
  config.method = method;
  GroundEstimator estimator(config);
  return estimator.estimate(points);
}

// The largest height error of `plane` against the scene's ground on a circle of `radius`
// around base_link (and at its centre).
float max_error(const GroundPlane& plane, const synth::Scene& scene, float radius) {
  float worst = std::abs(plane.height(0.0F, 0.0F) - scene.ground_z(0.0F, 0.0F));
  for (int k = 0; k < 16; ++k) {
    const float x = radius * std::cos(2.0F * kPi * static_cast<float>(k) / 16.0F);
    const float y = radius * std::sin(2.0F * kPi * static_cast<float>(k) / 16.0F);
    worst = std::max(worst, std::abs(plane.height(x, y) - scene.ground_z(x, y)));
  }
  return worst;
}

synth::Scene sloped() {
  synth::Scene scene;
  scene.slope_x = 0.02F;
  scene.slope_y = 0.01F;
  return scene;
}

// A busy scene: two rows of cones, a wall along the left, a post and a barrel.
void add_clutter(synth::Scene& scene) {
  for (float x = 4.0F; x < 30.0F; x += 3.0F) {
    scene.cones.push_back({x, 1.6F, kSmallCone});
    scene.cones.push_back({x + 1.5F, -1.6F, kLargeCone});
  }
  scene.boxes.push_back({12.0F, 5.0F, 0.0F, 10.0F, 0.1F, 1.2F});
  scene.cylinders.push_back({7.0F, -4.0F, 0.05F, 2.0F});
  scene.cylinders.push_back({10.0F, -6.0F, 0.3F, 0.9F});
}

std::string method_name(const ::testing::TestParamInfo<GroundMethod>& info) {
  switch (info.param) {
    case GroundMethod::kGridPlane:
      return "GridPlane";
    case GroundMethod::kRansacPlane:
      return "RansacPlane";
    case GroundMethod::kLowestFlat:
      return "LowestFlat";
  }
  return "Unknown";
}

class AllGroundMethods : public ::testing::TestWithParam<GroundMethod> {};
class PlaneGroundMethods : public ::testing::TestWithParam<GroundMethod> {};

TEST_P(AllGroundMethods, FlatGroundIsRecovered) {
  synth::Scene scene;
  scene.range_noise_m = 0.02F;
  const GroundEstimate g = estimate(GetParam(), cropped(scene));
  EXPECT_FALSE(g.from_prior);
  EXPECT_GT(g.support, 100U);
  EXPECT_LT(std::abs(g.plane.a), 0.01F);
  EXPECT_LT(std::abs(g.plane.b), 0.001F);
  EXPECT_LT(std::abs(g.plane.c), 0.001F);
}

TEST_P(AllGroundMethods, NoGroundFallsBackToThePrior) {
  synth::Scene scene;
  scene.has_ground = false;  // nothing but sky: no returns at all
  const PointVector points = cropped(scene);
  ASSERT_TRUE(points.empty());
  const GroundEstimate g = estimate(GetParam(), points);
  EXPECT_TRUE(g.from_prior);
  EXPECT_EQ(g.support, 0U);
  EXPECT_EQ(g.plane.a, 0.0F);
  EXPECT_EQ(g.plane.b, 0.0F);
  EXPECT_EQ(g.plane.c, 0.0F);
}

TEST_P(AllGroundMethods, TooFewPointsFallBackToThePrior) {
  const PointVector points{{5.0F, 0.0F, 0.1F, 0.0F}, {6.0F, 1.0F, 0.12F, 0.0F}};
  const GroundEstimate g = estimate(GetParam(), points);
  EXPECT_TRUE(g.from_prior);
  EXPECT_EQ(g.plane.a, 0.0F);
}

TEST_P(PlaneGroundMethods, GentleSlopeIsRecoveredTo30m) {
  const synth::Scene scene = sloped();
  const GroundEstimate g = estimate(GetParam(), cropped(scene));
  EXPECT_FALSE(g.from_prior);
  EXPECT_NEAR(g.plane.b, 0.02F, 5e-4F);
  EXPECT_NEAR(g.plane.c, 0.01F, 5e-4F);
  EXPECT_LT(max_error(g.plane, scene, 30.0F), 0.02F);
}

TEST_P(PlaneGroundMethods, MissingGroundSectorIsTolerated) {
  synth::Scene scene = sloped();
  scene.ground_dropout = true;  // no ground returns ahead-left: lidar azimuth 0..90 deg
  scene.dropout_from_rad = 0.0F;
  scene.dropout_to_rad = 0.5F * kPi;
  const PointVector points = cropped(scene);
  for (const PointXYZI& p : points) {
    ASSERT_FALSE(p.x > 1.3F && p.y > 0.1F) << "the dropout sector has a return";
  }
  const GroundEstimate g = estimate(GetParam(), points);
  EXPECT_FALSE(g.from_prior);
  EXPECT_LT(max_error(g.plane, scene, 30.0F), 0.02F);
}

TEST_P(PlaneGroundMethods, ConesAndWallsDoNotLiftTheGround) {
  synth::Scene scene = sloped();
  add_clutter(scene);
  scene.range_noise_m = 0.01F;
  const GroundEstimate g = estimate(GetParam(), cropped(scene));
  EXPECT_FALSE(g.from_prior);
  EXPECT_LT(max_error(g.plane, scene, 30.0F), 0.02F);
}

TEST_P(PlaneGroundMethods, HalfTheGroundMissingAndClutter) {
  // Half the ground missing (a 180 deg sector) and clutter on the rest.
  synth::Scene scene = sloped();
  add_clutter(scene);
  scene.ground_dropout = true;
  scene.dropout_from_rad = 0.5F * kPi;
  scene.dropout_to_rad = 1.5F * kPi;
  const GroundEstimate g = estimate(GetParam(), cropped(scene));
  EXPECT_FALSE(g.from_prior);
  EXPECT_LT(max_error(g.plane, scene, 20.0F), 0.02F);
}

TEST(GroundTest, GridPlaneWithOnlyConesKeepsThePrior) {
  // No ground, three cones: three cells of lowest points, under min_cells.
  synth::Scene scene;
  scene.has_ground = false;
  scene.cones = {{5.0F, 1.0F, kSmallCone}, {7.0F, -1.0F, kSmallCone}, {9.0F, 1.0F, kSmallCone}};
  const GroundEstimate g = estimate(GroundMethod::kGridPlane, cropped(scene));
  EXPECT_TRUE(g.from_prior);
  EXPECT_EQ(g.plane.a, 0.0F);
}

TEST(GroundTest, LowestFlatIsFlat) {
  synth::Scene scene = sloped();
  add_clutter(scene);
  const GroundEstimate g = estimate(GroundMethod::kLowestFlat, cropped(scene));
  EXPECT_FALSE(g.from_prior);
  EXPECT_EQ(g.plane.b, 0.0F);
  EXPECT_EQ(g.plane.c, 0.0F);
  // A low percentile of the near ground, which spans about -0.3..+0.35 m on this slope.
  EXPECT_GT(g.plane.a, -0.35F);
  EXPECT_LT(g.plane.a, 0.1F);
}

TEST(GroundTest, LowestFlatTakesTheConfiguredPercentile) {
  PointVector points;
  for (int i = 0; i < 101; ++i) {
    points.push_back(
        {5.0F + 0.01F * static_cast<float>(i), 0.0F, 0.001F * static_cast<float>(i), 0.0F});
  }
  GroundConfig config;
  config.method = GroundMethod::kLowestFlat;
  config.lowest_percentile = 0.1F;
  GroundEstimator estimator(config);
  const GroundEstimate g = estimator.estimate(points);
  EXPECT_NEAR(g.plane.a, 0.010F, 1e-6F);
  EXPECT_EQ(g.support, 101U);
}

TEST(GroundTest, EstimatorIsReusableAcrossScans) {
  GroundConfig config;
  GroundEstimator estimator(config);
  const synth::Scene slope = sloped();
  const synth::Scene flat;
  const GroundEstimate first = estimator.estimate(cropped(slope));
  const GroundEstimate second = estimator.estimate(cropped(flat));
  const GroundEstimate third = estimator.estimate(cropped(slope));
  EXPECT_NEAR(first.plane.b, 0.02F, 5e-4F);
  EXPECT_LT(std::abs(second.plane.b), 1e-4F);
  EXPECT_FLOAT_EQ(first.plane.a, third.plane.a);
  EXPECT_FLOAT_EQ(first.plane.b, third.plane.b);
  EXPECT_FLOAT_EQ(first.plane.c, third.plane.c);
}

INSTANTIATE_TEST_SUITE_P(Ground, AllGroundMethods,
                         ::testing::Values(GroundMethod::kGridPlane, GroundMethod::kRansacPlane,
                                           GroundMethod::kLowestFlat),
                         method_name);
INSTANTIATE_TEST_SUITE_P(Ground, PlaneGroundMethods,
                         ::testing::Values(GroundMethod::kGridPlane, GroundMethod::kRansacPlane),
                         method_name);

}  // namespace
}  // namespace fsai::perception
