#include "perception/pcl_adapters.hpp"

#include <cmath>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_plane.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
// The template itself: Debian's libpcl_segmentation would bring VTK in through pcl_features.
#include <pcl/segmentation/impl/extract_clusters.hpp>

namespace fsai::perception {

namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const PointVector& points, bool flatten) {
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points.size());
  for (const PointXYZI& p : points) cloud->push_back(pcl::PointXYZ(p.x, p.y, flatten ? 0.0F : p.z));
  return cloud;
}

}  // namespace

GroundEstimate ransac_ground_plane(const PointVector& candidates, const GroundConfig& config) {
  GroundEstimate result;
  result.from_prior = true;
  if (candidates.size() < 3) return result;
  const auto cloud = to_pcl(candidates, false);
  auto model = std::make_shared<pcl::SampleConsensusModelPlane<pcl::PointXYZ>>(cloud);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, config.ransac_distance_m);
  ransac.setMaxIterations(config.ransac_max_iterations);
  if (!ransac.computeModel()) return result;
  pcl::Indices inliers;
  ransac.getInliers(inliers);
  Eigen::VectorXf raw;
  ransac.getModelCoefficients(raw);
  Eigen::VectorXf coefficients = raw;
  model->optimizeModelCoefficients(inliers, raw, coefficients);
  if (coefficients.size() != 4 || std::abs(coefficients[2]) < 0.5F ||
      inliers.size() < static_cast<std::size_t>(config.min_cells)) {
    return result;  // no plane, or a wall rather than the ground
  }
  const float n_z = coefficients[2];
  result.plane =
      GroundPlane{-coefficients[3] / n_z, -coefficients[0] / n_z, -coefficients[1] / n_z};
  result.support = inliers.size();
  result.from_prior = false;
  return result;
}

void pcl_euclidean_clusters(const PointVector& points, float tolerance_m, ClusterSet& out) {
  out.clear();
  if (points.empty()) return;
  const auto cloud = to_pcl(points, true);
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
  tree->setInputCloud(cloud);
  std::vector<pcl::PointIndices> clusters;
  pcl::extractEuclideanClusters(*cloud, tree, tolerance_m, clusters, 1,
                                static_cast<unsigned int>(points.size()));
  for (const pcl::PointIndices& c : clusters) {
    for (const int i : c.indices) out.indices.push_back(static_cast<std::uint32_t>(i));
    out.offsets.push_back(static_cast<std::uint32_t>(out.indices.size()));
  }
}

}  // namespace fsai::perception
