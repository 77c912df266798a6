// DensityOutlierFilter against synthetic shapes with a known surface (issue: what it must show, 1-4 and 6).
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_types.h>

#include <synthetic_shapes.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

using namespace bayesmesh;
using bayesmesh::test::Shape;

namespace {

struct Score
{
  double recall;           // share of the outliers beyond the noise band that were removed
  double surface_removed;  // share of the true surface samples that were removed
};

// Uniform outliers that happen to fall inside the noise band (3 noise deviations of the surface) are,
// to any filter, surface samples: they count neither as outliers nor as surface.
Score score (const test::SampledCloud &s, const test::SampleOptions &o, const pcl::Indices &kept)
{
  std::vector<char> is_kept (s.cloud->size (), 0);
  for (const auto i : kept)
    is_kept[i] = 1;
  const double band = 3.0 * o.noise * test::diagonal (o.shape, o.scale);
  std::size_t far_outliers = 0, far_removed = 0, surface = 0, surface_removed = 0;
  for (std::size_t i = 0; i < s.cloud->size (); ++i)
  {
    if (s.is_outlier[i])
    {
      const Eigen::Vector3d p = (*s.cloud)[i].getVector3fMap ().cast<double> ();
      if (test::distanceToSurface (o.shape, p, o.scale) <= band)
        continue;
      ++far_outliers;
      far_removed += !is_kept[i];
    }
    else
    {
      ++surface;
      surface_removed += !is_kept[i];
    }
  }
  return {far_outliers ? double (far_removed) / far_outliers : 1.0,
          surface ? double (surface_removed) / surface : 0.0};
}

pcl::Indices runFilter (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud, DensityOutlierFilter<pcl::PointXYZ> &f)
{
  f.setInputCloud (cloud);
  pcl::Indices kept;
  f.filter (kept);
  return kept;
}

test::SampleOptions options (Shape shape, double noise, double outliers)
{
  test::SampleOptions o;
  o.shape = shape;
  o.num_points = 100000;
  o.noise = noise;
  o.outlier_fraction = outliers;
  o.seed = 7;
  return o;
}

}  // namespace

TEST (DensityOutlierFilter, BoxWithTenPercentOutliers)
{
  const auto o = options (Shape::Box, 0.01, 0.10);
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f;
  const Score r = score (s, o, runFilter (s.cloud, f));
  EXPECT_GE (r.recall, 0.95);
  EXPECT_LE (r.surface_removed, 0.01);
}

TEST (DensityOutlierFilter, CleanBoxKeepsItsSurface)
{
  const auto o = options (Shape::Box, 0.005, 0.0);
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f;
  EXPECT_LE (score (s, o, runFilter (s.cloud, f)).surface_removed, 0.01);
}

TEST (DensityOutlierFilter, TorusWithTwentyPercentOutliers)
{
  const auto o = options (Shape::Torus, 0.01, 0.20);
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f;
  const Score r = score (s, o, runFilter (s.cloud, f));
  EXPECT_GE (r.recall, 0.95);
  EXPECT_LE (r.surface_removed, 0.02);
}

TEST (DensityOutlierFilter, ScaleInvariance)
{
  auto o = options (Shape::Box, 0.01, 0.10);
  const auto s1 = test::sampleShape (o);
  o.scale = 1000.0;
  const auto s1000 = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f1, f1000;
  const pcl::Indices k1 = runFilter (s1.cloud, f1), k1000 = runFilter (s1000.cloud, f1000);
  EXPECT_NEAR (f1000.getSigma () / f1.getSigma (), 1000.0, 10.0);
  // Float rounding of the scaled coordinates may flip a point that sits exactly on the threshold.
  std::vector<int> diff;
  std::set_symmetric_difference (k1.begin (), k1.end (), k1000.begin (), k1000.end (), std::back_inserter (diff));
  EXPECT_LE (diff.size (), 10u);
}

namespace {

// The cloud with every coordinate times 2^e: exact in float, so the unit frame (unit_frame.h) sees the same cloud.
pcl::PointCloud<pcl::PointXYZ>::Ptr timesPowerOfTwo (const pcl::PointCloud<pcl::PointXYZ> &cloud, int e)
{
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> (cloud);
  for (auto &p : *out)
    p.getVector3fMap () = p.getVector3fMap ().unaryExpr ([e] (float v) { return std::ldexp (v, e); });
  return out;
}

}  // namespace

// Issue 13, rows 1 and 3: at 1e30 the squared distances overflow float and the entropy scan ran for ever; near
// FLT_MAX (2^127) the kd-tree recursed without end; at 1e-30 they underflow. In the unit frame the decision is
// the same at every scale, bit for bit, and sigma scales exactly.
TEST (DensityOutlierFilter, ExtremeScalesGiveTheSameDecision)
{
  const auto s = test::sampleNoisy (Shape::Sphere, 20000, 4);
  DensityOutlierFilter<pcl::PointXYZ> tiny, huge, limit, unit;
  const pcl::Indices k_tiny = runFilter (timesPowerOfTwo (*s.cloud, -100), tiny);
  const pcl::Indices k_huge = runFilter (timesPowerOfTwo (*s.cloud, 100), huge);
  const pcl::Indices k_limit = runFilter (timesPowerOfTwo (*s.cloud, 126), limit);
  const pcl::Indices k_unit = runFilter (s.cloud, unit);
  ASSERT_GT (tiny.getSigma (), 0.0);
  EXPECT_EQ (k_huge, k_tiny);
  EXPECT_EQ (k_limit, k_tiny);
  EXPECT_EQ (huge.getSigma (), std::ldexp (tiny.getSigma (), 200));
  EXPECT_EQ (limit.getSigma (), std::ldexp (tiny.getSigma (), 226));
  EXPECT_EQ (huge.getDensities (), tiny.getDensities ());
  // And the same as at unit scale, up to float rounding (the unit cloud is used as it is).
  EXPECT_NEAR (std::ldexp (tiny.getSigma (), 100) / unit.getSigma (), 1.0, 0.01);
  EXPECT_NEAR (double (k_tiny.size ()) / k_unit.size (), 1.0, 0.005);
}

// The scan itself is bounded: on points whose squared distances overflow float (the filter never gives it such
// points) it returns at once instead of looping for ever.
TEST (DensityOutlierFilter, EntropyScanEndsOnOverflowingDistances)
{
  const auto s = test::sampleNoisy (Shape::Sphere, 2000, 4);
  std::vector<Eigen::Vector3f> points;
  for (const auto &p : *s.cloud)
    points.push_back (1e30f * p.getVector3fMap ());
  const KernelDensity density (points, kDefaultSupportSize, 1);
  std::vector<EntropySample> curve;
  EXPECT_EQ (density.minimiseEntropy (&curve), 0.0);
  EXPECT_TRUE (curve.empty ());
}

TEST (DensityOutlierFilter, EntropyCurveShape)
{
  const auto o = options (Shape::Sphere, 0.005, 0.05);
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f;
  runFilter (s.cloud, f);
  const auto &curve = f.getEntropyCurve ();
  ASSERT_GT (curve.size (), 10u);
  // (2): every density tends to 1/n for a tiny window, so En tends to log n.
  EXPECT_NEAR (curve.front ().entropy, std::log (double (s.cloud->size ())), 1e-3);
  const auto min_it = std::min_element (curve.begin (), curve.end (),
      [] (const EntropySample &a, const EntropySample &b) { return a.entropy < b.entropy; });
  EXPECT_DOUBLE_EQ (min_it->sigma, f.getEntropyOptimalSigma ());
  EXPECT_LT (min_it->entropy, curve.front ().entropy - 0.01);
  EXPECT_LT (min_it->entropy, curve.back ().entropy);
  EXPECT_GT (min_it - curve.begin (), 0);  // a real interior minimum, not the end of the range
  EXPECT_LT (curve.end () - min_it, static_cast<long> (curve.size ()));
  EXPECT_DOUBLE_EQ (f.getSigma (), f.getWidthFactor () * f.getEntropyOptimalSigma ());
}

TEST (DensityOutlierFilter, NegativeRemovedIndicesAndOrganized)
{
  const auto o = options (Shape::Cylinder, 0.005, 0.05);
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f (true);
  const pcl::Indices kept = runFilter (s.cloud, f);
  const pcl::Indices removed = *f.getRemovedIndices ();
  EXPECT_EQ (kept.size () + removed.size (), s.cloud->size ());
  EXPECT_GT (removed.size (), 0u);

  DensityOutlierFilter<pcl::PointXYZ> neg;
  neg.setNegative (true);
  pcl::Indices neg_kept = runFilter (s.cloud, neg);
  pcl::Indices sorted_removed = removed;
  std::sort (sorted_removed.begin (), sorted_removed.end ());
  std::sort (neg_kept.begin (), neg_kept.end ());
  EXPECT_EQ (neg_kept, sorted_removed);

  DensityOutlierFilter<pcl::PointXYZ> org (true);
  org.setKeepOrganized (true);
  org.setInputCloud (s.cloud);
  pcl::PointCloud<pcl::PointXYZ> out;
  org.filter (out);
  ASSERT_EQ (out.size (), s.cloud->size ());
  std::size_t nan_points = 0;
  for (const auto &p : out)
    nan_points += !std::isfinite (p.x);
  EXPECT_EQ (nan_points, removed.size ());
}

TEST (DensityOutlierFilter, HonoursIndicesNaNAndWorksInPlace)
{
  auto o = options (Shape::Sphere, 0.005, 0.05);
  o.num_points = 20000;
  auto s = test::sampleShape (o);
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> (*s.cloud);
  for (std::size_t i = 0; i < cloud->size (); i += 10)
    (*cloud)[i].x = std::numeric_limits<float>::quiet_NaN ();
  cloud->is_dense = false;
  auto half = std::make_shared<pcl::Indices> ();
  for (std::size_t i = 0; i < cloud->size (); i += 2)
    half->push_back (static_cast<int> (i));

  DensityOutlierFilter<pcl::PointXYZ> f;
  f.setInputCloud (cloud);
  f.setIndices (half);
  pcl::Indices kept;
  f.filter (kept);
  EXPECT_EQ (f.getNumberOfNonFinite (), cloud->size () / 10);
  for (const auto i : kept)
  {
    EXPECT_EQ (i % 2, 0);
    EXPECT_TRUE (std::isfinite ((*cloud)[i].x));
  }
  // Every NaN point is even, so in the half; of the rest only the 5 % outliers may go.
  EXPECT_GT (kept.size (), (half->size () - f.getNumberOfNonFinite ()) * 9 / 10);

  // In place: the output cloud is the input cloud.
  DensityOutlierFilter<pcl::PointXYZ> g;
  g.setInputCloud (cloud);
  const std::size_t finite = cloud->size () - cloud->size () / 10;
  g.filter (*cloud);
  EXPECT_LE (cloud->size (), finite);
  EXPECT_GT (cloud->size (), finite * 9 / 10);
  for (const auto &p : *cloud)
    EXPECT_TRUE (std::isfinite (p.x));
}

TEST (DensityOutlierFilter, OtherPointTypesKeepTheirFields)
{
  auto o = options (Shape::Torus, 0.005, 0.05);
  o.num_points = 20000;
  const auto s = test::sampleShape (o);
  auto rgb = std::make_shared<pcl::PointCloud<pcl::PointXYZRGB>> ();
  for (std::size_t i = 0; i < s.cloud->size (); ++i)
  {
    pcl::PointXYZRGB p;
    p.getVector3fMap () = (*s.cloud)[i].getVector3fMap ();
    p.r = static_cast<std::uint8_t> (i % 251);
    p.g = s.is_outlier[i] ? 255 : 0;
    rgb->push_back (p);
  }
  DensityOutlierFilter<pcl::PointXYZRGB> f;
  f.setInputCloud (rgb);
  pcl::PointCloud<pcl::PointXYZRGB> out;
  f.filter (out);
  DensityOutlierFilter<pcl::PointXYZ> plain;
  EXPECT_EQ (out.size (), runFilter (s.cloud, plain).size ());
  std::size_t outliers_left = 0;
  for (const auto &p : out)
    outliers_left += p.g == 255;
  EXPECT_LT (outliers_left, 0.5 * o.outlier_fraction * o.num_points);
}

TEST (DensityOutlierFilter, DeterministicAcrossThreadCounts)
{
  auto o = options (Shape::Box, 0.01, 0.10);
  o.num_points = 30000;
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> one, two;
  one.setNumberOfThreads (1);
  two.setNumberOfThreads (2);
  EXPECT_EQ (runFilter (s.cloud, one), runFilter (s.cloud, two));
  EXPECT_EQ (one.getSigma (), two.getSigma ());
  EXPECT_EQ (one.getDensities (), two.getDensities ());
}

TEST (DensityOutlierFilter, DegenerateInputs)
{
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  DensityOutlierFilter<pcl::PointXYZ> f (true);

  auto empty = std::make_shared<Cloud> ();
  EXPECT_TRUE (runFilter (empty, f).empty ());

  auto all_nan = std::make_shared<Cloud> ();
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  all_nan->resize (100, pcl::PointXYZ (nan, nan, nan));
  all_nan->is_dense = false;
  EXPECT_TRUE (runFilter (all_nan, f).empty ());
  EXPECT_EQ (f.getNumberOfNonFinite (), 100u);
  EXPECT_EQ (f.getRemovedIndices ()->size (), 100u);

  // 1, 2 and 3 points: nothing to call sparse, everything is kept.
  for (int n = 1; n <= 3; ++n)
  {
    auto few = std::make_shared<Cloud> ();
    for (int i = 0; i < n; ++i)
      few->push_back (pcl::PointXYZ (float (i), float (i * i), 0.5f));
    EXPECT_EQ (runFilter (few, f).size (), std::size_t (n)) << n << " points";
  }

  // 200,000 identical points (PCL's statistical filter took 24 minutes, PCL #1146).
  auto same = std::make_shared<Cloud> ();
  same->resize (200000, pcl::PointXYZ (1.f, 2.f, 3.f));
  EXPECT_EQ (runFilter (same, f).size (), same->size ());
  EXPECT_EQ (f.getSigma (), 0.0);

  // A flat plane and a line: no outliers, and (nearly) nothing removed.
  auto o = options (Shape::Plane, 0.0, 0.0);
  o.num_points = 20000;
  const auto plane = test::sampleShape (o);
  EXPECT_GT (runFilter (plane.cloud, f).size (), plane.cloud->size () * 99 / 100);
  EXPECT_GT (f.getSigma (), 0.0);

  auto line = std::make_shared<Cloud> ();
  for (int i = 0; i < 5000; ++i)
    line->push_back (pcl::PointXYZ (0.001f * i, 0.f, 0.f));
  EXPECT_GT (runFilter (line, f).size (), 4900u);

  // Half the cloud duplicated: duplicates weigh as the points they are.
  auto doubled = std::make_shared<Cloud> (*plane.cloud);
  for (std::size_t i = 0; i < plane.cloud->size (); i += 2)
    doubled->push_back ((*plane.cloud)[i]);
  EXPECT_GT (runFilter (doubled, f).size (), doubled->size () * 98 / 100);
}

// Issue 11, must-show 1: a sphere and a box sampled 20x more densely at one end than at the other (a linear ramp)
// or facing a scanner (sparse at grazing angles and behind), no outliers. The paper's global xi removed about half
// of the sparsest fifth; the local rule keeps it, and decides a clean, uniformly sampled surface by xi alone.
TEST (DensityOutlierFilter, SparselyScannedRegionsSurvive)
{
  for (const Shape shape : {Shape::Sphere, Shape::Box})
    for (const test::Sampling sampling : {test::Sampling::Ramp, test::Sampling::Scan})
    {
      auto o = options (shape, 0.003, 0.0);
      o.sampling = sampling;
      o.sampling_ratio = 20.0;
      const auto s = test::sampleShape (o);
      DensityOutlierFilter<pcl::PointXYZ> f;
      const pcl::Indices kept = runFilter (s.cloud, f);
      std::vector<char> is_kept (s.cloud->size (), 0);
      for (const auto i : kept)
        is_kept[i] = 1;
      // The sparsest fifth of the surface points, by the density they were sampled with.
      std::vector<double> density;
      for (std::size_t i = 0; i < s.cloud->size (); ++i)
      {
        const Eigen::Vector3d p = s.true_point[i].cast<double> ();
        density.push_back (s.surface_density (p, test::closestSurfaceNormal (shape, p)));
      }
      std::vector<double> sorted (density);
      std::nth_element (sorted.begin (), sorted.begin () + sorted.size () / 5, sorted.end ());
      const double fifth = sorted[sorted.size () / 5];
      std::size_t sparse = 0, sparse_removed = 0;
      for (std::size_t i = 0; i < s.cloud->size (); ++i)
        if (density[i] <= fifth)
        {
          ++sparse;
          sparse_removed += !is_kept[i];
        }
      const std::string what =
          std::string (test::shapeName (shape)) + (sampling == test::Sampling::Ramp ? " ramp" : " scan");
      // On the ramps the noise tails where the density crosses xi stay (KernelDensity::kAmidSurroundings).
      // Measured, seed 7: sphere ramp 0.57 % (0.78 % before that band), box ramp 0.23 % (0.45 %), sphere scan 0.58 %,
      // box scan 0.52 %.
      EXPECT_LE (score (s, o, kept).surface_removed, sampling == test::Sampling::Ramp ? 0.0065 : 0.01) << what;
      // Measured, seed 7: 0.5-2.3 % of the sparsest fifth (1.9-3.0 % before the band of kAmidSurroundings; where
      // its density is near xi, at its dense edge: the sparse points among denser ones go as in the paper); with xi
      // alone about half of it.
      EXPECT_LE (static_cast<double> (sparse_removed) / sparse, 0.05)
          << what << ": " << sparse_removed << " of " << sparse;
      EXPECT_GT (f.getNumberOfSparseSurfacePoints (), 0u) << what;
    }

  const auto o = options (Shape::Box, 0.005, 0.0);
  DensityOutlierFilter<pcl::PointXYZ> f;
  const pcl::Indices kept = runFilter (test::sampleShape (o).cloud, f);
  EXPECT_EQ (f.getNumberOfSparseSurfacePoints (), 0u) << "a uniformly sampled surface is decided by xi alone";
  std::size_t dense = 0;
  for (const auto i : kept)
    dense += f.getDensities ()[i] > f.getThreshold ();
  EXPECT_EQ (dense, kept.size ());
}

// Outliers beside a sparsely scanned region are no denser than its points: they go because they are off the plane
// of their neighbours. Box scanned with a 20x density ratio, 0.5 % noise, 5 % outliers; measured, seed 7: recall
// beyond 3 noise deviations 0.986 (beyond 5: 0.9995), 1.37 % of the surface removed (xi alone: 14.5 %, seed 1).
// The sparse faces' noise is half their spacing, at the limit of KernelDensity::kFlatRatio: before the wider
// plane of KernelDensity::kRingFlatRatio, 3.2 % of the surface went (recall 0.994).
TEST (DensityOutlierFilter, OutliersBesideSparseRegionsGo)
{
  auto o = options (Shape::Box, 0.005, 0.05);
  o.sampling = test::Sampling::Scan;
  o.sampling_ratio = 20.0;
  const auto s = test::sampleShape (o);
  DensityOutlierFilter<pcl::PointXYZ> f;
  const Score r = score (s, o, runFilter (s.cloud, f));
  EXPECT_GE (r.recall, 0.98);
  EXPECT_LE (r.surface_removed, 0.02);
}

// Clusters of outliers as dense as the surface (xi keeps them: dust, a passer-by's smear) fill a volume and lie
// apart from the rest: they go, while a small closed object apart from the rest, as round but a hollow surface,
// stays. Sphere (0.5 % noise, 5 % outliers), 30 Gaussian clusters of 150 points 0.2-0.5 radii off it, and a sphere
// of radius 0.08 sampled as densely and as noisy as the big one, 0.4 off it. Before the clump rule every cluster
// was kept (and such clusters left the mesh with 32 boundary edges).
TEST (DensityOutlierFilter, DenseClustersOfOutliersGoSmallObjectsStay)
{
  const auto o = options (Shape::Sphere, 0.005, 0.05);
  const auto s = test::sampleShape (o);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud (new pcl::PointCloud<pcl::PointXYZ> (*s.cloud));
  const std::size_t surface_end = cloud->size ();
  auto addAt = [&] (const test::SampledCloud &part, const Eigen::Vector3f &at) {
    for (const auto &p : *part.cloud)
      cloud->push_back (pcl::PointXYZ (p.x + at.x (), p.y + at.y (), p.z + at.z ()));
  };
  constexpr int kClusters = 30;
  for (int c = 0; c < kClusters; ++c)
  {
    // A ball of radius 0.02 with noise well over its radius: a Gaussian cluster (deviation about 0.02).
    test::SampleOptions blob = options (Shape::Sphere, 0.3, 0.0);
    blob.num_points = 150;
    blob.scale = 0.02;
    blob.seed = 100 + c;
    // Spread over the sphere (a Fibonacci spiral), 1.2-1.5 from its centre. Nearer, where a cluster's points
    // reach into the surface's noise band, it is no group of its own and stays (measured: at 1.15 with a deviation
    // of 0.03, 85 % of each).
    const double z = 1.0 - (2.0 * c + 1.0) / kClusters, phi = 2.39996323 * c;
    const double r = std::sqrt (1.0 - z * z), distance = 1.2 + 0.3 * (c % 7) / 6.0;
    addAt (test::sampleShape (blob), distance * Eigen::Vector3d (r * std::cos (phi), r * std::sin (phi), z).cast<float> ());
  }
  const std::size_t clusters_end = cloud->size ();
  // The big sphere's noise (0.0625 of the small one's diagonal), over half its spacing: its points'
  // neighbourhoods are no flatter than a cluster's, but it is hollow.
  test::SampleOptions object = options (Shape::Sphere, 0.0625, 0.0);
  object.num_points = 640;  // the big sphere's spacing: 95,000 points on an area 156 times larger
  object.scale = 0.08;
  addAt (test::sampleShape (object), Eigen::Vector3f (0.0f, 0.0f, -1.48f));

  DensityOutlierFilter<pcl::PointXYZ> f;
  const pcl::Indices kept = runFilter (cloud, f);
  std::vector<char> is_kept (cloud->size (), 0);
  for (const auto i : kept)
    is_kept[i] = 1;
  std::size_t surface = 0, surface_kept = 0, cluster_kept = 0, object_kept = 0;
  for (std::size_t i = 0; i < cloud->size (); ++i)
  {
    if (i < surface_end)
    {
      surface += !s.is_outlier[i];
      surface_kept += !s.is_outlier[i] && is_kept[i];
    }
    else if (i < clusters_end)
      cluster_kept += is_kept[i];
    else
      object_kept += is_kept[i];
  }
  EXPECT_LE (cluster_kept, (clusters_end - surface_end) / 100) << "of " << clusters_end - surface_end;
  EXPECT_GE (object_kept, (cloud->size () - clusters_end) * 95 / 100) << "of " << cloud->size () - clusters_end;
  EXPECT_GE (surface_kept, surface * 99 / 100) << "of " << surface;
}
