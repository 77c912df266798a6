// bayesmesh_mesh: sphere-cover meshing (paper section 5) of an already shrunk cloud.
#include "app_common.h"

#include <bayesmesh/point_io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-tolerance", "T", "error tolerance of a sphere, times the bounding-box diagonal", "0.002"},
      {"-max_hole", "H", "fill holes of at most H boundary edges at the default tolerance (H x sqrt (0.002 / T) at T; open borders never)", "200"},
      {"-noise", "D", "noise deviation of the scan the cloud was shrunk from, in its units (bayesmesh_shrink prints it): tunnels through parts as thin as it stay closed; 0 = unknown", "0"},
      {"-threads", "N", "OpenMP threads (normals and mesher), 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () != 2)
    {
      app::printUsage ("bayesmesh_mesh", "IN.{pcd,ply,xyz,txt,off,conf} OUT.{ply,obj,vtk,stl} [options]",
                       "Meshes an already denoised cloud (bayesmesh_shrink's output keeps its normals and weights; "
                       "other clouds get PCA normals) by an adaptive sphere cover (paper section 5) and writes a "
                       "manifold triangle mesh.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string in = args.positional ()[0], out = args.positional ()[1];
    app::checkOutput (out, {"ply", "obj", "vtk", "stl"}, {in});
    const double tolerance = args.number ("-tolerance", 0.002);
    if (!(tolerance > 0.0))
      throw std::runtime_error ("-tolerance must be positive");
    const double noise = args.number ("-noise", 0.0);
    if (!(noise >= 0.0))
      throw std::runtime_error ("-noise must be zero or positive");

    app::Stopwatch watch;
    UnitFrame frame;
    const auto cloud = app::loadWeightedCloud (in, args.integer ("-threads", 0), frame);
    checkCoordinates (out, frame);
    std::printf ("loaded %zu points with normals from %s in %.3f s\n", cloud->size (), in.c_str (), watch.seconds ());

    app::Stopwatch mesh_time;
    const app::MeshResult m = app::meshAndWrite (cloud, tolerance, args.integer ("-max_hole", 200), noise / frame.scale,
                                                 out, frame, args.integer ("-threads", 0));
    const MeshReport &r = m.report;
    std::printf ("mesh: %zu spheres, %zu vertices, %zu triangles, %zu boundary edges, %zu non-manifold edges, "
                 "%zu components, Euler %ld, %zu self-intersecting pairs, %.3f s\n%s\n",
                 m.spheres, r.vertices, r.triangles, r.boundary_edges, r.non_manifold_edges, r.components, r.euler,
                 r.intersecting_pairs, mesh_time.seconds (),
                 app::describeHoles (m.holes_filled, m.holes_over_limit, m.open_borders, m.holes_unfilled).c_str ());
    const std::string clamped = app::describeTolerance (tolerance, m.tolerance_used);
    if (!clamped.empty ())
      std::printf ("%s\n", clamped.c_str ());
    std::printf ("wrote %s\n", out.c_str ());
    return 0;
  });
}
