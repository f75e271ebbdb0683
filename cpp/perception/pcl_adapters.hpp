#pragma once

// The only place where PCL appears: its RANSAC plane and its Euclidean clustering, behind the
// core's own types, as alternatives measured against the core's own stages.

#include "perception/clustering.hpp"
#include "perception/ground.hpp"
#include "perception/lidar_config.hpp"
#include "perception/point_cloud.hpp"

namespace fsai::perception {

// RANSAC plane (pcl::SACSegmentation, SACMODEL_PLANE) through `candidates`, as z = a + bx + cy.
GroundEstimate ransac_ground_plane(const PointVector& candidates, const GroundConfig& config);

// pcl::EuclideanClusterExtraction with a kd-tree over (x, y, 0): single linkage in the ground
// plane, the same semantics as GridClusterer::euclidean.
void pcl_euclidean_clusters(const PointVector& points, float tolerance_m, ClusterSet& out);

}  // namespace fsai::perception
