// bayesmesh_benchmark: wall time and peak memory of the stages, on point files (a Stanford .conf merges its
// scans) or on a synthetic shape.
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/point_io.h>

#include <synthetic_shapes.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-stages", "filter|shrink", "filter only, or filter + shrink (weights inside) + final filter", "shrink"},
      {"-shape", "NAME", "synthetic input when no file is given: sphere|box|cylinder|torus|plane", "box"},
      {"-n", "N", "synthetic points", "1000000"},
      {"-noise", "F", "synthetic Gaussian noise, fraction of the diagonal", "0.01"},
      {"-outliers", "F", "synthetic uniform outliers, fraction of the points", "0.1"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help ())
    {
      app::printUsage ("bayesmesh_benchmark", "[IN...] [options]",
                       "Times the stages with their default (automatic) parameters on the merged input files, "
                       "or on a synthetic shape, and prints wall time and peak memory.",
                       options);
      return 0;
    }
    const std::string stages = args.text ("-stages", "shrink");
    if (stages != "filter" && stages != "shrink")
      throw std::runtime_error ("-stages takes filter or shrink");
    const int threads = args.integer ("-threads", 0);

    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
    std::string source;
    if (args.positional ().empty ())
    {
      test::SampleOptions o;
      o.shape = test::shapeFromName (args.text ("-shape", "box"));
      o.num_points = static_cast<std::size_t> (args.number ("-n", 1e6));
      o.noise = args.number ("-noise", 0.01);
      o.outlier_fraction = args.number ("-outliers", 0.1);
      cloud = test::sampleShape (o).cloud;
      source = std::string ("synthetic ") + test::shapeName (o.shape);
    }
    else
      for (const auto &path : args.positional ())
      {
        *cloud += *loadPoints (path);
        source += (source.empty () ? "" : " + ") + path;
      }
    const double n = static_cast<double> (cloud->size ());
    const double before = app::currentMemoryBytes ();
    std::printf ("input            %s, %zu points\n", source.c_str (), cloud->size ());
    auto memory = [&] {
      const double peak = app::peakMemoryBytes ();
      std::printf ("  peak memory so far %s (%.0f bytes/point); above the loaded cloud %s (%.0f bytes/point)\n",
                   app::formatBytes (peak).c_str (), peak / n, app::formatBytes (peak - before).c_str (),
                   (peak - before) / n);
    };

    app::Stopwatch total;
    const app::FilteredCloud filtered = app::filterOutliers (cloud, threads);
    std::printf ("density filter   %.3f s: sigma %.6g, removed %zu\n", filtered.seconds, filtered.sigma,
                 filtered.removed);
    memory ();
    if (stages == "shrink")
    {
      app::Stopwatch watch;
      BayesianShrink<pcl::PointXYZ> shrink;
      shrink.setNumberOfThreads (threads);
      shrink.setDensities (filtered.densities, filtered.sigma);
      shrink.setInputCloud (filtered.cloud);
      pcl::PointCloud<PointWeighted> result;
      shrink.process (result);
      std::printf ("shrink           %.3f s: %d iterations (%s), final filter removed %zu, %zu points left\n",
                   watch.seconds (), shrink.getIterations (), shrink.hasConverged () ? "converged" : "NOT converged",
                   shrink.getRemovedIndices ().size (), result.size ());
      const auto &t = shrink.getTimings ();
      std::printf ("  of which: neighbour graph %.3f s, PCA frames and weights %.3f s, updates %.3f s, final filter "
                   "%.3f s\n", t.graph, t.frames, t.updates, t.final_filter);
      memory ();
    }
    std::printf ("wall time        %.3f s\n", total.seconds ());
    return 0;
  });
}
