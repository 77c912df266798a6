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

}  // namespace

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
  return r;
}

}  // namespace bayesmesh
