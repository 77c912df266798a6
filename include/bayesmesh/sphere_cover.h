#pragma once
// The sphere-cover mesher of paper section 5 (after Ohtake et al.), on plain arrays: the adaptive cover, then
// the connectivity. Non-template, compiled once.

#include <bayesmesh/neighbours.h>

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <memory>
#include <vector>

namespace bayesmesh {

struct SphereCoverOptions
{
  double tolerance = 0.002;     // eps: RMS weighted distance to the planes inside a sphere, times the diagonal
  double min_radius = 2.0;      // times the median spacing
  double max_radius = 0.1;      // times the bounding-box diagonal
  double cover_fraction = 0.7;  // points within this share of a sphere's radius count as covered
  int threads = 0;              // OpenMP threads of the parallel parts, 0 = OpenMP's default
};

struct CoverSphere
{
  std::size_t centre;      // index of the point the sphere is centred on
  float radius;
  Eigen::Vector3f vertex;  // the auxiliary vertex: the minimiser of the sphere's quadric (7), within the sphere
  Eigen::Vector3f normal;  // the quadric's strongest direction (unoriented)
  float error;             // the quadric's RMS residual at the vertex
};

/** Spheres over \a points (with unit \a normals and \a weights, e.g. BayesianShrink's output) as large as the
  * error (7) allows: E(x) = sum_i (w_i n_i . (x - p_i))^2 / sum_i w_i^2 over the points in the sphere, minimised
  * at the auxiliary vertex. A sphere grows (doubling, then bisection) while sqrt(E) stays within the tolerance
  * and its minimiser inside it; on a crease the vertex lands on the crease line, at a corner on the corner.
  * The tolerance is never taken below the points' own scatter across the surface (measured at the smallest
  * radius), which no sphere could meet. The arrays must outlive the cover. */
class SphereCover
{
public:
  SphereCover (const std::vector<Eigen::Vector3f> &points, const std::vector<Eigen::Vector3f> &normals,
               const std::vector<float> &weights, const SphereCoverOptions &options);
  ~SphereCover ();
  SphereCover (const SphereCover &) = delete;
  SphereCover &operator= (const SphereCover &) = delete;

  /** The adaptive cover: centres taken in a fixed (Morton) order among the points not yet covered, so the cover
    * is the same on every run. Flat parts get large spheres, bends and sharp edges small ones. */
  std::vector<CoverSphere> cover () const;
  /** The sphere centred on point \a centre; false where too few weighted points lie near it. */
  bool sphereAt (std::size_t centre, CoverSphere &sphere) const;

  /** The points within \a radius of \a centre. */
  void within (const Eigen::Vector3f &centre, float radius, std::vector<int> &indices) const;
  /** The kd-tree over the points (null for fewer than 3 points). */
  const PointIndex *index () const { return index_.get (); }
  const std::vector<Eigen::Vector3f> &normals () const { return normals_; }
  /** The points in the cover's (Morton) order. */
  const std::vector<std::size_t> &order () const { return order_; }

  const std::vector<Eigen::Vector3f> &points () const { return points_; }
  /** The tolerance in use, as a distance: the requested one, or the points' scatter where that is larger. */
  float tolerance () const { return eps_; }
  /** The points' RMS distance to their local quadric at the smallest radius (their residual scatter). */
  float scatter () const { return scatter_; }
  float diagonal () const { return diagonal_; }
  /** The median distance from a point to its nearest neighbour. */
  float spacing () const { return spacing_; }
  /** How far a vertex may lie from the nearest point: six spacings, about the radius over which the shrink
    * rounds a sharp edge or corner (measured on the box at 0.5 % noise: sharp corners 0.013 from the nearest
    * shrunk point, 4.6 spacings), plus the tolerance. */
  float reach () const { return 6.0f * spacing_ + eps_; }

private:
  struct Fit;
  Fit fitAt (const Eigen::Vector3f &c, float r, std::vector<int> &inside, std::vector<float> &d2) const;
  Fit fitAmong (const Eigen::Vector3f &c, float r, const std::vector<int> &inside) const;

  const std::vector<Eigen::Vector3f> &points_, &normals_;
  const std::vector<float> &weights_;
  SphereCoverOptions options_;
  std::vector<float> xyz_;
  std::unique_ptr<PointIndex> index_;
  std::vector<std::size_t> order_;  // Morton order
  float diagonal_ = 0.0f, spacing_ = 0.0f, r_min_ = 0.0f, r_max_ = 0.0f, eps_ = 0.0f, scatter_ = 0.0f;
};

/** SphereCover (points, normals, weights, options).cover (). */
std::vector<CoverSphere> coverBySpheres (const std::vector<Eigen::Vector3f> &points,
                                         const std::vector<Eigen::Vector3f> &normals,
                                         const std::vector<float> &weights, const SphereCoverOptions &options);

struct CoverMeshOptions
{
  int max_hole_edges = 200;          // unsampled regions closed over with borders of at most this many edges
                                     // (of the default tolerance's length: times sqrt (0.002 / tolerance))
  bool sharpen_creases = true;       // sharpenCreases (mesh_sharpening.h) at the end
  double min_open_fragment = 0.05;   // open components below this share of the largest one's area are dropped
  int refinement_rounds = 4;         // of adding vertices where points lie far from the mesh
  double noise_deviation = 0.0;      // of the scan the points were shrunk from (0: unknown): tunnels through the
                                     // surface narrower than kTunnelNoise of it are noise (keepTopology)
  int threads = 0;                   // 0: OpenMP's default
};

/** Seconds of the connectivity's parts, summed over the refinement rounds. */
struct CoverMeshTimings
{
  double setup = 0.0;      // the sample, its orientation (orientPoints), the first tetrahedralisation
  double orient = 0.0;     // each round: the points' nearest vertices, the vertices' normals
  double label = 0.0;      // the tetrahedra's inside / outside votes
  double manifold = 0.0;   // carving, the 1-ring repair, small components, the surface's triangles
  double measure = 0.0;    // the points' distances to the surface, sampled and unsampled faces
  double refine = 0.0;     // the vertices added (and their insertion)
  double finish = 0.0;     // open borders, crease sharpening, the output arrays
  int rounds = 0;
};

struct CoverMesh
{
  std::vector<Eigen::Vector3f> vertices;     // the auxiliary vertices that are used
  std::vector<Eigen::Vector3f> normals;      // per vertex, oriented with the triangles
  std::vector<std::array<int, 3>> triangles; // consistently oriented, outward
  std::size_t holes_filled = 0;              // unsampled regions the surface closes over
  std::size_t holes_left = 0;                // boundary loops of the result: the three below
  std::size_t holes_over_limit = 0;          //   around unsampled regions with borders over max_hole_edges
  std::size_t open_borders = 0;              //   the border of an open surface (a scan's edge)
  std::size_t holes_unfilled = 0;            //   any other (none is expected)
  std::size_t vertices_added = 0;            // by refinement, where points lay far from the mesh
  std::size_t repaired_vertices = 0;         // where the labelling was not a manifold and was changed
  std::size_t unrepaired_vertices = 0;       // where that failed (their triangles are removed)
  CoverMeshTimings timings;
};

/** Connects the cover's vertices into a triangle mesh (paper section 5), valid by construction.
  *
  * The vertices are tetrahedralised (Delaunay, exactly); their normals face as the shrunk points of their
  * cells, oriented over the points' nearest-neighbour graph, and each tetrahedron is inside or outside the
  * surface as its circumcentre (its dual Voronoi vertex) lies behind or in front of its vertices' tangent planes.
  * The mesh is the boundary between inside and outside tetrahedra: closed, consistently oriented and free of
  * self-intersections because its faces are Delaunay faces, i.e. the restricted Delaunay triangulation of the
  * vertices. Given the scan's noise (noise_deviation), a closed surface keeps the topology of the space around
  * it: the outside is grown again from the far space in, a tetrahedron at a time and only where that changes
  * no topology, except farther than 3 noise deviations from every point (a ring's hole, the gap between
  * objects), so that a tunnel the votes open through a part as thin as the noise stays closed (what the growth
  * left goes back outside only where the surface stays a manifold there). Where that
  * boundary is not a
  * manifold (an edge with four faces, a vertex whose faces make two fans) the labels of the cheapest
  * tetrahedra around the vertex change, the 1-rings of (16)-(18) deciding among the candidates (normal
  * deviation D >= 0.8, then fairness). Where shrunk points lie farther than the tolerance allows from the mesh
  * (thin parts, corners), spheres centred on them add vertices and the labelling runs again. Regions with no
  * points on them are the surface closing over a hole: kept when their border is short (max_hole_edges),
  * removed (left open) when long or where the surface is open (a single range scan). Creases are then
  * sharpened (mesh_sharpening.h), undoing any move that would make triangles cut each other. */
CoverMesh meshSphereCover (const SphereCover &cover, const std::vector<CoverSphere> &spheres,
                           const CoverMeshOptions &options);

}  // namespace bayesmesh
