// bayesmesh_benchmark: wall time and peak memory of the stages, on point files (a Stanford .conf merges its
// scans) or on a synthetic shape; every stage also as a multiple of one k-nearest-neighbour pass over the same
// points, measured first in the same run (this machine's speed varies by a quarter from run to run).
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/point_io.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include "synthetic_input.h"

#include <bayesmesh/neighbours.h>
#include <cstdio>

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

}  // namespace

int main (int argc, char **argv)
{
  std::vector<app::Option> options = {
      {"-stages", "filter|shrink|mesh", "filter only; filter + shrink (weights inside) + final filter; all of "
                                        "that + the mesher", "shrink"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  for (const auto &o : app::syntheticOptions ("1000000", "0.01", "0.1"))
    options.push_back (o);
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

    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
    std::string source;
    if (args.positional ().empty ())
    {
      const test::SampleOptions o = app::syntheticInput (args, 1e6, 0.01, 0.1);
      cloud = test::sampleShape (o).cloud;
      source = std::string ("synthetic ") + test::shapeName (o.shape);
    }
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
    app::FilteredCloud filtered = app::filterOutliers (cloud, threads);
    cloud.reset ();  // as in bayesmesh_shrink: the stages after the filter work on its output only
    releaseFreedMemory ();
    std::printf ("density filter   %.3f s (%.2f kNN): sigma %.6g, removed %zu\n", filtered.seconds,
                 filtered.seconds / knn, filtered.sigma, filtered.removed);
    memory ();
    if (stages != "filter")
    {
      app::Stopwatch watch;
      BayesianShrink<pcl::PointXYZ> shrink;
      shrink.setNumberOfThreads (threads);
      shrink.setDensities (std::move (filtered.densities), filtered.sigma);
      shrink.setInputCloud (filtered.cloud);
      auto shrunk = std::make_shared<pcl::PointCloud<PointWeighted>> ();
      pcl::PointCloud<PointWeighted> &result = *shrunk;
      shrink.process (result);
      const double shrink_seconds = watch.seconds ();
      std::printf ("shrink           %.3f s (%.2f kNN): %d iterations (%s), final filter removed %zu, %zu points "
                   "left\n", shrink_seconds, shrink_seconds / knn, shrink.getIterations (),
                   shrink.hasConverged () ? "converged" : "NOT converged", shrink.getRemovedIndices ().size (),
                   result.size ());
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
        mesher.setInputCloud (shrunk);
        pcl::PointCloud<PointWeighted> vertices;
        std::vector<pcl::Vertices> polygons;
        mesher.reconstruct (vertices, polygons);
        const double mesh_seconds = mesh_watch.seconds ();
        std::printf ("mesh             %.3f s (%.2f kNN): %zu spheres, %zu vertices, %zu triangles, %zu holes "
                     "filled, %zu left\n", mesh_seconds, mesh_seconds / knn, mesher.getNumberOfSpheres (),
                     vertices.size (), polygons.size (), mesher.getHolesFilled (), mesher.getHolesLeft ());
        std::printf ("  peak during the mesher %s, %s above what the process held before it\n",
                     app::formatBytes (app::peakMemoryBytes ()).c_str (),
                     app::formatBytes (app::peakMemoryBytes () - held).c_str ());
      }
    }
    std::printf ("wall time        %.3f s (%.2f kNN)\n", total.seconds (), total.seconds () / knn);
    return 0;
  });
}
