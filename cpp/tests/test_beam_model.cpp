#include "perception/beam_model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "perception/cone_geometry.hpp"
#include "perception/crop.hpp"
#include "perception/lidar_config.hpp"
#include "tests/synthetic_scan.hpp"

namespace fsai::perception {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr float kMountHeight = 0.8F;

double tan_deg(double deg) { return std::tan(deg * kPi / 180.0); }

double reference_radius(const ConeGeometry& cone, double h) {
  if (h > cone.height_m) return 0.0;
  if (h <= cone.plate_height_m) return 0.5 * cone.base_width_m;
  const double t = (h - cone.plate_height_m) / (cone.height_m - cone.plate_height_m);
  return 0.5 * (cone.body_bottom_diameter_m +
                t * (cone.body_top_diameter_m - cone.body_bottom_diameter_m));
}

// The returns a cone should give, counted independently of BeamModel: for each of the 16 rings
// (-15..+15 deg, 2 deg apart) that crosses the cone's visible surface (taken half a radius in
// front of its axis) between `min_height` and its top, the body's width at that height over the
// lateral spacing of 0.2 deg azimuth steps.
double reference_returns(const ConeGeometry& cone, double range, double sensor_height,
                         double min_height) {
  double total = 0.0;
  for (int ring = 0; ring < 16; ++ring) {
    const double tan_e = tan_deg(-15.0 + 2.0 * ring);
    const double h_axis = sensor_height + range * tan_e;
    const double front =
        range - 0.5 * reference_radius(cone, std::clamp(h_axis, 0.0, double{cone.height_m}));
    const double h = sensor_height + front * tan_e;
    if (h < min_height || h > cone.height_m) continue;
    total += 2.0 * reference_radius(cone, h) / (range * 0.2 * kPi / 180.0);
  }
  return total;
}

class BeamModelTest : public ::testing::Test {
 protected:
  BeamModel beam_{SensorModel{}};
};

TEST_F(BeamModelTest, SixteenRingsTwoDegreesApart) {
  ASSERT_EQ(beam_.channels(), 16);
  EXPECT_NEAR(beam_.ring_height(0, 10.0F, kMountHeight), 0.8 - 10.0 * tan_deg(15.0), 1e-4);
  EXPECT_NEAR(beam_.ring_height(7, 10.0F, kMountHeight), 0.8 - 10.0 * tan_deg(1.0), 1e-4);
  EXPECT_NEAR(beam_.ring_height(8, 10.0F, kMountHeight), 0.8 + 10.0 * tan_deg(1.0), 1e-4);
  EXPECT_NEAR(beam_.ring_height(15, 10.0F, kMountHeight), 0.8 + 10.0 * tan_deg(15.0), 1e-4);
  for (int ring = 0; ring < 16; ++ring) {
    // Ring i at -15 + 2 i deg; rings mirror each other about the horizon.
    EXPECT_NEAR(beam_.ring_height(ring, 7.5F, kMountHeight),
                0.8 + 7.5 * tan_deg(-15.0 + 2.0 * ring), 1e-4)
        << "ring " << ring;
    EXPECT_NEAR(beam_.ring_height(ring, 7.5F, kMountHeight) +
                    beam_.ring_height(15 - ring, 7.5F, kMountHeight),
                2.0 * 0.8, 1e-4);
  }
  EXPECT_FLOAT_EQ(beam_.ring_height(3, 0.0F, kMountHeight), kMountHeight);
}

TEST_F(BeamModelTest, ExpectedReturnsMatchIndependentCount) {
  for (const ConeGeometry& cone : {kSmallCone, kLargeCone}) {
    for (const float range : {2.0F, 3.0F, 5.0F, 7.5F, 10.0F, 12.0F, 14.0F, 16.0F, 30.0F, 40.0F}) {
      for (const float min_height : {0.0F, 0.05F}) {
        const double want = reference_returns(cone, range, kMountHeight, min_height);
        EXPECT_NEAR(beam_.expected_returns(cone, range, kMountHeight, min_height), want,
                    1e-3 * want + 1e-4)
            << "cone height " << cone.height_m << " range " << range << " min " << min_height;
      }
    }
  }
  // At 5 m the -7 deg ring crosses the body at 0.186 m and the -9 deg ring the plate at 0.008 m.
  EXPECT_NEAR(beam_.expected_returns(kSmallCone, 5.0F, kMountHeight, 0.0F), 19.5, 0.1);
  EXPECT_EQ(beam_.expected_returns(kSmallCone, 0.0F, kMountHeight, 0.0F), 0.0F);
  EXPECT_EQ(beam_.expected_returns(kSmallCone, -3.0F, kMountHeight, 0.0F), 0.0F);
}

TEST_F(BeamModelTest, SmallConeBlindBandWithMountAt80cm) {
  EXPECT_GT(beam_.expected_returns(kSmallCone, 5.0F, kMountHeight, 0.0F), 0.0F);
  EXPECT_GT(beam_.expected_returns(kSmallCone, 10.0F, kMountHeight, 0.0F), 0.0F);
  EXPECT_GT(beam_.expected_returns(kSmallCone, 30.0F, kMountHeight, 0.0F), 0.0F);
  // The -3 deg ring reaches the ground at 0.8 / tan 3 = 15.26 m (in front of the cone: its axis
  // is 6 cm further); the -1 deg ring clears the 0.325 m top until 0.475 / tan 1 = 27.21 m: no
  // ring meets a small cone in between.
  EXPECT_GT(beam_.expected_returns(kSmallCone, 15.3F, kMountHeight, 0.0F), 0.0F);
  for (float range = 15.35F; range <= 27.15F; range += 0.05F) {
    EXPECT_EQ(beam_.expected_returns(kSmallCone, range, kMountHeight, 0.0F), 0.0F) << range;
  }
  EXPECT_GT(beam_.expected_returns(kSmallCone, 27.25F, kMountHeight, 0.0F), 0.0F);
  EXPECT_FALSE(beam_.ring_crosses(20.0F, kMountHeight, 0.0F, kSmallCone.height_m));
  EXPECT_TRUE(beam_.ring_crosses(30.0F, kMountHeight, 0.0F, kSmallCone.height_m));
}

TEST_F(BeamModelTest, LargeConeBlindBandIsNarrow) {
  // The -1 deg ring meets the 0.505 m top from 0.295 / tan 1 = 16.90 m on.
  EXPECT_GT(beam_.expected_returns(kLargeCone, 15.25F, kMountHeight, 0.0F), 0.0F);
  for (float range = 15.4F; range <= 16.85F; range += 0.05F) {
    EXPECT_EQ(beam_.expected_returns(kLargeCone, range, kMountHeight, 0.0F), 0.0F) << range;
  }
  for (float range = 16.95F; range <= 40.0F; range += 0.25F) {
    EXPECT_GT(beam_.expected_returns(kLargeCone, range, kMountHeight, 0.0F), 0.0F) << range;
  }
}

TEST_F(BeamModelTest, CandidateBandMinimumWidensTheBlindBand) {
  // Above the 5 cm ground margin the -3 deg ring is lost from 0.75 / tan 3 = 14.31 m, and
  // between 8.57 m (-5 deg ring below 5 cm) and 9.06 m (-3 deg ring over the top) nothing meets
  // a small cone.
  EXPECT_GT(beam_.expected_returns(kSmallCone, 14.25F, kMountHeight, 0.05F), 0.0F);
  EXPECT_EQ(beam_.expected_returns(kSmallCone, 14.4F, kMountHeight, 0.05F), 0.0F);
  EXPECT_GT(beam_.expected_returns(kSmallCone, 14.4F, kMountHeight, 0.0F), 0.0F);
  EXPECT_EQ(beam_.expected_returns(kSmallCone, 8.8F, kMountHeight, 0.05F), 0.0F);
  EXPECT_GT(beam_.expected_returns(kSmallCone, 8.8F, kMountHeight, 0.0F), 0.0F);
}

TEST_F(BeamModelTest, RingCrossesTheBandOnlyLargeConesFill) {
  // Between a small cone's top (+8 cm) and a large cone's (-4 cm): the -3 deg ring at 6.4-7.5 m.
  EXPECT_TRUE(beam_.ring_crosses(7.0F, kMountHeight, 0.405F, 0.465F));
  EXPECT_FALSE(beam_.ring_crosses(10.0F, kMountHeight, 0.405F, 0.465F));
  EXPECT_TRUE(beam_.ring_crosses(4.2F, kMountHeight, 0.405F, 0.465F));  // -5 deg ring
}

// The ray caster and the beam model agree on how many returns a cone gives above the 5 cm
// ground margin. (Below it they need not: the model takes each ring's height at the cone's
// axis, while a steep ring meets the front of the body up to 3 cm higher, so at 3 m the -15 deg
// ring's ~20 returns at 2.3 cm are not in the model at all.)
TEST_F(BeamModelTest, MatchesRayCaster) {
  for (const ConeGeometry& cone : {kSmallCone, kLargeCone}) {
    for (const float range : {3.0F, 5.0F, 7.0F, 10.0F, 12.0F, 30.0F}) {
      synth::Scene scene;
      scene.has_ground = false;
      scene.cones.push_back({1.2F + range, 0.1F, cone});
      const synth::Scan scan = synth::cast_scan(scene, synth::mount());
      PointVector points;
      CropConfig crop;
      crop.max_range_m = 100.0F;
      crop_scan(scan.view(), synth::mount(), crop, points);
      int returns = 0;
      for (const PointXYZI& p : points) returns += p.z > 0.05F ? 1 : 0;
      const float expected = beam_.expected_returns(cone, range, kMountHeight, 0.05F);
      EXPECT_NEAR(static_cast<float>(returns), expected, 2.0F + 0.25F * expected)
          << "cone height " << cone.height_m << " range " << range;
    }
  }
}

}  // namespace
}  // namespace fsai::perception
