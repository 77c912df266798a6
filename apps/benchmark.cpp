// bayesmesh_benchmark: wall time and peak memory of the stages, on point files (a Stanford .conf merges its
// scans) or on a synthetic shape; every stage also as a multiple of one k-nearest-neighbour pass over the same
// points, measured first in the same run (this machine's speed varies by a quarter from run to run).
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/point_io.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include "synthetic_input.h"

#include <matrix_shapes.h>
#include <pcl_peers.h>

#include <bayesmesh/neighbours.h>
#include <pcl/common/io.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

using namespace bayesmesh;

namespace {

// The hardware reference: one k = 20 nearest-neighbour pass (FLANN kd-tree build and every query, on the
// benchmark's threads) over the distinct points in Morton order, as the stages' own passes run; the ordering
// itself is not timed.
double nearestNeighbourPassSeconds (const pcl::PointCloud<pcl::PointXYZ> &cloud, int threads)
{
  std::vector<Eigen::Vector3f> points;
  points.reserve (cloud.size ());
  for (const auto &p : cloud)
    points.emplace_back (p.x, p.y, p.z);
  const UniquePoints unique = mergeDuplicates (std::move (points));
  app::Stopwatch watch;
  forEachNearestNeighbourBlock (unique.xyz.data (), unique.size (), 20, threads,
                                [] (std::size_t, std::size_t, const std::uint32_t *, const int *) {});
  return watch.seconds ();
}

// -accuracy on a synthetic shape: what the filters removed and how close the shrunk cloud is to the true
// surface, against the sample's ground truth.
struct Accuracy
{
  const test::SampledCloud &sample;
  const test::GroundTruth &truth;
  double noise;  // Gaussian noise deviation, in the shape's units

  // Outliers farther than 3 and 5 noise deviations from the surface (the band below 3 cannot be told apart).
  void printRemoved (const char *stage, const std::vector<std::uint8_t> &removed) const
  {
    std::size_t surface = 0, surface_removed = 0, far3 = 0, far3_removed = 0, far5 = 0, far5_removed = 0;
    for (std::size_t i = 0; i < removed.size (); ++i)
    {
      if (!sample.is_outlier[i])
      {
        ++surface;
        surface_removed += removed[i];
        continue;
      }
      const double d = truth.distance (sample.cloud->points[i].getVector3fMap ().cast<double> ());
      if (d > 3.0 * noise)
      {
        ++far3;
        far3_removed += removed[i];
      }
      if (d > 5.0 * noise)
      {
        ++far5;
        far5_removed += removed[i];
      }
    }
    auto share = [] (std::size_t part, std::size_t whole) { return whole ? static_cast<double> (part) / whole : 0.0; };
    std::printf ("  accuracy after %s: surface points removed %zu of %zu (%.3f %%); outlier recall beyond 3 noise "
                 "deviations %.4f (%zu), beyond 5 %.4f (%zu)\n", stage, surface_removed, surface,
                 100.0 * share (surface_removed, surface), share (far3_removed, far3), far3, share (far5_removed, far5),
                 far5);
    printRemovedByDensity (removed);
  }

  // On an unevenly sampled surface, the surface points removed per fifth of them by the density they were sampled
  // with, sparsest first (where a filter mistakes a sparse region for outliers).
  void printRemovedByDensity (const std::vector<std::uint8_t> &removed) const
  {
    std::vector<std::pair<double, std::uint8_t>> by_density;
    for (std::size_t i = 0; i < removed.size (); ++i)
      if (!sample.is_outlier[i])
      {
        const Eigen::Vector3d p = sample.true_point[i].cast<double> ();
        by_density.emplace_back (sample.surface_density (p, truth.normal (p)), removed[i]);
      }
    if (by_density.size () < 5)
      return;
    std::sort (by_density.begin (), by_density.end ());
    if (by_density.front ().first >= 0.99 * by_density.back ().first)
      return;  // uniform sampling
    std::printf ("    removed per fifth by sampling density, sparsest first:");
    for (int f = 0; f < 5; ++f)
    {
      const std::size_t begin = by_density.size () * f / 5, end = by_density.size () * (f + 1) / 5;
      std::size_t gone = 0;
      for (std::size_t i = begin; i < end; ++i)
        gone += by_density[i].second;
      std::printf (" %.3f %%", 100.0 * static_cast<double> (gone) / static_cast<double> (end - begin));
    }
    std::printf ("\n");
  }

  // Where the kept outliers farther than 3 noise deviations ended: the shrink pulls those near the surface onto it
  // (then they are surface points of the output), the rest stay where they were. \a shrunk holds the points of
  // \a first_kept that \a removed (per input point, both filters) does not, in order.
  template <typename CloudT>
  void printKeptOutliers (const std::vector<int> &first_kept, const std::vector<std::uint8_t> &removed,
                          const CloudT &shrunk) const
  {
    std::size_t kept = 0, still_off = 0, out = 0;
    for (const int i : first_kept)
    {
      if (removed[i])
        continue;
      const std::size_t o = out++;
      const Eigen::Vector3d input = sample.cloud->points[i].getVector3fMap ().cast<double> ();
      if (!sample.is_outlier[i] || truth.distance (input) <= 3.0 * noise)
        continue;
      ++kept;
      if (o < shrunk.size () && truth.distance (shrunk[o].getVector3fMap ().template cast<double> ()) > 3.0 * noise)
        ++still_off;
    }
    std::printf ("  outliers farther than 3 noise deviations kept: %zu, of which still that far after the shrink: "
                 "%zu\n", kept, still_off);
  }

  // A cloud's distance to the truth, fractions of the diagonal: RMS, 99th percentile, and the RMS of the points
  // within 1 % of the diagonal of a sharp edge (0 without sharp edges).
  struct Distances
  {
    double rms = 0.0, p99 = 0.0, edge_rms = 0.0;
  };
  template <typename CloudT>
  Distances distances (const CloudT &cloud) const
  {
    const double diag = truth.diagonal ();
    std::vector<double> d (cloud.size ());
    double sum2 = 0.0, edge_sum2 = 0.0;
    std::size_t edge_count = 0;
    for (std::size_t i = 0; i < cloud.size (); ++i)
    {
      const Eigen::Vector3d p = cloud[i].getVector3fMap ().template cast<double> ();
      d[i] = truth.distance (p);
      sum2 += d[i] * d[i];
      if (truth.distanceToSharpEdge (p) < 0.01 * diag)
      {
        edge_sum2 += d[i] * d[i];
        ++edge_count;
      }
    }
    Distances r;
    if (d.empty ())
      return r;
    std::sort (d.begin (), d.end ());
    r.rms = std::sqrt (sum2 / d.size ()) / diag;
    r.p99 = d[static_cast<std::size_t> (0.99 * (d.size () - 1))] / diag;
    r.edge_rms = edge_count ? std::sqrt (edge_sum2 / edge_count) / diag : 0.0;
    return r;
  }

  // The shrunk cloud's distance to the truth, and the share of the true surface farther than 2 local spacings
  // (1 / sqrt of the sampling density there) from it.
  void printShrunk (const pcl::PointCloud<PointWeighted> &shrunk) const
  {
    const Distances d = distances (shrunk);
    pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
    pcl::copyPointCloud (shrunk, *xyz);
    const test::Coverage coverage = test::surfaceCoverage (truth, sample, xyz, 50000, 7);
    std::printf ("  accuracy of the shrunk cloud: RMS to the truth %.4f %% of the diagonal (within 1 %% of a sharp edge "
                 "%.4f %%), p99 %.4f %%; true surface farther than 2 local spacings %.3f %% (worst %.2f spacings)\n",
                 100.0 * d.rms, 100.0 * d.edge_rms, 100.0 * d.p99, 100.0 * coverage.far_share, coverage.worst);
  }
};

}  // namespace

int main (int argc, char **argv)
{
  std::vector<app::Option> options = {
      {"-stages", "filter|shrink|mesh", "filter only; filter + shrink (weights inside) + final filter; all of "
                                        "that + the mesher", "shrink"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
      {"-accuracy", "0|1", "synthetic input: also what the filters removed (surface points, outliers beyond 3 and 5 "
                           "noise deviations) and the shrunk cloud's distance to the true surface (not timed; the "
                           "sample is kept, so the memory figures are not the plain run's)", "0"},
      {"-mls", "0|1", "with -accuracy: also PCL's MovingLeastSquares (order 2, radius 6 x the mean spacing) on the "
                      "density filter's output, the shrink's input, and its distance to the truth", "0"},
      {"-k", "K", "the shrink's neighbours, 0 = from the measured noise", "0"},
      {"-tolerance", "T", "the mesher's error tolerance, times the bounding-box diagonal", "0.002"},
      {"-fandisk", "PATH", "the fandisk mesh, for -shape fandisk", "test/data/fandisk.off"},
  };
  for (auto o : app::syntheticOptions ("1000000", "0.01", "0.1"))
  {
    if (o.name == "-shape")
      o.help = "synthetic input when no file is given: sphere|box|cylinder|torus|plane, or a shape of "
                      "bayesmesh_matrix: octahedron|fandisk|plate|uneven";
    options.push_back (o);
  }
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help ())
    {
      app::printUsage ("bayesmesh_benchmark", "[IN...] [options]",
                       "Times the stages with their default (automatic) parameters on the merged input files, "
                       "or on a synthetic shape, and prints wall time (also as multiples of one k = 20 "
                       "nearest-neighbour pass over the same points, measured first) and peak memory.",
                       options);
      return 0;
    }
    const std::string stages = args.text ("-stages", "shrink");
    if (stages != "filter" && stages != "shrink" && stages != "mesh")
      throw std::runtime_error ("-stages takes filter, shrink or mesh");
    const int threads = args.integer ("-threads", 0);
    const double tolerance = args.number ("-tolerance", 0.002);
    if (!(tolerance > 0.0))
      throw std::runtime_error ("-tolerance must be positive");

    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
    std::string source;
    const bool accuracy = args.integer ("-accuracy", 0) != 0;
    test::SampledCloud sample;
    test::MatrixShape shape;
    std::unique_ptr<Accuracy> check;
    if (args.positional ().empty ())
    {
      const std::string name = args.text ("-shape", "box");
      shape = test::matrixShape (name, args.text ("-fandisk", "test/data/fandisk.off"));
      const test::SampleOptions o = app::syntheticInput (args, 1e6, 0.01, 0.1, false);
      sample = shape.sample (o);
      cloud = sample.cloud;
      source = "synthetic " + name;
      if (accuracy)
        check.reset (new Accuracy {sample, *shape.truth, o.noise * shape.truth->diagonal ()});
      else
        sample = test::SampledCloud ();
    }
    else if (accuracy)
      throw std::runtime_error ("-accuracy needs a synthetic input (no input file)");
    else
    {
      UnitFrame frame;  // timings and memory only: the unit frame the apps work in
      cloud = loadPoints (args.positional (), frame);
      for (const auto &path : args.positional ())
        source += (source.empty () ? "" : " + ") + path;
    }
    const double n = static_cast<double> (cloud->size ());
    std::printf ("input            %s, %zu points\n", source.c_str (), cloud->size ());
    const double knn = nearestNeighbourPassSeconds (*cloud, threads);
    releaseFreedMemory ();
    app::resetPeakMemory ();  // the stages' peaks, not the reference's
    std::printf ("reference        one k = 20 nearest-neighbour pass %.3f s (the 'kNN' unit below)\n", knn);
    const double before = app::currentMemoryBytes ();
    auto memory = [&] {
      const double peak = app::peakMemoryBytes ();
      std::printf ("  peak memory so far %s (%.0f bytes/point); above the loaded cloud %s (%.0f bytes/point)\n",
                   app::formatBytes (peak).c_str (), peak / n, app::formatBytes (peak - before).c_str (),
                   (peak - before) / n);
    };

    app::Stopwatch total;
    pcl::Indices first_kept;
    app::FilteredCloud filtered = app::filterOutliers (cloud, threads, check ? &first_kept : nullptr);
    cloud.reset ();  // as in bayesmesh_shrink: the stages after the filter work on its output only
    releaseFreedMemory ();
    std::printf ("density filter   %.3f s (%.2f kNN): sigma %.6g, removed %zu (kept %zu sparse points on a coherent "
                 "surface)\n", filtered.seconds, filtered.seconds / knn, filtered.sigma, filtered.removed,
                 filtered.sparse_surface);
    memory ();
    std::vector<std::uint8_t> removed;
    if (check)
    {
      removed.assign (sample.cloud->size (), 1);
      for (const auto i : first_kept)
        removed[i] = 0;
      check->printRemoved ("the density filter", removed);
      if (args.integer ("-mls", 0) != 0)
      {
        app::Stopwatch watch;
        const auto smoothed = test::movingLeastSquares (filtered.cloud, threads);
        const double seconds = watch.seconds ();
        const Accuracy::Distances d = check->distances (*smoothed);
        std::printf ("  PCL MLS on the filtered cloud %.3f s (%.2f kNN): RMS to the truth %.4f %% of the diagonal "
                     "(within 1 %% of a sharp edge %.4f %%), p99 %.4f %%\n", seconds, seconds / knn, 100.0 * d.rms,
                     100.0 * d.edge_rms, 100.0 * d.p99);
      }
    }
    if (stages != "filter")
    {
      app::Stopwatch watch;
      BayesianShrink<pcl::PointXYZ> shrink;
      shrink.setNumberOfThreads (threads);
      shrink.setNeighbours (args.integer ("-k", 0));
      shrink.setDensities (std::move (filtered.densities), filtered.sigma);
      shrink.setInputCloud (filtered.cloud);
      auto shrunk = std::make_shared<pcl::PointCloud<PointWeighted>> ();
      pcl::PointCloud<PointWeighted> &result = *shrunk;
      shrink.process (result);
      const double shrink_seconds = watch.seconds ();
      std::printf ("shrink           %.3f s (%.2f kNN): k %d (rows %d; (noise / spacing)^2 %.3g), %d iterations (%s), "
                   "final filter removed %zu, %zu points left\n", shrink_seconds, shrink_seconds / knn,
                   shrink.getNeighboursUsed (), shrink.getRowNeighbours (), shrink.getNoiseOverSpacingSquared (),
                   shrink.getIterations (),
                   shrink.hasConverged () ? "converged" : "NOT converged", shrink.getRemovedIndices ().size (),
                   result.size ());
      if (check)
      {
        for (const auto j : shrink.getRemovedIndices ())
          removed[first_kept[j]] = 1;
        check->printRemoved ("both filters", removed);
        check->printKeptOutliers (first_kept, removed, result);
        check->printShrunk (result);
      }
      const auto &t = shrink.getTimings ();
      std::printf ("  of which: neighbour graph %.3f s, PCA frames and weights %.3f s, updates %.3f s, final filter "
                   "%.3f s\n", t.graph, t.frames, t.updates, t.final_filter);
      memory ();
      if (stages == "mesh")
      {
        // The mesher's own peak, above what the process held when it started (the clouds before it).
        const double held = app::currentMemoryBytes ();
        app::resetPeakMemory ();
        app::Stopwatch mesh_watch;
        SphereCoverMesher<PointWeighted> mesher;
        mesher.setNumberOfThreads (threads);
        mesher.setErrorTolerance (tolerance);
        mesher.setNoiseDeviation (shrink.getNoiseDeviation ());
        mesher.setInputCloud (shrunk);
        pcl::PointCloud<PointWeighted> vertices;
        std::vector<pcl::Vertices> polygons;
        mesher.reconstruct (vertices, polygons);
        const double mesh_seconds = mesh_watch.seconds ();
        std::printf ("mesh             %.3f s (%.2f kNN): %zu spheres, %zu vertices, %zu triangles, %zu holes "
                     "filled, %zu left\n", mesh_seconds, mesh_seconds / knn, mesher.getNumberOfSpheres (),
                     vertices.size (), polygons.size (), mesher.getHolesFilled (), mesher.getHolesLeft ());
        const auto &mt = mesher.getTimings ();
        const auto &c = mt.connect;
        std::printf ("  of which: cover's search structures %.3f s, spheres %.3f s, connectivity setup %.3f s; over %d "
                     "rounds: nearest vertices and normals %.3f s, labels %.3f s, manifold %.3f s, distances %.3f "
                     "s, refinement %.3f s; open borders, creases, output %.3f s\n",
                     mt.cover_setup, mt.spheres, c.setup, c.rounds, c.orient, c.label, c.manifold, c.measure,
                     c.refine, c.finish);
        std::printf ("  peak during the mesher %s, %s above what the process held before it\n",
                     app::formatBytes (app::peakMemoryBytes ()).c_str (),
                     app::formatBytes (app::peakMemoryBytes () - held).c_str ());
      }
    }
    std::printf ("wall time        %.3f s (%.2f kNN)\n", total.seconds (), total.seconds () / knn);
    return 0;
  });
}
