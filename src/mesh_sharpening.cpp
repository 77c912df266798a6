#include <bayesmesh/mesh_sharpening.h>
#include <bayesmesh/neighbours.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

namespace bayesmesh {

namespace {

using Triangle = std::array<int, 3>;
using Vector = Eigen::Vector3f;

Vector unitNormal (const std::vector<Vector> &v, const Triangle &t, float *twice_area = nullptr)
{
  const Vector c = (v[t[1]] - v[t[0]]).cross (v[t[2]] - v[t[0]]);
  const float length = c.norm ();
  if (twice_area)
    *twice_area = length;
  return length > 0.0f ? Vector (c / length) : Vector::Zero ();
}

std::uint64_t edgeKey (int a, int b)
{
  if (a > b)
    std::swap (a, b);
  return (static_cast<std::uint64_t> (a) << 32) | static_cast<std::uint32_t> (b);
}

std::vector<std::vector<int>> facesOfVertices (std::size_t vertices, const std::vector<Triangle> &t)
{
  std::vector<std::vector<int>> out (vertices);
  for (std::size_t f = 0; f < t.size (); ++f)
    for (const int i : t[f])
      out[i].push_back (static_cast<int> (f));
  return out;
}

// Sun et al.'s filter: n_f <- normalise (sum_g A_g max (0, n_f . n_g - T)^2 n_g) over f and the faces sharing a
// vertex with it, repeatedly (Jacobi, so the result does not depend on the face order).
std::vector<Vector> filteredNormals (const std::vector<Vector> &v, const std::vector<Triangle> &t,
                                     const std::vector<std::vector<int>> &faces_of, const CreaseSharpeningOptions &o)
{
  const std::size_t count = t.size ();
  std::vector<Vector> n (count);
  std::vector<float> area (count);
  for (std::size_t f = 0; f < count; ++f)
    n[f] = unitNormal (v, t[f], &area[f]);
  // The faces sharing a corner with each face, as compressed rows: first[f] .. first[f] + length[f] of around
  // (each row sized for its corners' faces, then sorted and made unique in place).
  std::vector<std::size_t> first (count + 1, 0);
  for (std::size_t f = 0; f < count; ++f)
    first[f + 1] = first[f] + faces_of[t[f][0]].size () + faces_of[t[f][1]].size () + faces_of[t[f][2]].size ();
  std::vector<int> around (first[count]);
  std::vector<int> length (count);
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
  for (std::size_t f = 0; f < count; ++f)
  {
    int *row = around.data () + first[f], *end = row;
    for (const int i : t[f])
      for (const int g : faces_of[i])
        if (g != static_cast<int> (f))
          *end++ = g;
    std::sort (row, end);
    length[f] = static_cast<int> (std::unique (row, end) - row);
  }
  std::vector<Vector> next (count);
  for (int it = 0; it < o.normal_iterations; ++it)
  {
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
    for (std::size_t f = 0; f < count; ++f)
    {
      Vector sum = area[f] * n[f];
      for (const int *g_at = around.data () + first[f], *g_end = g_at + length[f]; g_at != g_end; ++g_at)
      {
        const int g = *g_at;
        const float d = n[f].dot (n[g]) - o.normal_threshold;
        if (d > 0.0f)
          sum += area[g] * d * d * n[g];
      }
      next[f] = sum.squaredNorm () > 0.0f ? Vector (sum.normalized ()) : n[f];
    }
    n.swap (next);
  }
  return n;
}

// Moves the vertices near creases onto the planes of their faces' filtered normals (each plane through its
// face's centroid), by Jacobi steps x += mean_f n_f (n_f . (c_f - x)).
void fitCreaseVertices (std::vector<Vector> &v, const std::vector<Triangle> &t,
                        const std::vector<std::vector<int>> &faces_of, const std::vector<Vector> &n, int iterations,
                        const CreaseSharpeningOptions &o)
{
  std::vector<char> crease (v.size (), 0);
  for (std::size_t i = 0; i < v.size (); ++i)
    for (std::size_t a = 0; a < faces_of[i].size () && !crease[i]; ++a)
      for (std::size_t b = a + 1; b < faces_of[i].size (); ++b)
        if (n[faces_of[i][a]].dot (n[faces_of[i][b]]) < o.crease_cos)
        {
          crease[i] = 1;
          break;
        }
  // The ring too: the strip's outer vertices carry its tilted faces (measured on the box: edge normal error 18
  // degrees without the ring, 8 with it; two rings began to flatten the torus).
  std::vector<char> moving = crease;
  for (const auto &tri : t)
    if (crease[tri[0]] || crease[tri[1]] || crease[tri[2]])
      for (const int i : tri)
        moving[i] = 1;

  std::vector<Vector> next (v.size ());
  for (int it = 0; it < iterations; ++it)
  {
#pragma omp parallel for schedule(static) num_threads(threadCount (o.threads))
    for (std::size_t i = 0; i < v.size (); ++i)
    {
      next[i] = v[i];
      if (!moving[i] || faces_of[i].empty ())
        continue;
      Vector step = Vector::Zero ();
      int pulling = 0;
      for (const int f : faces_of[i])
      {
        // A face far from its filtered normal straddles the crease (one corner on either side); its filtered
        // plane belongs to faces farther on and pulls its corners off the surface (measured: a cylinder's rim
        // vertex 1 % of the diagonal outside, along the plane of a side face 20 degrees round).
        if (std::abs (unitNormal (v, t[f]).dot (n[f])) < o.bridge_cos)
          continue;
        const Vector centroid = (v[t[f][0]] + v[t[f][1]] + v[t[f][2]]) / 3.0f;
        step += n[f] * n[f].dot (centroid - v[i]);
        ++pulling;
      }
      if (pulling > 0)
        next[i] = v[i] + step / static_cast<float> (pulling);
    }
    v.swap (next);
  }
}

// One pass of flips; returns how many. For the interior edge a-b of (a, b, c) and (b, a, d), the quad's four
// outer neighbours say which planes meet there: the diagonal whose two faces each lie closer to one of their
// outer neighbours is the one along the crease.
std::size_t flipAcrossCreases (const std::vector<Vector> &v, std::vector<Triangle> &t, const CreaseSharpeningOptions &o)
{
  std::vector<std::pair<std::uint64_t, int>> edges;
  edges.reserve (3 * t.size ());
  for (std::size_t f = 0; f < t.size (); ++f)
    for (int e = 0; e < 3; ++e)
      edges.push_back ({edgeKey (t[f][e], t[f][(e + 1) % 3]), static_cast<int> (f)});
  std::sort (edges.begin (), edges.end ());
  auto facesOn = [&] (int a, int b, int *faces) {  // up to 2; returns the count on the edge
    const std::uint64_t key = edgeKey (a, b);
    auto it = std::lower_bound (edges.begin (), edges.end (), std::make_pair (key, -1));
    int found = 0;
    for (; it != edges.end () && it->first == key; ++it, ++found)
      if (found < 2)
        faces[found] = it->second;
    return found;
  };
  auto runs = [&] (int f, int from, int to) {
    for (int e = 0; e < 3; ++e)
      if (t[f][e] == from && t[f][(e + 1) % 3] == to)
        return true;
    return false;
  };
  auto angle = [] (const Vector &x, const Vector &y) { return std::acos (std::clamp (x.dot (y), -1.0f, 1.0f)); };

  std::vector<char> touched (t.size (), 0);
  std::size_t flips = 0;
  for (std::size_t at = 0; at < edges.size ();)
  {
    std::size_t end = at;
    while (end < edges.size () && edges[end].first == edges[at].first)
      ++end;
    const bool interior = end - at == 2;
    const std::uint64_t key = edges[at].first;
    int t1 = edges[at].second, t2 = interior ? edges[at + 1].second : -1;
    at = end;
    if (!interior || touched[t1] || touched[t2])
      continue;
    const int a = static_cast<int> (key >> 32), b = static_cast<int> (key & 0xffffffffu);
    if (!runs (t1, a, b))
      std::swap (t1, t2);
    if (!runs (t1, a, b) || !runs (t2, b, a))
      continue;
    auto third = [&] (int f) {
      for (const int i : t[f])
        if (i != a && i != b)
          return i;
      return -1;
    };
    const int c = third (t1), d = third (t2);
    int on[2];
    if (c < 0 || d < 0 || c == d || facesOn (c, d, on) > 0)
      continue;
    const Vector n1 = unitNormal (v, t[t1]), n2 = unitNormal (v, t[t2]);
    if (n1.dot (n2) > o.flip_cos)
      continue;
    // The outer neighbours across b-c, c-a (of t1) and a-d, d-b (of t2).
    auto across = [&] (int x, int y, int self) {
      int faces[2];
      if (facesOn (x, y, faces) != 2)
        return -1;
      const int other = faces[0] == self ? faces[1] : faces[0];
      return touched[other] ? -1 : other;
    };
    const int nbc = across (b, c, t1), nca = across (c, a, t1), nad = across (a, d, t2), ndb = across (d, b, t2);
    if (nbc < 0 || nca < 0 || nad < 0 || ndb < 0)
      continue;
    const Vector gbc = unitNormal (v, t[nbc]), gca = unitNormal (v, t[nca]), gad = unitNormal (v, t[nad]),
                 gdb = unitNormal (v, t[ndb]);
    const Triangle u1 = {a, d, c}, u2 = {d, b, c};  // u1 borders a-d and c-a, u2 borders d-b and b-c
    const Vector m1 = unitNormal (v, u1), m2 = unitNormal (v, u2);
    if (m1.isZero () || m2.isZero () || m1.dot (n1 + n2) <= 0.0f || m2.dot (n1 + n2) <= 0.0f)
      continue;  // degenerate, or it would turn a face over
    const float now = std::min (angle (n1, gbc), angle (n1, gca)) + std::min (angle (n2, gad), angle (n2, gdb));
    const float then = std::min (angle (m1, gad), angle (m1, gca)) + std::min (angle (m2, gdb), angle (m2, gbc));
    if (!(then < now - 0.1f))  // 0.1 rad: no flipping back and forth over noise
      continue;
    t[t1] = u1;
    t[t2] = u2;
    touched[t1] = touched[t2] = 1;
    ++flips;
  }
  return flips;
}

}  // namespace

std::size_t sharpenCreases (std::vector<Vector> &vertices, std::vector<Triangle> &triangles,
                            const CreaseSharpeningOptions &o)
{
  if (triangles.empty ())
    return 0;
  auto faces_of = facesOfVertices (vertices.size (), triangles);
  fitCreaseVertices (vertices, triangles, faces_of, filteredNormals (vertices, triangles, faces_of, o),
                     o.vertex_iterations, o);
  std::size_t flips = 0;
  for (int round = 0; round < o.flip_rounds; ++round)
  {
    for (int pass = 0; pass < 3; ++pass)  // a flip can enable its neighbour's
    {
      const std::size_t flipped = flipAcrossCreases (vertices, triangles, o);
      flips += flipped;
      if (flipped == 0)
        break;
    }
    faces_of = facesOfVertices (vertices.size (), triangles);
    fitCreaseVertices (vertices, triangles, faces_of, filteredNormals (vertices, triangles, faces_of, o), 10, o);
  }
  return flips;
}

}  // namespace bayesmesh
