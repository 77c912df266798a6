#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/mesh_sharpening.h>
#include <bayesmesh/neighbours.h>
#include <bayesmesh/sphere_cover.h>

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <unordered_map>

namespace bayesmesh {

namespace {

using Triangle = std::array<int, 3>;

constexpr std::size_t kMinComponentTriangles = 8;
// Closed components under this share of the largest one's area are refill bubbles, not objects.
constexpr double kMinClosedFragment = 1e-3;
// A loop this short on a closed surface is a hole whatever its turn, which bent over a crease is unreliable.
constexpr std::size_t kAlwaysHoleEdges = 8;
constexpr float kPi = 3.14159265f;
// Faces apart by more than 45 degrees meet at a crease.
constexpr float kCreaseCos = 0.7071f;

std::uint64_t edgeKey (int a, int b)
{
  if (a > b)
    std::swap (a, b);
  return (static_cast<std::uint64_t> (a) << 32) | static_cast<std::uint32_t> (b);
}

// (18): ratio of the longest to the shortest edge.
float fairness (const Triangle &t, const std::vector<Eigen::Vector3f> &v)
{
  const float a = (v[t[0]] - v[t[1]]).norm (), b = (v[t[1]] - v[t[2]]).norm (), c = (v[t[2]] - v[t[0]]).norm ();
  const float shortest = std::min ({a, b, c});
  return shortest > 0.0f ? std::max ({a, b, c}) / shortest : std::numeric_limits<float>::infinity ();
}

Eigen::Vector3f areaNormal (const Triangle &t, const std::vector<Eigen::Vector3f> &v)
{
  return (v[t[1]] - v[t[0]]).cross (v[t[2]] - v[t[0]]);  // twice the area, along the normal
}

class TriangleSet
{
public:
  TriangleSet (std::vector<Triangle> triangles, std::size_t vertices)
    : tris_ (std::move (triangles)), alive_ (tris_.size (), 1), by_vertex_ (vertices)
  {
    for (std::size_t t = 0; t < tris_.size (); ++t)
      index (t);
  }

  std::size_t add (const Triangle &t)
  {
    tris_.push_back (t);
    alive_.push_back (1);
    index (tris_.size () - 1);
    return tris_.size () - 1;
  }
  /** Makes room for one more vertex (its index is the previous count). */
  void addVertex () { by_vertex_.emplace_back (); }
  void kill (std::size_t t) { alive_[t] = 0; }
  bool alive (std::size_t t) const { return alive_[t] != 0; }
  const Triangle &operator[] (std::size_t t) const { return tris_[t]; }
  Triangle &operator[] (std::size_t t) { return tris_[t]; }
  std::size_t size () const { return tris_.size (); }

  std::vector<std::size_t> onEdge (int a, int b) const
  {
    std::vector<std::size_t> out;
    const auto it = by_edge_.find (edgeKey (a, b));
    if (it != by_edge_.end ())
      for (const auto t : it->second)
        if (alive_[t])
          out.push_back (t);
    return out;
  }
  std::vector<std::size_t> atVertex (int v) const
  {
    std::vector<std::size_t> out;
    for (const auto t : by_vertex_[v])
      if (alive_[t])
        out.push_back (t);
    return out;
  }
  const std::unordered_map<std::uint64_t, std::vector<std::size_t>> &edges () const { return by_edge_; }

private:
  void index (std::size_t t)
  {
    const Triangle &tri = tris_[t];
    for (int e = 0; e < 3; ++e)
    {
      by_edge_[edgeKey (tri[e], tri[(e + 1) % 3])].push_back (t);
      by_vertex_[tri[e]].push_back (t);
    }
  }

  std::vector<Triangle> tris_;
  std::vector<char> alive_;
  std::vector<std::vector<std::size_t>> by_vertex_;
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> by_edge_;
};

// The boundary loops, each walked against its triangles' direction (b -> a for a boundary half-edge a -> b);
// a loop is simple when no vertex on it starts two boundary edges.
struct BoundaryLoop
{
  std::vector<int> vertices;
  bool simple = true;
};

std::vector<BoundaryLoop> boundaryLoops (const TriangleSet &tris)
{
  std::unordered_map<int, int> hole_next;
  std::unordered_map<int, int> starts;
  for (std::size_t t = 0; t < tris.size (); ++t)
  {
    if (!tris.alive (t))
      continue;
    for (int e = 0; e < 3; ++e)
    {
      const int a = tris[t][e], b = tris[t][(e + 1) % 3];
      if (tris.onEdge (a, b).size () == 1)
      {
        hole_next[b] = a;
        ++starts[b];
      }
    }
  }
  // Walk from the smallest unvisited start, so that the loops' order does not depend on the hash map.
  std::vector<int> begins;
  for (const auto &entry : hole_next)
    begins.push_back (entry.first);
  std::sort (begins.begin (), begins.end ());
  std::unordered_map<int, char> walked;
  std::vector<BoundaryLoop> loops;
  for (const int begin : begins)
  {
    if (walked.count (begin))
      continue;
    BoundaryLoop loop;
    int v = begin;
    while (!walked.count (v))
    {
      walked[v] = 1;
      loop.vertices.push_back (v);
      loop.simple = loop.simple && starts[v] == 1;
      const auto it = hole_next.find (v);
      if (it == hole_next.end ())
      {
        loop.simple = false;
        break;
      }
      v = it->second;
    }
    loop.simple = loop.simple && v == loop.vertices.front () && loop.vertices.size () >= 3;
    loops.push_back (std::move (loop));
  }
  return loops;
}

// The area of the triangles connected to triangle \a seed through edges.
double componentArea (const TriangleSet &tris, const std::vector<Eigen::Vector3f> &vertex, std::size_t seed)
{
  std::vector<char> seen (tris.size (), 0);
  std::vector<std::size_t> stack = {seed};
  seen[seed] = 1;
  double area = 0.0;
  while (!stack.empty ())
  {
    const std::size_t t = stack.back ();
    stack.pop_back ();
    area += 0.5 * areaNormal (tris[t], vertex).norm ();
    for (int e = 0; e < 3; ++e)
      for (const auto u : tris.onEdge (tris[t][e], tris[t][(e + 1) % 3]))
        if (!seen[u])
        {
          seen[u] = 1;
          stack.push_back (u);
        }
  }
  return area;
}

// A hole or the border of an open surface? Walked against its triangles, a hole's loop turns with the surface's
// normal (its filling faces the way its neighbours do); the outer border of an open patch turns against it, and
// filling it would fold a second sheet over the patch. A border also spans much of its surface (a flat patch's
// the whole area, a half cylinder's 2 / pi of it), so a loop that turns against the surface but spans under a
// tenth of its component is a hole in a bend (measured on the dragon: one such loop of 18 edges, spanning 0.4 %
// of the body). \a facing gets the neighbours' summed area normals.
bool turnsLikeAHole (const std::vector<int> &loop, const TriangleSet &tris, const std::vector<Eigen::Vector3f> &vertex,
                     Eigen::Vector3f &facing)
{
  Eigen::Vector3f turn = Eigen::Vector3f::Zero ();
  facing = Eigen::Vector3f::Zero ();
  std::size_t any = tris.size ();
  for (std::size_t i = 0; i < loop.size (); ++i)
  {
    const int a = loop[i], b = loop[(i + 1) % loop.size ()];
    turn += vertex[a].cross (vertex[b]);
    for (const auto t : tris.onEdge (a, b))
    {
      facing += areaNormal (tris[t], vertex);
      any = t;
    }
  }
  if (loop.size () <= kAlwaysHoleEdges || turn.dot (facing) > 0.0f)
    return true;
  return any < tris.size () && 0.5 * turn.norm () < 0.1 * componentArea (tris, vertex, any);
}

// The triangle t with edge a-b as its first edge, in its own direction (a, b, c), or false if it has no a -> b.
bool rotateToEdge (const Triangle &t, int a, int b, Triangle &out)
{
  for (int e = 0; e < 3; ++e)
    if (t[e] == a && t[(e + 1) % 3] == b)
    {
      out = {a, b, t[(e + 2) % 3]};
      return true;
    }
  return false;
}

float angleAt (const Eigen::Vector3f &apex, const Eigen::Vector3f &p, const Eigen::Vector3f &q)
{
  const Eigen::Vector3f u = p - apex, v = q - apex;
  return std::atan2 (u.cross (v).norm (), u.dot (v));
}

// Large holes subdivided to the surrounding density (after Liepa 2003, own implementation): a fill triangle is
// split at its centroid while the centroid is farther than the local edge length / sqrt 2 from each of its
// corners, the local edge length of a new vertex being the mean of the triangle's corners' and that of a loop
// vertex the mean length of its edges outside the fill; after each round the fill's interior edges are flipped
// until every one is locally Delaunay (opposite angles summing to at most pi). The new vertices then relax to the
// mean of their neighbours (umbrella fairing, the loop held fixed), so the patch spans the hole smoothly instead
// of lying in the plane of its first ears. \a patch: the fill's triangles; grows with the new ones.
void refineFill (TriangleSet &tris, std::vector<Eigen::Vector3f> &vertex, std::vector<Eigen::Vector3f> &vertex_normal,
                 std::vector<std::size_t> &patch, const std::vector<int> &loop)
{
  std::unordered_map<int, float> scale;  // local edge length
  std::vector<char> in_patch (tris.size (), 0);
  for (const auto t : patch)
    in_patch[t] = 1;
  auto inPatch = [&] (std::size_t t) { return t < in_patch.size () && in_patch[t]; };
  for (const int v : loop)
  {
    float sum = 0.0f;
    int count = 0;
    for (const auto t : tris.atVertex (v))
      if (!inPatch (t))
        for (int e = 0; e < 3; ++e)
          if (tris[t][e] == v)
          {
            // Each edge at v is seen from both of its triangles: counted twice, the mean is the same.
            sum += (vertex[tris[t][(e + 1) % 3]] - vertex[v]).norm () + (vertex[tris[t][(e + 2) % 3]] - vertex[v]).norm ();
            count += 2;
          }
    if (count == 0)
      return;  // a loop vertex with no triangle outside the fill: no density to match
    scale[v] = sum / static_cast<float> (count);
  }
  // A fill across a crease is left as it is: new vertices there would be faired onto the chord between the two
  // faces, off the surface (measured: a box hole next to an edge got a vertex 1.3 % of the diagonal inside the
  // box). Along the loop, the faces outside the fill turn gradually on a smooth part and jump at a crease.
  std::vector<Eigen::Vector3f> outside (loop.size (), Eigen::Vector3f::Zero ());
  for (std::size_t i = 0; i < loop.size (); ++i)
    for (const auto t : tris.onEdge (loop[i], loop[(i + 1) % loop.size ()]))
      if (!inPatch (t))
        outside[i] = areaNormal (tris[t], vertex).normalized ();
  for (std::size_t i = 0; i < loop.size (); ++i)
    if (outside[i].dot (outside[(i + 1) % loop.size ()]) < kCreaseCos)
      return;
  auto addToPatch = [&] (const Triangle &tri) {
    const std::size_t t = tris.add (tri);
    in_patch.resize (tris.size (), 0);
    in_patch[t] = 1;
    patch.push_back (t);
    return t;
  };
  // Flips interior edge a-b of the patch when it is not locally Delaunay; returns whether it did.
  auto relax = [&] (int a, int b) {
    const std::vector<std::size_t> on = tris.onEdge (a, b);
    if (on.size () != 2 || !inPatch (on[0]) || !inPatch (on[1]))
      return false;
    Triangle t1, t2;
    std::size_t s1 = on[0], s2 = on[1];
    if (!rotateToEdge (tris[s1], a, b, t1))
      std::swap (s1, s2);
    if (!rotateToEdge (tris[s1], a, b, t1) || !rotateToEdge (tris[s2], b, a, t2))
      return false;
    const int c = t1[2], d = t2[2];
    if (c == d || !tris.onEdge (c, d).empty ())
      return false;
    if (angleAt (vertex[c], vertex[a], vertex[b]) + angleAt (vertex[d], vertex[a], vertex[b]) <= kPi + 1e-4f)
      return false;
    tris.kill (s1);
    tris.kill (s2);
    addToPatch ({a, d, c});
    addToPatch ({d, b, c});
    return true;
  };
  auto relaxAll = [&] {
    for (int pass = 0; pass < 20; ++pass)
    {
      bool flipped = false;
      const std::vector<std::size_t> current = patch;
      for (const auto t : current)
        if (tris.alive (t))
          for (int e = 0; e < 3 && tris.alive (t); ++e)
            flipped = relax (tris[t][e], tris[t][(e + 1) % 3]) || flipped;
      if (!flipped)
        return;
    }
  };

  const std::size_t first_new = vertex.size ();
  const float sqrt2 = std::sqrt (2.0f);
  for (int round = 0; round < 30; ++round)
  {
    bool split = false;
    const std::vector<std::size_t> current = patch;
    for (const auto t : current)
    {
      if (!tris.alive (t))
        continue;
      const Triangle tri = tris[t];
      const Eigen::Vector3f centre = (vertex[tri[0]] + vertex[tri[1]] + vertex[tri[2]]) / 3.0f;
      const float centre_scale = (scale[tri[0]] + scale[tri[1]] + scale[tri[2]]) / 3.0f;
      bool large = true;
      for (const int v : tri)
      {
        const float d = sqrt2 * (centre - vertex[v]).norm ();
        large = large && d > centre_scale && d > scale[v];
      }
      if (!large)
        continue;
      const int nv = static_cast<int> (vertex.size ());
      vertex.push_back (centre);
      vertex_normal.push_back (areaNormal (tri, vertex).normalized ());
      tris.addVertex ();
      scale[nv] = centre_scale;
      tris.kill (t);
      for (int e = 0; e < 3; ++e)
        addToPatch ({tri[e], tri[(e + 1) % 3], nv});
      for (int e = 0; e < 3; ++e)
        relax (tri[e], tri[(e + 1) % 3]);
      split = true;
    }
    if (!split)
      break;
    relaxAll ();
  }
  if (vertex.size () == first_new)
    return;

  // Umbrella fairing of the new vertices (Jacobi: the result does not depend on their order).
  std::vector<std::vector<int>> ring (vertex.size () - first_new);
  for (const auto t : patch)
    if (tris.alive (t))
      for (int e = 0; e < 3; ++e)
      {
        const int v = tris[t][e], w = tris[t][(e + 1) % 3];
        if (v >= static_cast<int> (first_new))
          ring[v - first_new].push_back (w);
        if (w >= static_cast<int> (first_new))
          ring[w - first_new].push_back (v);
      }
  std::vector<Eigen::Vector3f> next (ring.size ());
  for (int it = 0; it < 50; ++it)
  {
    for (std::size_t i = 0; i < ring.size (); ++i)
    {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero ();
      for (const int w : ring[i])
        sum += vertex[w];
      next[i] = ring[i].empty () ? vertex[first_new + i] : Eigen::Vector3f (sum / static_cast<float> (ring[i].size ()));
    }
    for (std::size_t i = 0; i < ring.size (); ++i)
      vertex[first_new + i] = next[i];
  }
  for (const auto t : patch)
    if (tris.alive (t))
      for (const int v : tris[t])
        if (v >= static_cast<int> (first_new))
          vertex_normal[v] = areaNormal (tris[t], vertex).normalized ();
}

// Each point's sphere: the one whose centre (3 floats each in \a centres) is nearest, within \a r_max; -1 for none.
std::vector<int> nearestCentres (const std::vector<Eigen::Vector3f> &points, std::vector<float> centres, float r_max)
{
  const std::size_t m = centres.size () / 3;
  std::vector<int> label (points.size (), -1);
  // Each point belongs to the sphere whose centre is nearest: the Voronoi diagram of the centres, restricted to
  // the sampled surface. (A power diagram, |p - c|^2 - r^2, let the large spheres of flat faces swallow the
  // cells of the small ones along the edges: measured on a noisy box, 111 boundary edges left against 324.)
  {
    // One batched nearest-centre query per point (a radius query of the largest sphere's radius per point took
    // most of the mesher's time on large flat parts, where many centres fall within it).
    flann::Matrix<float> data (centres.data (), m, 3);
    flann::KDTreeSingleIndex<flann::L2_Simple<float>> index (data, flann::KDTreeSingleIndexParams (15, false));
    index.buildIndex ();
    flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
    params.cores = threadCount (0);
    std::vector<float> query (3 * points.size ());
    for (std::size_t i = 0; i < points.size (); ++i)
      std::copy (points[i].data (), points[i].data () + 3, &query[3 * i]);
    std::vector<float> d2 (points.size ());
    flann::Matrix<float> queries (query.data (), points.size (), 3);
    flann::Matrix<int> nearest (label.data (), points.size (), 1);
    flann::Matrix<float> distances (d2.data (), points.size (), 1);
    index.knnSearch (queries, nearest, distances, 1, params);
    for (std::size_t i = 0; i < points.size (); ++i)
      if (!(d2[i] <= r_max * r_max))
        label[i] = -1;
  }
  return label;
}

// The spheres' neighbour graph (sorted lists), with one diagonal of every four-cell quad dropped.
std::vector<std::vector<int>> sphereNeighbours (const std::vector<Eigen::Vector3f> &points, const std::vector<int> &label,
                                                const std::vector<Eigen::Vector3f> &vertex)
{
  const int m = static_cast<int> (vertex.size ());
  // Spheres are neighbours when neighbouring points belong to them; the triangles are the graph's 3-cycles.
  std::vector<std::vector<int>> adjacent (m);
  {
    std::vector<float> xyz;
    xyz.reserve (3 * points.size ());
    for (const auto &p : points)
      xyz.insert (xyz.end (), {p.x (), p.y (), p.z ()});
    forEachNearestNeighbours (xyz, 6, 0, [&] (std::size_t u, const int *nb, const float *, int count) {
      for (int j = 0; j < count; ++j)
      {
        const int a = label[u], b = label[nb[j]];
        if (a >= 0 && b >= 0 && a != b)
        {
          adjacent[a].push_back (b);
          adjacent[b].push_back (a);
        }
      }
    });
    for (auto &list : adjacent)
    {
      std::sort (list.begin (), list.end ());
      list.erase (std::unique (list.begin (), list.end ()), list.end ());
    }
  }
  // Where four cells meet at a point both diagonals of their quad are neighbours (a K4 in the graph), and the
  // four 3-cycles fold over each other. Drop each K4's longest edge, which is a diagonal, until none is left.
  auto connected = [&] (int a, int b) { return std::binary_search (adjacent[a].begin (), adjacent[a].end (), b); };
  auto disconnect = [&] (int a, int b) {
    adjacent[a].erase (std::lower_bound (adjacent[a].begin (), adjacent[a].end (), b));
    adjacent[b].erase (std::lower_bound (adjacent[b].begin (), adjacent[b].end (), a));
  };
  for (bool changed = true; changed;)
  {
    changed = false;
    for (int a = 0; a < m; ++a)
      for (std::size_t ib = 0; ib < adjacent[a].size (); ++ib)
      {
        const int b = adjacent[a][ib];
        if (b < a)
          continue;
        std::vector<int> common;
        std::set_intersection (adjacent[a].begin (), adjacent[a].end (), adjacent[b].begin (), adjacent[b].end (),
                               std::back_inserter (common));
        for (std::size_t i = 0; i < common.size () && !changed; ++i)
          for (std::size_t j = i + 1; j < common.size () && !changed; ++j)
          {
            const int c = common[i], d = common[j];
            if (!connected (c, d))
              continue;
            const int q[4] = {a, b, c, d};
            int ea = a, eb = b;
            float longest = -1.0f;
            for (int x = 0; x < 4; ++x)
              for (int y = x + 1; y < 4; ++y)
              {
                const float len = (vertex[q[x]] - vertex[q[y]]).squaredNorm ();
                if (len > longest)
                {
                  longest = len;
                  ea = q[x];
                  eb = q[y];
                }
              }
            disconnect (ea, eb);
            changed = true;
          }
        if (changed)
          break;
      }
  }
  return adjacent;
}

// The triangles: the 3-cycles of the graph.
std::vector<Triangle> threeCycles (const std::vector<std::vector<int>> &adjacent)
{
  const int m = static_cast<int> (adjacent.size ());
  std::vector<Triangle> candidates;
  for (int a = 0; a < m; ++a)
    for (const int b : adjacent[a])
      if (b > a)
        for (const int c : adjacent[b])
          if (c > b && std::binary_search (adjacent[a].begin (), adjacent[a].end (), c))
            candidates.push_back ({a, b, c});
  return candidates;
}

// The steps of meshSphereCover after the graph, on its candidate triangles: cleanup to a manifold (16)-(18),
// orientation, folds, holes, creases, self-intersections, outward facing, fragments, and the output.
class CoverRepair
{
public:
  CoverRepair (std::vector<Eigen::Vector3f> vertices, std::vector<Eigen::Vector3f> normals, std::vector<Triangle> candidates,
               const CoverMeshOptions &options, CoverMesh &result)
    : o (options), mesh (result), vertex (std::move (vertices)), vertex_normal (std::move (normals)),
      tris (std::move (candidates), vertex.size ())
  {
    // Vertices on one crease line can form 3-cycles of no area: never a face.
    {
      Eigen::Vector3f lo = vertex[0], hi = vertex[0];
      for (const auto &p : vertex)
      {
        lo = lo.cwiseMin (p);
        hi = hi.cwiseMax (p);
      }
      diagonal2 = (hi - lo).squaredNorm ();
    }
  }

  void run ();

private:
  bool degenerate (const Triangle &t) const { return areaNormal (t, vertex).norm () <= 1e-10f * diagonal2; }
  // (16)-(17): D of a triangle = the worst |n(i) . N| over its vertices; (18) its fairness.
  float normalDeviation (std::size_t t) const;
  bool worse (std::size_t s, std::size_t t) const;  // rejected rings first, then the less fair
  void cleanup ();
  void orient ();
  void removeFolds ();
  void fillHoles ();
  void sharpen ();
  void removeIntersections ();
  void faceOutward ();
  void dropFragments ();
  void reportOpenLoops ();
  void output ();

  const CoverMeshOptions &o;
  CoverMesh &mesh;
  std::vector<Eigen::Vector3f> vertex, vertex_normal;
  TriangleSet tris;
  float diagonal2 = 0.0f;
  std::vector<int> component;  // per triangle, from orient ()
  int components = 0;
};

float CoverRepair::normalDeviation (std::size_t t) const
{
  const Eigen::Vector3f n = areaNormal (tris[t], vertex).normalized ();
  float d = 1.0f;
  for (const int v : tris[t])
    d = std::min (d, std::abs (n.dot (vertex_normal[v])));
  return d;
}

bool CoverRepair::worse (std::size_t s, std::size_t t) const
{
  const bool rs = normalDeviation (s) < 0.8f, rt = normalDeviation (t) < 0.8f;
  if (rs != rt)
    return rs;
  return fairness (tris[s], vertex) > fairness (tris[t], vertex);
}

void CoverRepair::cleanup ()
{
  for (int pass = 0; pass < 3; ++pass)
  {
    // Edges with more than two triangles keep the two best.
    for (const auto &entry : tris.edges ())
    {
      std::vector<std::size_t> on;
      for (const auto t : entry.second)
        if (tris.alive (t))
          on.push_back (t);
      if (on.size () <= 2)
        continue;
      std::sort (on.begin (), on.end (), [&] (std::size_t s, std::size_t t) { return worse (t, s); });
      for (std::size_t j = 2; j < on.size (); ++j)
        tris.kill (on[j]);
    }
    // A vertex keeps one fan: of the groups of its triangles connected through edges at the vertex, the
    // largest (ties: the fairest).
    for (int v = 0; v < static_cast<int> (vertex.size ()); ++v)
    {
      const std::vector<std::size_t> around = tris.atVertex (v);
      if (around.size () < 2)
        continue;
      std::vector<int> group (around.size (), -1);
      int groups = 0;
      for (std::size_t s = 0; s < around.size (); ++s)
      {
        if (group[s] >= 0)
          continue;
        std::vector<std::size_t> stack{s};
        group[s] = groups;
        while (!stack.empty ())
        {
          const std::size_t cur = stack.back ();
          stack.pop_back ();
          for (std::size_t t = 0; t < around.size (); ++t)
          {
            if (group[t] >= 0)
              continue;
            int shared = 0;
            for (const int a : tris[around[cur]])
              for (const int b : tris[around[t]])
                shared += a == b && a != v;
            if (shared > 0)
            {
              group[t] = groups;
              stack.push_back (t);
            }
          }
        }
        ++groups;
      }
      if (groups < 2)
        continue;
      std::vector<int> size (groups, 0);
      for (const int g : group)
        ++size[g];
      const int keep = static_cast<int> (std::max_element (size.begin (), size.end ()) - size.begin ());
      for (std::size_t s = 0; s < around.size (); ++s)
        if (group[s] != keep)
          tris.kill (around[s]);
    }
  }
}

// Consistent orientation: across every edge, the two triangles run it in opposite directions.
void CoverRepair::orient ()
{
  component.assign (tris.size (), -1);
  components = 0;
  for (std::size_t seed = 0; seed < tris.size (); ++seed)
  {
    if (!tris.alive (seed) || component[seed] >= 0)
      continue;
    std::queue<std::size_t> queue;
    queue.push (seed);
    component[seed] = components;
    while (!queue.empty ())
    {
      const std::size_t t = queue.front ();
      queue.pop ();
      for (int e = 0; e < 3; ++e)
      {
        const int a = tris[t][e], b = tris[t][(e + 1) % 3];
        for (const auto u : tris.onEdge (a, b))
        {
          if (u == t || component[u] >= 0)
            continue;
          // u must run b -> a; if it runs a -> b, flip it.
          Triangle &tu = tris[u];
          for (int f = 0; f < 3; ++f)
            if (tu[f] == a && tu[(f + 1) % 3] == b)
            {
              std::swap (tu[1], tu[2]);
              break;
            }
          component[u] = components;
          queue.push (u);
        }
      }
    }
    ++components;
  }
}

// An edge whose two triangles run it the same way after orienting marks a fold: the worse of the two goes.
void CoverRepair::removeFolds ()
{
  for (const auto &entry : tris.edges ())
  {
    std::vector<std::size_t> on;
    for (const auto t : entry.second)
      if (tris.alive (t))
        on.push_back (t);
    if (on.size () != 2)
      continue;
    const int a = static_cast<int> (entry.first >> 32), b = static_cast<int> (entry.first & 0xffffffffu);
    int forward = 0;
    for (const auto t : on)
      for (int e = 0; e < 3; ++e)
        forward += tris[t][e] == a && tris[t][(e + 1) % 3] == b;
    if (forward != 1)
      tris.kill (worse (on[0], on[1]) ? on[0] : on[1]);
  }
}

void CoverRepair::fillHoles ()
{
  // Holes: boundary loops, filled by ear clipping (fairest ear first); too long ones and open borders stay.
  for (BoundaryLoop &boundary : boundaryLoops (tris))
  {
    std::vector<int> &loop = boundary.vertices;
    Eigen::Vector3f facing;
    if (!boundary.simple || static_cast<int> (loop.size ()) > o.max_hole_edges ||
        !turnsLikeAHole (loop, tris, vertex, facing))
      continue;
    // Ear clipping in the loop's plane (normal: the facing of its neighbours): an ear must be convex there and
    // hold no other loop vertex, or its triangle would cut the others; the fairest (18) such ear goes first.
    // Where none is left the fairest ear that only keeps the mesh manifold is taken.
    const Eigen::Vector3f plane_n = facing.normalized ();
    const Eigen::Vector3f axis_u = plane_n.unitOrthogonal (), axis_v = plane_n.cross (axis_u);
    auto flat = [&] (int v) { return Eigen::Vector2f (axis_u.dot (vertex[v]), axis_v.dot (vertex[v])); };
    auto cross2 = [] (const Eigen::Vector2f &a, const Eigen::Vector2f &b) { return a.x () * b.y () - a.y () * b.x (); };
    const std::vector<int> whole_loop = loop;
    std::vector<std::size_t> patch;
    while (loop.size () > 3)
    {
      std::size_t best = loop.size (), fallback = loop.size ();
      float best_fair = std::numeric_limits<float>::infinity (), fallback_fair = best_fair;
      for (std::size_t i = 0; i < loop.size (); ++i)
      {
        const int prev = loop[(i + loop.size () - 1) % loop.size ()], next = loop[(i + 1) % loop.size ()];
        if (!tris.onEdge (prev, next).empty () || degenerate ({prev, loop[i], next}))
          continue;  // an existing diagonal would become non-manifold; a flat ear is no face
        const float f = fairness ({prev, loop[i], next}, vertex);
        if (f < fallback_fair)
        {
          fallback_fair = f;
          fallback = i;
        }
        const Eigen::Vector2f a = flat (prev), b = flat (loop[i]), c = flat (next);
        if (cross2 (b - a, c - b) <= 0.0f)
          continue;  // reflex in the plane
        bool empty = true;
        for (std::size_t j = 0; j < loop.size () && empty; ++j)
        {
          const int w = loop[j];
          if (w == prev || w == loop[i] || w == next)
            continue;
          const Eigen::Vector2f p = flat (w);
          empty = !(cross2 (b - a, p - a) > 0.0f && cross2 (c - b, p - b) > 0.0f && cross2 (a - c, p - c) > 0.0f);
        }
        if (empty && f < best_fair)
        {
          best_fair = f;
          best = i;
        }
      }
      if (best == loop.size ())
        best = fallback;
      if (best == loop.size ())
        break;
      const int prev = loop[(best + loop.size () - 1) % loop.size ()], next = loop[(best + 1) % loop.size ()];
      patch.push_back (tris.add ({prev, loop[best], next}));
      loop.erase (loop.begin () + static_cast<std::ptrdiff_t> (best));
    }
    if (loop.size () == 3)
    {
      patch.push_back (tris.add ({loop[0], loop[1], loop[2]}));
      ++mesh.holes_filled;
      refineFill (tris, vertex, vertex_normal, patch, whole_loop);
    }
  }
}

// Sharp edges (mesh_sharpening.h): the vertices near creases move onto their faces' planes, edges across
// creases flip to run along them. Measured on the test box (0.5 % noise): normal error of the triangles
// near edges 39.9 -> 8.2 degrees, RMS distance to the truth 0.066 -> 0.047 % of the diagonal.
void CoverRepair::sharpen ()
{
  if (o.sharpen_creases)
  {
    std::vector<Triangle> alive;
    for (std::size_t t = 0; t < tris.size (); ++t)
      if (tris.alive (t))
        alive.push_back (tris[t]);
    const std::vector<Eigen::Vector3f> unsharpened = vertex;
    sharpenCreases (vertex, alive);
    // Do no harm: where moved vertices make triangles cut each other, they go back (a few rounds, as putting one
    // back can expose its neighbour).
    for (int round = 0; round < 4; ++round)
    {
      const auto pairs = findSelfIntersections (vertex, alive);
      std::size_t restored = 0;
      for (const auto &pr : pairs)
        for (const auto t : {pr.first, pr.second})
          for (const int v : alive[t])
            if (vertex[v] != unsharpened[v])
            {
              vertex[v] = unsharpened[v];
              ++restored;
            }
      if (restored == 0)
        break;
    }
    tris = TriangleSet (std::move (alive), vertex.size ());
    orient ();  // recounts the components over the new triangle ids
  }
}

// Triangles that cut each other (mostly fills bent over a crease) go, and their holes are filled again;
// up to six rounds. Measured on the box and cylinder, seeds 1, 2, 4, 5: 7-12 and 0-5 pairs left when only the
// cut triangles went each round, none with the fans removed from the second round; the dragon needed a fourth.
void CoverRepair::removeIntersections ()
{
  for (int round = 0; round < 6; ++round)
  {
    std::vector<std::size_t> alive_ids;
    std::vector<std::array<int, 3>> alive_tris;
    for (std::size_t t = 0; t < tris.size (); ++t)
      if (tris.alive (t))
      {
        alive_ids.push_back (t);
        alive_tris.push_back (tris[t]);
      }
    const auto pairs = findSelfIntersections (vertex, alive_tris);
    if (pairs.empty ())
      break;
    for (const auto &pr : pairs)
    {
      for (const auto t : {alive_ids[pr.first], alive_ids[pr.second]})
      {
        // Cuts that survive a refill come from a misplaced vertex (its fans fold whatever fills them): from the
        // second round on, the whole fan of every vertex of a cut triangle goes, and the vertex with it.
        if (round > 0)
          for (const int v : tris[t])
            for (const auto u : tris.atVertex (v))
              tris.kill (u);
        tris.kill (t);
      }
    }
    cleanup ();
    fillHoles ();
  }
}

// Closed components face outward (positive volume).
void CoverRepair::faceOutward ()
{
  component.resize (tris.size (), -1);
  std::vector<char> closed (components, 1);
  {
    // New hole triangles join the component of a neighbour.
    for (std::size_t t = 0; t < tris.size (); ++t)
      if (tris.alive (t) && component[t] < 0)
        for (int e = 0; e < 3 && component[t] < 0; ++e)
          for (const auto u : tris.onEdge (tris[t][e], tris[t][(e + 1) % 3]))
            if (component[u] >= 0)
              component[t] = component[u];
    std::vector<double> volume (components, 0.0);
    for (std::size_t t = 0; t < tris.size (); ++t)
    {
      if (!tris.alive (t) || component[t] < 0)
        continue;
      const Triangle &tri = tris[t];
      volume[component[t]] += vertex[tri[0]].cast<double> ().dot (
          vertex[tri[1]].cast<double> ().cross (vertex[tri[2]].cast<double> ()));
      for (int e = 0; e < 3; ++e)
        if (tris.onEdge (tri[e], tri[(e + 1) % 3]).size () != 2)
          closed[component[t]] = 0;
    }
    for (std::size_t t = 0; t < tris.size (); ++t)
      if (tris.alive (t) && component[t] >= 0 && closed[component[t]] && volume[component[t]] < 0.0)
        std::swap (tris[t][1], tris[t][2]);
  }
}

// Slivers cut off at an open border (a few triangles hanging off a corner) are no part of the surface, nor are
// open fragments far smaller than the main surface: on real scans the pieces of thin parts (the dragon's crest
// and whiskers, 0.04-3 % of its body's area, each an open patch). Closed components stay unless they are
// bubbles of almost no area (measured: one of 0.005 % beside a cylinder, left by the refills).
void CoverRepair::dropFragments ()
{
  {
    // Components afresh: the refills above may have split or joined them.
    std::vector<int> piece (tris.size (), -1);
    std::vector<std::size_t> size;
    std::vector<double> area;
    std::vector<char> piece_closed;
    for (std::size_t seed = 0; seed < tris.size (); ++seed)
    {
      if (!tris.alive (seed) || piece[seed] >= 0)
        continue;
      const int c = static_cast<int> (size.size ());
      size.push_back (0);
      area.push_back (0.0);
      piece_closed.push_back (1);
      std::vector<std::size_t> stack = {seed};
      piece[seed] = c;
      while (!stack.empty ())
      {
        const std::size_t t = stack.back ();
        stack.pop_back ();
        ++size[c];
        area[c] += 0.5 * areaNormal (tris[t], vertex).norm ();
        for (int e = 0; e < 3; ++e)
        {
          const auto on = tris.onEdge (tris[t][e], tris[t][(e + 1) % 3]);
          if (on.size () != 2)
            piece_closed[c] = 0;
          for (const auto u : on)
            if (piece[u] < 0)
            {
              piece[u] = c;
              stack.push_back (u);
            }
        }
      }
    }
    const double largest = area.empty () ? 0.0 : *std::max_element (area.begin (), area.end ());
    for (std::size_t t = 0; t < tris.size (); ++t)
    {
      if (!tris.alive (t))
        continue;
      const int c = piece[t];
      const double least = piece_closed[c] ? kMinClosedFragment : o.min_open_fragment;
      if (size[c] < kMinComponentTriangles || area[c] < least * largest)
        tris.kill (t);
    }
  }
}

// What stays open, and why (the apps report it).
void CoverRepair::reportOpenLoops ()
{
  for (const BoundaryLoop &boundary : boundaryLoops (tris))
  {
    Eigen::Vector3f facing;
    if (boundary.simple && static_cast<int> (boundary.vertices.size ()) > o.max_hole_edges)
      ++mesh.holes_over_limit;
    else if (boundary.simple && !turnsLikeAHole (boundary.vertices, tris, vertex, facing))
      ++mesh.open_borders;
    else
      ++mesh.holes_unfilled;
  }
  mesh.holes_left = mesh.holes_over_limit + mesh.open_borders + mesh.holes_unfilled;
}

// Keep the used vertices only; vertex normals from the oriented triangles.
void CoverRepair::output ()
{
  std::vector<int> new_index (vertex.size (), -1);
  for (std::size_t t = 0; t < tris.size (); ++t)
  {
    if (!tris.alive (t))
      continue;
    Triangle out;
    for (int e = 0; e < 3; ++e)
    {
      const int v = tris[t][e];
      if (new_index[v] < 0)
      {
        new_index[v] = static_cast<int> (mesh.vertices.size ());
        mesh.vertices.push_back (vertex[v]);
        mesh.normals.push_back (Eigen::Vector3f::Zero ());
      }
      out[e] = new_index[v];
    }
    const Eigen::Vector3f n = areaNormal (tris[t], vertex);
    for (const int v : out)
      mesh.normals[v] += n;
    mesh.triangles.push_back (out);
  }
  for (auto &n : mesh.normals)
    n.normalize ();
}

void CoverRepair::run ()
{
  for (std::size_t t = 0; t < tris.size (); ++t)
    if (degenerate (tris[t]))
      tris.kill (t);
  cleanup ();
  orient ();
  removeFolds ();
  cleanup ();  // removing folds can leave a vertex with two fans
  orient ();   // again, now that no edge contradicts itself
  fillHoles ();
  const std::size_t holes_found = mesh.holes_filled;  // refills below mend, they find no new holes
  sharpen ();  // if o.sharpen_creases
  removeIntersections ();
  mesh.holes_filled = holes_found;
  faceOutward ();
  dropFragments ();
  reportOpenLoops ();
  output ();
}

}  // namespace

CoverMesh meshSphereCover (const std::vector<Eigen::Vector3f> &points, const std::vector<CoverSphere> &spheres,
                           const CoverMeshOptions &o)
{
  CoverMesh mesh;
  const int m = static_cast<int> (spheres.size ());
  if (m < 3 || points.empty ())
    return mesh;
  std::vector<Eigen::Vector3f> vertex (m), vertex_normal (m);
  std::vector<float> centres;
  float r_max = 0.0f;
  for (int s = 0; s < m; ++s)
  {
    vertex[s] = spheres[s].vertex;
    vertex_normal[s] = spheres[s].normal;
    const Eigen::Vector3f &c = points[spheres[s].centre];
    centres.insert (centres.end (), {c.x (), c.y (), c.z ()});
    r_max = std::max (r_max, spheres[s].radius);
  }

  const std::vector<int> label = nearestCentres (points, centres, r_max);
  std::vector<Triangle> candidates = threeCycles (sphereNeighbours (points, label, vertex));
  CoverRepair (std::move (vertex), std::move (vertex_normal), std::move (candidates), o, mesh).run ();
  return mesh;
}

}  // namespace bayesmesh
