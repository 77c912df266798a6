// CurvatureWeightEstimation against synthetic shapes (issue: what it must show, 5).
#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>

#include <synthetic_shapes.h>

#include <pcl/io/pcd_io.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

using namespace bayesmesh;
using bayesmesh::test::Shape;

namespace {

double median (std::vector<double> v)
{
  if (v.empty ())
    return std::numeric_limits<double>::quiet_NaN ();
  std::nth_element (v.begin (), v.begin () + v.size () / 2, v.end ());
  return v[v.size () / 2];
}

struct Weighted
{
  test::SampledCloud sample;
  pcl::PointCloud<PointWeighted> out;
  double sigma;
  double radius;
};

Weighted estimate (Shape shape, double noise, std::size_t n)
{
  test::SampleOptions o;
  o.shape = shape;
  o.noise = noise;
  o.num_points = n;
  o.seed = 3;
  Weighted w{test::sampleShape (o), {}, 0.0, 0.0};
  CurvatureWeightEstimation<pcl::PointXYZ> est;
  est.setInputCloud (w.sample.cloud);
  est.compute (w.out);
  w.sigma = est.getSigma ();
  w.radius = est.getRadiusFactor () * w.sigma;
  return w;
}

}  // namespace

TEST (CurvatureWeightEstimation, PenaltyIsHighOnFacesAndLowAtEdges)
{
  const Weighted w = estimate (Shape::Box, 0.005, 100000);
  ASSERT_EQ (w.out.size (), w.sample.cloud->size ());
  ASSERT_GT (w.sigma, 0.0);
  std::vector<double> far, near;
  for (std::size_t i = 0; i < w.out.size (); ++i)
  {
    const double d = test::distanceToSharpEdge (Shape::Box, w.sample.true_point[i].cast<double> ());
    if (d > 2.0 * w.radius)
      far.push_back (w.out[i].penalty);
    else if (d < w.sigma)
      near.push_back (w.out[i].penalty);
  }
  ASSERT_GT (far.size (), 1000u);
  ASSERT_GT (near.size (), 100u);
  const double far_median = median (far), near_median = median (near);
  EXPECT_GE (far_median, 0.8);
  EXPECT_LE (near_median, 0.5 * far_median);
}

TEST (CurvatureWeightEstimation, NormalsFollowTheTrueSurface)
{
  const Weighted w = estimate (Shape::Sphere, 0.005, 50000);
  std::size_t good = 0;
  for (std::size_t i = 0; i < w.out.size (); ++i)
  {
    const Eigen::Vector3d truth = test::closestSurfaceNormal (Shape::Sphere, w.sample.true_point[i].cast<double> ());
    const Eigen::Vector3d n = w.out[i].getNormalVector3fMap ().cast<double> ();
    ASSERT_NEAR (n.norm (), 1.0, 1e-4);
    good += std::abs (n.dot (truth)) > std::cos (10.0 * M_PI / 180.0);
  }
  EXPECT_GT (good, w.out.size () * 95 / 100);
}

TEST (CurvatureWeightEstimation, WeightIsDensityTimesPenalty)
{
  const Weighted w = estimate (Shape::Torus, 0.005, 20000);
  for (const auto &p : w.out)
  {
    ASSERT_GE (p.penalty, 0.0f);
    ASSERT_LE (p.penalty, 1.0f);
    ASSERT_GT (p.density, 0.0f);
    ASSERT_FLOAT_EQ (p.weight, p.density * p.penalty);
  }
}

TEST (CurvatureWeightEstimation, UsesGivenDensitiesAndIndices)
{
  test::SampleOptions o;
  o.shape = Shape::Cylinder;
  o.num_points = 20000;
  o.noise = 0.005;
  o.outlier_fraction = 0.05;
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setInputCloud (s.cloud);
  auto kept = std::make_shared<pcl::Indices> ();
  filter.filter (*kept);

  CurvatureWeightEstimation<pcl::PointXYZ> est;
  est.setInputCloud (s.cloud);
  est.setIndices (kept);
  est.setDensities (filter.getDensities (), filter.getSigma ());
  pcl::PointCloud<PointWeighted> out;
  est.compute (out);
  ASSERT_EQ (out.size (), kept->size ());
  for (std::size_t j = 0; j < kept->size (); ++j)
  {
    ASSERT_EQ (out[j].x, (*s.cloud)[(*kept)[j]].x);
    ASSERT_EQ (out[j].density, filter.getDensities ()[(*kept)[j]]);
  }

  // A density vector that does not match the input is refused, not read past its end.
  est.setDensities (std::vector<float> (10, 1.f), filter.getSigma ());
  est.compute (out);
  EXPECT_TRUE (out.empty ());
}

// Issue 13, row 9: 3,000 distinct points at 1e-30 gave "too few distinct points" (squared distances underflow
// float). The estimator works on a unit-frame copy: the normals and penalties are those at unit scale (up to
// float rounding of the scaled input), the output keeps the input's own coordinates.
TEST (CurvatureWeightEstimation, TinyAndHugeScalesGiveTheUnitScaleWeights)
{
  test::SampleOptions o;
  o.shape = Shape::Box;
  o.noise = 0.002;
  o.num_points = 3000;
  o.seed = 5;
  const auto unit = test::sampleShape (o);
  for (const double scale : {1e-30, 1e30})
  {
    auto scaled = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> (*unit.cloud);
    for (auto &p : *scaled)
      p.getVector3fMap () = (scale * p.getVector3fMap ().cast<double> ()).cast<float> ();
    CurvatureWeightEstimation<pcl::PointXYZ> a, b;
    pcl::PointCloud<PointWeighted> at_unit, at_scale;
    a.setInputCloud (unit.cloud);
    a.compute (at_unit);
    b.setInputCloud (scaled);
    b.compute (at_scale);
    ASSERT_EQ (at_scale.size (), scaled->size ()) << scale;
    EXPECT_NEAR (b.getSigma () / (scale * a.getSigma ()), 1.0, 0.01) << scale;
    std::size_t agree = 0;
    for (std::size_t i = 0; i < at_scale.size (); ++i)
    {
      const auto &p = at_scale[i], &q = at_unit[i];
      ASSERT_EQ (p.getVector3fMap (), (*scaled)[i].getVector3fMap ()) << "the input's coordinates";
      ASSERT_TRUE (p.getNormalVector3fMap ().allFinite ()) << scale << " point " << i;
      agree += std::abs (p.getNormalVector3fMap ().dot (q.getNormalVector3fMap ())) > 0.999f &&
               std::abs (p.penalty - q.penalty) < 0.01f;
    }
    EXPECT_GT (agree, 0.98 * at_scale.size ()) << scale;
  }
}

TEST (CurvatureWeightEstimation, BadInputs)
{
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  CurvatureWeightEstimation<pcl::PointXYZ> est;
  pcl::PointCloud<PointWeighted> out;

  est.setInputCloud (std::make_shared<Cloud> ());
  est.compute (out);
  EXPECT_TRUE (out.empty ());

  // Too few points for a plane: defined output, no normal, zero weight.
  auto three = std::make_shared<Cloud> ();
  three->push_back ({0.f, 0.f, 0.f});
  three->push_back ({1.f, 0.f, 0.f});
  three->push_back ({0.f, 1.f, 0.f});
  CurvatureWeightEstimation<pcl::PointXYZ> est3;
  est3.setInputCloud (three);
  est3.setKSearch (2);
  est3.compute (out);
  ASSERT_EQ (out.size (), 3u);
  for (const auto &p : out)
  {
    EXPECT_FALSE (std::isfinite (p.normal_x));
    EXPECT_EQ (p.weight, 0.f);
  }

  // All identical: no neighbourhood size can be derived; a clear error and an empty result.
  auto same = std::make_shared<Cloud> ();
  same->resize (1000, pcl::PointXYZ (1.f, 1.f, 1.f));
  CurvatureWeightEstimation<pcl::PointXYZ> est_same;
  est_same.setInputCloud (same);
  est_same.compute (out);
  EXPECT_TRUE (out.empty ());

  // NaN points get NaN normals and do not disturb the others.
  test::SampleOptions o;
  o.shape = Shape::Plane;
  o.num_points = 5000;
  auto plane = std::make_shared<Cloud> (*test::sampleShape (o).cloud);
  (*plane)[0].x = std::numeric_limits<float>::quiet_NaN ();
  plane->is_dense = false;
  CurvatureWeightEstimation<pcl::PointXYZ> est_plane;
  est_plane.setInputCloud (plane);
  est_plane.compute (out);
  ASSERT_EQ (out.size (), plane->size ());
  EXPECT_FALSE (out.is_dense);
  EXPECT_FALSE (std::isfinite (out[0].normal_x));
  std::size_t vertical = 0;
  for (std::size_t i = 1; i < out.size (); ++i)
    vertical += std::abs (out[i].normal_z) > 0.999f;
  EXPECT_GT (vertical, out.size () * 99 / 100);
}

TEST (CurvatureWeightEstimation, SavesEveryFieldToPCD)
{
  const Weighted w = estimate (Shape::Torus, 0.005, 5000);
  const auto dir = std::filesystem::temp_directory_path () / ("bayesmesh_weights_" + std::to_string (::getpid ()));
  std::filesystem::create_directories (dir);
  const std::string path = (dir / "weighted.pcd").string ();
  savePoints (path, w.out);
  pcl::PCLPointCloud2 blob;
  ASSERT_EQ (pcl::io::loadPCDFile (path, blob), 0);
  std::vector<std::string> names;
  for (const auto &f : blob.fields)
    names.push_back (f.name);
  for (const char *field : {"x", "normal_x", "curvature", "penalty", "density", "weight"})
    EXPECT_NE (std::find (names.begin (), names.end (), field), names.end ()) << field;
  pcl::PointCloud<PointWeighted> back;
  pcl::fromPCLPointCloud2 (blob, back);
  ASSERT_EQ (back.size (), w.out.size ());
  EXPECT_EQ (back[10].weight, w.out[10].weight);
  std::filesystem::remove_all (dir);
}
