#pragma once
// The adaptive sphere cover of paper section 5 (after Ohtake et al.), on plain arrays: the first half of the
// mesher. Non-template, compiled once.

#include <Eigen/Core>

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
