#include "perception/deskew.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace fsai::perception {
namespace {

constexpr float kSpeed = 8.0F;    // m/s
constexpr float kYawRate = 1.0F;  // rad/s: a fast bend

Eigen::Matrix4f mount() {
  Eigen::Matrix4f m = Eigen::Matrix4f::Identity();
  m.topRightCorner<3, 1>() = Eigen::Vector3f(1.2F, 0.0F, 0.8F);
  return m;
}

// A fixed point (odom) as the LiDAR sees it at time t, the car on a circle from the origin.
Eigen::Vector3f seen(const Eigen::Vector3f& world, float t) {
  const float yaw = kYawRate * t;
  const float radius = kSpeed / kYawRate;
  const float x = radius * std::sin(yaw);
  const float y = radius * (1.0F - std::cos(yaw));
  const float dx = world.x() - x;
  const float dy = world.y() - y;
  const Eigen::Vector3f base(std::cos(yaw) * dx + std::sin(yaw) * dy,
                             -std::sin(yaw) * dx + std::cos(yaw) * dy, world.z());
  return base - mount().topRightCorner<3, 1>();
}

TEST(DeskewTest, APointFiredAtOverATurnComesBackToWhereTheSensorSeesItAtTheReference) {
  const Eigen::Vector3f cone(10.0F, 3.0F, 0.2F);
  std::vector<float> rows;
  std::vector<float> times;
  for (int k = 0; k <= 20; ++k) {
    const float t = 0.005F * static_cast<float>(k);
    const Eigen::Vector3f p = seen(cone, t);
    rows.insert(rows.end(), {p.x(), p.y(), p.z(), 0.5F});
    times.push_back(t);
  }
  rows.insert(rows.end(), {std::numeric_limits<float>::quiet_NaN(), 0.0F, 0.0F, 0.0F});
  times.push_back(0.02F);  // a ray with no return
  const ScanView scan(rows.data(), times.size());
  std::vector<float> out(rows.size());
  deskew_scan(scan, times.data(), 0.05F, {kSpeed, 0.0F, kYawRate}, mount(), out.data());
  const Eigen::Vector3f expected = seen(cone, 0.05F);
  for (std::size_t i = 0; i + 1 < times.size(); ++i) {
    EXPECT_NEAR(out[4 * i], expected.x(), 2e-3F) << i;
    EXPECT_NEAR(out[4 * i + 1], expected.y(), 2e-3F) << i;
    EXPECT_FLOAT_EQ(out[4 * i + 3], 0.5F);
  }
  EXPECT_GT(std::abs(rows[0] - rows[4 * 20]), 0.4F);  // the skew it undid
  EXPECT_TRUE(std::isnan(out[4 * (times.size() - 1)]));
}

TEST(DeskewTest, AStillCarOrTheReferenceTimeLeavesThePointWhereItIs) {
  const std::vector<float> rows{4.0F, -2.0F, 0.1F, 0.3F, 7.0F, 1.0F, -0.5F, 0.9F};
  const std::vector<float> times{0.0F, std::numeric_limits<float>::quiet_NaN()};
  const ScanView scan(rows.data(), 2);
  std::vector<float> out(rows.size());
  deskew_scan(scan, times.data(), 0.05F, {}, mount(), out.data());
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_NEAR(out[i], rows[i], 1e-6F);
  deskew_scan(scan, times.data(), 0.0F, {kSpeed, 0.0F, kYawRate}, mount(), out.data());
  for (std::size_t i = 0; i < 4; ++i) EXPECT_NEAR(out[i], rows[i], 1e-6F);  // fired then
  for (std::size_t i = 4; i < 8; ++i) EXPECT_NEAR(out[i], rows[i], 1e-6F);  // no time: then
}

}  // namespace
}  // namespace fsai::perception
