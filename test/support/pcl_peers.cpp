#include "pcl_peers.h"

#include <bayesmesh/neighbours.h>

#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/gp3.h>
#include <pcl/surface/mls.h>
#include <pcl/surface/poisson.h>

#include <chrono>
#include <functional>
#include <cmath>
#include <queue>

namespace bayesmesh::test {

namespace {

double secondsSince(std::chrono::steady_clock::time_point start)
{
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

template <typename PointT>
std::vector<float> flatten(const pcl::PointCloud<PointT>& cloud)
{
  std::vector<float> xyz;
  xyz.reserve(3 * cloud.size());
  for (const auto& p : cloud) xyz.insert(xyz.end(), {p.x, p.y, p.z});
  return xyz;
}

void takeTriangles(const std::vector<pcl::Vertices>& polygons, PeerMesh& mesh)
{
  for (const auto& poly : polygons) {
    // Fan-split anything larger than a triangle (Poisson may emit polygons when not in manifold mode).
    for (std::size_t i = 2; i < poly.vertices.size(); ++i)
      mesh.triangles.push_back({static_cast<int>(poly.vertices[0]), static_cast<int>(poly.vertices[i - 1]),
                                static_cast<int>(poly.vertices[i])});
  }
}

}  // namespace

double meanSpacing(const pcl::PointCloud<pcl::PointXYZ>& cloud, int threads)
{
  if (cloud.size() < 2) return 0.0;
  double sum = 0.0;
  forEachNearestNeighbours(flatten(cloud), 1, threads, [&](std::size_t, const int*, const float* d2, int count) {
    sum += count ? std::sqrt(d2[0]) : 0.0;
  });
  return sum / cloud.size();
}

pcl::PointCloud<pcl::PointXYZ>::Ptr statisticalOutlierRemoval(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud)
{
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
  sor.setInputCloud(cloud);
  sor.setMeanK(50);
  sor.setStddevMulThresh(1.0);
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  sor.filter(*out);
  return out;
}

pcl::PointCloud<pcl::PointNormal>::Ptr movingLeastSquares(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud,
                                                          int threads, double radius_factor)
{
  pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointNormal> mls;
  mls.setInputCloud(cloud);
  mls.setPolynomialOrder(2);
  mls.setSearchRadius(radius_factor * meanSpacing(*cloud, threads));
  mls.setComputeNormals(true);
  mls.setNumberOfThreads(threads > 0 ? threads : threadCount(0));
  auto out = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  mls.process(*out);
  // MLS leaves NaN normals where a neighbourhood was too small; no mesher takes them.
  auto finite = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  for (const auto& p : *out)
    if (p.getVector3fMap().allFinite() && p.getNormalVector3fMap().allFinite()) finite->push_back(p);
  return finite;
}

void orientNormals(pcl::PointCloud<pcl::PointNormal>& cloud, int k, int threads)
{
  const std::size_t n = cloud.size();
  if (n == 0) return;
  std::vector<std::vector<int>> neighbours(n);
  forEachNearestNeighbours(flatten(cloud), k, threads, [&](std::size_t u, const int* nb, const float*, int count) {
    neighbours[u].assign(nb, nb + count);
  });
  for (std::size_t u = 0; u < n; ++u)  // symmetric, so the tree can reach every neighbour pair
    for (std::size_t j = 0, m = neighbours[u].size(); j < m; ++j) neighbours[neighbours[u][j]].push_back(static_cast<int>(u));

  Eigen::Vector3f centre = Eigen::Vector3f::Zero();
  for (const auto& p : cloud) centre += p.getVector3fMap();
  centre /= static_cast<float>(n);
  // Seeds: the points farthest from the centre first; their normals point away from it.
  std::vector<int> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<int>(i);
  std::vector<float> reach(n);
  for (std::size_t i = 0; i < n; ++i) reach[i] = (cloud[i].getVector3fMap() - centre).squaredNorm();
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return reach[a] > reach[b]; });

  std::vector<char> done(n, 0);
  using Edge = std::pair<float, std::pair<int, int>>;  // (|cos|, (from, to)), most parallel first
  std::priority_queue<Edge> queue;
  const auto push = [&](int from) {
    for (const int to : neighbours[from])
      if (!done[to])
        queue.push({std::abs(cloud[from].getNormalVector3fMap().dot(cloud[to].getNormalVector3fMap())), {from, to}});
  };
  for (const int seed : order) {
    if (done[seed]) continue;
    auto& s = cloud[seed];
    if (s.getNormalVector3fMap().dot(s.getVector3fMap() - centre) < 0.0f) s.getNormalVector3fMap() *= -1.0f;
    done[seed] = 1;
    push(seed);
    while (!queue.empty()) {
      const auto [from, to] = queue.top().second;
      queue.pop();
      if (done[to]) continue;
      if (cloud[from].getNormalVector3fMap().dot(cloud[to].getNormalVector3fMap()) < 0.0f)
        cloud[to].getNormalVector3fMap() *= -1.0f;
      done[to] = 1;
      push(to);
    }
  }
}

void greedyTriangulation(const pcl::PointCloud<pcl::PointNormal>::ConstPtr& cloud, PeerMesh& mesh)
{
  pcl::PointCloud<pcl::PointXYZ> xyz;
  for (const auto& p : *cloud) xyz.push_back(pcl::PointXYZ(p.x, p.y, p.z));
  pcl::GreedyProjectionTriangulation<pcl::PointNormal> gp3;
  gp3.setSearchRadius(5.0 * meanSpacing(xyz));
  gp3.setMu(2.5);
  gp3.setMaximumNearestNeighbors(100);
  gp3.setMaximumSurfaceAngle(M_PI / 4);
  gp3.setMinimumAngle(M_PI / 18);
  gp3.setMaximumAngle(2 * M_PI / 3);
  gp3.setNormalConsistency(false);
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointNormal>>();
  gp3.setSearchMethod(tree);
  gp3.setInputCloud(cloud);
  std::vector<pcl::Vertices> polygons;
  gp3.reconstruct(polygons);
  mesh.vertices.clear();
  for (const auto& p : *cloud) mesh.vertices.push_back(p.getVector3fMap());
  takeTriangles(polygons, mesh);
}

void poissonReconstruction(const pcl::PointCloud<pcl::PointNormal>::ConstPtr& cloud, int depth, int threads,
                           PeerMesh& mesh)
{
  pcl::Poisson<pcl::PointNormal> poisson;
  poisson.setDepth(depth);
  poisson.setThreads(threads > 0 ? threads : threadCount(0));
  poisson.setInputCloud(cloud);
  pcl::PolygonMesh out;
  poisson.reconstruct(out);
  pcl::PointCloud<pcl::PointXYZ> vertices;
  // PCL 1.13 copies from the blob's data pointer even when it is empty: a null memcpy (UBSan), when Poisson fails.
  if (!out.cloud.data.empty()) pcl::fromPCLPointCloud2(out.cloud, vertices);
  mesh.vertices.clear();
  for (const auto& p : vertices) mesh.vertices.push_back(p.getVector3fMap());
  takeTriangles(out.polygons, mesh);
}

namespace {

// SOR, MLS (normals oriented when asked), then the mesher, each timed into the result.
PeerMesh timedChain(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, int threads, bool orient,
                    const std::function<void(const pcl::PointCloud<pcl::PointNormal>::ConstPtr&, PeerMesh&)>& mesher)
{
  PeerMesh mesh;
  auto start = std::chrono::steady_clock::now();
  const auto clean = statisticalOutlierRemoval(cloud);
  mesh.seconds_filter = secondsSince(start);
  start = std::chrono::steady_clock::now();
  const auto smooth = movingLeastSquares(clean, threads);
  if (orient) orientNormals(*smooth, 12, threads);
  mesh.seconds_smooth = secondsSince(start);
  start = std::chrono::steady_clock::now();
  mesher(smooth, mesh);
  mesh.seconds_mesh = secondsSince(start);
  return mesh;
}

}  // namespace

PeerMesh pclGreedyChain(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, int threads)
{
  return timedChain(cloud, threads, false, greedyTriangulation);
}

PeerMesh pclPoissonChain(const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, int threads, int depth)
{
  return timedChain(cloud, threads, true, [&](const pcl::PointCloud<pcl::PointNormal>::ConstPtr& smooth, PeerMesh& mesh) {
    poissonReconstruction(smooth, depth, threads, mesh);
  });
}

}  // namespace bayesmesh::test
