#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/neighbours.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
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
  std::array<Eigen::Vector3d, 17> axes;
  axes[0] = ea[0].cross (ea[1]);
  axes[1] = eb[0].cross (eb[1]);
  int count = 2;
  for (const auto &x : ea)
    for (const auto &y : eb)
      axes[count++] = x.cross (y);
  // Edge normals within each triangle's plane: the axes that separate coplanar triangles.
  for (const auto &x : ea)
    axes[count++] = axes[0].cross (x);
  for (const auto &y : eb)
    axes[count++] = axes[1].cross (y);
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
                                                                      const std::vector<std::array<int, 3>> &triangles,
                                                                      const std::vector<char> &only, int threads)
{
  constexpr std::size_t kChunk = 256;  // triangles a thread takes at a time
  // A uniform grid of cells about as large as a triangle's bounding box: each triangle is listed in the cells
  // its box meets, and only triangles sharing a cell are tested (linear in the triangles, where a sweep along
  // one axis tests every pair in a slab across the whole mesh).
  struct Box
  {
    Eigen::Vector3f lo, hi;
  };
  const std::size_t count = triangles.size ();
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  if (count < 2)
    return pairs;
  std::vector<Box> boxes (count);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant (std::numeric_limits<float>::infinity ()), hi = -lo;
  double extent = 0.0;
  for (std::size_t t = 0; t < count; ++t)
  {
    const auto &tri = triangles[t];
    boxes[t] = {v[tri[0]].cwiseMin (v[tri[1]]).cwiseMin (v[tri[2]]), v[tri[0]].cwiseMax (v[tri[1]]).cwiseMax (v[tri[2]])};
    lo = lo.cwiseMin (boxes[t].lo);
    hi = hi.cwiseMax (boxes[t].hi);
    extent += (boxes[t].hi - boxes[t].lo).maxCoeff ();
  }
  // Cells no smaller than the mean box, nor so small that the grid has more than about 2^20 per axis.
  const float cell = std::max ({static_cast<float> (extent / static_cast<double> (count)),
                                (hi - lo).maxCoeff () * 1e-6f, std::numeric_limits<float>::min ()});
  auto cellOf = [&] (const Eigen::Vector3f &p) {
    return ((p - lo) / cell).array ().floor ().cast<std::int64_t> ().cwiseMax (0).cwiseMin ((1 << 20) - 1).eval ();
  };
  auto keyOf = [] (std::int64_t x, std::int64_t y, std::int64_t z) {
    return static_cast<std::uint64_t> (x) << 40 | static_cast<std::uint64_t> (y) << 20 | static_cast<std::uint64_t> (z);
  };
  std::vector<std::pair<std::uint64_t, std::uint32_t>> entries;  // (cell, triangle)
  for (std::size_t t = 0; t < count; ++t)
  {
    const auto a = cellOf (boxes[t].lo), b = cellOf (boxes[t].hi);
    for (std::int64_t x = a[0]; x <= b[0]; ++x)
      for (std::int64_t y = a[1]; y <= b[1]; ++y)
        for (std::int64_t z = a[2]; z <= b[2]; ++z)
          entries.push_back ({keyOf (x, y, z), static_cast<std::uint32_t> (t)});
  }
  std::sort (entries.begin (), entries.end ());
  auto tested = [&] (std::size_t t) { return only.empty () || only[t]; };
  // One chunk's worth on one thread: a team's start and barrier cost more than such a check, and on a loaded
  // machine much more (MeshChecks.GridFindsEveryCuttingPair, 80,000 two-triangle checks beside a two-thread run:
  // over 600 s against 1.4 s).
  const int team = count > kChunk ? threadCount (threads) : 1;
#pragma omp parallel num_threads(team)
  {
    std::vector<std::pair<std::size_t, std::size_t>> found;
#pragma omp for schedule(dynamic, kChunk)
    for (long long ti = 0; ti < static_cast<long long> (count); ++ti)
    {
      const std::size_t t = static_cast<std::size_t> (ti);
      if (!tested (t))
        continue;
      const Box &a = boxes[t];
      const auto &ta = triangles[t];
      const std::array<Eigen::Vector3d, 3> pa = {v[ta[0]].cast<double> (), v[ta[1]].cast<double> (), v[ta[2]].cast<double> ()};
      const auto c0 = cellOf (a.lo), c1 = cellOf (a.hi);
      for (std::int64_t x = c0[0]; x <= c1[0]; ++x)
        for (std::int64_t y = c0[1]; y <= c1[1]; ++y)
          for (std::int64_t z = c0[2]; z <= c1[2]; ++z)
          {
            const std::uint64_t k = keyOf (x, y, z);
            for (auto it = std::lower_bound (entries.begin (), entries.end (), std::make_pair (k, std::uint32_t (0)));
                 it != entries.end () && it->first == k; ++it)
            {
              const std::size_t u = it->second;
              if (u == t || (u < t && tested (u)))
                continue;  // (each pair once, from its smaller tested triangle; repeats across cells go below)
              const Box &b = boxes[u];
              if ((a.lo.array () > b.hi.array ()).any () || (b.lo.array () > a.hi.array ()).any ())
                continue;
              const auto &tb = triangles[u];
              bool shared = false;
              for (const int i : ta)
                for (const int j : tb)
                  shared = shared || i == j;
              if (shared)
                continue;
              const std::array<Eigen::Vector3d, 3> pb = {v[tb[0]].cast<double> (), v[tb[1]].cast<double> (), v[tb[2]].cast<double> ()};
              if (trianglesIntersect (pa, pb))
                found.emplace_back (std::min (t, u), std::max (t, u));
            }
          }
    }
#pragma omp critical
    pairs.insert (pairs.end (), found.begin (), found.end ());
  }
  std::sort (pairs.begin (), pairs.end ());
  pairs.erase (std::unique (pairs.begin (), pairs.end ()), pairs.end ());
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
