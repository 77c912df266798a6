#include "synthetic_shapes.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace bayesmesh::test {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Dimensions at scale 1.
constexpr double kSphereRadius = 1.0;
constexpr double kBoxHalf[3] = {0.5, 0.4, 0.3};
constexpr double kCylinderRadius = 0.4;
constexpr double kCylinderHalfHeight = 0.5;
constexpr double kTorusMajor = 0.5;
constexpr double kTorusMinor = 0.2;
constexpr double kPlaneHalf = 0.5;

// Independent streams per purpose, so e.g. changing the noise level keeps the same surface samples.
enum Stream : std::uint64_t {
  kSurfaceStream, kNoiseStream, kOutlierStream, kShuffleStream, kTrueSurfaceStream, kSamplingStream
};

// splitmix64 finaliser: decorrelates (seed, stream) pairs.
std::uint64_t streamSeed(std::uint64_t seed, std::uint64_t stream)
{
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// std::*_distribution are implementation-defined; these transforms are not.
class Random {
 public:
  explicit Random(std::uint64_t seed) : gen_(seed) {}

  double uniform() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }  // [0, 1), 53 bits
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  std::size_t index(std::size_t n) { return std::min(static_cast<std::size_t>(uniform() * static_cast<double>(n)), n - 1); }

  // Box-Muller; the second value of each pair is kept for the next call.
  double normal()
  {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double radius = std::sqrt(-2.0 * std::log(1.0 - uniform()));  // 1 - u in (0, 1]: log is finite
    const double angle = 2.0 * kPi * uniform();
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }

 private:
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

double sign(double v) { return v < 0 ? -1.0 : 1.0; }

Eigen::Vector3d boxHalf() { return {kBoxHalf[0], kBoxHalf[1], kBoxHalf[2]}; }

// Half-extents of the true surface's bounding box at scale 1.
Eigen::Vector3d bboxHalf(Shape shape)
{
  switch (shape) {
    case Shape::Sphere: return Eigen::Vector3d::Constant(kSphereRadius);
    case Shape::Box: return boxHalf();
    case Shape::Cylinder: return {kCylinderRadius, kCylinderRadius, kCylinderHalfHeight};
    case Shape::Torus: return {kTorusMajor + kTorusMinor, kTorusMajor + kTorusMinor, kTorusMinor};
    case Shape::Plane: return {kPlaneHalf, kPlaneHalf, 0.0};
  }
  throw std::invalid_argument("bad shape");
}

// Numbers in [0, 1) from a caller's source, with Random's interval transform (for SurfaceModel::draw).
class Uniforms {
 public:
  explicit Uniforms(const std::function<double()>& source) : source_(source) {}
  double uniform() { return source_(); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }

 private:
  const std::function<double()>& source_;
};

// One area-uniform sample of the surface at scale 1 (Rng: Random or Uniforms).
template <typename Rng>
Eigen::Vector3d surfaceSample(Shape shape, Rng& rng)
{
  switch (shape) {
    case Shape::Sphere: {  // Archimedes: z uniform gives uniform area
      const double z = rng.uniform(-1.0, 1.0);
      const double phi = 2.0 * kPi * rng.uniform();
      const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
      return kSphereRadius * Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
    }
    case Shape::Box: {  // a face pair by area, then a side, then a uniform point on it
      const Eigen::Vector3d h = boxHalf();
      const double area[3] = {h.y() * h.z(), h.x() * h.z(), h.x() * h.y()};
      const double t = rng.uniform() * (area[0] + area[1] + area[2]);
      const int axis = t < area[0] ? 0 : t < area[0] + area[1] ? 1 : 2;
      Eigen::Vector3d p;
      for (int a = 0; a < 3; ++a) p[a] = rng.uniform(-h[a], h[a]);
      p[axis] = rng.uniform() < 0.5 ? -h[axis] : h[axis];
      return p;
    }
    case Shape::Cylinder: {
      const double side = 2.0 * kPi * kCylinderRadius * 2.0 * kCylinderHalfHeight;
      const double cap = kPi * kCylinderRadius * kCylinderRadius;
      const double t = rng.uniform() * (side + 2.0 * cap);
      const double phi = 2.0 * kPi * rng.uniform();
      if (t < side)
        return {kCylinderRadius * std::cos(phi), kCylinderRadius * std::sin(phi),
                rng.uniform(-kCylinderHalfHeight, kCylinderHalfHeight)};
      const double r = kCylinderRadius * std::sqrt(rng.uniform());  // uniform on the disk
      return {r * std::cos(phi), r * std::sin(phi), t < side + cap ? kCylinderHalfHeight : -kCylinderHalfHeight};
    }
    case Shape::Torus: {  // the area element is proportional to R + r cos(v): rejection on v
      for (;;) {
        const double u = 2.0 * kPi * rng.uniform();
        const double v = 2.0 * kPi * rng.uniform();
        const double ring = kTorusMajor + kTorusMinor * std::cos(v);
        if (rng.uniform() * (kTorusMajor + kTorusMinor) <= ring)
          return {ring * std::cos(u), ring * std::sin(u), kTorusMinor * std::sin(v)};
      }
    }
    case Shape::Plane: return {rng.uniform(-kPlaneHalf, kPlaneHalf), rng.uniform(-kPlaneHalf, kPlaneHalf), 0.0};
  }
  throw std::invalid_argument("bad shape");
}

// Distance to the boundary of the origin-centred box [-h, h]^k, inside or outside (k = 2 or 3).
template <int K>
double boxBoundaryDistance(const Eigen::Matrix<double, K, 1>& p, const Eigen::Matrix<double, K, 1>& h)
{
  const Eigen::Matrix<double, K, 1> q = p.cwiseAbs() - h;
  const double outside = q.cwiseMax(0.0).norm();
  return outside > 0.0 ? outside : -q.maxCoeff();
}

double unitDistance(Shape shape, const Eigen::Vector3d& p)
{
  switch (shape) {
    case Shape::Sphere: return std::abs(p.norm() - kSphereRadius);
    case Shape::Box: return boxBoundaryDistance<3>(p, boxHalf());
    case Shape::Cylinder: {  // the solid's boundary in the (rho, z) half-plane; the axis is not a boundary
      const Eigen::Vector2d rz(std::hypot(p.x(), p.y()), p.z());
      return boxBoundaryDistance<2>(rz, Eigen::Vector2d(kCylinderRadius, kCylinderHalfHeight));
    }
    case Shape::Torus: return std::abs(std::hypot(std::hypot(p.x(), p.y()) - kTorusMajor, p.z()) - kTorusMinor);
    case Shape::Plane: {
      const double dx = std::max(std::abs(p.x()) - kPlaneHalf, 0.0);
      const double dy = std::max(std::abs(p.y()) - kPlaneHalf, 0.0);
      return std::sqrt(dx * dx + dy * dy + p.z() * p.z());
    }
  }
  throw std::invalid_argument("bad shape");
}

Eigen::Vector3d unitNormal(Shape shape, const Eigen::Vector3d& p)
{
  const double rho = std::hypot(p.x(), p.y());
  const Eigen::Vector3d radial = rho > 0.0 ? Eigen::Vector3d(p.x() / rho, p.y() / rho, 0.0) : Eigen::Vector3d::UnitX();
  switch (shape) {
    case Shape::Sphere: return p.norm() > 0.0 ? Eigen::Vector3d(p.normalized()) : Eigen::Vector3d::UnitZ();
    case Shape::Box: {
      Eigen::Index axis;
      (p.cwiseAbs() - boxHalf()).maxCoeff(&axis);
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign(p[axis]);
      return n;
    }
    case Shape::Cylinder:
      if (rho - kCylinderRadius >= std::abs(p.z()) - kCylinderHalfHeight) return radial;
      return {0.0, 0.0, sign(p.z())};
    case Shape::Torus: {
      const Eigen::Vector3d d = p - kTorusMajor * radial;  // from the core circle
      return d.norm() > 0.0 ? Eigen::Vector3d(d.normalized()) : radial;
    }
    case Shape::Plane: return Eigen::Vector3d::UnitZ();
  }
  throw std::invalid_argument("bad shape");
}

double unitEdgeDistance(Shape shape, const Eigen::Vector3d& p)
{
  switch (shape) {
    case Shape::Sphere:
    case Shape::Torus: return std::numeric_limits<double>::infinity();
    case Shape::Box: {  // by symmetry only the edges in the positive octant matter; one per axis direction
      const Eigen::Vector3d a = p.cwiseAbs();
      const Eigen::Vector3d h = boxHalf();
      double best = std::numeric_limits<double>::infinity();
      for (int axis = 0; axis < 3; ++axis) {
        Eigen::Vector3d d = a - h;
        d[axis] = std::max(a[axis] - h[axis], 0.0);  // along the edge: only beyond its ends
        best = std::min(best, d.norm());
      }
      return best;
    }
    case Shape::Cylinder:
      return std::hypot(std::hypot(p.x(), p.y()) - kCylinderRadius, std::abs(p.z()) - kCylinderHalfHeight);
    case Shape::Plane: {  // the border lies in z = 0: in-plane distance to the square's boundary, then z
      const double in_plane = boxBoundaryDistance<2>(Eigen::Vector2d(p.x(), p.y()), Eigen::Vector2d(kPlaneHalf, kPlaneHalf));
      return std::hypot(in_plane, p.z());
    }
  }
  throw std::invalid_argument("bad shape");
}

Eigen::Vector3f toFloat(const Eigen::Vector3d& p) { return p.cast<float>(); }

}  // namespace

Shape shapeFromName(const std::string& name)
{
  std::string n = name;
  for (char& c : n) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (Shape s : {Shape::Sphere, Shape::Box, Shape::Cylinder, Shape::Torus, Shape::Plane})
    if (n == shapeName(s)) return s;
  throw std::invalid_argument("unknown shape '" + name + "' (expected sphere, box, cylinder, torus or plane)");
}

const char* shapeName(Shape shape)
{
  switch (shape) {
    case Shape::Sphere: return "sphere";
    case Shape::Box: return "box";
    case Shape::Cylinder: return "cylinder";
    case Shape::Torus: return "torus";
    case Shape::Plane: return "plane";
  }
  return "unknown";
}

double diagonal(Shape shape, double scale) { return 2.0 * bboxHalf(shape).norm() * scale; }

double area(Shape shape, double scale)
{
  const double s2 = scale * scale;
  switch (shape) {
    case Shape::Sphere: return 4.0 * kPi * kSphereRadius * kSphereRadius * s2;
    case Shape::Box: {
      const Eigen::Vector3d e = 2.0 * boxHalf();
      return 2.0 * (e.x() * e.y() + e.y() * e.z() + e.x() * e.z()) * s2;
    }
    case Shape::Cylinder:
      return (2.0 * kPi * kCylinderRadius * 2.0 * kCylinderHalfHeight + 2.0 * kPi * kCylinderRadius * kCylinderRadius) * s2;
    case Shape::Torus: return 4.0 * kPi * kPi * kTorusMajor * kTorusMinor * s2;
    case Shape::Plane: return 4.0 * kPlaneHalf * kPlaneHalf * s2;
  }
  throw std::invalid_argument("bad shape");
}

double distanceToSurface(Shape shape, const Eigen::Vector3d& p, double scale)
{
  return unitDistance(shape, p / scale) * scale;
}

Eigen::Vector3d closestSurfaceNormal(Shape shape, const Eigen::Vector3d& p, double scale)
{
  return unitNormal(shape, p / scale);
}

double distanceToSharpEdge(Shape shape, const Eigen::Vector3d& p, double scale)
{
  return unitEdgeDistance(shape, p / scale) * scale;
}

SampledCloud sampleShape(const SampleOptions& o)
{
  SurfaceModel model;
  const Shape shape = o.shape;
  model.draw = [shape](const std::function<double()>& uniform) {
    Uniforms rng(uniform);
    const Eigen::Vector3d p = surfaceSample(shape, rng);
    return std::make_pair(p, unitNormal(shape, p));
  };
  model.lo = -bboxHalf(o.shape);
  model.hi = bboxHalf(o.shape);
  model.area = area(o.shape);
  return sampleSurface(model, o);
}

SampledCloud sampleSurface(const SurfaceModel& model, const SampleOptions& o)
{
  if (!(o.noise >= 0.0) || !(o.outlier_margin >= 0.0) || !(o.outlier_fraction >= 0.0 && o.outlier_fraction <= 1.0) ||
      !(o.scale > 0.0) || !(o.sampling_ratio >= 1.0) || !(o.sampling_axis.norm() > 0.0) || !(model.area > 0.0))
    throw std::invalid_argument("sampleShape: bad options");

  const std::size_t n = o.num_points;
  const auto num_outliers =
      std::min<std::size_t>(n, static_cast<std::size_t>(std::llround(o.outlier_fraction * static_cast<double>(n))));
  const std::size_t num_surface = n - num_outliers;

  // The sampling pattern's relative density in (0, 1] at a surface point with normal nrm; the samples are drawn
  // area-uniformly and kept with that probability (from a stream of their own, so that a uniform sampling draws
  // exactly the numbers it always did).
  const Eigen::Vector3d axis = o.sampling_axis.normalized();
  double reach_lo = 0.0, reach_hi = 0.0;  // the surface's extent along the axis
  for (int a = 0; a < 3; ++a) {
    reach_lo += std::min(axis[a] * model.lo[a], axis[a] * model.hi[a]);
    reach_hi += std::max(axis[a] * model.lo[a], axis[a] * model.hi[a]);
  }
  const double floor = 1.0 / o.sampling_ratio;
  const Sampling sampling = o.sampling_ratio > 1.0 ? o.sampling : Sampling::Uniform;
  auto relative = [=](const Eigen::Vector3d& p, const Eigen::Vector3d& nrm) {
    switch (sampling) {
      case Sampling::Uniform: return 1.0;
      case Sampling::Ramp: {
        const double t = std::clamp((axis.dot(p) - reach_lo) / std::max(reach_hi - reach_lo, 1e-300), 0.0, 1.0);
        return floor + (1.0 - floor) * t;
      }
      case Sampling::Scan: return floor + (1.0 - floor) * std::max(0.0, nrm.dot(axis));
    }
    return 1.0;
  };

  // Generated in unit coordinates; noise and margin are fractions of the diagonal, so they scale along.
  const double diag = (model.hi - model.lo).norm();
  std::vector<Eigen::Vector3d> point(n), truth(n);
  std::vector<std::uint8_t> outlier(n, 0);
  Random surface_rng(streamSeed(o.seed, kSurfaceStream));
  Random noise_rng(streamSeed(o.seed, kNoiseStream));
  Random sampling_rng(streamSeed(o.seed, kSamplingStream));
  const std::function<double()> surface_uniform = [&] { return surface_rng.uniform(); };
  const double sigma = o.noise * diag;
  std::size_t drawn = 0;
  for (std::size_t i = 0; i < num_surface; ++i) {
    for (;;) {
      const auto [p, nrm] = model.draw(surface_uniform);
      ++drawn;
      if (sampling == Sampling::Uniform || sampling_rng.uniform() < relative(p, nrm)) {
        truth[i] = p;
        break;
      }
    }
    const Eigen::Vector3d e(noise_rng.normal(), noise_rng.normal(), noise_rng.normal());
    point[i] = truth[i] + sigma * e;
  }
  Random outlier_rng(streamSeed(o.seed, kOutlierStream));
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(o.outlier_margin * diag);
  const Eigen::Vector3d lo = model.lo - margin, hi = model.hi + margin;
  for (std::size_t i = num_surface; i < n; ++i) {
    for (int a = 0; a < 3; ++a) point[i][a] = outlier_rng.uniform(lo[a], hi[a]);
    truth[i] = point[i];
    outlier[i] = 1;
  }

  // Fisher-Yates, so outliers are not all at the end (order-sensitive code would be favoured).
  Random shuffle_rng(streamSeed(o.seed, kShuffleStream));
  for (std::size_t i = n; i > 1; --i) {
    const std::size_t j = shuffle_rng.index(i);
    std::swap(point[i - 1], point[j]);
    std::swap(truth[i - 1], truth[j]);
    std::swap(outlier[i - 1], outlier[j]);
  }

  SampledCloud out;
  out.cloud.reset(new pcl::PointCloud<pcl::PointXYZ>);
  out.cloud->points.reserve(n);
  out.true_point.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p = toFloat(o.scale * point[i]);
    out.cloud->points.emplace_back(p.x(), p.y(), p.z());
    out.true_point.push_back(outlier[i] ? p : toFloat(o.scale * truth[i]));
  }
  out.cloud->width = static_cast<std::uint32_t>(n);
  out.cloud->height = 1;
  out.cloud->is_dense = true;
  out.is_outlier = std::move(outlier);
  // Area-uniform draws at drawn / area per unit area, each kept with probability relative (p, n).
  const double per_area = static_cast<double>(drawn) / (model.area * o.scale * o.scale);
  const double scale = o.scale;
  out.surface_density = [=](const Eigen::Vector3d& p, const Eigen::Vector3d& nrm) {
    const Eigen::Vector3d q = p / scale;
    return per_area * relative(q, nrm);
  };
  return out;
}

std::vector<Eigen::Vector3f> sampleTrueSurface(Shape shape, std::size_t n, std::uint64_t seed, double scale)
{
  // Own stream: independent of sampleShape's samples for the same seed, so recall is not trivially perfect.
  Random rng(streamSeed(seed, kTrueSurfaceStream));
  std::vector<Eigen::Vector3f> samples;
  samples.reserve(n);
  for (std::size_t i = 0; i < n; ++i) samples.push_back(toFloat(scale * surfaceSample(shape, rng)));
  return samples;
}

SampledCloud sampleNoisy(Shape shape, std::size_t num_points, std::uint64_t seed)
{
  SampleOptions o;
  o.shape = shape;
  o.num_points = num_points;
  o.noise = 0.005;
  o.outlier_fraction = 0.05;
  o.seed = seed;
  return sampleShape(o);
}

SampledCloud sampleHeavy(Shape shape, std::size_t num_points, double noise, double outliers, std::uint64_t seed)
{
  SampleOptions o;
  o.shape = shape;
  o.num_points = num_points;
  o.noise = noise;
  o.outlier_fraction = outliers;
  o.seed = seed;
  return sampleShape(o);
}

}  // namespace bayesmesh::test
