// bayesmesh_density_filter: kernel-density outlier removal (paper 2.1-2.2) on a point file.
#include "app_common.h"

#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-sigma", "S", "kernel window width; 0 = minimise the density entropy", "0"},
      {"-ratio", "R", "threshold xi = R x mean density", "0.4"},
      {"-negative", "0|1", "1 = write the removed points instead of the kept ones", "0"},
      {"-k", "K", "support set size (nearest distinct neighbours)", "24"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () != 2)
    {
      app::printUsage ("bayesmesh_density_filter", "IN.{pcd,ply,xyz,txt,off} OUT.{pcd,ply} [options]",
                       "Removes outliers by kernel density; the window width is chosen by minimising the "
                       "density entropy (paper sections 2.1-2.2).",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string in = args.positional ()[0], out = args.positional ()[1];
    app::checkOutput (out, {"pcd", "ply"}, {in});

    DensityOutlierFilter<pcl::PointXYZ> filter (true);
    const double sigma = args.number ("-sigma", 0.0);
    filter.setThresholdRatio (args.number ("-ratio", 0.4));
    filter.setNegative (args.integer ("-negative", 0) != 0);
    filter.setNeighbours (args.integer ("-k", 24));
    filter.setNumberOfThreads (args.integer ("-threads", 0));
    if (filter.getNeighbours () < 1 || filter.getThresholdRatio () < 0.0)
      throw std::runtime_error ("-k must be at least 1 and -ratio not negative");

    app::Stopwatch load_time;
    UnitFrame frame;  // the cloud is read into its unit frame; sigma is given and printed in the file's units
    const auto cloud = loadPoints ({in}, frame);
    filter.setSigma (sigma / frame.scale);
    std::printf ("loaded %zu points from %s in %.3f s\n", cloud->size (), in.c_str (), load_time.seconds ());

    app::Stopwatch filter_time;
    pcl::PointCloud<pcl::PointXYZ> result;
    filter.setInputCloud (cloud);
    filter.filter (result);
    const double seconds = filter_time.seconds ();
    std::printf ("sigma %.6g (entropy minimum %.6g), mean density %.4g, threshold %.4g\n", filter.getSigma () * frame.scale,
                 filter.getEntropyOptimalSigma () * frame.scale, filter.getMeanDensity (), filter.getThreshold ());
    // In negative mode the output is what the filter removes, and the removed indices what it keeps (with the
    // non-finite points, which neither mode writes).
    const std::size_t non_finite = filter.getNumberOfNonFinite ();
    const std::size_t removed = filter.getNegative () ? result.size () + non_finite : filter.getRemovedIndices ()->size ();
    std::printf ("kept %zu, removed %zu of %zu points (%zu not finite) in %.3f s\n", cloud->size () - removed, removed,
                 cloud->size (), non_finite, seconds);
    std::printf ("kept below the threshold, where the sampling itself is sparse and on a coherent surface: %zu distinct "
                 "points\n", filter.getNumberOfSparseSurfacePoints ());
    if (result.empty ())
      throw std::runtime_error ("no point left to write");
    savePoints (out, result, frame);
    std::printf ("wrote %zu points to %s\n", result.size (), out.c_str ());
    return 0;
  });
}
