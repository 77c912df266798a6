// BayesianShrink against synthetic shapes with a known surface, and against PCL's MovingLeastSquares.
#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/neighbours.h>

#include <matrix_shapes.h>
#include <pipeline.h>
#include <pcl_peers.h>
#include <synthetic_shapes.h>

#include <pcl/common/io.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

using namespace bayesmesh;
using bayesmesh::test::Shape;

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

test::SampledCloud sample (Shape shape, double noise, double outliers, std::size_t n = 100000)
{
  test::SampleOptions o;
  o.shape = shape;
  o.noise = noise;
  o.outlier_fraction = outliers;
  o.num_points = n;
  o.seed = 21;
  return test::sampleShape (o);
}

template <typename PointOutT>
pcl::PointCloud<PointOutT> pipeline (const Cloud::ConstPtr &cloud, BayesianShrink<pcl::PointXYZ, PointOutT> &shrink)
{
  return test::filterAndShrink (cloud, shrink);
}

struct Accuracy
{
  double rms;       // RMS distance to the true surface, fraction of the diagonal
  double edge_rms;  // the same for points within 1 % of the diagonal of a sharp edge
  double p99;
};

template <typename CloudT>
Accuracy accuracy (const CloudT &cloud, Shape shape)
{
  const double diag = test::diagonal (shape);
  double sum = 0.0, edge_sum = 0.0;
  std::size_t edge_count = 0;
  std::vector<double> d;
  for (const auto &p : cloud)
  {
    const Eigen::Vector3d x = p.getVector3fMap ().template cast<double> ();
    const double e = test::distanceToSurface (shape, x);
    d.push_back (e);
    sum += e * e;
    if (test::distanceToSharpEdge (shape, x) < 0.01 * diag)
    {
      edge_sum += e * e;
      ++edge_count;
    }
  }
  std::sort (d.begin (), d.end ());
  return {std::sqrt (sum / cloud.size ()) / diag, edge_count ? std::sqrt (edge_sum / edge_count) / diag : 0.0,
          d[d.size () * 99 / 100] / diag};
}

// RMS distance of a cloud to the truth, fraction of its diagonal.
template <typename CloudT>
double rmsToTruth (const CloudT &cloud, const test::GroundTruth &truth)
{
  double sum = 0.0;
  for (const auto &p : cloud)
    sum += std::pow (truth.distance (p.getVector3fMap ().template cast<double> ()), 2);
  return std::sqrt (sum / std::max<std::size_t> (1, cloud.size ())) / truth.diagonal ();
}

// Issue 11, must-show 3: at 1 % and 2 % noise the shrunk cloud is nearer the truth than 0.8 x PCL's MLS on the
// same (filtered) input. It needs the graph's k from the noise: with 48 neighbours the frames tilt with the noise
// (seed 1: torus 1 % 0.30 % vs MLS 0.31 %, box 0.25 vs 0.25, fandisk 0.32 vs 0.34). Measured, seed 21, ours / MLS:
// 1 % noise: torus 0.127 / 0.320 %, box 0.171 / 0.246, fandisk 0.215 / 0.342 (k 128, the box 96); 2 %: torus
// 0.275 / 1.423, box 0.373 / 0.889, fandisk 0.735 / 1.172 (rows of 128 from a subset 881, 404, 889 wide; at most
// 512 wide, before the radius bound: 0.227, 0.401, 0.592; with the 128 nearest 0.713, 0.480, 0.727).
void expectHeavyNoiseBeatsMovingLeastSquares (const std::string &name, double outliers)
{
  const test::MatrixShape shape = test::matrixShape (name, std::string (BAYESMESH_DATA_DIR) + "/fandisk.off");
  for (const double noise : {0.01, 0.02})
  {
    test::SampleOptions o;
    o.num_points = 100000;
    o.noise = noise;
    o.outlier_fraction = outliers;
    o.seed = 21;
    const test::SampledCloud s = shape.sample (o);
    BayesianShrink<pcl::PointXYZ> shrink;
    pcl::PointCloud<pcl::PointXYZ>::Ptr filtered;
    const double ours = rmsToTruth (test::filterAndShrink (s.cloud, shrink, nullptr, &filtered), *shape.truth);
    const double mls = rmsToTruth (*test::movingLeastSquares (filtered), *shape.truth);
    std::printf ("%s, %.0f %% noise: RMS / diagonal ours %.4f %% (k %d), MLS %.4f %%\n", name.c_str (), 100 * noise,
                 100 * ours, shrink.getNeighboursUsed (), 100 * mls);
    EXPECT_LE (ours, 0.8 * mls) << name << " at noise " << noise;
    EXPECT_GT (shrink.getNeighboursUsed (), 48) << "the noise spans several spacings: a wider graph";
  }
}

// The thin plate (faces 3 % of the diagonal apart) sampled with seed 21, filtered and shrunk: RMS distance to its
// truth, fraction of the diagonal, and the neighbourhood the shrink used.
double shrunkPlateRms (std::size_t n, double noise, double outliers, int &neighbours)
{
  const test::MatrixShape plate = test::matrixShape ("plate", std::string (BAYESMESH_DATA_DIR) + "/fandisk.off");
  test::SampleOptions o;
  o.num_points = n;
  o.noise = noise;
  o.outlier_fraction = outliers;
  o.seed = 21;
  BayesianShrink<pcl::PointXYZ> shrink;
  const double rms = rmsToTruth (test::filterAndShrink (plate.sample (o).cloud, shrink), *plate.truth);
  neighbours = shrink.getNeighboursUsed ();
  return rms;
}

}  // namespace

TEST (BayesianShrink, HeavyNoiseTorusBeatsMovingLeastSquares)
{
  expectHeavyNoiseBeatsMovingLeastSquares ("torus", 0.2);
}
TEST (BayesianShrink, HeavyNoiseBoxBeatsMovingLeastSquares) { expectHeavyNoiseBeatsMovingLeastSquares ("box", 0.1); }
TEST (BayesianShrink, HeavyNoiseFandiskBeatsMovingLeastSquares)
{
  expectHeavyNoiseBeatsMovingLeastSquares ("fandisk", 0.1);
}

// A thin part at heavy noise looks like one thicker sheet to the noise measure: the plate's faces, 3 noise
// deviations apart, asked for 1,345 neighbours, which merged them (RMS 1.30 % of the diagonal). The spread's
// kurtosis across the surface tells two sheets (2.1-2.2) from one (2.5-2.6), and the noise is measured again in
// a narrower neighbourhood. Measured, seed 21: RMS 0.46 %, k 48 (the 128 nearest: 0.50 %); a torus at 2 % noise
// (one sheet) is given 729.
TEST (BayesianShrink, ThinPlateFacesAreNotMergedByAWideNeighbourhood)
{
  int neighbours = 0;
  const double rms = shrunkPlateRms (100000, 0.01, 0.2, neighbours);
  EXPECT_LE (neighbours, 128);
  EXPECT_LE (rms, 0.007);
}

// A sparsely sampled thin part: the plate's faces 3.7 spacings apart at 15,000 points and 0.2 % noise, which the
// noise measure took for one thick sheet (kurtosis 1.4, bimodality 0.84) and asked 128 neighbours for, merging the
// faces. Measured, seed 21: RMS 1.16 % of the diagonal before the bimodality test, 0.44 % (k 48) after.
TEST (BayesianShrink, SparselySampledThinPlateKeepsItsFaces)
{
  int neighbours = 0;
  const double rms = shrunkPlateRms (15000, 0.002, 0.0, neighbours);
  std::printf ("plate, 15,000 points: RMS %.4f %% (k %d)\n", 100 * rms, neighbours);
  EXPECT_LE (rms, 0.006);
}

TEST (BayesianShrink, BoxBeatsMovingLeastSquaresAndKeepsEdges)
{
  const auto s = sample (Shape::Box, 0.005, 0.0);
  BayesianShrink<pcl::PointXYZ> shrink;
  const auto ours = accuracy (pipeline (s.cloud, shrink), Shape::Box);
  const auto input = accuracy (*s.cloud, Shape::Box);
  const auto mls = accuracy (*test::movingLeastSquares (s.cloud, 2), Shape::Box);
  RecordProperty ("rms_input", std::to_string (input.rms));
  RecordProperty ("rms_ours", std::to_string (ours.rms));
  RecordProperty ("rms_mls", std::to_string (mls.rms));
  std::printf ("RMS / diagonal: input %.4f%%, ours %.4f%% (edges %.4f%%), MLS %.4f%% (edges %.4f%%)\n",
               100 * input.rms, 100 * ours.rms, 100 * ours.edge_rms, 100 * mls.rms, 100 * mls.edge_rms);
  EXPECT_LE (ours.rms, 0.3 * input.rms);
  EXPECT_LE (ours.rms, mls.rms);
  EXPECT_LE (ours.edge_rms, mls.edge_rms);
  EXPECT_TRUE (shrink.hasConverged ());
}

TEST (BayesianShrink, SphereDoesNotShrink)
{
  const auto s = sample (Shape::Sphere, 0.005, 0.0);
  BayesianShrink<pcl::PointXYZ, pcl::PointNormal> shrink;
  const auto out = pipeline (s.cloud, shrink);
  double radius = 0.0;
  for (const auto &p : out)
    radius += p.getVector3fMap ().norm ();
  radius /= out.size ();
  EXPECT_LE (std::abs (radius - 1.0), 0.0005 * test::diagonal (Shape::Sphere));
  // The normals are the sphere's (unoriented).
  std::size_t good = 0;
  for (const auto &p : out)
    good += std::abs (p.getNormalVector3fMap ().dot (p.getVector3fMap ().normalized ())) > 0.99f;
  EXPECT_GT (good, out.size () * 95 / 100);
}

TEST (BayesianShrink, DetachedOutliersGo)
{
  const auto s = sample (Shape::Torus, 0.01, 0.20);
  BayesianShrink<pcl::PointXYZ> shrink;
  const auto out = pipeline (s.cloud, shrink);
  EXPECT_LE (accuracy (out, Shape::Torus).p99, 0.01);
  EXPECT_GT (out.size (), 0.9 * 0.8 * s.cloud->size ());
}

// Issue 11, must-show 2: the outliers beyond the noise band are gone after both filters (about a third of uniform
// outliers fall within 3 noise deviations of the surface: surface samples to any filter), and little of the
// surface with them. Measured, seed 21: torus 1 % noise, 20 % outliers: beyond 3 deviations 0.9766, beyond 5
// 0.9992, surface removed 0.46 % (with the shrink's k fixed at 48: 0.9808, 0.9997, 2.5 %; with the k from the
// noise, 128 here, outliers 3-4 deviations off are shrunk onto the surface with it); box 1 % noise, 10 %
// outliers: 0.9942, 0.9998, 1.75 %. Since the final filter keeps the shrunk sheet's own sparse points
// (KernelDensity::keep's on_sheet): torus 0.9760, 0.9992, 0.15 %; box 0.9941, 0.9998, 0.78 %.
TEST (BayesianShrink, BothFiltersTakeTheFarOutliers)
{
  struct Case
  {
    Shape shape;
    double outliers, beyond_3, beyond_5, surface_removed;
  };
  for (const Case &c : {Case {Shape::Torus, 0.20, 0.975, 0.998, 0.01}, Case {Shape::Box, 0.10, 0.99, 0.998, 0.01}})
  {
    const auto s = sample (c.shape, 0.01, c.outliers);
    BayesianShrink<pcl::PointXYZ> shrink;
    pcl::Indices survivors;
    test::filterAndShrink (s.cloud, shrink, &survivors);
    std::vector<char> kept (s.cloud->size (), 0);
    for (const auto i : survivors)
      kept[i] = 1;
    const double deviation = 0.01 * test::diagonal (c.shape);
    std::size_t far3 = 0, gone3 = 0, far5 = 0, gone5 = 0, surface = 0, surface_gone = 0;
    for (std::size_t i = 0; i < s.cloud->size (); ++i)
    {
      if (!s.is_outlier[i])
      {
        ++surface;
        surface_gone += !kept[i];
        continue;
      }
      const double d = test::distanceToSurface (c.shape, (*s.cloud)[i].getVector3fMap ().cast<double> ());
      if (d > 3.0 * deviation)
      {
        ++far3;
        gone3 += !kept[i];
      }
      if (d > 5.0 * deviation)
      {
        ++far5;
        gone5 += !kept[i];
      }
    }
    ASSERT_GT (far5, 1000u);
    EXPECT_GE (static_cast<double> (gone3) / far3, c.beyond_3) << test::shapeName (c.shape);
    EXPECT_GE (static_cast<double> (gone5) / far5, c.beyond_5) << test::shapeName (c.shape);
    EXPECT_LE (static_cast<double> (surface_gone) / surface, c.surface_removed) << test::shapeName (c.shape);
  }
}

// Issue 11, must-show 1 through both filters: a sphere sampled along a 20x ramp and a box scanned with a 20x
// density ratio (0.3 % noise, no outliers) keep their sparse parts. Measured, seed 21: removed 0.59 % and 0.81 %
// (0.64 % and 0.83 % before the band's straggler test was the angular gap, KernelDensity::kSurroundedGap; 1.38 %
// and 0.86 % before the final filter kept the shrunk sheet's own sparse points, 1.64 % and 0.89 % before
// the first filter's band of KernelDensity::kAmidSurroundings), true surface farther than 2 local spacings from the
// shrunk cloud 0.005 % and 0.150 % (worst 2.4 spacings both); with the paper's global xi alone 6.6 % and 15.8 %
// removed, 12 % and 76 % far (worst 11 and 178).
TEST (BayesianShrink, SparselySampledRegionsSurviveBothFilters)
{
  struct Case
  {
    Shape shape;
    test::Sampling sampling;
  };
  for (const Case &c : {Case {Shape::Sphere, test::Sampling::Ramp}, Case {Shape::Box, test::Sampling::Scan}})
  {
    test::SampleOptions o;
    o.shape = c.shape;
    o.noise = 0.003;
    o.num_points = 100000;
    o.seed = 21;
    o.sampling = c.sampling;
    o.sampling_ratio = 20.0;
    const auto s = test::sampleShape (o);
    BayesianShrink<pcl::PointXYZ> shrink;
    const auto out = pipeline (s.cloud, shrink);
    const std::string what = test::shapeName (c.shape);
    EXPECT_GE (out.size (), 0.99 * s.cloud->size ()) << what;
    auto xyz = std::make_shared<Cloud> ();
    pcl::copyPointCloud (out, *xyz);
    const test::Coverage coverage = test::surfaceCoverage (*test::syntheticTruth (c.shape), s, xyz, 20000, 3);
    EXPECT_LE (coverage.far_share, 0.01) << what;
    EXPECT_LE (coverage.worst, 4.0) << what;
  }
}

// The same where the sparse part's noise is about as wide as its spacing: its points' own 24 neighbours are not
// flat there, the plane of their neighbours' neighbours is (KernelDensity::kRingFlatRatio). Sphere scanned with a
// 20x density ratio, 1 % noise, 50,000 points, seed 21; measured: removed 2.0 %, true surface farther than 2 local
// spacings 0.005 % (worst 2.1 spacings); before that rule 10.6 % removed, 40 % far (worst 8.1).
TEST (BayesianShrink, SparseRegionAsNoisyAsItsSpacingSurvives)
{
  test::SampleOptions o;
  o.shape = Shape::Sphere;
  o.noise = 0.01;
  o.num_points = 50000;
  o.seed = 21;
  o.sampling = test::Sampling::Scan;
  o.sampling_ratio = 20.0;
  const auto s = test::sampleShape (o);
  BayesianShrink<pcl::PointXYZ> shrink;
  const auto out = pipeline (s.cloud, shrink);
  EXPECT_GE (out.size (), 0.96 * s.cloud->size ());
  auto xyz = std::make_shared<Cloud> ();
  pcl::copyPointCloud (out, *xyz);
  const test::Coverage coverage = test::surfaceCoverage (*test::syntheticTruth (Shape::Sphere), s, xyz, 20000, 3);
  EXPECT_LE (coverage.far_share, 0.01);
  EXPECT_LE (coverage.worst, 4.0);
}

TEST (BayesianShrink, ConvergesOnEveryShape)
{
  for (const Shape shape : {Shape::Sphere, Shape::Box, Shape::Cylinder, Shape::Torus})
  {
    const auto s = sample (shape, 0.005, 0.05, 50000);
    BayesianShrink<pcl::PointXYZ> shrink;
    pipeline (s.cloud, shrink);
    EXPECT_TRUE (shrink.hasConverged ()) << test::shapeName (shape);
    EXPECT_LT (shrink.getIterations (), shrink.getMaxIterations ()) << test::shapeName (shape);
    EXPECT_LT (shrink.getLastDisplacement (), 1e-2 * shrink.getSigma ()) << test::shapeName (shape);
  }
}

TEST (BayesianShrink, FullStepsGetCloser)
{
  // The update moves points toward the weighted tangent planes, never away: on a smooth surface the error
  // falls with each full step. Not asserted beyond them: measured on this 30,000-point sphere, the cooling
  // steps that follow let the error creep up by 2 % (0.0690 % after 4 steps, 0.0704 % after 6), the points
  // whose Cur is below the median taking less of the centroid's pull; on a cylinder the full steps after the
  // second trade a little of the edges for the faces.
  const auto s = sample (Shape::Sphere, 0.005, 0.0, 30000);
  double last = accuracy (*s.cloud, Shape::Sphere).rms;
  for (int iterations = 1; iterations <= 4; ++iterations)
  {
    BayesianShrink<pcl::PointXYZ> shrink;
    shrink.setMaxIterations (iterations);
    shrink.setFinalFilter (false);
    const double rms = accuracy (pipeline (s.cloud, shrink), Shape::Sphere).rms;
    EXPECT_LT (rms, last) << iterations << " iterations";
    last = rms;
  }

  // One point lifted off a clean plane goes back toward it, and not past it.
  auto plane = std::make_shared<Cloud> (*sample (Shape::Plane, 0.0, 0.0, 20000).cloud);
  std::size_t centre = 0;
  for (std::size_t i = 0; i < plane->size (); ++i)
    if ((*plane)[i].getVector3fMap ().norm () < (*plane)[centre].getVector3fMap ().norm ())
      centre = i;
  const float lift = 0.004f;
  (*plane)[centre].z = lift;
  BayesianShrink<pcl::PointXYZ> one;
  one.setMaxIterations (1);
  one.setFinalFilter (false);
  one.setInputCloud (plane);
  pcl::PointCloud<PointWeighted> out;
  one.process (out);
  ASSERT_EQ (out.size (), plane->size ());
  EXPECT_LT (out[centre].z, 0.9f * lift);
  EXPECT_GE (out[centre].z, -0.1f * lift);
}

TEST (BayesianShrink, DeterministicAcrossThreadCounts)
{
  const auto s = sample (Shape::Box, 0.005, 0.05, 20000);
  BayesianShrink<pcl::PointXYZ> one, two;
  one.setNumberOfThreads (1);
  two.setNumberOfThreads (2);
  const auto a = pipeline (s.cloud, one), b = pipeline (s.cloud, two);
  ASSERT_EQ (a.size (), b.size ());
  for (std::size_t i = 0; i < a.size (); ++i)
  {
    ASSERT_EQ (a[i].x, b[i].x);
    ASSERT_EQ (a[i].normal_z, b[i].normal_z);
  }
}

TEST (BayesianShrink, DegenerateInputs)
{
  BayesianShrink<pcl::PointXYZ> shrink;
  pcl::PointCloud<PointWeighted> out;

  shrink.setInputCloud (std::make_shared<Cloud> ());
  shrink.process (out);
  EXPECT_TRUE (out.empty ());

  for (int n = 1; n <= 3; ++n)
  {
    auto few = std::make_shared<Cloud> ();
    for (int i = 0; i < n; ++i)
      few->push_back (pcl::PointXYZ (float (i), float (i % 2), 0.f));
    shrink.setInputCloud (few);
    shrink.process (out);
    EXPECT_LE (out.size (), std::size_t (n));
    for (const auto &p : out)
      EXPECT_TRUE (std::isfinite (p.x));
  }

  // All duplicates: nothing moves, nothing breaks.
  auto same = std::make_shared<Cloud> ();
  same->resize (10000, pcl::PointXYZ (1.f, 2.f, 3.f));
  shrink.setInputCloud (same);
  shrink.process (out);
  EXPECT_EQ (out.size (), same->size ());
  for (const auto &p : out)
    EXPECT_EQ (p.x, 1.f);

  // Coplanar: stays on its plane.
  const auto plane = sample (Shape::Plane, 0.0, 0.0, 10000);
  shrink.setInputCloud (plane.cloud);
  shrink.process (out);
  ASSERT_GT (out.size (), 9900u);
  for (const auto &p : out)
    ASSERT_LT (std::abs (p.z), 1e-5f);

  // NaN points are dropped and listed as removed.
  auto with_nan = std::make_shared<Cloud> (*plane.cloud);
  (*with_nan)[5].y = std::numeric_limits<float>::quiet_NaN ();
  with_nan->is_dense = false;
  shrink.setInputCloud (with_nan);
  shrink.process (out);
  EXPECT_NE (std::find (shrink.getRemovedIndices ().begin (), shrink.getRemovedIndices ().end (), 5),
             shrink.getRemovedIndices ().end ());
  for (const auto &p : out)
    EXPECT_TRUE (std::isfinite (p.y));
}
