#pragma once

#include <bayesmesh/point_types.h>
#include <bayesmesh/sphere_cover.h>

#include <pcl/surface/reconstruction.h>

namespace bayesmesh {

/** \brief Meshes a denoised, oriented-or-not cloud with normals by an adaptive sphere cover (paper section 5).
  *
  * Spheres grow as large as the prior (7) allows within the tolerance (relative to the bounding-box diagonal),
  * each one gives an auxiliary vertex at the minimiser of its quadric (on a crease the crease, at a corner the
  * corner), the vertices are connected by their restricted Delaunay surface (the Delaunay faces between
  * tetrahedra labelled inside and outside, made a disk around every vertex, refined where points lie too far
  * from it; see sphere_cover.h), so triangles cannot cross. The vertices are new points, as with pcl::Poisson: the output cloud holds them, with
  * their normals. Weights: the `weight` field of PointWeighted (BayesianShrink's output), 1 for other types.
  * Input normals need no orientation; output triangles are consistently oriented, outward where closed.
  */
template <typename PointNT>
class SphereCoverMesher : public pcl::SurfaceReconstruction<PointNT>
{
public:
  using Ptr = std::shared_ptr<SphereCoverMesher<PointNT>>;
  using ConstPtr = std::shared_ptr<const SphereCoverMesher<PointNT>>;

  SphereCoverMesher () { this->check_tree_ = false; }  // the cover builds its own search structures

  /** RMS distance a sphere's points may keep from its quadric's planes, times the diagonal (default 0.002):
    * smaller gives more, smaller triangles. */
  void setErrorTolerance (double tolerance) { cover_.tolerance = tolerance; }
  double getErrorTolerance () const { return cover_.tolerance; }
  /** Boundary loops of at most this many edges are filled (default 200); open borders never are. The edges are
    * counted as long as those of the default tolerance (0.002): at tolerance T the limit is this many times
    * sqrt (0.002 / T), so that a hole is filled at every tolerance or at none. */
  void setMaxHoleEdges (int edges) { mesh_.max_hole_edges = edges; }
  int getMaxHoleEdges () const { return mesh_.max_hole_edges; }

  /** Open components (with a border) smaller than this share of the largest component's area are dropped
    * (default 0.05): the pieces thin parts of real scans break into. Closed components are kept down to 0.1 %. */
  void setMinOpenFragment (double fraction) { mesh_.min_open_fragment = fraction; }
  double getMinOpenFragment () const { return mesh_.min_open_fragment; }

  /** The noise deviation of the scan the cloud was shrunk from, in its units (BayesianShrink::getNoiseDeviation;
    * default 0: unknown). A closed surface then keeps the topology of the space around it: a tunnel that the
    * points' planes open through a part as thin as the noise, nowhere three deviations from every point, is noise,
    * not a hole, and stays closed. Open surfaces (a range scan's) are meshed as without it. */
  void setNoiseDeviation (double deviation) { mesh_.noise_deviation = deviation; }
  double getNoiseDeviation () const { return mesh_.noise_deviation; }

  /** Threads of the mesher's parallel parts (0, the default: OpenMP's choice). */
  void setNumberOfThreads (int threads) { mesh_.threads = cover_.threads = threads; }

  std::size_t getNumberOfSpheres () const { return spheres_; }
  /** The tolerance the last run used, times the diagonal: the one set, or the shrunk points' own scatter across
    * the surface where that is larger (no sphere could meet a tolerance below it). */
  double getToleranceUsed () const { return tolerance_used_; }
  /** Vertices the refinement added where points lay farther than the tolerance allows from the surface. */
  std::size_t getVerticesAdded () const { return mesh_report_.vertices_added; }
  std::size_t getHolesFilled () const { return mesh_report_.holes_filled; }
  /** Boundary loops left open: over the size limit, open borders (the rim of an open surface) and holes that
    * could not be filled (getHolesLeft () is their sum). */
  std::size_t getHolesLeft () const { return mesh_report_.holes_left; }
  std::size_t getHolesOverLimit () const { return mesh_report_.holes_over_limit; }
  std::size_t getOpenBorders () const { return mesh_report_.open_borders; }
  std::size_t getHolesUnfilled () const { return mesh_report_.holes_unfilled; }

  /** Seconds of the last run: the cover's search structures (kd-tree, order, spacing, scatter), the spheres,
    * and the connectivity's parts. */
  struct Timings
  {
    double cover_setup = 0.0, spheres = 0.0;
    CoverMeshTimings connect;
  };
  const Timings &getTimings () const { return timings_; }

  std::string getClassName () const override { return "SphereCoverMesher"; }

protected:
  void performReconstruction (pcl::PolygonMesh &output) override;
  void performReconstruction (pcl::PointCloud<PointNT> &points, std::vector<pcl::Vertices> &polygons) override;

private:
  CoverMesh build ();

  SphereCoverOptions cover_;
  CoverMeshOptions mesh_;
  std::size_t spheres_ = 0;
  double tolerance_used_ = 0.0;
  CoverMesh mesh_report_;  // the counts of the last run (its arrays are left empty)
  Timings timings_;
};

}  // namespace bayesmesh

#ifdef PCL_NO_PRECOMPILE
#include <bayesmesh/impl/sphere_cover_mesher.hpp>
#endif
