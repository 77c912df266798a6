#pragma once
// The adaptive sphere cover of paper section 5 (after Ohtake et al.), on plain arrays: the first half of the
// mesher. Non-template, compiled once.

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <vector>

namespace bayesmesh {

struct SphereCoverOptions
{
  double tolerance = 0.002;     // eps: RMS weighted distance to the planes inside a sphere, times the diagonal
  double min_radius = 2.0;      // times the median spacing
  double max_radius = 0.1;      // times the bounding-box diagonal
  double cover_fraction = 0.7;  // points within this share of a sphere's radius count as covered
};

struct CoverSphere
{
  std::size_t centre;      // index of the point the sphere is centred on
  float radius;
  Eigen::Vector3f vertex;  // the auxiliary vertex: the minimiser of the sphere's quadric (7)
  Eigen::Vector3f normal;  // the quadric's strongest direction (unoriented)
  float error;             // the quadric's RMS residual at the vertex
};

/** Covers \a points (with unit \a normals and \a weights, e.g. BayesianShrink's output) by spheres as large as
  * the error (7) allows: E(x) = sum_i (w_i n_i . (x - p_i))^2 / sum_i w_i^2 over the points in the sphere,
  * minimised at the auxiliary vertex; a sphere grows (doubling, then bisection) while sqrt(E) stays within
  * the tolerance. Centres are taken in a fixed (Morton) order among the points not yet covered, so the cover is
  * the same on every run. Flat parts get large spheres, bends and sharp edges small ones; on a crease the
  * vertex lands on the crease line, at a corner on the corner. */
std::vector<CoverSphere> coverBySpheres (const std::vector<Eigen::Vector3f> &points,
                                         const std::vector<Eigen::Vector3f> &normals,
                                         const std::vector<float> &weights, const SphereCoverOptions &options);

}  // namespace bayesmesh


namespace bayesmesh {

struct CoverMeshOptions
{
  int max_hole_edges = 200;  // boundary loops of at most this many edges are filled
  bool sharpen_creases = true;  // sharpenCreases (mesh_sharpening.h) before the self-intersection check
  double min_open_fragment = 0.05;  // open components below this share of the largest one's area are dropped
};

struct CoverMesh
{
  std::vector<Eigen::Vector3f> vertices;     // the auxiliary vertices that are used
  std::vector<Eigen::Vector3f> normals;      // per vertex, oriented with the triangles
  std::vector<std::array<int, 3>> triangles; // consistently oriented; outward on closed components
  std::size_t holes_filled = 0;
  std::size_t holes_left = 0;                // boundary loops of the result: the three below
  std::size_t holes_over_limit = 0;          //   longer than max_hole_edges
  std::size_t open_borders = 0;              //   turning like the border of an open surface
  std::size_t holes_unfilled = 0;            //   not simple (a vertex on two loops), or ear clipping got stuck
};

/** Connects the cover's vertices into a manifold mesh (paper section 5). Each point belongs to the sphere
  * whose centre is nearest (the Voronoi diagram of the centres, restricted to the sampled surface); two spheres
  * are neighbours when neighbouring points belong to them (their spheres then intersect), and the triangles are
  * the 3-cycles of that graph, after dropping one diagonal of every quad where four cells meet. Edges with more
  * than two triangles and vertices whose triangles are not one fan keep the triangles that pass the normal test
  * D = |n . N| >= 0.8 of (16)-(17) and are fairest by (18); triangles are oriented consistently (folds removed),
  * holes up to max_hole_edges are filled by ear clipping (the border of an open surface is told from a hole by
  * the way its loop turns) and large fills subdivided to the density around them, their new vertices faired
  * (after Liepa 2003), creases are sharpened (mesh_sharpening.h), triangles that cut each other are removed
  * and their holes refilled (up to six rounds), slivers, open fragments
  * below min_open_fragment of the largest component's area and unused vertices are dropped, and closed
  * components face outward. */
CoverMesh meshSphereCover (const std::vector<Eigen::Vector3f> &points, const std::vector<CoverSphere> &spheres,
                           const CoverMeshOptions &options);

}  // namespace bayesmesh
