#pragma once
// Checks of a triangle mesh's validity: what the mesher promises and the comparison measures.

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <utility>
#include <vector>

namespace bayesmesh {

struct MeshReport
{
  std::size_t vertices = 0, triangles = 0, edges = 0;
  std::size_t non_manifold_edges = 0;    // more than two triangles
  std::size_t boundary_edges = 0;        // exactly one triangle
  std::size_t inconsistent_edges = 0;    // two triangles running the edge the same way (orientation flips)
  std::size_t degenerate_triangles = 0;  // repeated vertex or zero area
  std::size_t non_fan_vertices = 0;      // triangles around a vertex that are not one fan
  std::size_t isolated_vertices = 0;     // in no triangle
  std::size_t components = 0;            // connected through edges
  std::size_t intersecting_pairs = 0;    // pairs of triangles sharing no vertex that cut each other
  long euler = 0;                        // V - E + F over the used vertices
};

/** Pairs of triangles that share no vertex and cut each other (separating-axis test of the pairs whose boxes
  * meet in a uniform grid). */
std::size_t countSelfIntersections (const std::vector<Eigen::Vector3f> &vertices,
                                    const std::vector<std::array<int, 3>> &triangles);

/** The pairs themselves (indices into \a triangles, smaller first, sorted). With \a only non-empty (one flag a
  * triangle), only the pairs with a flagged triangle: what a change can have made cut where the rest did not.
  * \a threads: OpenMP threads, 0 = OpenMP's default. */
std::vector<std::pair<std::size_t, std::size_t>> findSelfIntersections (const std::vector<Eigen::Vector3f> &vertices,
                                                                      const std::vector<std::array<int, 3>> &triangles,
                                                                      const std::vector<char> &only = {},
                                                                      int threads = 0);

MeshReport checkMesh (const std::vector<Eigen::Vector3f> &vertices, const std::vector<std::array<int, 3>> &triangles);

}  // namespace bayesmesh
