#include "perception/cone_validation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <numeric>
#include <ostream>
#include <string>
#include <vector>

#include "perception/lidar_cone_detector.hpp"
#include "tests/synthetic_scan.hpp"

namespace fsai::perception {
namespace {

constexpr float kSensorX = 1.2F;
constexpr float kSensorHeight = 0.8F;

std::size_t outcome(const DetectionStats& stats, Rejection r) {
  return stats.clusters_by_outcome[static_cast<std::size_t>(r)];
}

// (x, y) in base_link at `range` from the sensor and `bearing` (rad) left of straight ahead.
Eigen::Vector2f at(float range, float bearing) {
  return {kSensorX + range * std::cos(bearing), range * std::sin(bearing)};
}

// ---------------------------------------------------------------------------------------------
// Through the detector: distractors are rejected for the right reason, cones accepted.

enum class Distractor { kWall, kPost, kBarrel };

struct DistractorCase {
  Distractor kind;
  float range_m;
  float bearing_rad;
  Rejection reason;
};

std::string distractor_name(const ::testing::TestParamInfo<DistractorCase>& info) {
  const char* kind = info.param.kind == Distractor::kWall   ? "Wall"
                     : info.param.kind == Distractor::kPost ? "Post"
                                                            : "Barrel";
  return std::string(kind) + "At" + std::to_string(static_cast<int>(info.param.range_m)) + "m" +
         (info.param.bearing_rad < 0.0F   ? "Right"
          : info.param.bearing_rad > 0.0F ? "Left"
                                          : "");
}

void PrintTo(const DistractorCase& c, std::ostream* os) {
  *os << "kind " << static_cast<int>(c.kind) << " at " << c.range_m << " m, bearing "
      << c.bearing_rad;
}

class DistractorTest : public ::testing::TestWithParam<DistractorCase> {};

TEST_P(DistractorTest, IsRejected) {
  const DistractorCase& c = GetParam();
  const Eigen::Vector2f p = at(c.range_m, c.bearing_rad);
  synth::Scene scene;
  switch (c.kind) {
    case Distractor::kWall:  // 10 m long, 0.1 m thick, 1.2 m tall, facing the sensor
      scene.boxes.push_back({p.x(), p.y(), c.bearing_rad, 0.1F, 10.0F, 1.2F});
      break;
    case Distractor::kPost:  // 0.1 m across, 2 m tall
      scene.cylinders.push_back({p.x(), p.y(), 0.05F, 2.0F});
      break;
    case Distractor::kBarrel:  // 0.6 m across, 0.9 m tall
      scene.cylinders.push_back({p.x(), p.y(), 0.3F, 0.9F});
      break;
  }
  LidarConeDetector detector;
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
  const DetectionStats& stats = detector.stats();
  EXPECT_TRUE(cones.empty()) << cones.size() << " cones, the first at " << cones[0].x << ", "
                             << cones[0].y;
  EXPECT_EQ(outcome(stats, Rejection::kAccepted), 0U);
  EXPECT_GE(stats.clusters, 1U);
  EXPECT_GE(outcome(stats, c.reason), 1U) << "reason " << static_cast<int>(c.reason);
}

std::vector<DistractorCase> distractor_cases() {
  std::vector<DistractorCase> cases;
  for (const float range : {6.0F, 8.0F, 10.0F, 12.0F}) {
    for (const float bearing : {0.0F, 0.4F, -0.7F}) {
      cases.push_back({Distractor::kWall, range, bearing, Rejection::kTooWide});
      cases.push_back({Distractor::kPost, range, bearing, Rejection::kUnderTallObject});
      cases.push_back({Distractor::kBarrel, range, bearing, Rejection::kTooWide});
    }
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Validation, DistractorTest, ::testing::ValuesIn(distractor_cases()),
                         distractor_name);

TEST(ValidationTest, SmallConesFrom4To12mAreAccepted) {
  LidarConeDetector detector;
  const BeamModel& beam = detector.validator().beam_model();
  const float band = detector.config().candidates.min_height_m;
  int checked = 0;
  for (const float bearing : {0.0F, 0.4F, -0.7F}) {
    for (int step = 16; step <= 48; ++step) {
      const float range = 0.25F * static_cast<float>(step);
      const Eigen::Vector2f truth = at(range, bearing);
      synth::Scene scene;
      scene.cones.push_back({truth.x(), truth.y(), kSmallCone});
      const synth::Scan scan = synth::cast_scan(scene, synth::mount());
      const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
      ASSERT_LE(cones.size(), 1U) << range;
      // Between 8.6 and 10.2 m a small cone gives fewer than 2 returns above the ground margin
      // (the -5 deg ring is under 5 cm, the -3 deg one at its tip): the tracker does not count
      // it as visible either, so it need not be detected there.
      const bool visible = beam.expected_returns(kSmallCone, range, kSensorHeight, band) >= 2.0F;
      if (!visible && cones.empty()) continue;
      ASSERT_EQ(cones.size(), 1U) << "range " << range << " bearing " << bearing;
      ++checked;
      const LidarCone& cone = cones[0];
      EXPECT_LT(std::hypot(cone.x - truth.x(), cone.y - truth.y()), 0.05F) << range;
      EXPECT_NEAR(cone.z, 0.0F, 0.01F);
      EXPECT_NEAR(cone.range_m, range, 0.15F);
      EXPECT_GE(cone.num_points, 2);
      EXPECT_GE(cone.confidence, detector.config().confidence.min_confidence);
      EXPECT_LE(cone.confidence, 1.0F);
      EXPECT_LE(cone.height_m, kSmallCone.height_m + 0.01F);
      // Small where a ring crosses the band only a large cone would fill; unknown elsewhere.
      const bool can_tell = beam.ring_crosses(cone.range_m, kSensorHeight, 0.405F, 0.465F);
      EXPECT_EQ(cone.size, can_tell ? ConeSize::kSmall : ConeSize::kUnknown) << range;
    }
  }
  EXPECT_GE(checked, 80);  // of 99: only the band beam geometry hides is skipped
}

TEST(ValidationTest, LargeConesAreClassifiedLarge) {
  LidarConeDetector detector;
  for (const float range : {4.0F, 6.0F}) {
    for (const float bearing : {0.0F, 0.3F}) {
      const Eigen::Vector2f truth = at(range, bearing);
      synth::Scene scene;
      scene.cones.push_back({truth.x(), truth.y(), kLargeCone});
      const synth::Scan scan = synth::cast_scan(scene, synth::mount());
      const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
      ASSERT_EQ(cones.size(), 1U) << range;
      EXPECT_EQ(cones[0].size, ConeSize::kLarge) << range;
      EXPECT_LT(std::hypot(cones[0].x - truth.x(), cones[0].y - truth.y()), 0.05F) << range;
      EXPECT_GT(cones[0].height_m, 0.45F);
    }
  }
}

// Known core bug (left failing on purpose): a large cone whose returns all lie below a small
// cone's top + tolerance is classified kUnknown, and ConeValidator::evaluate then scores it
// against the small cone only (count and shape), so it falls under min_confidence: large cones
// are lost at about 4.8-4.9 m and 8.7-9.6 m (9 of 111 ranges in this sweep).
TEST(ValidationTest, LargeConesAreAcceptedWhereTheBeamModelSeesThem) {
  LidarConeDetector detector;
  const BeamModel& beam = detector.validator().beam_model();
  const float band = detector.config().candidates.min_height_m;
  int visible = 0;
  int found = 0;
  for (int step = 30; step <= 140; ++step) {
    const float range = 0.1F * static_cast<float>(step);
    if (beam.expected_returns(kLargeCone, range, kSensorHeight, band) < 2.0F) continue;
    ++visible;
    const Eigen::Vector2f truth = at(range, 0.3F);
    synth::Scene scene;
    scene.cones.push_back({truth.x(), truth.y(), kLargeCone});
    const synth::Scan scan = synth::cast_scan(scene, synth::mount());
    const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
    EXPECT_EQ(cones.size(), 1U) << "large cone at " << range << " m: low confidence "
                                << outcome(detector.stats(), Rejection::kLowConfidence);
    found += cones.size() == 1 ? 1 : 0;
  }
  EXPECT_EQ(found, visible);
}

TEST(ValidationTest, LargeConeIsNeverCalledSmall) {
  LidarConeDetector detector;
  for (int step = 6; step <= 28; ++step) {
    const float range = 0.5F * static_cast<float>(step);
    const Eigen::Vector2f truth = at(range, 0.2F);
    synth::Scene scene;
    scene.cones.push_back({truth.x(), truth.y(), kLargeCone});
    const synth::Scan scan = synth::cast_scan(scene, synth::mount());
    for (const LidarCone& cone : detector.detect(scan.view(), synth::mount())) {
      EXPECT_NE(cone.size, ConeSize::kSmall) << range;
      EXPECT_LT(std::hypot(cone.x - truth.x(), cone.y - truth.y()), 0.05F) << range;
    }
  }
}

TEST(ValidationTest, ConeNextToAPostIsRejectedButAClearOneIsNot) {
  synth::Scene scene;
  scene.cones = {{8.0F, 0.1F, kSmallCone}, {8.0F, 2.0F, kSmallCone}};
  scene.cylinders.push_back({8.1F, 0.1F, 0.03F, 1.5F});  // a pole just behind the first cone
  LidarConeDetector detector;
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
  ASSERT_EQ(cones.size(), 1U);
  EXPECT_NEAR(cones[0].y, 2.0F, 0.05F);
  EXPECT_EQ(outcome(detector.stats(), Rejection::kUnderTallObject), 1U);
}

// ---------------------------------------------------------------------------------------------
// ConeValidator on hand-made clusters.

class ValidatorTest : public ::testing::Test {
 protected:
  // Judges `points` as one cluster; `column` are the points of the taller band.
  Rejection judge(const PointVector& points, const PointVector& column = {},
                  bool has_intensity = false) {
    candidates_ = points;
    column_ = column;
    column_index_.build(column_, config_.validation.column_radius_m);
    const ScanContext context{candidates_, column_index_, ground_,
                              Eigen::Vector3f(kSensorX, 0.0F, kSensorHeight), has_intensity};
    indices_.resize(candidates_.size());
    std::iota(indices_.begin(), indices_.end(), 0U);
    cone_ = LidarCone{};
    return validator_.evaluate(context, indices_.data(), indices_.data() + indices_.size(), cone_);
  }

  // The cone-height band of a small cone straight ahead at `range` from the ray caster.
  PointVector cone_points(float range, const ConeGeometry& geometry = kSmallCone) const {
    synth::Scene scene;
    scene.cones.push_back({kSensorX + range, 0.0F, geometry});
    LidarConeDetector detector(config_);
    const synth::Scan scan = synth::cast_scan(scene, synth::mount());
    detector.detect(scan.view(), synth::mount());
    return detector.candidate_points();
  }

  LidarDetectorConfig config_;
  ConeValidator validator_{config_};
  GroundPlane ground_;
  PointVector candidates_;
  PointVector column_;
  GridIndex2D column_index_;
  std::vector<std::uint32_t> indices_;
  LidarCone cone_;
};

TEST_F(ValidatorTest, MinPointsFollowsTheBeamModel) {
  EXPECT_EQ(validator_.min_points(3.0F, kSensorHeight), 5);   // 27.8 expected: capped at 5
  EXPECT_EQ(validator_.min_points(4.0F, kSensorHeight), 3);   // 12.3 expected
  EXPECT_EQ(validator_.min_points(12.0F, kSensorHeight), 2);  // 2.9 expected: the floor
  EXPECT_EQ(validator_.min_points(20.0F, kSensorHeight), 2);  // none expected: the floor
}

TEST_F(ValidatorTest, ARealConeIsAccepted) {
  const PointVector points = cone_points(6.0F);
  ASSERT_GE(points.size(), 5U);
  EXPECT_EQ(judge(points), Rejection::kAccepted);
  EXPECT_NEAR(cone_.x, kSensorX + 6.0F, 0.05F);
  EXPECT_NEAR(cone_.y, 0.0F, 0.05F);
  EXPECT_EQ(cone_.num_points, static_cast<int>(points.size()));
  EXPECT_NEAR(cone_.range_m, 6.0F - 0.07F, 0.05F);  // of the returns, in front of the axis
}

TEST_F(ValidatorTest, TooManyPoints) {
  const PointVector one = cone_points(6.0F);
  PointVector many;
  while (many.size() <= 4000) many.insert(many.end(), one.begin(), one.end());
  EXPECT_EQ(judge(many), Rejection::kTooManyPoints);
}

TEST_F(ValidatorTest, TooFewPoints) {
  EXPECT_EQ(judge({{7.2F, 0.0F, 0.2F, 0.0F}}), Rejection::kTooFewPoints);
  // At 4 m a small cone gives 12 returns: two are too few.
  EXPECT_EQ(judge({{5.2F, 0.0F, 0.2F, 0.0F}, {5.2F, 0.02F, 0.2F, 0.0F}}), Rejection::kTooFewPoints);
}

TEST_F(ValidatorTest, TooWide) {
  PointVector bar;  // 0.5 m across the ray at 6 m
  for (int i = 0; i <= 10; ++i)
    bar.push_back({7.2F, -0.25F + 0.05F * static_cast<float>(i), 0.2F, 0.0F});
  EXPECT_EQ(judge(bar), Rejection::kTooWide);
}

TEST_F(ValidatorTest, TooDeep) {
  PointVector bar;  // 0.5 m along the ray at 6 m
  for (int i = 0; i <= 10; ++i)
    bar.push_back({7.0F + 0.05F * static_cast<float>(i), 0.0F, 0.2F, 0.0F});
  EXPECT_EQ(judge(bar), Rejection::kTooDeep);
}

TEST_F(ValidatorTest, TooTall) {
  PointVector points = cone_points(6.0F);
  for (PointXYZI& p : points) p.z += 0.4F;  // top (0.28 m at 6 m) over 0.505 + 0.08 m
  EXPECT_EQ(judge(points), Rejection::kTooTall);
}

TEST_F(ValidatorTest, UnderTallObject) {
  const PointVector points = cone_points(6.0F);
  EXPECT_EQ(judge(points, {{kSensorX + 6.05F, 0.05F, 1.5F, 0.0F}}), Rejection::kUnderTallObject);
  // A taller return more than column_radius_m from the cone leaves it alone.
  EXPECT_EQ(judge(points, {{kSensorX + 6.0F, 0.5F, 1.5F, 0.0F}}), Rejection::kAccepted);
}

TEST_F(ValidatorTest, LowConfidence) {
  // Three returns at 4 m (12 expected) strung across 0.28 m at 0.3 m, where the body is 5 cm
  // across: few points, far from the cone's surface.
  const PointVector bar{
      {5.2F, -0.14F, 0.3F, 0.0F}, {5.2F, 0.0F, 0.3F, 0.0F}, {5.2F, 0.14F, 0.3F, 0.0F}};
  EXPECT_EQ(judge(bar), Rejection::kLowConfidence);
}

TEST_F(ValidatorTest, IntensityCountsOnlyWhereTheScanHasIt) {
  PointVector points = cone_points(6.0F);
  ASSERT_EQ(judge(points, {}, false), Rejection::kAccepted);
  const float without = cone_.confidence;
  for (PointXYZI& p : points) p.intensity = 0.9F;  // over intensity_reference: scores 1
  ASSERT_EQ(judge(points, {}, true), Rejection::kAccepted);
  const float bright = cone_.confidence;
  for (PointXYZI& p : points) p.intensity = 0.0F;
  ASSERT_EQ(judge(points, {}, true), Rejection::kAccepted);
  const float dark = cone_.confidence;
  EXPECT_GT(bright, without);
  EXPECT_LT(dark, without);
  // Without intensity: (0.5 count + 0.35 shape) / 0.85; with it, 0.15 more weight.
  EXPECT_NEAR(bright, (0.85F * without + 0.15F) / 1.0F, 1e-4F);
  EXPECT_NEAR(dark, 0.85F * without, 1e-4F);
}

// Known core bug (see LargeConesAreAcceptedWhereTheBeamModelSeesThem): at 9 m a large cone's
// four returns (top 0.33 m) fit a small cone's size, so it is kUnknown, scored as a small cone
// (none expected above its 0.325 m top) and rejected; scored as large it gets 0.91.
TEST_F(ValidatorTest, UnknownSizeLargeConeIsNotScoredAsSmallOnly) {
  const PointVector points = cone_points(9.0F, kLargeCone);
  ASSERT_GE(points.size(), 3U);
  EXPECT_EQ(judge(points, {}, true), Rejection::kAccepted);
}

TEST_F(ValidatorTest, FollowsASlopedGround) {
  // The same cone standing on ground 0.2 m higher: accepted once the plane says so.
  PointVector points = cone_points(6.0F);
  for (PointXYZI& p : points) p.z += 0.2F;
  ground_ = GroundPlane{0.2F, 0.0F, 0.0F};
  EXPECT_EQ(judge(points), Rejection::kAccepted);
  EXPECT_NEAR(cone_.z, 0.2F, 1e-6F);
  EXPECT_LT(cone_.height_m, kSmallCone.height_m + 0.01F);
}

}  // namespace
}  // namespace fsai::perception
