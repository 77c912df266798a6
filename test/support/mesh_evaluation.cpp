#include "mesh_evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <stdexcept>

namespace bayesmesh::test {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDegrees = 180.0 / 3.14159265358979323846;

double uniform01(std::mt19937_64& gen) { return static_cast<double>(gen() >> 11) * 0x1.0p-53; }

Eigen::Vector3d corner(const std::vector<Eigen::Vector3f>& v, int i) { return v[i].cast<double>(); }

Eigen::Vector3d faceNormal(const std::vector<Eigen::Vector3f>& v, const std::array<int, 3>& t)
{
  const Eigen::Vector3d n = (corner(v, t[1]) - corner(v, t[0])).cross(corner(v, t[2]) - corner(v, t[0]));
  const double length = n.norm();
  return length > 0.0 ? Eigen::Vector3d(n / length) : Eigen::Vector3d::Zero();
}

pcl::PointCloud<pcl::PointXYZ>::Ptr toCloud(const std::vector<Eigen::Vector3f>& points)
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points.size());
  for (const auto& p : points) cloud->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return cloud;
}

double nearestDistance(const pcl::KdTreeFLANN<pcl::PointXYZ>& tree, const Eigen::Vector3d& p)
{
  pcl::Indices index(1);
  std::vector<float> d2(1);
  const pcl::PointXYZ q(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  return tree.nearestKSearch(q, 1, index, d2) > 0 ? std::sqrt(static_cast<double>(d2[0])) : kInf;
}

class SyntheticTruth : public GroundTruth {
 public:
  SyntheticTruth(Shape shape, double scale) : shape_(shape), scale_(scale) {}
  double diagonal() const override { return test::diagonal(shape_, scale_); }
  double distance(const Eigen::Vector3d& p) const override { return distanceToSurface(shape_, p, scale_); }
  Eigen::Vector3d normal(const Eigen::Vector3d& p) const override { return closestSurfaceNormal(shape_, p, scale_); }
  double distanceToSharpEdge(const Eigen::Vector3d& p) const override { return test::distanceToSharpEdge(shape_, p, scale_); }
  std::vector<Eigen::Vector3f> samples(std::size_t n, std::uint64_t seed) const override
  {
    return sampleTrueSurface(shape_, n, seed, scale_);
  }

 private:
  Shape shape_;
  double scale_;
};

class MeshTruth : public GroundTruth {
 public:
  MeshTruth(std::vector<Eigen::Vector3f> vertices, Triangles triangles, double sharp_angle_deg)
      : vertices_(std::move(vertices)), triangles_(std::move(triangles)), distance_(vertices_, triangles_)
  {
    if (distance_.empty()) throw std::invalid_argument("the ground-truth mesh has no triangle");
    Eigen::Vector3f lo = vertices_[triangles_[0][0]], hi = lo;
    for (const auto& t : triangles_)
      for (const int i : t) {
        lo = lo.cwiseMin(vertices_[i]);
        hi = hi.cwiseMax(vertices_[i]);
      }
    diagonal_ = (hi - lo).cast<double>().norm();
    // Sharp edges: an edge whose two faces' normals differ by more than the angle, sampled densely.
    std::map<std::pair<int, int>, std::vector<int>> faces_of_edge;
    for (std::size_t f = 0; f < triangles_.size(); ++f)
      for (int e = 0; e < 3; ++e) {
        const int a = triangles_[f][e], b = triangles_[f][(e + 1) % 3];
        faces_of_edge[{std::min(a, b), std::max(a, b)}].push_back(static_cast<int>(f));
      }
    const double cos_sharp = std::cos(sharp_angle_deg / kDegrees);
    const double step = 1e-3 * diagonal_;
    std::vector<Eigen::Vector3f> edge_points;
    for (const auto& [edge, faces] : faces_of_edge) {
      if (faces.size() != 2) continue;
      if (faceNormal(vertices_, triangles_[faces[0]]).dot(faceNormal(vertices_, triangles_[faces[1]])) > cos_sharp)
        continue;
      const Eigen::Vector3f a = vertices_[edge.first], b = vertices_[edge.second];
      const int pieces = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
      for (int i = 0; i <= pieces; ++i) edge_points.push_back(a + (b - a) * (static_cast<float>(i) / pieces));
    }
    if (!edge_points.empty()) edges_.setInputCloud(toCloud(edge_points));
    has_edges_ = !edge_points.empty();
  }
  double diagonal() const override { return diagonal_; }
  double distance(const Eigen::Vector3d& p) const override { return distance_.distance(p); }
  Eigen::Vector3d normal(const Eigen::Vector3d& p) const override
  {
    int triangle = -1;
    distance_.distance(p, &triangle);
    return triangle >= 0 ? faceNormal(vertices_, triangles_[triangle]) : Eigen::Vector3d::UnitZ();
  }
  double distanceToSharpEdge(const Eigen::Vector3d& p) const override
  {
    return has_edges_ ? nearestDistance(edges_, p) : kInf;
  }
  std::vector<Eigen::Vector3f> samples(std::size_t n, std::uint64_t seed) const override
  {
    return sampleMesh(vertices_, triangles_, n, seed);
  }

 private:
  std::vector<Eigen::Vector3f> vertices_;
  Triangles triangles_;
  TriangleMeshDistance distance_;
  double diagonal_ = 0.0;
  pcl::KdTreeFLANN<pcl::PointXYZ> edges_;
  bool has_edges_ = false;
};

}  // namespace

SurfaceModel meshSurface(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles)
{
  auto cumulative = std::make_shared<std::vector<double>>();
  auto corners = std::make_shared<std::vector<std::array<Eigen::Vector3d, 3>>>();
  double total = 0.0;
  SurfaceModel model;
  model.lo = Eigen::Vector3d::Constant(kInf);
  model.hi = Eigen::Vector3d::Constant(-kInf);
  for (const auto& t : triangles) {
    const std::array<Eigen::Vector3d, 3> c = {corner(vertices, t[0]), corner(vertices, t[1]), corner(vertices, t[2])};
    total += 0.5 * (c[1] - c[0]).cross(c[2] - c[0]).norm();
    cumulative->push_back(total);
    corners->push_back(c);
    for (const auto& p : c) {
      model.lo = model.lo.cwiseMin(p);
      model.hi = model.hi.cwiseMax(p);
    }
  }
  if (!(total > 0.0)) throw std::invalid_argument("meshSurface: the mesh has no area");
  model.area = total;
  model.draw = [cumulative, corners, total](const std::function<double()>& uniform) {
    const double pick = uniform() * total;
    const std::size_t f = std::min<std::size_t>(
        std::upper_bound(cumulative->begin(), cumulative->end(), pick) - cumulative->begin(), cumulative->size() - 1);
    double u = uniform(), v = uniform();
    if (u + v > 1.0) {  // fold the parallelogram back onto the triangle
      u = 1.0 - u;
      v = 1.0 - v;
    }
    const auto& c = (*corners)[f];
    const Eigen::Vector3d n = (c[1] - c[0]).cross(c[2] - c[0]);
    return std::make_pair(Eigen::Vector3d(c[0] + u * (c[1] - c[0]) + v * (c[2] - c[0])),
                          Eigen::Vector3d(n.norm() > 0.0 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::UnitZ()));
  };
  return model;
}

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c)
{
  // Which Voronoi region of the triangle p falls in, from the barycentric signs (vertex, edge or face).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) return a;  // degenerate triangle
  return a + ab * (vb / sum) + ac * (vc / sum);
}

std::vector<Eigen::Vector3f> sampleMesh(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles,
                                        std::size_t n, std::uint64_t seed, std::vector<int>* owner)
{
  std::vector<double> cumulative(triangles.size());
  double total = 0.0;
  for (std::size_t f = 0; f < triangles.size(); ++f) {
    const auto& t = triangles[f];
    total += 0.5 * (corner(vertices, t[1]) - corner(vertices, t[0])).cross(corner(vertices, t[2]) - corner(vertices, t[0])).norm();
    cumulative[f] = total;
  }
  std::vector<Eigen::Vector3f> out;
  if (owner) owner->clear();
  if (!(total > 0.0)) return out;
  std::mt19937_64 gen(seed);
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double pick = uniform01(gen) * total;
    const std::size_t f = std::min<std::size_t>(
        std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(), triangles.size() - 1);
    double u = uniform01(gen), v = uniform01(gen);
    if (u + v > 1.0) {  // fold the parallelogram back onto the triangle
      u = 1.0 - u;
      v = 1.0 - v;
    }
    const auto& t = triangles[f];
    const Eigen::Vector3d a = corner(vertices, t[0]);
    out.push_back((a + u * (corner(vertices, t[1]) - a) + v * (corner(vertices, t[2]) - a)).cast<float>());
    if (owner) owner->push_back(static_cast<int>(f));
  }
  return out;
}

TriangleMeshDistance::TriangleMeshDistance(const std::vector<Eigen::Vector3f>& vertices, const Triangles& triangles,
                                           std::size_t samples, std::uint64_t seed)
    : vertices_(vertices), triangles_(triangles)
{
  std::vector<Eigen::Vector3f> points = sampleMesh(vertices_, triangles_, samples, seed, &owner_);
  // Every triangle gets its centroid, so small ones are candidates too.
  for (std::size_t f = 0; f < triangles_.size(); ++f) {
    const auto& t = triangles_[f];
    points.push_back((vertices_[t[0]] + vertices_[t[1]] + vertices_[t[2]]) / 3.0f);
    owner_.push_back(static_cast<int>(f));
  }
  if (!owner_.empty()) tree_.setInputCloud(toCloud(points));
}

double TriangleMeshDistance::distance(const Eigen::Vector3d& p, int* triangle) const
{
  if (triangle) *triangle = -1;
  if (owner_.empty()) return kInf;
  constexpr int kCandidates = 16;
  pcl::Indices index(kCandidates);
  std::vector<float> d2(kCandidates);
  const pcl::PointXYZ q(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
  const int found = tree_.nearestKSearch(q, kCandidates, index, d2);
  double best = kInf;
  for (int i = 0; i < found; ++i) {
    const int f = owner_[index[i]];
    const auto& t = triangles_[f];
    const double d = (closestPointOnTriangle(p, corner(vertices_, t[0]), corner(vertices_, t[1]), corner(vertices_, t[2])) - p).norm();
    if (d < best) {
      best = d;
      if (triangle) *triangle = f;
    }
  }
  return best;
}

std::unique_ptr<GroundTruth> syntheticTruth(Shape shape, double scale)
{
  return std::make_unique<SyntheticTruth>(shape, scale);
}

std::unique_ptr<GroundTruth> meshTruth(std::vector<Eigen::Vector3f> vertices, Triangles triangles, double sharp_angle_deg)
{
  return std::make_unique<MeshTruth>(std::move(vertices), std::move(triangles), sharp_angle_deg);
}

Coverage surfaceCoverage(const GroundTruth& truth, const SampledCloud& sample,
                         const pcl::PointCloud<pcl::PointXYZ>::ConstPtr& cloud, std::size_t samples, std::uint64_t seed)
{
  Coverage c;
  if (cloud->empty()) return {1.0, kInf};
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(cloud);
  const std::vector<Eigen::Vector3f> points = truth.samples(samples, seed);
  std::size_t far = 0;
  for (const auto& t : points) {
    const Eigen::Vector3d p = t.cast<double>();
    const double spacing = 1.0 / std::sqrt(sample.surface_density(p, truth.normal(p)));
    const double in_spacings = nearestDistance(tree, p) / spacing;
    c.worst = std::max(c.worst, in_spacings);
    far += in_spacings > 2.0;
  }
  c.far_share = points.empty() ? 0.0 : static_cast<double>(far) / points.size();
  return c;
}

MeshAccuracy evaluateMesh(const GroundTruth& truth, const std::vector<Eigen::Vector3f>& vertices,
                          const Triangles& triangles, const EvaluationOptions& options)
{
  MeshAccuracy a;
  const double diagonal = truth.diagonal();
  const double tau = options.tau * diagonal;
  const std::vector<Eigen::Vector3f> mesh_samples = sampleMesh(vertices, triangles, options.samples, options.seed);
  if (mesh_samples.empty()) {
    a.edge_normal_error = std::numeric_limits<double>::quiet_NaN();
    return a;
  }

  // Accuracy and precision: the mesh's surface against the truth.
  std::vector<double> d(mesh_samples.size());
  for (std::size_t i = 0; i < mesh_samples.size(); ++i) d[i] = truth.distance(mesh_samples[i].cast<double>());
  double sum = 0.0, sum2 = 0.0;
  std::size_t close = 0;
  for (const double x : d) {
    sum += x;
    sum2 += x * x;
    close += x <= tau;
  }
  a.mean = sum / d.size() / diagonal;
  a.rms = std::sqrt(sum2 / d.size()) / diagonal;
  std::nth_element(d.begin(), d.begin() + d.size() * 99 / 100, d.end());
  a.p99 = d[d.size() * 99 / 100] / diagonal;
  a.precision = static_cast<double>(close) / d.size();

  // Completeness: the truth against the mesh.
  const TriangleMeshDistance to_mesh(vertices, triangles, options.samples, options.seed + 1);
  const std::vector<Eigen::Vector3f> truth_samples = truth.samples(options.samples, options.seed + 2);
  std::size_t covered = 0;
  for (const auto& p : truth_samples) covered += to_mesh.distance(p.cast<double>()) <= tau;
  a.completeness = truth_samples.empty() ? 0.0 : static_cast<double>(covered) / truth_samples.size();
  a.fscore = a.precision + a.completeness > 0.0 ? 2.0 * a.precision * a.completeness / (a.precision + a.completeness) : 0.0;

  // Normals: each triangle's against the true normal at its centroid, unsigned (peers need not orient).
  double angle_sum = 0.0, edge_sum = 0.0;
  std::size_t counted = 0;
  for (const auto& t : triangles) {
    const Eigen::Vector3d n = faceNormal(vertices, t);
    if (n.isZero()) continue;
    const Eigen::Vector3d centroid = (corner(vertices, t[0]) + corner(vertices, t[1]) + corner(vertices, t[2])) / 3.0;
    const double angle = std::acos(std::min(1.0, std::abs(n.dot(truth.normal(centroid))))) * kDegrees;
    angle_sum += angle;
    ++counted;
    if (truth.distanceToSharpEdge(centroid) <= options.edge_band * diagonal) {
      edge_sum += angle;
      ++a.edge_triangles;
    }
  }
  a.normal_error = counted ? angle_sum / counted : 0.0;
  a.edge_normal_error = a.edge_triangles ? edge_sum / a.edge_triangles : std::numeric_limits<double>::quiet_NaN();
  return a;
}

}  // namespace bayesmesh::test
