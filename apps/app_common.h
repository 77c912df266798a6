#pragma once
// Plumbing shared by the bayesmesh apps: PCL-tool style usage and argument parsing, timing, memory,
// and one place that turns every failure into a one-line error and exit code 1.

#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/point_types.h>
#include <bayesmesh/unit_frame.h>

#include <pcl/Vertices.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <chrono>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace bayesmesh::app {

struct Option
{
  std::string name;          // "-sigma"
  std::string value;         // "S", or empty for a 0|1 style flag that still takes a value
  std::string help;
  std::string default_text;  // printed as "(default: ...)"
};

/** Parses `-name value` options (only those declared) and positional arguments. Throws std::runtime_error
  * with a one-line message on an unknown option, a missing value or a value that is not a number. */
class Arguments
{
public:
  Arguments (int argc, char **argv, const std::vector<Option> &options);

  bool help () const { return help_; }
  const std::vector<std::string> &positional () const { return positional_; }
  bool has (const std::string &name) const { return values_.count (name) > 0; }
  double number (const std::string &name, double fallback) const;
  int integer (const std::string &name, int fallback) const;
  std::string text (const std::string &name, const std::string &fallback) const;

private:
  bool help_ = false;
  std::vector<std::string> positional_;
  std::map<std::string, std::string> values_;
};

void printUsage (const std::string &program, const std::string &synopsis, const std::string &description,
                 const std::vector<Option> &options);

/** Runs an app body: any exception becomes "error: <message>" on stderr and exit code 1. */
int run (const std::function<int ()> &body);

/** Peak resident memory of this process so far, and the current one, in bytes. */
double peakMemoryBytes ();
double currentMemoryBytes ();
/** Restarts the peak at the current use (Linux /proc/self/clear_refs), to measure one stage's peak. */
void resetPeakMemory ();

class Stopwatch
{
public:
  Stopwatch () : start_ (std::chrono::steady_clock::now ()) {}
  double seconds () const
  {
    return std::chrono::duration<double> (std::chrono::steady_clock::now () - start_).count ();
  }

private:
  std::chrono::steady_clock::time_point start_;
};

/** The density filter as the first stage of an app: the kept points, their densities (1) and sigma. */
struct FilteredCloud
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  std::vector<float> densities;
  double sigma = 0.0;
  std::size_t removed = 0;
  std::size_t sparse_surface = 0;  // kept though sparser than xi (DensityOutlierFilter::getNumberOfSparseSurfacePoints)
  double seconds = 0.0;
};
/** \a kept (if given): the input indices of the points kept, in order. */
FilteredCloud filterOutliers (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud, int threads,
                              pcl::Indices *kept = nullptr);

/** Before any work: \a out can be written (checkWritable) and is none of \a inputs (checkNotAnInput). */
void checkOutput (const std::string &out, const std::vector<std::string> &extensions,
                  const std::vector<std::string> &inputs);

/** A cloud with normals and weights for the mesher, in its unit frame (loadPoints (paths, frame)): a PCD with
  * normal fields (bayesmesh_shrink's output) as it is, anything else through CurvatureWeightEstimation. */
pcl::PointCloud<PointWeighted>::Ptr loadWeightedCloud (const std::string &path, int threads, UnitFrame &frame);

/** Meshes \a cloud (in \a frame) with SphereCoverMesher, checks the mesh (mesh_checks.h) and writes it out of the
  * frame (saveMesh); throws when no triangle could be made. */
struct MeshResult
{
  MeshReport report;
  std::size_t spheres = 0, holes_filled = 0, holes_over_limit = 0, open_borders = 0, holes_unfilled = 0;
  double tolerance_used = 0.0;  // times the diagonal
};
MeshResult meshAndWrite (const pcl::PointCloud<PointWeighted>::ConstPtr &cloud, double tolerance, int max_hole_edges,
                         double noise_deviation, const std::string &path, const UnitFrame &frame, int threads);

/** "85 holes filled; open: 2 over -max_hole, 10 open borders, 1 not fillable" */
std::string describeHoles (std::size_t filled, std::size_t over_limit, std::size_t open_borders, std::size_t unfilled);

/** "tolerance: 0.0002 asked, 0.00031 used (...)" where the mesher could not go as fine as asked (the shrunk
  * points' own scatter), else empty. */
std::string describeTolerance (double asked, double used);

/** Prints "[stage] message" progress lines on stderr, with the elapsed time. */
void progress (const std::string &stage, const std::string &message, const Stopwatch &since);

/** A default value as -h prints it: "0.002", "0.5". */
std::string text (double value);

/** "12.3 MB" */
std::string formatBytes (double bytes);

}  // namespace bayesmesh::app
