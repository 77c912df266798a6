#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "support/synthetic_shapes.h"

namespace bayesmesh::test {
namespace {

const Shape kAllShapes[] = {Shape::Sphere, Shape::Box, Shape::Cylinder, Shape::Torus, Shape::Plane};

Eigen::Vector3d at(const SampledCloud& s, std::size_t i) { return (*s.cloud)[i].getVector3fMap().cast<double>(); }

SampledCloud sample(Shape shape, std::size_t n, double noise = 0.0, std::uint64_t seed = 1)
{
  SampleOptions o;
  o.shape = shape;
  o.num_points = n;
  o.noise = noise;
  o.seed = seed;
  return sampleShape(o);
}

TEST(ShapeNames, RoundTripAndReject)
{
  for (Shape s : kAllShapes) EXPECT_EQ(shapeFromName(shapeName(s)), s);
  EXPECT_EQ(shapeFromName("Torus"), Shape::Torus);
  EXPECT_THROW(shapeFromName("cube"), std::invalid_argument);
  EXPECT_THROW(shapeFromName(""), std::invalid_argument);
}

class EveryShape : public ::testing::TestWithParam<Shape> {};

TEST_P(EveryShape, NoiseFreeSamplesLieOnTheSurface)
{
  const Shape shape = GetParam();
  const SampledCloud s = sample(shape, 20000);
  ASSERT_EQ(s.cloud->size(), 20000u);
  ASSERT_EQ(s.is_outlier.size(), 20000u);
  ASSERT_EQ(s.true_point.size(), 20000u);
  EXPECT_EQ(s.cloud->width, 20000u);
  EXPECT_EQ(s.cloud->height, 1u);
  for (std::size_t i = 0; i < s.cloud->size(); ++i) {
    ASSERT_LT(distanceToSurface(shape, at(s, i)), 1e-6) << "point " << i;
    ASSERT_EQ(s.true_point[i], (*s.cloud)[i].getVector3fMap());
    ASSERT_EQ(s.is_outlier[i], 0);
  }
}

TEST_P(EveryShape, TrueSurfaceSamplesLieOnTheSurfaceAndAreSeeded)
{
  const Shape shape = GetParam();
  const auto a = sampleTrueSurface(shape, 5000, 7);
  ASSERT_EQ(a.size(), 5000u);
  for (const auto& p : a) ASSERT_LT(distanceToSurface(shape, p.cast<double>()), 1e-6);
  EXPECT_EQ(a, sampleTrueSurface(shape, 5000, 7));
  EXPECT_NE(a, sampleTrueSurface(shape, 5000, 8));
  for (const auto& p : sampleTrueSurface(shape, 1000, 7, 3.0)) ASSERT_LT(distanceToSurface(shape, p.cast<double>(), 3.0), 3e-6);
}

// For isotropic 3D noise of std s, the distance to a locally flat surface has RMS s; edges (box, cylinder)
// lower it slightly and the open border (plane) raises it slightly, about 1% here.
TEST_P(EveryShape, NoiseRmsMatchesItsStd)
{
  const Shape shape = GetParam();
  const SampledCloud s = sample(shape, 100000, 0.01);
  const double sigma = 0.01 * diagonal(shape);
  double dist2 = 0.0, disp2 = 0.0;
  for (std::size_t i = 0; i < s.cloud->size(); ++i) {
    const double d = distanceToSurface(shape, at(s, i));
    dist2 += d * d;
    disp2 += (at(s, i) - s.true_point[i].cast<double>()).squaredNorm();
  }
  const double n = static_cast<double>(s.cloud->size());
  EXPECT_NEAR(std::sqrt(dist2 / n) / sigma, 1.0, 0.03);
  EXPECT_NEAR(std::sqrt(disp2 / (3.0 * n)) / sigma, 1.0, 0.01);  // per-axis std of the displacement itself
}

TEST_P(EveryShape, OutlierCountAndRange)
{
  const Shape shape = GetParam();
  SampleOptions o;
  o.shape = shape;
  o.num_points = 10001;
  o.outlier_fraction = 0.25;  // 2500.25 -> 2500
  o.outlier_margin = 0.1;
  const SampledCloud s = sampleShape(o);
  const double grow = 0.1 * diagonal(shape);
  std::size_t count = 0, in_first_half = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = -lo;
  for (std::size_t i = 0; i < s.cloud->size(); ++i) {
    if (s.true_point[i] != (*s.cloud)[i].getVector3fMap()) {
      ASSERT_FALSE(s.is_outlier[i]);
    }
    if (!s.is_outlier[i]) continue;
    ++count;
    in_first_half += i < s.cloud->size() / 2;
    lo = lo.cwiseMin(at(s, i));
    hi = hi.cwiseMax(at(s, i));
  }
  EXPECT_EQ(count, 2500u);
  EXPECT_GT(in_first_half, 1000u);  // shuffled in, not appended
  // The outliers fill the bounding box grown by the margin (the true box follows from the surface samples).
  const auto truth = sampleTrueSurface(shape, 20000, 1);
  Eigen::Vector3d tlo = Eigen::Vector3d::Constant(1e9), thi = -tlo;
  for (const auto& p : truth) {
    tlo = tlo.cwiseMin(p.cast<double>());
    thi = thi.cwiseMax(p.cast<double>());
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_GE(lo[a], tlo[a] - grow - 1e-3);
    EXPECT_LE(hi[a], thi[a] + grow + 1e-3);
    EXPECT_LT(lo[a], tlo[a] - 0.8 * grow);
    EXPECT_GT(hi[a], thi[a] + 0.8 * grow);
  }
  o.outlier_fraction = 1.0;
  const SampledCloud all = sampleShape(o);
  EXPECT_EQ(std::count(all.is_outlier.begin(), all.is_outlier.end(), 1), 10001);
}

TEST_P(EveryShape, SameSeedSameCloudOtherSeedDiffers)
{
  SampleOptions o;
  o.shape = GetParam();
  o.num_points = 3000;
  o.noise = 0.005;
  o.outlier_fraction = 0.1;
  o.seed = 42;
  const SampledCloud a = sampleShape(o), b = sampleShape(o);
  ASSERT_EQ(a.cloud->size(), b.cloud->size());
  for (std::size_t i = 0; i < a.cloud->size(); ++i) ASSERT_EQ((*a.cloud)[i].getVector3fMap(), (*b.cloud)[i].getVector3fMap());
  EXPECT_EQ(a.is_outlier, b.is_outlier);
  EXPECT_EQ(a.true_point, b.true_point);
  o.seed = 43;
  const SampledCloud c = sampleShape(o);
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.cloud->size(); ++i) same += (*a.cloud)[i].getVector3fMap() == (*c.cloud)[i].getVector3fMap();
  EXPECT_LT(same, 10u);
}

TEST_P(EveryShape, ScaleMultipliesEverything)
{
  const Shape shape = GetParam();
  SampleOptions o;
  o.shape = shape;
  o.num_points = 2000;
  o.noise = 0.01;
  o.outlier_fraction = 0.05;
  const SampledCloud unit = sampleShape(o);
  o.scale = 4.0;  // a power of two: the float coordinates scale exactly
  const SampledCloud big = sampleShape(o);
  for (std::size_t i = 0; i < unit.cloud->size(); ++i) {
    ASSERT_EQ((*big.cloud)[i].getVector3fMap(), 4.0f * (*unit.cloud)[i].getVector3fMap());
    ASSERT_EQ(big.true_point[i], 4.0f * unit.true_point[i]);
    ASSERT_NEAR(distanceToSurface(shape, at(big, i), 4.0), 4.0 * distanceToSurface(shape, at(unit, i)), 1e-9);
  }
  EXPECT_DOUBLE_EQ(diagonal(shape, 4.0), 4.0 * diagonal(shape));
}

// Moving a surface point along the returned normal by a small step gives exactly that distance, and the
// normal points away from the solid.
TEST_P(EveryShape, NormalsAreUnitOutwardAndConsistentWithDistance)
{
  const Shape shape = GetParam();
  const SampledCloud s = sample(shape, 5000);
  const double step = 1e-3;
  for (std::size_t i = 0; i < s.cloud->size(); ++i) {
    const Eigen::Vector3d p = at(s, i);
    if (distanceToSharpEdge(shape, p) < 3 * step) continue;
    const Eigen::Vector3d n = closestSurfaceNormal(shape, p);
    ASSERT_NEAR(n.norm(), 1.0, 1e-12);
    ASSERT_NEAR(distanceToSurface(shape, p + step * n), step, 1e-6);
    if (shape == Shape::Plane) continue;  // open: no inside, no outward direction
    ASSERT_NEAR(distanceToSurface(shape, p - step * n), step, 1e-6);
    // Outward: from the centre for the convex shapes, from the core circle for the torus.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    if (shape == Shape::Torus) centre = 0.5 * Eigen::Vector3d(p.x(), p.y(), 0.0).normalized();
    ASSERT_GT(n.dot(p - centre), 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, EveryShape, ::testing::ValuesIn(kAllShapes),
                         [](const ::testing::TestParamInfo<Shape>& info) { return std::string(shapeName(info.param)); });

// Area-uniformity: shares of surface regions against their exact area shares, within 1% (relative).
TEST(AreaUniformity, BoxFacesByArea)
{
  const SampledCloud s = sample(Shape::Box, 1000000);
  const double h[3] = {0.5, 0.4, 0.3};
  const double face_area[3] = {4 * h[1] * h[2], 4 * h[0] * h[2], 4 * h[0] * h[1]};
  const double total = 2 * (face_area[0] + face_area[1] + face_area[2]);
  std::size_t count[6] = {0, 0, 0, 0, 0, 0};  // -x +x -y +y -z +z
  for (const auto& p : s.true_point) {
    int face = -1;
    for (int a = 0; a < 3; ++a)
      if (std::abs(std::abs(p[a]) - h[a]) < 1e-6) face = 2 * a + (p[a] > 0);
    ASSERT_GE(face, 0);
    ++count[face];
  }
  for (int f = 0; f < 6; ++f) {
    const double share = static_cast<double>(count[f]) / 1e6;
    const double expected = face_area[f / 2] / total;
    EXPECT_NEAR(share / expected, 1.0, 0.01) << "face " << f;
  }
}

TEST(AreaUniformity, CylinderSideCapsAndDisk)
{
  const SampledCloud s = sample(Shape::Cylinder, 1000000);
  std::size_t side = 0, top = 0, inner_cap = 0;
  for (const auto& p : s.true_point) {
    const double rho = std::hypot(p.x(), p.y());
    if (std::abs(rho - 0.4) < 1e-6 && std::abs(p.z()) < 0.5 - 1e-6) {
      ++side;
    } else {
      top += p.z() > 0;
      inner_cap += rho < 0.2;
    }
  }
  const double caps = 1e6 - static_cast<double>(side);
  EXPECT_NEAR(side / 1e6 / (0.8 / 1.12), 1.0, 0.01);  // side 2 pi r h against 2 pi r h + 2 pi r^2
  EXPECT_NEAR(top / caps / 0.5, 1.0, 0.01);
  EXPECT_NEAR(inner_cap / caps / 0.25, 1.0, 0.01);  // inner half radius = a quarter of the disk
}

TEST(AreaUniformity, TorusInnerHalfAndSphereCap)
{
  // Inner half of the torus (rho < R) holds (pi R - 2 r) / (2 pi R) of the area.
  const SampledCloud t = sample(Shape::Torus, 1000000);
  std::size_t inner = 0;
  for (const auto& p : t.true_point) inner += std::hypot(p.x(), p.y()) < 0.5;
  const double pi = 3.14159265358979323846;
  EXPECT_NEAR(inner / 1e6 / ((pi * 0.5 - 0.4) / (pi * 1.0)), 1.0, 0.01);

  const SampledCloud s = sample(Shape::Sphere, 1000000);
  std::size_t cap = 0;
  for (const auto& p : s.true_point) cap += p.z() > 0.5;
  EXPECT_NEAR(cap / 1e6 / 0.25, 1.0, 0.01);  // a zone's area is proportional to its height
}

TEST(ExactGeometry, DistanceToSurface)
{
  EXPECT_NEAR(distanceToSurface(Shape::Sphere, {0, 0, 0}), 1.0, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Sphere, {0, 3, 0}), 2.0, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Box, {0, 0, 0}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Box, {0.6, 0.5, 0.4}), std::sqrt(0.03), 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Box, {0.45, 0, 0}), 0.05, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Cylinder, {0, 0, 0}), 0.4, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Cylinder, {0, 0, 0.45}), 0.05, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Cylinder, {0.7, 0, 0.9}), 0.5, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Torus, {0.5, 0, 0}), 0.2, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Torus, {0, 0, 0}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Plane, {0.1, 0.2, -0.3}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Plane, {0.7, 0, 0.1}), std::sqrt(0.05), 1e-12);
  EXPECT_NEAR(distanceToSurface(Shape::Box, {0, 0, 0}, 10.0), 3.0, 1e-12);
}

TEST(ExactGeometry, Normals)
{
  EXPECT_TRUE(closestSurfaceNormal(Shape::Box, {0.1, 0.1, 0.29}).isApprox(Eigen::Vector3d(0, 0, 1)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Box, {-0.6, 0.1, 0.0}).isApprox(Eigen::Vector3d(-1, 0, 0)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Box, {0.6, 0.7, 0.0}).isApprox(Eigen::Vector3d(0, 1, 0)));  // farther out in y
  EXPECT_TRUE(closestSurfaceNormal(Shape::Cylinder, {0.0, -0.3, 0.1}).isApprox(Eigen::Vector3d(0, -1, 0)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Cylinder, {0.1, 0.0, -0.45}).isApprox(Eigen::Vector3d(0, 0, -1)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Torus, {0.0, 0.8, 0.0}).isApprox(Eigen::Vector3d(0, 1, 0)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Torus, {0.0, 0.4, 0.0}).isApprox(Eigen::Vector3d(0, -1, 0)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Sphere, {0, 0, -2}).isApprox(Eigen::Vector3d(0, 0, -1)));
  EXPECT_TRUE(closestSurfaceNormal(Shape::Plane, {0.2, 0.2, -1}).isApprox(Eigen::Vector3d(0, 0, 1)));
}

TEST(ExactGeometry, DistanceToSharpEdge)
{
  // Box face centres: the nearest edges are those along the face's longer side.
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0.5, 0, 0}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {-0.5, 0, 0}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0, 0.4, 0}), 0.3, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0, 0, -0.3}), 0.4, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0, 0, 0}), 0.5, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0.5, 0.4, 0.3}), 0.0, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0.2, 0.4, 0.3}), 0.0, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {0.7, 0.4, 0.3}), 0.2, 1e-12);  // beyond the edge's end
  EXPECT_NEAR(distanceToSharpEdge(Shape::Box, {1.0, 0, 0}, 2.0), 0.6, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Cylinder, {0, 0, 0.5}), 0.4, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Cylinder, {0.4, 0, 0}), 0.5, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Cylinder, {0, 0.4, -0.5}), 0.0, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Plane, {0, 0, 0}), 0.5, 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Plane, {0.4, 0, 0.1}), std::sqrt(0.02), 1e-12);
  EXPECT_NEAR(distanceToSharpEdge(Shape::Plane, {0.8, 0.9, 0}), 0.5, 1e-12);
  EXPECT_EQ(distanceToSharpEdge(Shape::Sphere, {1, 0, 0}), std::numeric_limits<double>::infinity());
  EXPECT_EQ(distanceToSharpEdge(Shape::Torus, {0.7, 0, 0}), std::numeric_limits<double>::infinity());
}

// Uneven sampling (the ramps and scan patterns): the counts follow the requested density, surface_density
// says what it is, and a uniform sampling is the area-uniform one whatever the ratio.
TEST(UnevenSampling, RampFollowsItsLinearDensity)
{
  SampleOptions o;
  o.shape = Shape::Box;
  o.num_points = 400000;
  o.sampling = Sampling::Ramp;
  o.sampling_ratio = 20.0;
  o.sampling_axis = Eigen::Vector3d::UnitX();
  const SampledCloud s = sampleShape(o);
  // Slabs of the box's four side faces (constant cross-section along x) near either end: relative densities
  // 1/20 + (19/20) t at t = 0.1 and 0.9.
  std::size_t near = 0, far = 0;
  for (const auto& p : s.true_point) {
    if (std::abs(p.x()) > 0.499f) continue;  // the end faces
    near += p.x() > -0.45f && p.x() < -0.35f;
    far += p.x() > 0.35f && p.x() < 0.45f;
  }
  const double expected = (0.05 + 0.95 * 0.9) / (0.05 + 0.95 * 0.1);
  EXPECT_NEAR(static_cast<double>(far) / near / expected, 1.0, 0.05);
  // The local density integrates to the number of surface samples.
  double integral = 0.0;
  const auto uniform = sampleTrueSurface(Shape::Box, 200000, 3);
  for (const auto& t : uniform) {
    const Eigen::Vector3d q = t.cast<double>();
    integral += s.surface_density(q, closestSurfaceNormal(Shape::Box, q));
  }
  EXPECT_NEAR(integral / uniform.size() * area(Shape::Box) / 400000.0, 1.0, 0.01);
  // At the ends: the sparse end is 20 times sparser than the dense end.
  EXPECT_NEAR(s.surface_density({0.5, 0, 0}, {1, 0, 0}) / s.surface_density({-0.5, 0, 0}, {-1, 0, 0}), 20.0, 1e-9);
}

TEST(UnevenSampling, ScanIsDenseFacingTheScannerAndSparseAtGrazingAngles)
{
  SampleOptions o;
  o.shape = Shape::Sphere;
  o.num_points = 400000;
  o.sampling = Sampling::Scan;
  o.sampling_ratio = 50.0;
  const SampledCloud s = sampleShape(o);
  // Equal-area zones (a zone's area is proportional to its height): z > 0.9 faces the scanner, |z| < 0.05 grazes it,
  // z < -0.9 is behind.
  std::size_t facing = 0, grazing = 0, behind = 0;
  for (const auto& p : s.true_point) {
    facing += p.z() > 0.9f;
    grazing += std::abs(p.z()) < 0.05f;
    behind += p.z() < -0.9f;
  }
  // Mean relative density over each zone: 1/50 + (49/50) mean(z) for the facing one, about 1/50 elsewhere.
  const double f = 0.02 + 0.98 * 0.95, g = 0.02 + 0.98 * 0.0125;
  EXPECT_NEAR(static_cast<double>(facing) / behind / (f / 0.02), 1.0, 0.1);
  EXPECT_NEAR(static_cast<double>(facing) / grazing / (f / g), 1.0, 0.1);
  EXPECT_NEAR(s.surface_density({0, 0, 1}, {0, 0, 1}) / s.surface_density({1, 0, 0}, {1, 0, 0}), 50.0, 1e-9);
  // The far side, turned away from the scanner (outward normal -z), is as sparse as the grazing parts.
  EXPECT_NEAR(s.surface_density({0, 0, 1}, {0, 0, 1}) / s.surface_density({0, 0, -1}, {0, 0, -1}), 50.0, 1e-9);
}

TEST(UnevenSampling, UniformIgnoresTheRatio)
{
  SampleOptions o;
  o.shape = Shape::Torus;
  o.num_points = 20000;
  o.noise = 0.01;
  o.outlier_fraction = 0.1;
  const SampledCloud a = sampleShape(o);
  o.sampling_ratio = 20.0;  // Sampling::Uniform
  const SampledCloud b = sampleShape(o);
  ASSERT_EQ(a.cloud->size(), b.cloud->size());
  for (std::size_t i = 0; i < a.cloud->size(); ++i) ASSERT_EQ((*a.cloud)[i].getVector3fMap(), (*b.cloud)[i].getVector3fMap());
  EXPECT_NEAR(a.surface_density({0.7, 0, 0}, {1, 0, 0}), 18000.0 / area(Shape::Torus), 1e-6);
  o.sampling_ratio = 0.5;
  EXPECT_THROW(sampleShape(o), std::invalid_argument);
}

TEST(SampleOptionsValidation, BadOptionsThrow)
{
  SampleOptions o;
  o.num_points = 10;
  o.noise = -0.1;
  EXPECT_THROW(sampleShape(o), std::invalid_argument);
  o.noise = 0.0;
  o.outlier_fraction = 1.5;
  EXPECT_THROW(sampleShape(o), std::invalid_argument);
  o.outlier_fraction = 0.0;
  o.scale = 0.0;
  EXPECT_THROW(sampleShape(o), std::invalid_argument);
  o.scale = 1.0;
  o.num_points = 0;
  EXPECT_EQ(sampleShape(o).cloud->size(), 0u);
}

}  // namespace
}  // namespace bayesmesh::test
