#pragma once

// Accuracy of a triangle mesh against a known true surface: a synthetic shape (synthetic_shapes.h) or a
// ground-truth mesh. Used by the tests and by bayesmesh_compare, so every figure is computed one way.

#include "synthetic_shapes.h"

#include <pcl/kdtree/kdtree_flann.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace bayesmesh::test {

using Triangles = std::vector<std::array<int, 3>>;

// Exact distance from p to a triangle mesh: candidates are the triangles of the nearest samples (every
// triangle's centroid plus area-uniform samples), each measured exactly; exact whenever the closest triangle
// owns one of the 16 nearest samples, which dense sampling makes the rule.
class TriangleMeshDistance {
 public:
  TriangleMeshDistance(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles,
                       std::size_t samples = 200000, std::uint64_t seed = 11);
  // Distance, and the closest triangle in *triangle when given. +infinity for an empty mesh.
  double distance(const Eigen::Vector3d& p, int* triangle = nullptr) const;
  bool empty() const { return owner_.empty(); }

 private:
  std::vector<Eigen::Vector3f> vertices_;
  Triangles triangles_;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree_;
  std::vector<int> owner_;  // triangle of each sample
};

// Area-uniform samples of a mesh, with the triangle each one lies on.
std::vector<Eigen::Vector3f> sampleMesh(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles,
                                        std::size_t n, std::uint64_t seed, std::vector<int>* owner = nullptr);

// A triangle mesh as a SurfaceModel (synthetic_shapes.h), so that sampleSurface draws noisy, unevenly sampled
// clouds with outliers from it; the normals are the faces' (either orientation). Holds copies of the arrays.
SurfaceModel meshSurface(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles);

// The closest point of triangle (a, b, c) to p.
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c);

// The true surface, as the evaluation sees it.
class GroundTruth {
 public:
  virtual ~GroundTruth() = default;
  virtual double diagonal() const = 0;
  virtual double distance(const Eigen::Vector3d& p) const = 0;
  virtual Eigen::Vector3d normal(const Eigen::Vector3d& p) const = 0;  // at the closest surface point
  virtual double distanceToSharpEdge(const Eigen::Vector3d& p) const = 0;  // +infinity without sharp edges
  virtual std::vector<Eigen::Vector3f> samples(std::size_t n, std::uint64_t seed) const = 0;
};

std::unique_ptr<GroundTruth> syntheticTruth(Shape shape, double scale = 1.0);
// A mesh as the truth; its sharp edges are the edges whose two faces meet at more than sharp_angle_deg.
std::unique_ptr<GroundTruth> meshTruth(std::vector<Eigen::Vector3f> vertices, Triangles triangles,
                                       double sharp_angle_deg = 30.0);

struct EvaluationOptions {
  double tau = 0.005;        // F-score threshold, fraction of the truth's diagonal
  double edge_band = 0.01;   // "near a sharp edge": triangle centroid within this fraction of the diagonal
  std::size_t samples = 200000;  // surface samples on each side
  std::uint64_t seed = 7;
};

// Distances are fractions of the truth's diagonal, angles in degrees.
struct MeshAccuracy {
  double mean = 0, rms = 0, p99 = 0;  // mesh-surface samples -> truth
  double precision = 0;               // share of mesh samples within tau of the truth
  double completeness = 0;            // share of truth samples within tau of the mesh (recall)
  double fscore = 0;
  double normal_error = 0;            // mean over triangles of the angle to the true normal (unsigned)
  double edge_normal_error = 0;       // the same over triangles near sharp edges (NaN when none)
  std::size_t edge_triangles = 0;
};

MeshAccuracy evaluateMesh(const GroundTruth& truth, const std::vector<Eigen::Vector3f>& vertices,
                          const Triangles& triangles, const EvaluationOptions& options = {});

// How much of the true surface a cloud (say, the shrunk one) leaves uncovered, in local spacings (1 / sqrt of
// the sampling density the sample was drawn with there): the share of \a samples truth samples (seed \a seed)
// farther than 2 of them from the cloud's nearest point, and the farthest, in spacings.
struct Coverage {
  double far_share = 0;
  double worst = 0;
};
Coverage surfaceCoverage(const GroundTruth& truth, const SampledCloud& sample,
                         const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, std::size_t samples, std::uint64_t seed);

}  // namespace bayesmesh::test
