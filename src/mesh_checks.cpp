#include <bayesmesh/mesh_checks.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <unordered_map>

namespace bayesmesh {

namespace {

std::uint64_t key (int a, int b)
{
  return (static_cast<std::uint64_t> (std::min (a, b)) << 32) | static_cast<std::uint32_t> (std::max (a, b));
}

int root (std::vector<int> &parent, int x)
{
  while (parent[x] != x)
    x = parent[x] = parent[parent[x]];
  return x;
}

// Separating-axis test of two triangles: they are disjoint if their projections on some axis (a face normal,
// the cross product of two edges, or an edge normal within a face for coplanar pairs) do not overlap by more
// than a hair (touching is not cutting).
bool trianglesIntersect (const std::array<Eigen::Vector3d, 3> &a, const std::array<Eigen::Vector3d, 3> &b)
{
  const Eigen::Vector3d ea[3] = {a[1] - a[0], a[2] - a[1], a[0] - a[2]};
  const Eigen::Vector3d eb[3] = {b[1] - b[0], b[2] - b[1], b[0] - b[2]};
  std::vector<Eigen::Vector3d> axes = {ea[0].cross (ea[1]), eb[0].cross (eb[1])};
  for (const auto &x : ea)
    for (const auto &y : eb)
      axes.push_back (x.cross (y));
  // Edge normals within each triangle's plane: the axes that separate coplanar triangles.
  for (const auto &x : ea)
    axes.push_back (axes[0].cross (x));
  for (const auto &y : eb)
    axes.push_back (axes[1].cross (y));
  const double scale = std::max ({ea[0].norm (), ea[1].norm (), ea[2].norm (), eb[0].norm (), eb[1].norm (), eb[2].norm ()});
  for (const auto &axis : axes)
  {
    const double len = axis.norm ();
    if (!(len > 1e-12 * scale * scale))
      continue;  // parallel edges: that axis separates nothing the others miss
    const Eigen::Vector3d n = axis / len;
    double a_lo = n.dot (a[0]), a_hi = a_lo, b_lo = n.dot (b[0]), b_hi = b_lo;
    for (int i = 1; i < 3; ++i)
    {
      a_lo = std::min (a_lo, n.dot (a[i]));
      a_hi = std::max (a_hi, n.dot (a[i]));
      b_lo = std::min (b_lo, n.dot (b[i]));
      b_hi = std::max (b_hi, n.dot (b[i]));
    }
    if (a_hi <= b_lo + 1e-9 * scale || b_hi <= a_lo + 1e-9 * scale)
      return false;
  }
  return true;
}

}  // namespace

std::size_t countSelfIntersections (const std::vector<Eigen::Vector3f> &v, const std::vector<std::array<int, 3>> &triangles)
{
  return findSelfIntersections (v, triangles).size ();
}

std::vector<std::pair<std::size_t, std::size_t>> findSelfIntersections (const std::vector<Eigen::Vector3f> &v,
                                                                      const std::vector<std::array<int, 3>> &triangles)
{
  // Bounding boxes sorted along x; only pairs whose boxes overlap are tested.
  struct Box
  {
    Eigen::Vector3f lo, hi;
    std::size_t t;
  };
  std::vector<Box> boxes;
  for (std::size_t t = 0; t < triangles.size (); ++t)
  {
    const auto &tri = triangles[t];
    boxes.push_back ({v[tri[0]].cwiseMin (v[tri[1]]).cwiseMin (v[tri[2]]), v[tri[0]].cwiseMax (v[tri[1]]).cwiseMax (v[tri[2]]), t});
  }
  std::sort (boxes.begin (), boxes.end (), [] (const Box &a, const Box &b) { return a.lo.x () < b.lo.x (); });
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t i = 0; i < boxes.size (); ++i)
    for (std::size_t j = i + 1; j < boxes.size () && boxes[j].lo.x () <= boxes[i].hi.x (); ++j)
    {
      const Box &a = boxes[i], &b = boxes[j];
      if ((a.lo.array () > b.hi.array ()).any () || (b.lo.array () > a.hi.array ()).any ())
        continue;
      const auto &ta = triangles[a.t], &tb = triangles[b.t];
      bool shared = false;
      for (const int x : ta)
        for (const int y : tb)
          shared = shared || x == y;
      if (shared)
        continue;
      const std::array<Eigen::Vector3d, 3> pa = {v[ta[0]].cast<double> (), v[ta[1]].cast<double> (), v[ta[2]].cast<double> ()};
      const std::array<Eigen::Vector3d, 3> pb = {v[tb[0]].cast<double> (), v[tb[1]].cast<double> (), v[tb[2]].cast<double> ()};
      if (trianglesIntersect (pa, pb))
        pairs.emplace_back (std::min (a.t, b.t), std::max (a.t, b.t));
    }
  std::sort (pairs.begin (), pairs.end ());
  return pairs;
}

MeshReport checkMesh (const std::vector<Eigen::Vector3f> &v, const std::vector<std::array<int, 3>> &triangles)
{
  MeshReport r;
  r.triangles = triangles.size ();
  struct EdgeUse
  {
    int count = 0, forward = 0;  // forward: runs from the smaller index to the larger
  };
  std::unordered_map<std::uint64_t, EdgeUse> edges;
  std::vector<std::vector<int>> around (v.size ());
  std::vector<int> parent (triangles.size ());
  std::iota (parent.begin (), parent.end (), 0);
  std::unordered_map<std::uint64_t, int> first_triangle;
  for (std::size_t t = 0; t < triangles.size (); ++t)
  {
    const auto &tri = triangles[t];
    const double area = (v[tri[1]] - v[tri[0]]).cross (v[tri[2]] - v[tri[0]]).norm ();
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] || !(area > 0.0))
      ++r.degenerate_triangles;
    for (int e = 0; e < 3; ++e)
    {
      const int a = tri[e], b = tri[(e + 1) % 3];
      EdgeUse &use = edges[key (a, b)];
      ++use.count;
      use.forward += a < b;
      around[a].push_back (static_cast<int> (t));
      const auto it = first_triangle.emplace (key (a, b), static_cast<int> (t)).first;
      parent[root (parent, static_cast<int> (t))] = root (parent, it->second);
    }
  }
  r.edges = edges.size ();
  for (const auto &e : edges)
  {
    r.non_manifold_edges += e.second.count > 2;
    r.boundary_edges += e.second.count == 1;
    r.inconsistent_edges += e.second.count == 2 && e.second.forward != 1;
  }
  std::size_t used = 0;
  for (std::size_t i = 0; i < v.size (); ++i)
  {
    auto &list = around[i];
    std::sort (list.begin (), list.end ());
    list.erase (std::unique (list.begin (), list.end ()), list.end ());
    if (list.empty ())
    {
      ++r.isolated_vertices;
      continue;
    }
    ++used;
    // One fan: the triangles at the vertex are connected through the edges at the vertex.
    std::vector<int> group (list.size ());
    std::iota (group.begin (), group.end (), 0);
    for (std::size_t s = 0; s < list.size (); ++s)
      for (std::size_t t = s + 1; t < list.size (); ++t)
      {
        int shared = 0;
        for (const int a : triangles[list[s]])
          for (const int b : triangles[list[t]])
            shared += a == b && a != static_cast<int> (i);
        if (shared)
          group[root (group, static_cast<int> (s))] = root (group, static_cast<int> (t));
      }
    std::size_t roots = 0;
    for (std::size_t s = 0; s < list.size (); ++s)
      roots += root (group, static_cast<int> (s)) == static_cast<int> (s);
    r.non_fan_vertices += roots > 1;
  }
  r.vertices = used;
  for (std::size_t t = 0; t < triangles.size (); ++t)
    r.components += root (parent, static_cast<int> (t)) == static_cast<int> (t);
  r.euler = static_cast<long> (used) - static_cast<long> (r.edges) + static_cast<long> (r.triangles);
  r.intersecting_pairs = countSelfIntersections (v, triangles);
  return r;
}

}  // namespace bayesmesh
