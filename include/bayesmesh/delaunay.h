#pragma once
// An incremental 3D Delaunay tetrahedralisation (Bowyer-Watson) with exact predicates, for the sphere-cover
// mesher: its faces never cross, so a surface made of them cannot cut itself. Non-template, compiled once.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <vector>

namespace bayesmesh {

/** Delaunay tetrahedralisation of points inserted one at a time.
  *
  * Points are snapped to an integer grid of 2^19 steps across the box given at construction (a step is 2e-6 of
  * the box), so that the orientation and in-sphere predicates are decided exactly in 128-bit integers (a
  * floating-point filter first, the exact sum only when the filter cannot tell). Ties (five points on one
  * sphere) are broken as if each new point were lifted by an infinitesimal: a point on a circumsphere is outside
  * it. The triangulation lives inside a bounding tetrahedron of four extra vertices (ids 0-3, far outside the
  * box), so every inserted point is interior and the hull needs no special case; faces between inserted
  * points are Delaunay faces of the inserted points alone.
  *
  * Tetrahedra are positively oriented; neighbour i of a tetrahedron is the one across the face opposite its
  * vertex i (-1 outside the bounding tetrahedron). Insertions reuse the slots of the tetrahedra they destroy. */
class DelaunayTetrahedralisation
{
public:
  static constexpr int kBoundingVertices = 4;

  /** Points to be inserted lie in [lo, hi] (points outside are clamped to it). */
  DelaunayTetrahedralisation (const Eigen::Vector3d &lo, const Eigen::Vector3d &hi);

  /** Inserts \a p; returns its vertex id, or the id of the vertex already on its grid point. */
  int insert (const Eigen::Vector3d &p);

  int vertexCount () const { return static_cast<int> (grid_.size ()); }
  bool isBoundingVertex (int v) const { return v < kBoundingVertices; }
  /** The vertex's position as snapped to the grid. */
  Eigen::Vector3d position (int v) const;

  int tetCapacity () const { return static_cast<int> (tets_.size ()); }
  bool alive (int t) const { return alive_[t] != 0; }
  const std::array<int, 4> &tet (int t) const { return tets_[t]; }
  const std::array<int, 4> &neighbours (int t) const { return neighbours_[t]; }
  bool touchesBoundingVertex (int t) const;
  /** Centre of the tetrahedron's circumsphere (its dual Voronoi vertex). */
  Eigen::Vector3d circumcentre (int t) const;
  /** A living tetrahedron with vertex \a v. */
  int tetOf (int v) const { return vertex_tet_[v]; }
  /** The tetrahedra the last insert made (empty when it found a duplicate). */
  const std::vector<int> &created () const { return created_; }

private:
  using Grid = std::array<std::int64_t, 3>;
  int orientWith (int t, int face, int v) const;  // sign of tet t with vertex[face] replaced by v
  bool inConflict (int t, int v) const;            // v strictly inside t's circumsphere
  int locate (int v, int start);
  int newTet ();

  Eigen::Vector3d centre_;
  double scale_ = 1.0;  // grid steps per unit
  std::vector<Grid> grid_;
  std::vector<std::array<int, 4>> tets_, neighbours_;
  std::vector<char> alive_;
  std::vector<int> free_, vertex_tet_, created_;
  struct Link  // a face through the new point, by its edge opposite the point
  {
    int a, b, tet, face;
  };
  std::vector<int> cavity_;  // scratch of insert, kept to save allocations
  std::vector<std::pair<int, int>> boundary_;
  std::vector<Link> links_;
  std::vector<std::pair<std::uint32_t, int>> slots_;  // (stamp, link) of the pairing table
  std::uint32_t slot_stamp_ = 0;
  std::vector<std::uint32_t> mark_;  // per tet: stamp of the insertion that tested it
  std::uint32_t stamp_ = 0;
  int hint_ = 0;
  std::uint64_t walk_state_ = 0x9e3779b97f4a7c15ull;  // fixed: the walk, and so the result, is deterministic
};

}  // namespace bayesmesh
