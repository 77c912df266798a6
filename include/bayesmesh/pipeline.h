#pragma once
// The whole method in one call: density filter, curvature weights, Bayesian shrinking, final filter and
// sphere-cover meshing, with the defaults of the stages (none needs tuning).

#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/point_types.h>

#include <pcl/PolygonMesh.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <array>
#include <functional>
#include <string>
#include <vector>

namespace bayesmesh {

struct PipelineParameters
{
  double filter_ratio = 0.4;     // outlier threshold, times the mean density (paper 2.2)
  double filter_sigma = 0.0;     // window width of the first filter; 0: the entropy minimiser's (2.1)
  double epsilon = 0.5;          // (10)
  int shrink_neighbours = 0;     // k of the shrink's neighbour graph; 0: from the measured noise (48-128 nearest, or 128 of a thinned subset)
  int max_iterations = 30;       // of the shrink
  bool final_filter = true;      // the density filter again after the shrink (paper 4)
  double tolerance = 0.002;      // mesh error tolerance, times the bounding-box diagonal
  int max_hole_edges = 200;      // fill holes of at most this many boundary edges (of the default tolerance)
  int threads = 0;               // OpenMP threads, 0 = all cores
};

/** What a run did, stage by stage. */
struct PipelineReport
{
  std::size_t input_points = 0, filtered_points = 0, shrunk_points = 0;
  double sigma = 0.0;                  // the first filter's window width
  int iterations = 0;                  // of the shrink
  int shrink_neighbours = 0;           // k of its graph (given, or from the measured noise)
  double noise_deviation = 0.0;        // the input's noise across the surface as the shrink measured it (0: k given)
  bool converged = false;
  double last_displacement = 0.0;      // the shrink's last largest move
  std::size_t spheres = 0, holes_filled = 0;
  double tolerance_used = 0.0;         // the mesher's, times the diagonal: the one set, or the points' scatter
  std::size_t holes_left = 0;          // open loops: the three below
  std::size_t holes_over_limit = 0, open_borders = 0, holes_unfilled = 0;
  MeshReport mesh;                     // mesh_checks.h
  double filter_seconds = 0.0, shrink_seconds = 0.0, mesh_seconds = 0.0, total_seconds = 0.0;
};

/** A triangle mesh as plain arrays (what saveMesh and checkMesh take). */
struct TriangleMeshData
{
  std::vector<Eigen::Vector3f> vertices, normals;
  std::vector<std::array<int, 3>> triangles;

  pcl::PolygonMesh toPolygonMesh () const;  // vertices with normals as pcl::PointNormal
};

/** \brief Runs the method on a raw, noisy, unoriented cloud. The input is never modified.
  *
  * \code
  * bayesmesh::Pipeline pipeline;                 // every parameter has a working default
  * pcl::PolygonMesh mesh;
  * pipeline.reconstruct (cloud, mesh);           // throws std::runtime_error if nothing can be meshed
  * pipeline.getReport ().mesh.triangles;
  * \endcode
  */
class Pipeline
{
public:
  enum class Stage { Filter, Shrink, Mesh };

  PipelineParameters &parameters () { return parameters_; }
  const PipelineParameters &parameters () const { return parameters_; }

  /** Progress: the stage, its completed fraction in [0, 1] and a one-line message. */
  void setProgressCallback (const std::function<void (Stage, double, const std::string &)> &callback)
  {
    progress_ = callback;
  }
  /** Keeps the stages' clouds (getFilteredCloud (), getRemovedCloud (), getWeightedCloud (), getShrunkCloud ())
    * after a run; off by default (memory). The weighted cloud costs an extra CurvatureWeightEstimation pass. */
  void setKeepStages (bool keep) { keep_stages_ = keep; }

  /** Throws std::runtime_error when fewer than 3 points survive the filters or no triangle can be made. */
  TriangleMeshData reconstruct (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud);
  void reconstruct (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud, pcl::PolygonMesh &mesh);

  const PipelineReport &getReport () const { return report_; }

  using WeightedCloud = pcl::PointCloud<PointWeighted>;
  /** The first filter's kept points with their density (1), and its removed points (density only). */
  const WeightedCloud::Ptr &getFilteredCloud () const { return filtered_; }
  const WeightedCloud::Ptr &getRemovedCloud () const { return removed_; }
  /** The kept points' PCA normals, penalties and weights (2.3) before the shrink. */
  const WeightedCloud::Ptr &getWeightedCloud () const { return weighted_; }
  /** The shrunk points that survived the final filter, with normals and weights: the mesher's input. */
  const WeightedCloud::Ptr &getShrunkCloud () const { return shrunk_; }

private:
  void report (Stage stage, double fraction, const std::string &message) const;

  PipelineParameters parameters_;
  std::function<void (Stage, double, const std::string &)> progress_;
  bool keep_stages_ = false;
  PipelineReport report_;
  WeightedCloud::Ptr filtered_, removed_, weighted_, shrunk_;
};

}  // namespace bayesmesh
