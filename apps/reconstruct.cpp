// bayesmesh_reconstruct: the whole chain on raw scans: density filter, Bayesian shrinking, final filter,
// sphere-cover meshing.
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/point_io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-tolerance", "T", "mesh error tolerance, times the bounding-box diagonal", "0.002"},
      {"-max_hole", "H", "fill holes of at most H boundary edges (open borders never)", "200"},
      {"-epsilon", "E", "shrink: ratio of the manifold term (10)", "0.5"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () < 2)
    {
      app::printUsage ("bayesmesh_reconstruct", "IN... OUT.{ply,obj,vtk,stl} [options]",
                       "Reconstructs a manifold triangle mesh from raw, noisy, unoriented scans (the inputs are "
                       "merged; a Stanford .conf brings its scans into one frame): density filter, Bayesian "
                       "shrinking, final filter and sphere-cover meshing, all with automatic parameters.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::vector<std::string> &files = args.positional ();
    const std::string out = files.back ();
    checkWritable (out, {"ply", "obj", "vtk", "stl"});
    const int threads = args.integer ("-threads", 0);
    const double tolerance = args.number ("-tolerance", 0.002);
    if (!(tolerance > 0.0))
      throw std::runtime_error ("-tolerance must be positive");

    app::Stopwatch total;
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
    for (std::size_t i = 0; i + 1 < files.size (); ++i)
      *cloud += *loadPoints (files[i]);
    app::progress ("load", std::to_string (cloud->size ()) + " points", total);

    const app::FilteredCloud filtered = app::filterOutliers (cloud, threads);
    app::progress ("1/3 density filter", "removed " + std::to_string (filtered.removed) + ", sigma " +
                                             std::to_string (filtered.sigma), total);

    BayesianShrink<pcl::PointXYZ> shrink;
    shrink.setEpsilon (args.number ("-epsilon", 0.5));
    shrink.setNumberOfThreads (threads);
    shrink.setDensities (filtered.densities, filtered.sigma);
    shrink.setInputCloud (filtered.cloud);
    auto shrunk = std::make_shared<pcl::PointCloud<PointWeighted>> ();
    shrink.process (*shrunk);
    app::progress ("2/3 shrink", std::to_string (shrink.getIterations ()) + " iterations" +
                                     (shrink.hasConverged () ? "" : " (NOT converged)") + ", final filter removed " +
                                     std::to_string (shrink.getRemovedIndices ().size ()), total);
    if (shrunk->size () < 3)
      throw std::runtime_error ("fewer than 3 points left after filtering: nothing to mesh");

    const app::MeshResult m = app::meshAndWrite (shrunk, tolerance, args.integer ("-max_hole", 200), out);
    const MeshReport &r = m.report;
    app::progress ("3/3 mesh", std::to_string (m.spheres) + " spheres, " + std::to_string (r.triangles) +
                                   " triangles, " + std::to_string (m.holes_filled) + " holes filled, " +
                                   std::to_string (m.holes_left) + " left open", total);
    std::printf ("%zu points -> %zu vertices, %zu triangles (%zu boundary edges, %zu non-manifold edges, "
                 "%zu components, Euler %ld) in %.3f s; wrote %s\n",
                 cloud->size (), r.vertices, r.triangles, r.boundary_edges, r.non_manifold_edges, r.components,
                 r.euler, total.seconds (), out.c_str ());
    return 0;
  });
}
