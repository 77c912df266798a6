// bayesmesh_shrink: density filter, Bayesian shrinking (paper 3-4), final density filter.
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/point_io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-epsilon", "E", "ratio of the manifold term (10), 0.4-0.6", "0.5"},
      {"-iterations", "N", "iteration cap", "30"},
      {"-k", "K", "neighbours in the graph SPT(p), 0 = from the measured noise", "0"},
      {"-filter", "0|1", "remove low-density outliers first", "1"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () != 2)
    {
      app::printUsage ("bayesmesh_shrink", "IN.{pcd,ply,xyz,txt,off,conf} OUT.{pcd,ply} [options]",
                       "Moves every point to the most probable surface (paper sections 3-4): density filter, "
                       "the Bayesian shrinking iteration, and the density filter again for detached outliers. "
                       "OUT holds the points with their normals, penalty, density and weight.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string in = args.positional ()[0], out = args.positional ()[1];
    app::checkOutput (out, {"pcd", "ply"}, {in});
    const int threads = args.integer ("-threads", 0);
    BayesianShrink<pcl::PointXYZ> shrink;
    shrink.setEpsilon (args.number ("-epsilon", 0.5));
    shrink.setMaxIterations (args.integer ("-iterations", 30));
    shrink.setNeighbours (args.integer ("-k", 0));
    shrink.setNumberOfThreads (threads);
    if (shrink.getEpsilon () <= 0.0 || shrink.getEpsilon () > 0.7 || (shrink.getNeighbours () != 0 && shrink.getNeighbours () < 3) ||
        shrink.getMaxIterations () < 1)
      throw std::runtime_error ("-epsilon must be in (0, 0.7], -k 0 or at least 3, -iterations at least 1");

    app::Stopwatch load_time;
    UnitFrame frame;  // the cloud is read into its unit frame; lengths are printed in the file's units
    auto cloud = loadPoints ({in}, frame);
    std::printf ("loaded %zu points from %s in %.3f s\n", cloud->size (), in.c_str (), load_time.seconds ());

    if (args.integer ("-filter", 1) != 0)
    {
      app::FilteredCloud filtered = app::filterOutliers (cloud, threads);
      std::printf ("density filter: sigma %.6g, removed %zu, %zu left, %.3f s\n", filtered.sigma * frame.scale, filtered.removed,
                   filtered.cloud->size (), filtered.seconds);
      cloud = filtered.cloud;
      shrink.setDensities (filtered.densities, filtered.sigma);
    }

    app::Stopwatch shrink_time;
    pcl::PointCloud<PointWeighted> result;
    shrink.setInputCloud (cloud);
    shrink.process (result);
    std::printf ("shrink: k %d, noise %.3g (bayesmesh_mesh -noise), %d iterations (%s), last largest move %.3g "
                 "(%.3g sigma), final filter removed %zu, %zu points, %.3f s\n",
                 shrink.getNeighboursUsed (), shrink.getNoiseDeviation () * frame.scale, shrink.getIterations (),
                 shrink.hasConverged () ? "converged" : "NOT converged",
                 shrink.getLastDisplacement () * frame.scale,
                 shrink.getLastDisplacement () / std::max (shrink.getSigma (), 1e-300),
                 shrink.getRemovedIndices ().size (), result.size (), shrink_time.seconds ());
    if (result.empty ())
      throw std::runtime_error ("no point left to write");
    savePoints (out, result, frame);
    std::printf ("wrote %s\n", out.c_str ());
    return 0;
  });
}
