#include "app_common.h"

#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include <pcl/io/pcd_io.h>

#include <pcl/common/io.h>
#include <pcl/console/print.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

namespace bayesmesh::app {

Arguments::Arguments (int argc, char **argv, const std::vector<Option> &options)
{
  for (int i = 1; i < argc; ++i)
  {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help" || arg == "-help")
    {
      help_ = true;
      continue;
    }
    // A leading '-' followed by a digit or '.' is a negative number, hence positional.
    const bool is_option = arg.size () > 1 && arg[0] == '-' && !(std::isdigit (arg[1]) || arg[1] == '.');
    if (!is_option)
    {
      positional_.push_back (arg);
      continue;
    }
    bool known = false;
    for (const auto &o : options)
      known = known || o.name == arg;
    if (!known)
      throw std::runtime_error ("unknown option '" + arg + "' (see -h)");
    if (i + 1 >= argc)
      throw std::runtime_error ("option '" + arg + "' needs a value");
    values_[arg] = argv[++i];
  }
}

double Arguments::number (const std::string &name, double fallback) const
{
  const auto it = values_.find (name);
  if (it == values_.end ())
    return fallback;
  char *end = nullptr;
  errno = 0;
  const double v = std::strtod (it->second.c_str (), &end);
  if (it->second.empty () || *end != '\0' || errno != 0 || !std::isfinite (v))
    throw std::runtime_error ("option '" + name + "': '" + it->second + "' is not a number");
  return v;
}

int Arguments::integer (const std::string &name, int fallback) const
{
  const double v = number (name, fallback);
  if (v != static_cast<double> (static_cast<int> (v)))
    throw std::runtime_error ("option '" + name + "': '" + values_.at (name) + "' is not a whole number");
  return static_cast<int> (v);
}

std::string Arguments::text (const std::string &name, const std::string &fallback) const
{
  const auto it = values_.find (name);
  return it == values_.end () ? fallback : it->second;
}

void printUsage (const std::string &program, const std::string &synopsis, const std::string &description,
                 const std::vector<Option> &options)
{
  std::cout << "Usage: " << program << " " << synopsis << "\n\n" << description << "\n\nOptions:\n";
  for (const auto &o : options)
  {
    std::string left = "  " + o.name + (o.value.empty () ? "" : " " + o.value);
    if (left.size () < 22)
      left.resize (22, ' ');
    else
      left += "  ";
    std::cout << left << o.help;
    if (!o.default_text.empty ())
      std::cout << " (default: " << o.default_text << ")";
    std::cout << "\n";
  }
  std::cout << "  -h                  this help\n";
}

int run (const std::function<int ()> &body)
{
  // Failures reach the user as one line from the exception below, not as PCL's console chatter.
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  try
  {
    return body ();
  }
  catch (const std::exception &e)
  {
    std::fflush (stdout);
    std::cerr << "error: " << e.what () << std::endl;
    return 1;
  }
}

double peakMemoryBytes ()
{
  // VmHWM rather than getrusage: it follows resetPeakMemory ().
  std::ifstream status ("/proc/self/status");
  std::string line;
  while (std::getline (status, line))
    if (line.rfind ("VmHWM:", 0) == 0)
      return std::strtod (line.c_str () + 6, nullptr) * 1024.0;  // kB
  rusage usage{};
  getrusage (RUSAGE_SELF, &usage);
  return static_cast<double> (usage.ru_maxrss) * 1024.0;  // Linux reports KiB
}

void resetPeakMemory ()
{
  std::ofstream ("/proc/self/clear_refs") << "5";
}

double currentMemoryBytes ()
{
  std::ifstream statm ("/proc/self/statm");
  double pages_total = 0, pages_resident = 0;
  statm >> pages_total >> pages_resident;
  return pages_resident * static_cast<double> (sysconf (_SC_PAGESIZE));
}

FilteredCloud filterOutliers (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud, int threads,
                              pcl::Indices *kept_out)
{
  Stopwatch watch;
  DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setNumberOfThreads (threads);
  filter.setInputCloud (cloud);
  pcl::Indices kept;
  filter.filter (kept);
  FilteredCloud out;
  out.cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  pcl::copyPointCloud (*cloud, kept, *out.cloud);
  out.densities.resize (kept.size ());
  for (std::size_t j = 0; j < kept.size (); ++j)
    out.densities[j] = filter.getDensities ()[kept[j]];
  out.sigma = filter.getSigma ();
  out.removed = cloud->size () - kept.size ();
  out.sparse_surface = filter.getNumberOfSparseSurfacePoints ();
  out.seconds = watch.seconds ();
  if (kept_out)
    *kept_out = std::move (kept);
  return out;
}

void checkOutput (const std::string &out, const std::vector<std::string> &extensions,
                  const std::vector<std::string> &inputs)
{
  checkWritable (out, extensions);
  checkNotAnInput (out, inputs);
}

pcl::PointCloud<PointWeighted>::Ptr loadWeightedCloud (const std::string &path, int threads, UnitFrame &frame)
{
  // Validates the file (PCL's own reader crashes on some garbage) and gives the positions, read in double, in
  // the unit frame: the PCD may hold them as double (written far from the origin), which PCL's conversion into
  // float fields does not read.
  const auto xyz = loadPoints ({path}, frame);
  auto cloud = std::make_shared<pcl::PointCloud<PointWeighted>> ();
  pcl::PCLPointCloud2 blob;
  const bool pcd = path.size () > 4 && path.compare (path.size () - 4, 4, ".pcd") == 0;
  if (pcd && pcl::io::loadPCDFile (path, blob) == 0 && pcl::getFieldIndex (blob, "normal_x") >= 0)
  {
    // loadPoints kept the rows whose x, y, z are finite, in order.
    std::vector<bool> finite (std::size_t (blob.width) * blob.height, true);
    for (auto &f : blob.fields)
      if ((f.name == "x" || f.name == "y" || f.name == "z") && f.count == 1)
      {
        for (std::size_t row = 0; row < finite.size (); ++row)
        {
          const std::uint8_t *at = blob.data.data () + row * blob.point_step + f.offset;
          double v = 0.0;
          if (f.datatype == pcl::PCLPointField::FLOAT64)
            std::memcpy (&v, at, sizeof v);
          else if (f.datatype == pcl::PCLPointField::FLOAT32)
          {
            float single;
            std::memcpy (&single, at, sizeof single);
            v = single;
          }
          finite[row] = finite[row] && std::isfinite (v);
        }
        f.name = "_";  // the positions are loadPoints' own
      }
    pcl::PointCloud<PointWeighted> read;
    pcl::fromPCLPointCloud2 (blob, read);
    if (read.size () != finite.size () ||
        std::size_t (std::count (finite.begin (), finite.end (), true)) != xyz->size ())
      throw std::runtime_error ("PCL's reader and loadPoints disagree on the points of '" + path + "'");
    const bool has_weight = pcl::getFieldIndex (blob, "weight") >= 0;
    std::size_t next = 0;
    for (std::size_t row = 0; row < read.size (); ++row)
    {
      if (!finite[row])
        continue;
      PointWeighted q = read[row];
      q.getVector3fMap () = (*xyz)[next++].getVector3fMap ();
      if (!q.getNormalVector3fMap ().allFinite ())
        continue;
      if (!has_weight)
        q.weight = 1.0f;
      cloud->push_back (q);
    }
    return cloud;
  }
  CurvatureWeightEstimation<pcl::PointXYZ> weights;
  weights.setInputCloud (xyz);
  weights.setNumberOfThreads (threads);
  weights.compute (*cloud);
  if (cloud->empty ())
    throw std::runtime_error ("cannot estimate normals for '" + path + "' (too few distinct points)");
  return cloud;
}

MeshResult meshAndWrite (const pcl::PointCloud<PointWeighted>::ConstPtr &cloud, double tolerance, int max_hole_edges,
                         double noise_deviation, const std::string &path, const UnitFrame &frame, int threads)
{
  SphereCoverMesher<PointWeighted> mesher;
  mesher.setNumberOfThreads (threads);
  mesher.setErrorTolerance (tolerance);
  mesher.setMaxHoleEdges (max_hole_edges);
  mesher.setNoiseDeviation (noise_deviation);
  mesher.setInputCloud (cloud);
  pcl::PointCloud<PointWeighted> vertices;
  std::vector<pcl::Vertices> polygons;
  mesher.reconstruct (vertices, polygons);
  if (polygons.empty ())
    throw std::runtime_error ("no triangle could be made");
  std::vector<Eigen::Vector3f> v, n;
  for (const auto &p : vertices)
  {
    v.push_back (p.getVector3fMap ());
    n.push_back (p.getNormalVector3fMap ());
  }
  std::vector<std::array<int, 3>> t;
  for (const auto &poly : polygons)
    t.push_back ({static_cast<int> (poly.vertices[0]), static_cast<int> (poly.vertices[1]),
                  static_cast<int> (poly.vertices[2])});
  MeshResult result;
  result.report = checkMesh (v, t);
  result.spheres = mesher.getNumberOfSpheres ();
  result.tolerance_used = mesher.getToleranceUsed ();
  result.holes_filled = mesher.getHolesFilled ();
  result.holes_over_limit = mesher.getHolesOverLimit ();
  result.open_borders = mesher.getOpenBorders ();
  result.holes_unfilled = mesher.getHolesUnfilled ();
  saveMesh (path, v, n, t, frame);
  return result;
}

std::string describeTolerance (double asked, double used)
{
  if (!(used > asked * (1.0 + 1e-6)))
    return "";
  return "tolerance: " + text (asked) + " asked, " + text (used) +
         " used (the shrunk points' own scatter across the surface: no sphere meets a finer one)";
}

std::string describeHoles (std::size_t filled, std::size_t over_limit, std::size_t open_borders, std::size_t unfilled)
{
  return std::to_string (filled) + " holes filled; open: " + std::to_string (over_limit) + " over -max_hole, " +
         std::to_string (open_borders) + " open borders, " + std::to_string (unfilled) + " not fillable";
}

void progress (const std::string &stage, const std::string &message, const Stopwatch &since)
{
  std::fprintf (stderr, "[%s] %s (%.1f s)\n", stage.c_str (), message.c_str (), since.seconds ());
}

std::string text (double value)
{
  char out[32];
  std::snprintf (out, sizeof out, "%g", value);
  return out;
}

std::string formatBytes (double bytes)
{
  char text[32];
  std::snprintf (text, sizeof text, "%.1f MB", bytes / 1e6);
  return text;
}

}  // namespace bayesmesh::app
