// bayesmesh_reconstruct: the whole chain on raw scans (bayesmesh::Pipeline): density filter, Bayesian
// shrinking, final filter, sphere-cover meshing.
#include "app_common.h"

#include <bayesmesh/pipeline.h>
#include <bayesmesh/point_io.h>

#include <cstdio>
#include <filesystem>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const PipelineParameters defaults;
  const std::vector<app::Option> options = {
      {"-conf", "FILE", "also merge the range scans a Stanford .conf lists, aligned by it", "none"},
      {"-tolerance", "T", "mesh error tolerance, times the bounding-box diagonal", app::text (defaults.tolerance)},
      {"-max_hole", "H", "fill holes of at most H boundary edges at the default tolerance (H x sqrt (0.002 / T) at T; open borders never)",
       std::to_string (defaults.max_hole_edges)},
      {"-epsilon", "E", "shrink: ratio of the manifold term (10)", app::text (defaults.epsilon)},
      {"-iterations", "N", "shrink: iteration cap", std::to_string (defaults.max_iterations)},
      {"-k", "K", "shrink: neighbours in its graph, 0 = from the measured noise",
       std::to_string (defaults.shrink_neighbours)},
      {"-ratio", "R", "density filters: threshold, times the mean density", app::text (defaults.filter_ratio)},
      {"-save_stages", "DIR", "write each stage's cloud there as PCD (1_filter_kept, 1_filter_removed, "
                              "2_weights, 3_shrunk) for pcl_viewer", "none"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    const std::vector<std::string> &files = args.positional ();
    const bool has_conf = args.has ("-conf");
    if (args.help () || files.size () < (has_conf ? 1u : 2u))
    {
      app::printUsage ("bayesmesh_reconstruct", "IN... OUT.{ply,obj,vtk,stl} [options]",
                       "Reconstructs a manifold triangle mesh from raw, noisy, unoriented scans (the inputs are "
                       "merged; a Stanford .conf, as an input or with -conf, brings its scans into one frame): "
                       "density filter, Bayesian shrinking, final filter and sphere-cover meshing, all with "
                       "automatic parameters. Progress on stderr; exit code 0 only when a mesh was written.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string out = files.back ();
    std::vector<std::string> inputs (files.begin (), files.end () - 1);
    if (has_conf)
    {
      const std::string conf = args.text ("-conf", "");
      if (std::filesystem::path (conf).extension () != ".conf")
        throw std::runtime_error ("-conf: '" + conf + "' is not a .conf file");
      inputs.push_back (conf);
    }
    app::checkOutput (out, {"ply", "obj", "vtk", "stl"}, inputs);
    const std::string stages_dir = args.text ("-save_stages", "");
    const char *stage_files[] = {"1_filter_kept.pcd", "1_filter_removed.pcd", "2_weights.pcd", "3_shrunk.pcd"};
    if (!stages_dir.empty ())
    {
      std::error_code ec;
      std::filesystem::create_directories (stages_dir, ec);
      for (const char *name : stage_files)
        app::checkOutput ((std::filesystem::path (stages_dir) / name).string (), {"pcd"}, inputs);
    }

    Pipeline pipeline;
    PipelineParameters &p = pipeline.parameters ();
    p.tolerance = args.number ("-tolerance", p.tolerance);
    p.max_hole_edges = args.integer ("-max_hole", p.max_hole_edges);
    p.epsilon = args.number ("-epsilon", p.epsilon);
    p.max_iterations = args.integer ("-iterations", p.max_iterations);
    p.shrink_neighbours = args.integer ("-k", p.shrink_neighbours);
    p.filter_ratio = args.number ("-ratio", p.filter_ratio);
    p.threads = args.integer ("-threads", 0);
    if (!(p.tolerance > 0.0))
      throw std::runtime_error ("-tolerance must be positive");
    if (p.max_iterations < 1 || (p.shrink_neighbours != 0 && p.shrink_neighbours < 3))
      throw std::runtime_error ("-iterations must be at least 1 and -k 0 or at least 3");
    if (!(p.filter_ratio >= 0.0))
      throw std::runtime_error ("-ratio must not be negative");

    app::Stopwatch total;
    // Merged and moved to their unit frame in double (georeferenced scans keep their detail); written back out.
    UnitFrame frame;
    const auto cloud = loadPoints (inputs, frame);
    checkCoordinates (out, frame);
    app::progress ("load", std::to_string (cloud->size ()) + " points", total);

    const char *stage_names[] = {"1/3 density filter", "2/3 shrink", "3/3 mesh"};
    pipeline.setProgressCallback ([&] (Pipeline::Stage stage, double fraction, const std::string &message) {
      char head[64];
      std::snprintf (head, sizeof head, "%s %3.0f%%", stage_names[static_cast<int> (stage)], 100.0 * fraction);
      app::progress (head, message, total);
    });
    pipeline.setKeepStages (!stages_dir.empty ());
    const TriangleMeshData mesh = pipeline.reconstruct (cloud);
    if (!stages_dir.empty ())
    {
      const Pipeline::WeightedCloud::Ptr clouds[] = {pipeline.getFilteredCloud (), pipeline.getRemovedCloud (),
                                                     pipeline.getWeightedCloud (), pipeline.getShrunkCloud ()};
      for (int s = 0; s < 4; ++s)
        if (clouds[s] && !clouds[s]->empty ())
          savePoints ((std::filesystem::path (stages_dir) / stage_files[s]).string (), *clouds[s], frame);
    }
    saveMesh (out, mesh.vertices, mesh.normals, mesh.triangles, frame);

    const PipelineReport &r = pipeline.getReport ();
    const std::string clamped = app::describeTolerance (p.tolerance, r.tolerance_used);
    if (!clamped.empty ())
      std::printf ("%s\n", clamped.c_str ());
    std::printf ("%zu points -> %zu after the filter -> %zu shrunk (%d iterations%s) -> %zu vertices, %zu triangles\n"
                 "mesh: %zu boundary edges, %zu non-manifold edges, %zu components, Euler %ld, %zu self-intersecting "
                 "pairs; %s\n"
                 "time: filter %.2f s, shrink %.2f s, mesh %.2f s, total %.2f s; peak memory %s; wrote %s\n",
                 r.input_points, r.filtered_points, r.shrunk_points, r.iterations,
                 r.converged ? "" : ", not converged", r.mesh.vertices, r.mesh.triangles, r.mesh.boundary_edges,
                 r.mesh.non_manifold_edges, r.mesh.components, r.mesh.euler, r.mesh.intersecting_pairs,
                 app::describeHoles (r.holes_filled, r.holes_over_limit, r.open_borders, r.holes_unfilled).c_str (),
                 r.filter_seconds, r.shrink_seconds, r.mesh_seconds, total.seconds (),
                 app::formatBytes (app::peakMemoryBytes ()).c_str (), out.c_str ());
    return 0;
  });
}
