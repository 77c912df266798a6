#pragma once
// Sharp edges for the sphere-cover mesh: the last step of the mesher. Non-template, compiled once.

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <vector>

namespace bayesmesh {

struct CreaseSharpeningOptions
{
  float normal_threshold = 0.2f;  // a face averages the neighbour normals with n_f . n_g above this, weight (.. - T)^2
  int normal_iterations = 20;     // of that filter
  float crease_cos = 0.7f;        // a vertex is on a crease when two of its faces' filtered normals differ more
  int vertex_iterations = 20;     // first fit of the crease vertices to the filtered normals
  float bridge_cos = 0.5f;        // faces further than this from their filtered normal do not pull their corners
  int flip_rounds = 3;            // then: flip edges across creases, refilter, refit (10 iterations)
  float flip_cos = 0.94f;         // only edges whose two faces differ by more than this (20 degrees) are flipped
  int threads = 0;                // OpenMP threads of the filter and the fit, 0 = OpenMP's default
};

/** Makes the creases of a consistently oriented triangle mesh sharp, in place.
  *
  * Why: the shrunk points round a sharp edge over a few spacings, and every sphere that reaches the crease puts
  * its vertex near it, so the mesh has a strip of small triangles along each edge tilted some 40 degrees from
  * either face (measured on the test box). Three steps, after Sun et al.'s normal filtering (2007):
  * - face normals are filtered: each face averages the normals of the faces around its vertices that point
  *   within the threshold of its own, repeatedly, so the two sides of a crease settle on their two planes;
  * - vertices near a crease (two of their faces' filtered normals apart by more than crease_cos, and their ring)
  *   move to the least-squares fit of their faces' filtered planes (but for faces that straddle the crease,
  *   more than acos(bridge_cos) from their filtered normal); elsewhere the vertices stay the cover's
  *   quadric minimisers (moving them would shrink curved parts);
  * - an edge between two faces that differ by more than flip_cos is flipped when the other diagonal's faces
  *   agree better with the faces around the quad, so that the crease runs along edges, not across triangles.
  * Returns the number of flips. Edges with other than two triangles, or whose triangles contradict each other's
  * orientation, are never flipped; a flip that would turn a face over is refused. */
std::size_t sharpenCreases (std::vector<Eigen::Vector3f> &vertices, std::vector<std::array<int, 3>> &triangles,
                            const CreaseSharpeningOptions &options = {});

}  // namespace bayesmesh
