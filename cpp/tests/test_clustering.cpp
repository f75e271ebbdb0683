#include "perception/clustering.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "perception/grid_index.hpp"
#include "perception/lidar_cone_detector.hpp"
#include "perception/pcl_adapters.hpp"
#include "tests/synthetic_scan.hpp"

namespace fsai::perception {
namespace {

using Partition = std::set<std::set<std::uint32_t>>;

Partition as_partition(const ClusterSet& clusters) {
  Partition partition;
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    partition.emplace(clusters.begin(k), clusters.end(k));
  }
  return partition;
}

PointVector random_points(std::size_t n, float extent_m, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-extent_m, extent_m);
  PointVector points(n);
  for (PointXYZI& p : points) p = PointXYZI{u(rng), u(rng), 0.5F * u(rng), 0.0F};
  return points;
}

// The cone-height band of a synthetic scan, as the detector selects it.
PointVector candidates_of(const synth::Scene& scene) {
  LidarConeDetector detector;
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  detector.detect(scan.view(), synth::mount());
  return detector.candidate_points();
}

// ---------------------------------------------------------------------------------------------
// GridIndex2D

std::set<std::uint32_t> brute_force_within(const PointVector& points, float x, float y, float r) {
  std::set<std::uint32_t> out;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (std::hypot(points[i].x - x, points[i].y - y) <= r)
      out.insert(static_cast<std::uint32_t>(i));
  }
  return out;
}

TEST(GridIndexTest, RadiusQueryMatchesBruteForce) {
  const PointVector points = random_points(2000, 5.0F, 7);
  GridIndex2D grid;
  grid.build(points, 0.3F);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-6.0F, 6.0F);  // some queries outside the points' box
  for (int q = 0; q < 300; ++q) {
    const float x = u(rng);
    const float y = u(rng);
    for (const float r : {0.05F, 0.2F, 0.3F}) {
      std::set<std::uint32_t> found;
      grid.for_each_within(x, y, r, [&](std::uint32_t i) { EXPECT_TRUE(found.insert(i).second); });
      EXPECT_EQ(found, brute_force_within(points, x, y, r)) << x << " " << y << " " << r;
    }
  }
}

TEST(GridIndexTest, WideSparseSetGetsCoarserCellsAndStaysCorrect) {
  // 20 km across with 0.3 m cells would be 4e9 cells: the index must coarsen its grid.
  PointVector points = random_points(500, 10000.0F, 3);
  points.push_back({0.0F, 0.0F, 0.0F, 0.0F});
  points.push_back({0.2F, 0.1F, 0.0F, 0.0F});
  GridIndex2D grid;
  grid.build(points, 0.3F);
  std::set<std::uint32_t> found;
  grid.for_each_within(0.0F, 0.0F, 0.3F, [&](std::uint32_t i) { found.insert(i); });
  EXPECT_EQ(found, brute_force_within(points, 0.0F, 0.0F, 0.3F));
  EXPECT_EQ(found.size(), 2U);
}

TEST(GridIndexTest, EmptyAndRebuilt) {
  GridIndex2D grid;
  EXPECT_TRUE(grid.empty());
  const PointVector none;
  grid.build(none, 0.3F);
  EXPECT_TRUE(grid.empty());
  int calls = 0;
  grid.for_each_within(0.0F, 0.0F, 0.3F, [&](std::uint32_t) { ++calls; });
  EXPECT_EQ(calls, 0);
  const PointVector one{{1.0F, 1.0F, 0.0F, 0.0F}};
  grid.build(one, 0.3F);
  grid.for_each_within(1.1F, 1.1F, 0.3F,
                       [&](std::uint32_t i) { calls += static_cast<int>(i) + 1; });
  EXPECT_EQ(calls, 1);
}

// ---------------------------------------------------------------------------------------------
// Euclidean (grid and PCL) and DBSCAN directly

TEST(ClusteringTest, EuclideanIsSingleLinkage) {
  PointVector chain;  // 0.29 m steps: one cluster however long
  for (int i = 0; i < 20; ++i) chain.push_back({0.29F * static_cast<float>(i), 0.0F, 0.2F, 0.0F});
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.euclidean(chain, 0.3F, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out.cluster_size(0), 20U);

  PointVector spaced;  // 0.31 m steps: every point alone
  for (int i = 0; i < 20; ++i) spaced.push_back({0.0F, 0.31F * static_cast<float>(i), 0.2F, 0.0F});
  clusterer.euclidean(spaced, 0.3F, out);
  EXPECT_EQ(out.size(), 20U);
  EXPECT_EQ(out.indices.size(), 20U);
}

TEST(ClusteringTest, EuclideanIgnoresHeight) {
  const PointVector points{{5.0F, 0.0F, 0.1F, 0.0F}, {5.1F, 0.0F, 2.0F, 0.0F}};
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.euclidean(points, 0.3F, out);
  EXPECT_EQ(out.size(), 1U);
}

TEST(ClusteringTest, EmptyInputGivesNoClusters) {
  const PointVector none;
  GridClusterer clusterer;
  ClusterSet out;
  out.indices = {1, 2, 3};
  out.offsets = {0, 3};
  clusterer.euclidean(none, 0.3F, out);
  EXPECT_EQ(out.size(), 0U);
  clusterer.dbscan(none, 0.3F, {}, out);
  EXPECT_EQ(out.size(), 0U);
  pcl_euclidean_clusters(none, 0.3F, out);
  EXPECT_EQ(out.size(), 0U);
}

TEST(ClusteringTest, GridAndPclEuclideanGiveTheSamePartition) {
  GridClusterer clusterer;
  for (const unsigned seed : {1U, 2U, 3U}) {
    // 3000 points over 16 x 16 m: clusters of every size from 1 to hundreds.
    const PointVector points = random_points(3000, 8.0F, seed);
    ClusterSet grid;
    ClusterSet pcl;
    clusterer.euclidean(points, 0.3F, grid);
    pcl_euclidean_clusters(points, 0.3F, pcl);
    EXPECT_EQ(grid.indices.size(), points.size());
    EXPECT_EQ(pcl.indices.size(), points.size());
    EXPECT_GT(grid.size(), 100U);
    EXPECT_EQ(as_partition(grid), as_partition(pcl)) << "seed " << seed;
  }
}

// Single linkage by brute force: every pair within the tolerance joined.
Partition brute_force_single_linkage(const PointVector& points, float tolerance_m) {
  std::vector<std::uint32_t> parent(points.size());
  for (std::uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto find = [&](std::uint32_t i) {
    while (parent[i] != i) i = parent[i];
    return i;
  };
  for (std::uint32_t i = 0; i < points.size(); ++i) {
    for (std::uint32_t j = i + 1; j < points.size(); ++j) {
      if (std::hypot(points[i].x - points[j].x, points[i].y - points[j].y) <= tolerance_m) {
        parent[std::max(find(i), find(j))] = std::min(find(i), find(j));
      }
    }
  }
  std::map<std::uint32_t, std::set<std::uint32_t>> groups;
  for (std::uint32_t i = 0; i < points.size(); ++i) groups[find(i)].insert(i);
  Partition out;
  for (auto& [root, members] : groups) out.insert(members);
  return out;
}

TEST(ClusteringTest, EuclideanIsBruteForceSingleLinkageOnDenseAndSparseSets) {
  GridClusterer clusterer;
  for (const unsigned seed : {11U, 12U}) {
    PointVector points = random_points(1500, 6.0F, seed);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> blob(0.0F, 0.15F);
    for (int k = 0; k < 800; ++k)
      points.push_back({1.0F + blob(rng), 1.0F + blob(rng), 0.2F, 0.0F});
    for (int k = 0; k < 300; ++k) points.push_back({-3.0F + 3.0F * blob(rng), 0.5F, 0.2F, 0.0F});
    ClusterSet out;
    clusterer.euclidean(points, 0.3F, out);
    EXPECT_EQ(as_partition(out), brute_force_single_linkage(points, 0.3F)) << "seed " << seed;
  }
}

TEST(ClusteringTest, EuclideanOnAWideSparseSetIsBruteForceSingleLinkage) {
  // 400 pairs 0.2 m apart, 50 km across: the grid gets coarser cells than asked for.
  PointVector points;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-25000.0F, 25000.0F);
  for (int k = 0; k < 400; ++k) {
    const float x = u(rng);
    const float y = u(rng);
    points.push_back({x, y, 0.2F, 0.0F});
    points.push_back({x + 0.2F, y, 0.2F, 0.0F});
  }
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.euclidean(points, 0.3F, out);
  EXPECT_EQ(as_partition(out), brute_force_single_linkage(points, 0.3F));
}

TEST(ClusteringTest, AClosePointBlobIsOneClusterWithoutComparingEveryPair) {
  // 200,000 points in one 0.2 m square (a close obstacle): each pair compared would be 2e10
  // distance tests; with cells of tolerance / sqrt(2) the cell is joined as a chain and each
  // pair of cells compared up to its first joined pair: a few tests a point.
  PointVector points;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.0F, 0.2F);
  for (int k = 0; k < 200000; ++k) points.push_back({2.0F + u(rng), u(rng), 0.2F, 0.0F});
  GridIndex2D grid;
  grid.build(points, 0.3F * 0.7071F);
  std::vector<std::uint32_t> parent(points.size());
  for (std::uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto find = [&](std::uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  std::size_t tests = 0;
  grid.link_within(
      0.3F, [&](std::uint32_t i, std::uint32_t j) { parent[find(i)] = find(j); },
      [&](std::uint32_t i, std::uint32_t j) {
        ++tests;
        return find(i) == find(j);
      });
  EXPECT_LE(tests, 4 * points.size());
  std::set<std::uint32_t> roots;
  for (std::uint32_t i = 0; i < parent.size(); ++i) roots.insert(find(i));
  EXPECT_EQ(roots.size(), 1U);
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.euclidean(points, 0.3F, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(out.cluster_size(0), points.size());
}

TEST(ClusteringTest, DbscanWithMinSamplesOneIsEuclidean) {
  const PointVector points = random_points(2000, 8.0F, 5);
  GridClusterer clusterer;
  ClusterSet euclidean;
  ClusterSet dbscan;
  clusterer.euclidean(points, 0.3F, euclidean);
  clusterer.dbscan(points, 0.3F, std::vector<int>(points.size(), 1), dbscan);
  EXPECT_EQ(as_partition(euclidean), as_partition(dbscan));
}

TEST(ClusteringTest, DbscanLeavesIsolatedPointsOut) {
  const PointVector points{
      {0.0F, 0.0F, 0.2F, 0.0F},  {0.1F, 0.0F, 0.2F, 0.0F},  {0.2F, 0.05F, 0.2F, 0.0F},  // a group
      {5.0F, 5.0F, 0.2F, 0.0F},                                                         // alone
      {-3.0F, 2.0F, 0.2F, 0.0F}, {-3.2F, 2.0F, 0.2F, 0.0F},                             // a pair
  };
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.dbscan(points, 0.3F, std::vector<int>(points.size(), 3), out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(as_partition(out), (Partition{{0, 1, 2}}));
}

TEST(ClusteringTest, DbscanRespectsPerPointMinSamples) {
  const PointVector points{
      {0.0F, 0.0F, 0.2F, 0.0F},  {0.2F, 0.0F, 0.2F, 0.0F},                               // a pair
      {5.0F, 5.0F, 0.2F, 0.0F},                                                          // alone
      {-4.0F, 0.0F, 0.2F, 0.0F}, {-4.25F, 0.0F, 0.2F, 0.0F}, {-4.5F, 0.0F, 0.2F, 0.0F},  // a row
  };
  GridClusterer clusterer;
  ClusterSet out;
  // Everything needs 3: only the row's middle point is core; its neighbours border it.
  clusterer.dbscan(points, 0.3F, {3, 3, 3, 3, 3, 3}, out);
  EXPECT_EQ(as_partition(out), (Partition{{3, 4, 5}}));
  // The pair's first point needs only 2 (itself and its partner): core, and the partner, which
  // needs 3, is its border point. A lone point that needs 1 is a cluster of its own.
  clusterer.dbscan(points, 0.3F, {2, 3, 1, 3, 3, 3}, out);
  EXPECT_EQ(as_partition(out), (Partition{{0, 1}, {2}, {3, 4, 5}}));
  // The row's middle point now needs 4: no core point there, so it is all noise.
  clusterer.dbscan(points, 0.3F, {2, 3, 1, 3, 4, 3}, out);
  EXPECT_EQ(as_partition(out), (Partition{{0, 1}, {2}}));
}

TEST(ClusteringTest, DbscanBorderPointJoinsOneClusterOnly) {
  // Two core groups 0.5 m apart with one non-core point 0.25 m from each: it joins one of them.
  const PointVector points{
      {0.0F, 0.0F, 0.2F, 0.0F},  {0.0F, 0.1F, 0.2F, 0.0F}, {0.0F, -0.1F, 0.2F, 0.0F},
      {0.5F, 0.0F, 0.2F, 0.0F},  {0.5F, 0.1F, 0.2F, 0.0F}, {0.5F, -0.1F, 0.2F, 0.0F},
      {0.25F, 0.0F, 0.2F, 0.0F},
  };
  GridClusterer clusterer;
  ClusterSet out;
  clusterer.dbscan(points, 0.3F, {3, 3, 3, 3, 3, 3, 10}, out);
  ASSERT_EQ(out.size(), 2U);
  EXPECT_EQ(out.indices.size(), 7U);
  const Partition partition = as_partition(out);
  EXPECT_TRUE(partition == (Partition{{0, 1, 2, 6}, {3, 4, 5}}) ||
              partition == (Partition{{0, 1, 2}, {3, 4, 5, 6}}));
}

// ---------------------------------------------------------------------------------------------
// The three methods on cone returns from the ray caster.

std::vector<std::set<std::uint32_t>> cluster_with(ClusterMethod method, const PointVector& points) {
  GridClusterer clusterer;
  ClusterSet out;
  switch (method) {
    case ClusterMethod::kGridEuclidean:
      clusterer.euclidean(points, 0.3F, out);
      break;
    case ClusterMethod::kPclEuclidean:
      pcl_euclidean_clusters(points, 0.3F, out);
      break;
    case ClusterMethod::kDbscan:
      clusterer.dbscan(points, 0.3F, std::vector<int>(points.size(), 3), out);
      break;
  }
  std::vector<std::set<std::uint32_t>> clusters;
  for (std::size_t k = 0; k < out.size(); ++k) clusters.emplace_back(out.begin(k), out.end(k));
  return clusters;
}

std::string method_name(const ::testing::TestParamInfo<ClusterMethod>& info) {
  switch (info.param) {
    case ClusterMethod::kGridEuclidean:
      return "GridEuclidean";
    case ClusterMethod::kDbscan:
      return "Dbscan";
    case ClusterMethod::kPclEuclidean:
      return "PclEuclidean";
  }
  return "Unknown";
}

class ClusterMethods : public ::testing::TestWithParam<ClusterMethod> {};

TEST_P(ClusterMethods, TwoConesSixtyCentimetresApartAreTwoClusters) {
  struct Layout {
    const char* name;
    float x0, y0, x1, y1;
  };
  for (const Layout& l : {Layout{"side by side", 7.2F, -0.3F, 7.2F, 0.3F},
                          // Straight behind, the front cone would hide the other one.
                          Layout{"one behind the other", 6.9F, -0.1F, 7.4657F, 0.1F},
                          Layout{"diagonal", 6.0F, 2.0F, 6.0F + 0.4243F, 2.4243F},
                          Layout{"side by side at 12 m", 13.2F, -0.3F, 13.2F, 0.3F}}) {
    synth::Scene scene;
    scene.cones = {{l.x0, l.y0, kSmallCone}, {l.x1, l.y1, kSmallCone}};
    const PointVector points = candidates_of(scene);
    const auto clusters = cluster_with(GetParam(), points);
    ASSERT_EQ(clusters.size(), 2U) << l.name;
    // Each cluster holds one cone's returns, and together they hold all of them.
    std::size_t total = 0;
    for (const auto& cluster : clusters) {
      total += cluster.size();
      int near_first = 0;
      for (const std::uint32_t i : cluster) {
        const bool first = std::hypot(points[i].x - l.x0, points[i].y - l.y0) <
                           std::hypot(points[i].x - l.x1, points[i].y - l.y1);
        near_first += first ? 1 : 0;
      }
      EXPECT_TRUE(near_first == 0 || near_first == static_cast<int>(cluster.size())) << l.name;
    }
    EXPECT_EQ(total, points.size()) << l.name;
  }
}

TEST_P(ClusterMethods, OneConesReturnsAreOneCluster) {
  // Ranges where a small cone gives at least 3 returns in the band (DBSCAN's min_samples).
  for (const float range : {3.0F, 4.0F, 5.0F, 6.0F, 7.0F, 8.0F, 12.0F, 13.0F}) {
    for (const ConeGeometry& cone : {kSmallCone, kLargeCone}) {
      synth::Scene scene;
      scene.cones = {{1.2F + range * 0.8F, range * 0.6F, cone}};
      const PointVector points = candidates_of(scene);
      ASSERT_GE(points.size(), 3U) << range;
      const auto clusters = cluster_with(GetParam(), points);
      ASSERT_EQ(clusters.size(), 1U) << "range " << range << " height " << cone.height_m;
      EXPECT_EQ(clusters[0].size(), points.size());
    }
  }
}

TEST_P(ClusterMethods, ThroughTheDetectorTwoConesAreTwoDetections) {
  LidarDetectorConfig config;
  config.cluster.method = GetParam();
  LidarConeDetector detector(config);
  synth::Scene scene;
  scene.cones = {{7.2F, -0.3F, kSmallCone}, {7.2F, 0.3F, kSmallCone}};
  const synth::Scan scan = synth::cast_scan(scene, synth::mount());
  const std::vector<LidarCone>& cones = detector.detect(scan.view(), synth::mount());
  EXPECT_EQ(detector.stats().clusters, 2U);
  ASSERT_EQ(cones.size(), 2U);
  const float y_low = std::min(cones[0].y, cones[1].y);
  const float y_high = std::max(cones[0].y, cones[1].y);
  EXPECT_NEAR(y_low, -0.3F, 0.05F);
  EXPECT_NEAR(y_high, 0.3F, 0.05F);
}

INSTANTIATE_TEST_SUITE_P(Clustering, ClusterMethods,
                         ::testing::Values(ClusterMethod::kGridEuclidean, ClusterMethod::kDbscan,
                                           ClusterMethod::kPclEuclidean),
                         method_name);

}  // namespace
}  // namespace fsai::perception
