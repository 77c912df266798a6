// bayesmesh_matrix: the mesher's robustness matrix (shapes x noise and outliers x tolerances x seeds), each run
// checked against its ground truth and against PCL's SOR + MLS + greedy triangulation on the same input.
#include "app_common.h"

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/point_io.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include <matrix_shapes.h>
#include <mesh_evaluation.h>
#include <pcl_peers.h>
#include <pipeline.h>

#include <pcl/conversions.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

using namespace bayesmesh;

namespace {

std::vector<std::string> split (const std::string &list)
{
  std::vector<std::string> out;
  std::stringstream in (list);
  for (std::string item; std::getline (in, item, ',');)
    if (!item.empty ())
      out.push_back (item);
  return out;
}

double toNumber (const std::string &text)
{
  std::size_t used = 0;
  const double value = std::stod (text, &used);
  if (used != text.size ())
    throw std::runtime_error ("not a number: '" + text + "'");
  return value;
}

struct Accuracy
{
  double p99 = 0.0, f5 = 0.0, f2 = 0.0, edge = 0.0;
};

Accuracy accuracy (const test::GroundTruth &truth, const std::vector<Eigen::Vector3f> &vertices,
                   const test::Triangles &triangles)
{
  test::EvaluationOptions o;
  o.samples = 100000;
  const test::MeshAccuracy a = test::evaluateMesh (truth, vertices, triangles, o);
  o.tau = 0.002;
  const test::MeshAccuracy b = test::evaluateMesh (truth, vertices, triangles, o);
  return {a.p99, a.fscore, b.fscore, a.edge_normal_error};
}

struct Tally
{
  int runs = 0, valid = 0, tolerance = 0, fscore = 0, fscore_runs = 0, sharp = 0, sharp_runs = 0, corners = 0,
      corner_runs = 0;
};

}  // namespace

int main (int argc, char **argv)
{
  return app::run ([&] {
    const std::vector<app::Option> options = {
        {"-shapes", "LIST", "comma-separated: sphere,box,octahedron,cylinder,torus,fandisk,plate,uneven; none: only -meshes", "all"},
        {"-cases", "LIST", "noise:outliers pairs (fractions of the diagonal and of the points)", "0.005:0.05,0.01:0.2"},
        {"-tolerances", "LIST", "mesher tolerances", "0.0005,0.001,0.002,0.005"},
        {"-seeds", "LIST", "sampling seeds", "1,2,3,4,5"},
        {"-n", "N", "points per sample", "100000"},
        {"-fandisk", "PATH", "the fandisk mesh", "test/data/fandisk.off"},
        {"-meshes", "LIST", "comma-separated closed mesh files, each one more shape, named by its file name (with the "
                            "Euler characteristic of its own mesh)", "none"},
        {"-greedy", "0|1", "run PCL's SOR + MLS + greedy triangulation for the comparisons", "1"},
        {"-csv", "FILE", "also write every run as CSV", ""},
        {"-save", "DIR", "also write each sample's input and shrunk cloud (.pcd) and each mesh (.ply) into DIR", ""},
        {"-k", "K", "the shrink's neighbours, 0 = from the measured noise", "0"},
        {"-threads", "N", "threads (0: all)", "0"}};
    const app::Arguments args (argc, argv, options);
    if (args.help ())
    {
      app::printUsage ("bayesmesh_matrix", "[options]",
                       "Runs filter, shrink and mesher on every shape, noise case, tolerance and seed and checks each "
                       "mesh: closed, manifold, one component, the shape's Euler characteristic, no self-"
                       "intersection; its 99th percentile distance to the truth within the shrunk cloud's plus 2 x "
                       "tolerance x diagonal; at tolerance <= 0.001 F-score@0.5% >= 0.99 and F-score@0.2% >= PCL "
                       "greedy's; on box and fandisk the normal error near sharp edges <= half greedy's; every "
                       "octahedron corner within 1% of the diagonal. Prints a row per run and a summary.",
                       options);
      return 0;
    }
    const std::string shape_list = args.text ("-shapes", "all");
    const std::vector<std::string> shapes = shape_list == "all"    ? test::matrixShapeNames ()
                                            : shape_list == "none" ? std::vector<std::string> ()
                                                                   : split (shape_list);
    const std::vector<std::string> mesh_files =
        args.text ("-meshes", "none") == "none" ? std::vector<std::string> () : split (args.text ("-meshes", ""));
    std::vector<std::pair<double, double>> cases;
    for (const auto &c : split (args.text ("-cases", "0.005:0.05,0.01:0.2")))
    {
      const auto colon = c.find (':');
      if (colon == std::string::npos)
        throw std::runtime_error ("a case is noise:outliers, not '" + c + "'");
      cases.push_back ({toNumber (c.substr (0, colon)), toNumber (c.substr (colon + 1))});
    }
    std::vector<double> tolerances;
    for (const auto &t : split (args.text ("-tolerances", "0.0005,0.001,0.002,0.005")))
      tolerances.push_back (toNumber (t));
    std::vector<int> seeds;
    for (const auto &s : split (args.text ("-seeds", "1,2,3,4,5")))
      seeds.push_back (static_cast<int> (toNumber (s)));
    const int threads = args.integer ("-threads", 0);
    const int neighbours = args.integer ("-k", 0);
    const bool greedy = args.integer ("-greedy", 1) != 0;
    const std::size_t n = static_cast<std::size_t> (args.number ("-n", 100000));
    const std::string save_dir = args.text ("-save", "");
    std::ofstream csv;
    if (!args.text ("-csv", "").empty ())
    {
      csv.open (args.text ("-csv", ""));
      if (!csv)
        throw std::runtime_error ("cannot write '" + args.text ("-csv", "") + "'");
      csv << "shape,noise,outliers,seed,tolerance,triangles,boundary_edges,non_manifold_edges,non_fan_vertices,"
             "components,euler,intersecting_pairs,p99,shrunk_p99,f05,f02,greedy_f02,edge_error,greedy_edge_error,"
             "worst_corner,mesh_seconds,valid,within_tolerance\n";
    }

    std::printf ("| shape | noise | outliers | seed | tolerance | triangles | boundary | non-manifold | components | "
                 "Euler | self-int. | p99 % | shrunk p99 % | F@0.5 | F@0.2 | greedy F@0.2 | edge deg | greedy edge | "
                 "corner % | mesh s | valid | tol |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
                 "---:|---:|---:|---:|---:|---:|---:|---|---|\n");
    std::map<std::string, Tally> tally;  // per shape, case and tolerance
    std::vector<test::MatrixShape> all;
    for (const auto &name : shapes)
      all.push_back (test::matrixShape (name, args.text ("-fandisk", "test/data/fandisk.off")));
    for (const auto &file : mesh_files)
      all.push_back (test::meshFileShape (file));
    for (const test::MatrixShape &shape : all)
    {
      const std::string &name = shape.name;
      const double diagonal = shape.truth->diagonal ();
      const bool sharp = name == "box" || name == "fandisk";
      for (const auto &[noise, outliers] : cases)
        for (const int seed : seeds)
        {
          test::SampleOptions so;
          so.num_points = n;
          so.noise = noise;
          so.outlier_fraction = outliers;
          so.seed = static_cast<std::uint64_t> (seed);
          const test::SampledCloud sampled = shape.sample (so);
          BayesianShrink<pcl::PointXYZ> shrink;
          shrink.setNumberOfThreads (threads);
          shrink.setNeighbours (neighbours);
          auto shrunk = std::make_shared<pcl::PointCloud<PointWeighted>> (test::filterAndShrink (sampled.cloud, shrink));
          std::ostringstream run_name;
          run_name << save_dir << "/" << name << "_" << noise << "_" << outliers << "_" << seed;
          if (!save_dir.empty ())
          {
            savePoints (run_name.str () + "_input.pcd", *sampled.cloud);
            savePoints (run_name.str () + "_shrunk.pcd", *shrunk);
          }
          std::vector<double> offsets;
          for (const auto &p : *shrunk)
            offsets.push_back (shape.truth->distance (p.getVector3fMap ().cast<double> ()) / diagonal);
          std::sort (offsets.begin (), offsets.end ());
          const double shrunk_p99 = offsets.empty () ? 0.0 : offsets[(offsets.size () - 1) * 99 / 100];
          Accuracy peer;
          if (greedy)
          {
            const test::PeerMesh g = test::pclGreedyChain (sampled.cloud, threads);
            peer = accuracy (*shape.truth, g.vertices, g.triangles);
          }
          for (const double tolerance : tolerances)
          {
            SphereCoverMesher<PointWeighted> mesher;
            mesher.setErrorTolerance (tolerance);
            mesher.setNumberOfThreads (threads);
            mesher.setNoiseDeviation (shrink.getNoiseDeviation ());
            mesher.setInputCloud (shrunk);
            pcl::PolygonMesh polygons;
            app::Stopwatch watch;
            mesher.reconstruct (polygons);
            const double seconds = watch.seconds ();
            pcl::PointCloud<pcl::PointNormal> cloud;
            pcl::fromPCLPointCloud2 (polygons.cloud, cloud);
            std::vector<Eigen::Vector3f> vertices;
            test::Triangles triangles;
            for (const auto &p : cloud)
              vertices.push_back (p.getVector3fMap ());
            for (const auto &poly : polygons.polygons)
              triangles.push_back ({static_cast<int> (poly.vertices[0]), static_cast<int> (poly.vertices[1]),
                                    static_cast<int> (poly.vertices[2])});
            if (!save_dir.empty ())
            {
              std::vector<Eigen::Vector3f> normals;
              for (const auto &p : cloud)
                normals.push_back (p.getNormalVector3fMap ());
              std::ostringstream mesh_name;
              mesh_name << run_name.str () << "_" << tolerance << ".ply";
              saveMesh (mesh_name.str (), vertices, normals, triangles);
            }
            const MeshReport r = checkMesh (vertices, triangles);
            const Accuracy a = triangles.empty () ? Accuracy{1.0, 0.0, 0.0, 90.0} : accuracy (*shape.truth, vertices, triangles);
            double worst_corner = 0.0;
            if (!shape.corners.empty () && !triangles.empty ())
            {
              const test::TriangleMeshDistance to_mesh (vertices, triangles);
              for (const auto &c : shape.corners)
                worst_corner = std::max (worst_corner, to_mesh.distance (c.cast<double> ()) / diagonal);
            }
            const bool valid = !triangles.empty () && r.boundary_edges == 0 && r.non_manifold_edges == 0 &&
                               r.non_fan_vertices == 0 && r.inconsistent_edges == 0 && r.components == 1 &&
                               r.euler == shape.euler && r.intersecting_pairs == 0 && r.degenerate_triangles == 0;
            const bool within = a.p99 <= shrunk_p99 + 2.0 * tolerance;
            std::ostringstream key;
            key << name << " " << noise << ":" << outliers << " " << tolerance;
            Tally &t = tally[key.str ()];
            ++t.runs;
            t.valid += valid;
            t.tolerance += within;
            if (tolerance <= 0.001 && greedy)
            {
              ++t.fscore_runs;
              t.fscore += a.f5 >= 0.99 && a.f2 >= peer.f2;
            }
            if (sharp && greedy)
            {
              ++t.sharp_runs;
              t.sharp += a.edge <= 0.5 * peer.edge;
            }
            if (!shape.corners.empty ())
            {
              ++t.corner_runs;
              t.corners += worst_corner <= 0.01;
            }
            std::printf ("| %s | %g | %g | %d | %g | %zu | %zu | %zu | %zu | %ld | %zu | %.3f | %.3f | %.3f | %.3f | %.3f "
                         "| %.1f | %.1f | %.2f | %.2f | %s | %s |\n",
                         name.c_str (), noise, outliers, seed, tolerance, r.triangles, r.boundary_edges,
                         r.non_manifold_edges, r.components, r.euler, r.intersecting_pairs, 100.0 * a.p99,
                         100.0 * shrunk_p99, a.f5, a.f2, peer.f2, a.edge, peer.edge, 100.0 * worst_corner, seconds,
                         valid ? "yes" : "NO", within ? "yes" : "NO");
            std::fflush (stdout);
            if (csv)
              csv << name << ',' << noise << ',' << outliers << ',' << seed << ',' << tolerance << ',' << r.triangles
                  << ',' << r.boundary_edges << ',' << r.non_manifold_edges << ',' << r.non_fan_vertices << ','
                  << r.components << ',' << r.euler << ',' << r.intersecting_pairs << ',' << a.p99 << ','
                  << shrunk_p99 << ',' << a.f5 << ',' << a.f2 << ',' << peer.f2 << ',' << a.edge << ',' << peer.edge
                  << ',' << worst_corner << ',' << seconds << ',' << valid << ',' << within << '\n';
          }
        }
    }
    std::printf ("\n| shape noise:outliers tolerance | runs | valid | within tolerance | F-scores | sharp edges | corners |\n"
                 "|---|---:|---:|---:|---:|---:|---:|\n");
    auto ratio = [] (int good, int of) { return of ? std::to_string (good) + "/" + std::to_string (of) : std::string ("-"); };
    for (const auto &[key, t] : tally)
      std::printf ("| %s | %d | %s | %s | %s | %s | %s |\n", key.c_str (), t.runs, ratio (t.valid, t.runs).c_str (),
                   ratio (t.tolerance, t.runs).c_str (), ratio (t.fscore, t.fscore_runs).c_str (),
                   ratio (t.sharp, t.sharp_runs).c_str (), ratio (t.corners, t.corner_runs).c_str ());
    return 0;
  });
}
