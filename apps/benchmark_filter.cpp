// bayesmesh_benchmark_filter: time and peak memory of DensityOutlierFilter with automatic sigma, on point
// files or on a synthetic shape.
#include "app_common.h"

#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>

#include <synthetic_shapes.h>

#include <pcl/common/io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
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
      app::printUsage ("bayesmesh_benchmark_filter", "[IN...] [options]",
                       "Times DensityOutlierFilter (automatic sigma) on the merged input files, or on a "
                       "synthetic shape, and prints wall time and peak memory.",
                       options);
      return 0;
    }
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
    const double before = app::currentMemoryBytes ();

    DensityOutlierFilter<pcl::PointXYZ> filter;
    filter.setNumberOfThreads (args.integer ("-threads", 0));
    filter.setInputCloud (cloud);
    pcl::Indices kept;
    app::Stopwatch watch;
    filter.filter (kept);
    const double seconds = watch.seconds ();
    const double peak = app::peakMemoryBytes ();
    const double n = static_cast<double> (cloud->size ());

    std::printf ("input            %s, %zu points\n", source.c_str (), cloud->size ());
    std::printf ("sigma            %.6g (entropy minimum %.6g, %zu entropy evaluations)\n", filter.getSigma (),
                 filter.getEntropyOptimalSigma (), filter.getEntropyCurve ().size ());
    std::printf ("kept             %zu (removed %zu)\n", kept.size (), cloud->size () - kept.size ());
    std::printf ("wall time        %.3f s\n", seconds);
    std::printf ("peak memory      %s (%.0f bytes/point); above the loaded cloud: %s (%.0f bytes/point)\n",
                 app::formatBytes (peak).c_str (), peak / n, app::formatBytes (peak - before).c_str (),
                 (peak - before) / n);
    return 0;
  });
}
