#pragma once

// PCL's own tools as the peers the comparison and the tests measure bayesmesh against, configured the way a
// PCL user would (sizes from the measured point spacing, no hand tuning per input):
//   StatisticalOutlierRemoval (50 neighbours, 1 standard deviation) + MovingLeastSquares (order 2, radius
//   6 x the mean spacing, normals) + GreedyProjectionTriangulation; and the same MLS output with its normals
//   oriented over a neighbour graph + Poisson (depth 9).

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <array>
#include <vector>

#include <Eigen/Core>

namespace bayesmesh::test {

struct PeerMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> triangles;
  double seconds_filter = 0, seconds_smooth = 0, seconds_mesh = 0;  // SOR, MLS (+ orientation), mesher
};

// Mean distance of a point to its nearest other point.
double meanSpacing(const pcl::PointCloud<pcl::PointXYZ>& cloud, int threads = 0);

// StatisticalOutlierRemoval (mean_k 50, stddev 1).
pcl::PointCloud<pcl::PointXYZ>::Ptr statisticalOutlierRemoval(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud);

// MovingLeastSquares, order 2, radius radius_factor x the mean spacing, with normals.
pcl::PointCloud<pcl::PointNormal>::Ptr movingLeastSquares(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud,
                                                          int threads = 0, double radius_factor = 6.0);

// Flips normals to one consistent orientation: propagated over the k-nearest-neighbour graph, most parallel
// neighbours first (a maximum spanning tree, as Hoppe et al. orient), from a seed per component that points
// away from the cloud's centre.
void orientNormals(pcl::PointCloud<pcl::PointNormal>& cloud, int k = 12, int threads = 0);

// GreedyProjectionTriangulation over the cloud (radius 5 x the mean spacing, mu 2.5, 100 neighbours).
void greedyTriangulation(const pcl::PointCloud<pcl::PointNormal>::ConstPtr& cloud, PeerMesh& mesh);

// pcl::Poisson at the given depth; the normals must be oriented.
void poissonReconstruction(const pcl::PointCloud<pcl::PointNormal>::ConstPtr& cloud, int depth, int threads,
                           PeerMesh& mesh);

// The whole chains, timed per stage.
PeerMesh pclGreedyChain(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, int threads = 0);
PeerMesh pclPoissonChain(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, int threads = 0, int depth = 9);

}  // namespace bayesmesh::test
