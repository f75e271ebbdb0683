#include "perception/crop.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tests/synthetic_scan.hpp"

namespace fsai::perception {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// Rows of (x, y, z, intensity) in lidar_link.
struct Rows {
  std::vector<float> data;
  void add(float x, float y, float z, float intensity = 0.5F) {
    data.insert(data.end(), {x, y, z, intensity});
  }
  ScanView view() const { return ScanView(data.data(), data.size() / 4); }
};

TEST(CropTest, NonFinitePointsAreDroppedAndCounted) {
  Rows rows;
  rows.add(5.0F, 0.0F, -0.5F);
  rows.add(kNaN, 0.0F, 0.0F);
  rows.add(5.0F, kNaN, 0.0F);
  rows.add(5.0F, 1.0F, kNaN);
  rows.add(kInf, 0.0F, 0.0F);
  rows.add(5.0F, -kInf, 0.0F);
  rows.add(0.0F, 6.0F, -0.7F);
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.non_finite, 5U);
  EXPECT_EQ(counts.ego, 0U);
  EXPECT_EQ(counts.out_of_window, 0U);
  ASSERT_EQ(out.size(), 2U);
  for (const PointXYZI& p : out) EXPECT_TRUE(std::isfinite(p.x + p.y + p.z));
}

TEST(CropTest, NonFiniteIntensityKeepsThePointWithZeroIntensity) {
  Rows rows;
  rows.add(5.0F, 0.0F, -0.5F, kNaN);
  rows.add(6.0F, 0.0F, -0.5F, kInf);
  rows.add(7.0F, 0.0F, -0.5F, 0.25F);
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.non_finite, 0U);
  ASSERT_EQ(out.size(), 3U);
  EXPECT_EQ(out[0].intensity, 0.0F);
  EXPECT_EQ(out[1].intensity, 0.0F);
  EXPECT_EQ(out[2].intensity, 0.25F);
}

TEST(CropTest, EgoBoxPointsAreDropped) {
  // base_link = lidar_link + (1.2, 0, 0.8); the ego box is x -0.7..2.9, y +-0.85, z -0.3..1.5.
  Rows rows;
  rows.add(-0.7F, 0.0F, -0.3F);   // base (0.5, 0, 0.5): on the car
  rows.add(1.6F, 0.8F, 0.6F);     // base (2.8, 0.8, 1.4): inside, near a corner
  rows.add(-1.8F, -0.8F, -1.0F);  // base (-0.6, -0.8, -0.2): inside, behind the axle
  rows.add(1.8F, 0.0F, -0.3F);    // base (3.0, 0, 0.5): just ahead of the box
  rows.add(0.0F, 0.9F, -0.3F);    // base (1.2, 0.9, 0.5): just left of it (range 0.9 m)
  rows.add(0.0F, -1.1F, -0.3F);   // base (1.2, -1.1, 0.5): right of it, range 1.1 m
  rows.add(-0.5F, 0.0F, 0.8F);    // base (0.7, 0, 1.6): above it
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.ego, 3U);
  EXPECT_EQ(counts.out_of_window, 2U);  // (1.2, 0.9) is under 1 m from the sensor, and so is
                                        // (0.7, 0, 1.6), 0.5 m behind it
  ASSERT_EQ(out.size(), 2U);
  EXPECT_NEAR(out[0].x, 3.0F, 1e-6F);
  EXPECT_NEAR(out[1].y, -1.1F, 1e-6F);
}

TEST(CropTest, HorizontalRangeWindowAndHeightLimit) {
  Rows rows;
  rows.add(0.0F, 0.95F, 0.0F);    // 0.95 m from the sensor: too near
  rows.add(0.0F, 1.05F, 0.0F);    // kept
  rows.add(39.9F, 0.0F, 3.0F);    // slant range 40.01 m, horizontal 39.9 m, z 3.8 m: kept
  rows.add(0.0F, -40.1F, -0.8F);  // too far
  rows.add(28.0F, 28.0F, 0.0F);   // 39.6 m: kept
  rows.add(30.0F, 0.0F, 3.3F);    // z 4.1 m in base_link: too high
  rows.add(30.0F, 0.0F, -4.9F);   // z -4.1 m: too low
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.non_finite, 0U);
  EXPECT_EQ(counts.ego, 0U);
  EXPECT_EQ(counts.out_of_window, 4U);
  ASSERT_EQ(out.size(), 3U);
  EXPECT_NEAR(out[0].y, 1.05F, 1e-6F);
  EXPECT_NEAR(out[1].x, 41.1F, 1e-5F);
  EXPECT_NEAR(out[2].y, 28.0F, 1e-5F);
}

TEST(CropTest, HugeCoordinatesAreDroppedWithoutCrash) {
  Rows rows;
  rows.add(1e30F, 0.0F, 0.0F);
  rows.add(0.0F, -1e30F, 0.0F);
  rows.add(5.0F, 0.0F, 1e30F);
  rows.add(1e30F, 1e30F, 1e30F);
  rows.add(3e38F, 3e38F, -3e38F);
  rows.add(-std::numeric_limits<float>::max(), 0.0F, 0.0F);
  rows.add(5.0F, 0.0F, -0.5F);  // the one real point
  // A rotated mount, so that the huge values mix (and 3e38 + 3e38 overflows).
  const Eigen::Matrix4f mount = synth::mount(1.2F, 0.0F, 0.8F, 0.7F, 0.05F, 0.02F);
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), mount, CropConfig{}, out);
  EXPECT_EQ(counts.non_finite + counts.ego + counts.out_of_window, 6U);
  EXPECT_EQ(counts.ego, 0U);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_TRUE(std::isfinite(out[0].x + out[0].y + out[0].z));
}

TEST(CropTest, TransformIsApplied) {
  Rows rows;
  rows.add(5.0F, 0.0F, -0.5F, 0.7F);
  // Mount turned 90 deg to the left: lidar x is base_link y.
  PointVector out;
  crop_scan(rows.view(), synth::mount(1.2F, 0.0F, 0.8F, 1.5707963F), CropConfig{}, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_NEAR(out[0].x, 1.2F, 1e-5F);
  EXPECT_NEAR(out[0].y, 5.0F, 1e-5F);
  EXPECT_NEAR(out[0].z, 0.3F, 1e-5F);
  EXPECT_EQ(out[0].intensity, 0.7F);

  // Pitched 10 deg nose down (REP-103: positive pitch about y).
  rows.data.clear();
  rows.add(10.0F, 0.0F, 0.0F);
  const float pitch = 10.0F * 3.14159265F / 180.0F;
  crop_scan(rows.view(), synth::mount(1.2F, 0.0F, 0.8F, 0.0F, pitch), CropConfig{}, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_NEAR(out[0].x, 1.2F + 10.0F * std::cos(pitch), 1e-4F);
  EXPECT_NEAR(out[0].y, 0.0F, 1e-5F);
  EXPECT_NEAR(out[0].z, 0.8F - 10.0F * std::sin(pitch), 1e-4F);
}

TEST(CropTest, RangeIsMeasuredFromTheSensorNotBaseLink) {
  // The sensor sits 1.2 m ahead of base_link's origin.
  Rows rows;
  rows.add(-0.9F, 0.9F, 0.8F);   // base (0.3, 0.9, 1.6): 0.95 m from the axle, 1.27 m from the
                                 // sensor: kept
  rows.add(0.0F, 0.9F, -0.3F);   // base (1.2, 0.9, 0.5): 1.5 m from the axle, 0.9 m from the
                                 // sensor: dropped
  rows.add(39.3F, 0.0F, -0.8F);  // base (40.5, 0, 0): 39.3 m from the sensor: kept
  rows.add(-39.5F, 0.0F, 0.0F);  // base (-38.3, 0, 0.8): 39.5 m from the sensor: kept
  rows.add(-40.2F, 0.0F, 0.0F);  // base (-39.0, 0, 0.8): 40.2 m from the sensor: dropped
  PointVector out;
  const CropCounts counts = crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.out_of_window, 2U);
  ASSERT_EQ(out.size(), 3U);
  EXPECT_NEAR(out[0].x, 0.3F, 1e-6F);
  EXPECT_NEAR(out[1].x, 40.5F, 1e-5F);
  EXPECT_NEAR(out[2].x, -38.3F, 1e-5F);
}

TEST(CropTest, OutputIsOverwritten) {
  PointVector out(10, PointXYZI{1.0F, 2.0F, 3.0F, 4.0F});
  Rows rows;
  rows.add(5.0F, 0.0F, -0.5F);
  crop_scan(rows.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(out.size(), 1U);
  crop_scan(ScanView(), synth::mount(), CropConfig{}, out);
  EXPECT_TRUE(out.empty());
}

TEST(CropTest, SyntheticScanKeepsGroundAndCone) {
  synth::Scene scene;
  scene.cones.push_back({8.0F, 1.0F, kSmallCone});
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  PointVector out;
  const CropCounts counts = crop_scan(scan.view(), synth::mount(), CropConfig{}, out);
  EXPECT_EQ(counts.non_finite, 0U);
  EXPECT_EQ(counts.ego + counts.out_of_window + out.size(), scan.size());
  int on_cone = 0;
  for (const PointXYZI& p : out) {
    EXPECT_GE(p.z, -1e-4F);  // nothing below flat ground
    if (std::hypot(p.x - 8.0F, p.y - 1.0F) < 0.15F && p.z > 0.01F) ++on_cone;
  }
  EXPECT_GT(on_cone, 3);
}

}  // namespace
}  // namespace fsai::perception
