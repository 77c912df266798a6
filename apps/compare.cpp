// bayesmesh_compare: our pipeline and PCL's peers on the same input, one table. Each method runs in its own
// forked process, so its wall time and peak memory are its own (the parent holds only the input when it forks).
#include "app_common.h"
#include "synthetic_input.h"

#include <bayesmesh/neighbours.h>
#include <bayesmesh/pipeline.h>
#include <bayesmesh/point_io.h>

#include <mesh_evaluation.h>
#include <pcl_peers.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace bayesmesh;

namespace {

struct MethodResult
{
  std::string name;
  std::string error;  // empty when it produced a mesh
  double seconds = 0.0, peak_bytes = 0.0;
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> triangles;
};

using Method = std::function<test::PeerMesh ()>;

bool writeAll (int fd, const void *data, std::size_t size)
{
  const char *p = static_cast<const char *> (data);
  while (size > 0)
  {
    const ssize_t n = ::write (fd, p, size);
    if (n <= 0)
      return false;
    p += n;
    size -= static_cast<std::size_t> (n);
  }
  return true;
}

struct Reader
{
  const std::string &data;
  std::size_t at = 0;
  template <typename T>
  bool get (T &value)
  {
    if (at + sizeof (T) > data.size ())
      return false;
    std::memcpy (&value, data.data () + at, sizeof (T));
    at += sizeof (T);
    return true;
  }
  bool get (void *out, std::size_t size)
  {
    if (at + size > data.size ())
      return false;
    std::memcpy (out, data.data () + at, size);
    at += size;
    return true;
  }
};

// Runs \a method in a child process; the mesh comes back through a pipe as raw arrays.
MethodResult runIsolated (const std::string &name, const Method &method)
{
  MethodResult result;
  result.name = name;
  int fds[2];
  if (pipe (fds) != 0)
    throw std::runtime_error ("cannot create a pipe");
  std::fflush (stdout);
  std::fflush (stderr);
  const pid_t pid = fork ();
  if (pid < 0)
    throw std::runtime_error ("cannot fork");
  if (pid == 0)
  {
    close (fds[0]);
    std::string error;
    test::PeerMesh mesh;
    app::Stopwatch watch;
    try
    {
      mesh = method ();
      if (mesh.triangles.empty ())
        error = "no triangle";
    }
    catch (const std::exception &e)
    {
      error = e.what ();
    }
    const double seconds = watch.seconds (), peak = app::peakMemoryBytes ();
    const std::uint64_t error_size = error.size (), nv = mesh.vertices.size (), nt = mesh.triangles.size ();
    const bool ok = writeAll (fds[1], &error_size, sizeof error_size) && writeAll (fds[1], error.data (), error.size ()) &&
                    writeAll (fds[1], &seconds, sizeof seconds) && writeAll (fds[1], &peak, sizeof peak) &&
                    writeAll (fds[1], &nv, sizeof nv) && writeAll (fds[1], &nt, sizeof nt) &&
                    writeAll (fds[1], mesh.vertices.data (), nv * sizeof (Eigen::Vector3f)) &&
                    writeAll (fds[1], mesh.triangles.data (), nt * sizeof (std::array<int, 3>));
    close (fds[1]);
    _exit (ok ? 0 : 1);
  }
  close (fds[1]);
  std::string data;
  char buffer[1 << 16];
  ssize_t n;
  while ((n = ::read (fds[0], buffer, sizeof buffer)) > 0)
    data.append (buffer, static_cast<std::size_t> (n));
  close (fds[0]);
  int status = 0;
  waitpid (pid, &status, 0);
  Reader in{data};
  std::uint64_t error_size = 0, nv = 0, nt = 0;
  if (!WIFEXITED (status) || WEXITSTATUS (status) != 0 || !in.get (error_size) || error_size > data.size ())
  {
    result.error = WIFSIGNALED (status) ? "crashed (signal " + std::to_string (WTERMSIG (status)) + ")" : "failed";
    return result;
  }
  result.error.resize (error_size);
  in.get (result.error.data (), error_size);
  in.get (result.seconds);
  in.get (result.peak_bytes);
  if (in.get (nv) && in.get (nt) && nv <= data.size () && nt <= data.size ())
  {
    result.vertices.resize (nv);
    result.triangles.resize (nt);
    in.get (result.vertices.data (), nv * sizeof (Eigen::Vector3f));
    in.get (result.triangles.data (), nt * sizeof (std::array<int, 3>));
  }
  return result;
}

std::vector<Eigen::Vector3f> vertexNormals (const MethodResult &m)
{
  std::vector<Eigen::Vector3f> normals (m.vertices.size (), Eigen::Vector3f::Zero ());
  for (const auto &t : m.triangles)
  {
    const Eigen::Vector3f n = (m.vertices[t[1]] - m.vertices[t[0]]).cross (m.vertices[t[2]] - m.vertices[t[0]]);
    for (const int i : t)
      normals[i] += n;
  }
  for (auto &n : normals)
    n = n.squaredNorm () > 0.0f ? n.normalized () : Eigen::Vector3f::UnitZ ();
  return normals;
}

std::string fixed (double value, int digits)
{
  if (!std::isfinite (value))
    return "-";
  char text[48];
  std::snprintf (text, sizeof text, "%.*f", digits, value);
  return text;
}

}  // namespace

int main (int argc, char **argv)
{
  std::vector<app::Option> options = {
      {"-gt", "MESH", "ground-truth mesh (.ply/.obj/.off/.stl/.vtk) for the accuracy columns", "none"},
      {"-out", "DIR", "write the meshes (PLY) and the table (compare.csv, compare.md) there", "none"},
      {"-methods", "LIST", "comma-separated, of: bayesmesh,greedy,poisson", "bayesmesh,greedy,poisson"},
      {"-depth", "D", "Poisson octree depth", "9"},
      {"-tau", "F", "F-score threshold, fraction of the ground truth's diagonal", "0.005"},
      {"-threads", "N", "OpenMP threads for every method, 0 = all cores", "0"},
      {"-tolerance", "T", "bayesmesh's mesh error tolerance, times the bounding-box diagonal",
       app::text (PipelineParameters ().tolerance)},
  };
  for (const auto &o : app::syntheticOptions ("100000", "0.005", "0.05"))
    options.push_back (o);
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || (args.positional ().empty () && !args.has ("-shape")))
    {
      app::printUsage ("bayesmesh_compare", "IN... [options] | -shape NAME [options]",
                       "Runs bayesmesh (density filter, shrink, sphere-cover mesher) and PCL's peers on the same "
                       "input: StatisticalOutlierRemoval + MovingLeastSquares (order 2, radius 6 x the mean "
                       "spacing) + GreedyProjectionTriangulation, and the same MLS output with its normals "
                       "oriented over a neighbour graph + Poisson. Prints one Markdown table: wall time, peak "
                       "memory, mesh validity and, with a ground truth (-gt, or a synthetic -shape), accuracy as "
                       "fractions of its diagonal, completeness, F-score and normal errors in degrees.",
                       options);
      return args.help () ? 0 : 1;
    }
    const int threads = args.integer ("-threads", 0);
    const double tolerance = args.number ("-tolerance", PipelineParameters ().tolerance);
    if (!(tolerance > 0.0))
      throw std::runtime_error ("-tolerance must be positive");
    const int depth = args.integer ("-depth", 9);
    const double tau = args.number ("-tau", 0.005);
    if (depth < 1 || depth > 14)
      throw std::runtime_error ("-depth must be in 1..14");
    if (!(tau > 0.0))
      throw std::runtime_error ("-tau must be positive");
    const std::string out_dir = args.text ("-out", "");
    if (!out_dir.empty ())
    {
      std::error_code ec;
      std::filesystem::create_directories (out_dir, ec);
      checkWritable ((std::filesystem::path (out_dir) / "compare.csv").string (), {"csv"});
    }

    // The input and its ground truth.
    auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
    std::unique_ptr<test::GroundTruth> truth;
    std::string source;
    if (args.positional ().empty ())
    {
      const test::SampleOptions o = app::syntheticInput (args, 1e5, 0.005, 0.05);
      cloud = test::sampleShape (o).cloud;
      truth = test::syntheticTruth (o.shape);
      source = std::string ("synthetic ") + test::shapeName (o.shape) + ", " + std::to_string (o.num_points) +
               " points, noise " + app::text (o.noise) + ", outliers " + app::text (o.outlier_fraction) +
               ", seed " + std::to_string (o.seed);
    }
    UnitFrame frame;  // of the input files: every method, and the ground truth, work in it
    if (!args.positional ().empty ())
    {
      cloud = loadPoints (args.positional (), frame);
      for (const auto &path : args.positional ())
        source += (source.empty () ? "" : " + ") + path;
    }
    if (args.has ("-gt"))
    {
      UnitFrame gt_frame;
      TriangleMesh gt = loadMesh (args.text ("-gt", ""), gt_frame);
      for (auto &v : gt.vertices)
        v = frame.toUnitFloat (gt_frame.fromUnit (v));
      truth = test::meshTruth (gt.vertices, gt.triangles);
    }

    std::vector<std::pair<std::string, Method>> methods;
    std::stringstream list (args.text ("-methods", "bayesmesh,greedy,poisson"));
    for (std::string name; std::getline (list, name, ',');)
    {
      if (name == "bayesmesh")
        methods.push_back ({"bayesmesh", [&] {
                              Pipeline pipeline;
                              pipeline.parameters ().threads = threads;
                              pipeline.parameters ().tolerance = tolerance;
                              const TriangleMeshData m = pipeline.reconstruct (cloud);
                              test::PeerMesh mesh;
                              mesh.vertices = m.vertices;
                              mesh.triangles = m.triangles;
                              return mesh;
                            }});
      else if (name == "greedy")
        methods.push_back ({"PCL SOR + MLS + greedy", [&] { return test::pclGreedyChain (cloud, threads); }});
      else if (name == "poisson")
        methods.push_back ({"PCL SOR + MLS + Poisson " + std::to_string (depth),
                            [&] { return test::pclPoissonChain (cloud, threads, depth); }});
      else
        throw std::runtime_error ("-methods: unknown method '" + name + "'");
    }
    std::fprintf (stderr, "input: %s (%zu points)\n", source.c_str (), cloud->size ());

    std::vector<MethodResult> results;
    for (const auto &[name, method] : methods)
    {
      std::fprintf (stderr, "[%s] running...\n", name.c_str ());
      results.push_back (runIsolated (name, method));
      const MethodResult &r = results.back ();
      std::fprintf (stderr, "[%s] %s (%.1f s)\n", name.c_str (),
                    r.error.empty () ? (std::to_string (r.triangles.size ()) + " triangles").c_str () : r.error.c_str (),
                    r.seconds);
    }

    std::vector<std::string> header = {"method", "time s", "peak MB", "triangles", "non-manifold edges",
                                       "boundary edges", "components", "self-intersecting pairs"};
    if (truth)
      header.insert (header.end (), {"mean % diag", "RMS % diag", "p99 % diag", "completeness",
                                     "F-score @" + app::text (100 * tau) + "%", "normal error deg",
                                     "edge normal error deg"});
    std::vector<std::vector<std::string>> rows;
    for (const MethodResult &r : results)
    {
      std::vector<std::string> row = {r.name};
      if (!r.error.empty ())
      {
        row.push_back ("failed: " + r.error);
        row.resize (header.size (), "-");
        rows.push_back (row);
        continue;
      }
      std::fprintf (stderr, "[%s] checking and measuring the mesh...\n", r.name.c_str ());
      const MeshReport check = checkMesh (r.vertices, r.triangles);
      row.insert (row.end (), {fixed (r.seconds, 2), fixed (r.peak_bytes / 1e6, 0), std::to_string (check.triangles),
                               std::to_string (check.non_manifold_edges), std::to_string (check.boundary_edges),
                               std::to_string (check.components), std::to_string (check.intersecting_pairs)});
      if (truth)
      {
        test::EvaluationOptions eo;
        eo.tau = tau;
        const test::MeshAccuracy a = test::evaluateMesh (*truth, r.vertices, r.triangles, eo);
        row.insert (row.end (), {fixed (100 * a.mean, 3), fixed (100 * a.rms, 3), fixed (100 * a.p99, 3),
                                 fixed (a.completeness, 3), fixed (a.fscore, 3), fixed (a.normal_error, 1),
                                 fixed (a.edge_normal_error, 1)});
      }
      rows.push_back (row);
      if (!out_dir.empty ())
      {
        std::string file = r.name.substr (0, r.name.find (' ')) == "bayesmesh" ? "bayesmesh" : r.name;
        for (char &c : file)
          c = std::isalnum (static_cast<unsigned char> (c)) ? static_cast<char> (std::tolower (c)) : '_';
        saveMesh ((std::filesystem::path (out_dir) / (file + ".ply")).string (), r.vertices, vertexNormals (r),
                  r.triangles, frame);
      }
    }

    std::ostringstream md, csv;
    md << "Input: " << source << " (" << cloud->size () << " points); " << threadCount (threads) << " threads.\n\n|";
    for (const auto &h : header)
      md << " " << h << " |";
    md << "\n|";
    for (std::size_t i = 0; i < header.size (); ++i)
      md << (i == 0 ? "---|" : "---:|");
    md << "\n";
    for (const auto &row : rows)
    {
      md << "|";
      for (const auto &cell : row)
        md << " " << cell << " |";
      md << "\n";
    }
    rows.insert (rows.begin (), header);
    for (const auto &row : rows)
      for (std::size_t i = 0; i < row.size (); ++i)
        csv << (i ? "," : "") << '"' << row[i] << '"' << (i + 1 == row.size () ? "\n" : "");
    std::printf ("%s", md.str ().c_str ());
    if (!out_dir.empty ())
    {
      for (const auto &[name, text] : {std::pair<std::string, std::string> {"compare.csv", csv.str ()},
                                       std::pair<std::string, std::string> {"compare.md", md.str ()}})
        writeThroughTempFile ((std::filesystem::path (out_dir) / name).string (), {"csv", "md"},
                              [&, &text = text] (const std::string &temporary) {
                                std::ofstream out (temporary);
                                out << text;
                                if (!out.flush ())
                                  throw std::runtime_error ("write failed");
                              });
    }
    for (const MethodResult &r : results)
      if (r.name == "bayesmesh" && !r.error.empty ())
        return 1;
    return 0;
  });
}
