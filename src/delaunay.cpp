#include <bayesmesh/delaunay.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace bayesmesh {

namespace {

using Int = std::int64_t;
using Wide = __int128;
using Grid = std::array<Int, 3>;

// Inserted points lie within +-2^18 grid steps of the box's centre, the bounding vertices at +-2^21: coordinate
// differences stay below 2^22, so a 3x3 determinant is below 2^70 and the lifted 4x4 one below 2^118, both
// exact in 128 bits.
constexpr Int kHalfGrid = Int{1} << 18;
constexpr Int kBoundingCorner = Int{1} << 21;

int sign (Wide x) { return (x > 0) - (x < 0); }

Grid difference (const Grid &a, const Grid &b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

Eigen::Vector3d toVector (const Grid &g) { return {static_cast<double> (g[0]), static_cast<double> (g[1]), static_cast<double> (g[2])}; }

// det [x; y; z] exactly (components below 2^22: the cross product fits 64 bits).
Wide determinant (const Grid &x, const Grid &y, const Grid &z)
{
  const Int cx = y[1] * z[2] - y[2] * z[1], cy = y[2] * z[0] - y[0] * z[2], cz = y[0] * z[1] - y[1] * z[0];
  return Wide (x[0]) * cx + Wide (x[1]) * cy + Wide (x[2]) * cz;
}

// det [x; y; z] in doubles, and a bound on its rounding error (the coordinates themselves are exact).
double determinant (const double *x, const double *y, const double *z, double &error)
{
  const double a = y[1] * z[2], b = y[2] * z[1], c = y[2] * z[0], d = y[0] * z[2], e = y[0] * z[1], f = y[1] * z[0];
  const double permanent = std::abs (x[0]) * (std::abs (a) + std::abs (b)) +
                           std::abs (x[1]) * (std::abs (c) + std::abs (d)) +
                           std::abs (x[2]) * (std::abs (e) + std::abs (f));
  error = 1e-14 * permanent;  // about 7 roundings of 1.1e-16 each, with a wide margin
  return x[0] * (a - b) + x[1] * (c - d) + x[2] * (e - f);
}

// Sign of det [b - a; c - a; d - a]: positive when d lies on the side of plane abc that (b - a) x (c - a) faces.
int orient (const Grid &a, const Grid &b, const Grid &c, const Grid &d)
{
  const Grid u = difference (b, a), v = difference (c, a), w = difference (d, a);
  const double du[3] = {double (u[0]), double (u[1]), double (u[2])}, dv[3] = {double (v[0]), double (v[1]), double (v[2])},
               dw[3] = {double (w[0]), double (w[1]), double (w[2])};
  double error;
  const double det = determinant (du, dv, dw, error);
  if (det > error)
    return 1;
  if (det < -error)
    return -1;
  return sign (determinant (u, v, w));
}

// Sign of the lifted determinant | p - e, |p - e|^2 | over p = a, b, c, d: for a positively oriented (a, b, c, d)
// it is negative exactly when e lies strictly inside their circumsphere.
int inSphere (const Grid &a, const Grid &b, const Grid &c, const Grid &d, const Grid &e)
{
  const Grid A = difference (a, e), B = difference (b, e), C = difference (c, e), D = difference (d, e);
  auto lift = [] (const Grid &p) { return p[0] * p[0] + p[1] * p[1] + p[2] * p[2]; };
  {
    auto toDouble = [] (const Grid &p, double *out) {
      for (int k = 0; k < 3; ++k)
        out[k] = double (p[k]);
    };
    double a3[3], b3[3], c3[3], d3[3];
    toDouble (A, a3);
    toDouble (B, b3);
    toDouble (C, c3);
    toDouble (D, d3);
    const double la = double (lift (A)), lb = double (lift (B)), lc = double (lift (C)), ld = double (lift (D));
    double ebcd, eacd, eabd, eabc;
    const double bcd = determinant (b3, c3, d3, ebcd), acd = determinant (a3, c3, d3, eacd),
                 abd = determinant (a3, b3, d3, eabd), abc = determinant (a3, b3, c3, eabc);
    const double det = -la * bcd + lb * acd - lc * abd + ld * abc;
    // The minors' errors, scaled by the lifts, plus the rounding of the sum itself.
    const double error = la * ebcd + lb * eacd + lc * eabd + ld * eabc +
                         1e-14 * (la * std::abs (bcd) + lb * std::abs (acd) + lc * std::abs (abd) + ld * std::abs (abc));
    if (det > error)
      return 1;
    if (det < -error)
      return -1;
  }
  const Wide det = -Wide (lift (A)) * determinant (B, C, D) + Wide (lift (B)) * determinant (A, C, D) -
                   Wide (lift (C)) * determinant (A, B, D) + Wide (lift (D)) * determinant (A, B, C);
  return sign (det);
}

}  // namespace

DelaunayTetrahedralisation::DelaunayTetrahedralisation (const Eigen::Vector3d &lo, const Eigen::Vector3d &hi)
{
  centre_ = 0.5 * (lo + hi);
  const double half = 0.5 * (hi - lo).maxCoeff ();
  scale_ = half > 0.0 && std::isfinite (half) ? double (kHalfGrid) / half : 1.0;
  // A regular tetrahedron whose inscribed sphere (radius 2^21 / sqrt 3) holds the grid's box (half-diagonal
  // 2^18 sqrt 3) with room to spare.
  const Int k = kBoundingCorner;
  grid_ = {{k, k, k}, {k, -k, -k}, {-k, k, -k}, {-k, -k, k}};
  if (orient (grid_[0], grid_[1], grid_[2], grid_[3]) < 0)
    std::swap (grid_[2], grid_[3]);
  vertex_tet_.assign (4, 0);
  tets_.push_back ({0, 1, 2, 3});
  neighbours_.push_back ({-1, -1, -1, -1});
  alive_.push_back (1);
  mark_.push_back (0);
}

Eigen::Vector3d DelaunayTetrahedralisation::position (int v) const
{
  return centre_ + toVector (grid_[v]) / scale_;
}

bool DelaunayTetrahedralisation::touchesBoundingVertex (int t) const
{
  const auto &q = tets_[t];
  return q[0] < kBoundingVertices || q[1] < kBoundingVertices || q[2] < kBoundingVertices || q[3] < kBoundingVertices;
}

Eigen::Vector3d DelaunayTetrahedralisation::circumcentre (int t) const
{
  const auto &q = tets_[t];
  const Grid &a = grid_[q[0]];
  const Grid u = difference (grid_[q[1]], a), v = difference (grid_[q[2]], a), w = difference (grid_[q[3]], a);
  const Eigen::Vector3d du = toVector (u), dv = toVector (v), dw = toVector (w);
  // c - a = (|u|^2 v x w + |v|^2 w x u + |w|^2 u x v) / (2 det [u; v; w]); the determinant taken exactly, as a
  // flat tetrahedron's rounds to zero.
  const double det = double (determinant (u, v, w));
  const Eigen::Vector3d numerator = du.squaredNorm () * dv.cross (dw) + dv.squaredNorm () * dw.cross (du) +
                                    dw.squaredNorm () * du.cross (dv);
  return centre_ + (toVector (a) + numerator / (2.0 * det)) / scale_;
}

int DelaunayTetrahedralisation::orientWith (int t, int face, int v) const
{
  std::array<int, 4> q = tets_[t];
  q[face] = v;
  return orient (grid_[q[0]], grid_[q[1]], grid_[q[2]], grid_[q[3]]);
}

bool DelaunayTetrahedralisation::inConflict (int t, int v) const
{
  const auto &q = tets_[t];
  return inSphere (grid_[q[0]], grid_[q[1]], grid_[q[2]], grid_[q[3]], grid_[v]) < 0;
}

// A visibility walk: step across any face that has the point on its far side, trying the faces from a
// pseudo-random start (a fixed sequence) so that the walk cannot cycle.
int DelaunayTetrahedralisation::locate (int v, int t)
{
  for (;;)
  {
    walk_state_ ^= walk_state_ << 13;
    walk_state_ ^= walk_state_ >> 7;
    walk_state_ ^= walk_state_ << 17;
    const int start = static_cast<int> (walk_state_ & 3u);
    int next = -1;
    for (int k = 0; k < 4 && next < 0; ++k)
    {
      const int face = (start + k) & 3;
      if (orientWith (t, face, v) < 0)
        next = neighbours_[t][face];
    }
    if (next < 0)
      return t;
    t = next;
  }
}

int DelaunayTetrahedralisation::newTet ()
{
  if (!free_.empty ())
  {
    const int t = free_.back ();
    free_.pop_back ();
    alive_[t] = 1;
    return t;
  }
  tets_.emplace_back ();
  neighbours_.emplace_back ();
  alive_.push_back (1);
  mark_.push_back (0);
  return static_cast<int> (tets_.size ()) - 1;
}

int DelaunayTetrahedralisation::insert (const Eigen::Vector3d &p)
{
  Grid g;
  for (int k = 0; k < 3; ++k)
  {
    const double x = std::isfinite (p[k]) ? (p[k] - centre_[k]) * scale_ : 0.0;
    g[k] = std::clamp (static_cast<Int> (std::llround (std::clamp (x, -2.0 * kHalfGrid, 2.0 * kHalfGrid))), -kHalfGrid,
                       kHalfGrid);
  }
  created_.clear ();
  const int v = vertexCount ();
  grid_.push_back (g);
  const int start = locate (v, alive (hint_) ? hint_ : vertex_tet_.back ());
  for (const int w : tets_[start])
    if (grid_[w] == g)
    {
      grid_.pop_back ();
      return w;
    }
  vertex_tet_.push_back (start);

  // The cavity: the tetrahedra whose circumspheres hold the point strictly, grown from the one that contains it
  // (which always does). Its boundary faces see the point from inside.
  stamp_ += 2;
  const std::uint32_t in = stamp_, out = stamp_ + 1;
  std::vector<int> &cavity = cavity_;
  std::vector<std::pair<int, int>> &boundary = boundary_;  // (cavity tetrahedron, face)
  cavity.assign (1, start);
  boundary.clear ();
  mark_[start] = in;
  for (std::size_t s = 0; s < cavity.size (); ++s)
  {
    const int c = cavity[s];
    for (int face = 0; face < 4; ++face)
    {
      const int u = neighbours_[c][face];
      if (u >= 0 && mark_[u] == in)
        continue;
      if (u >= 0 && mark_[u] != out && inConflict (u, v))
      {
        mark_[u] = in;
        cavity.push_back (u);
        continue;
      }
      if (u >= 0)
        mark_[u] = out;
      boundary.emplace_back (c, face);
    }
  }

  // A new tetrahedron on each boundary face (the point replaces the vertex opposite it, which keeps the
  // orientation); new ones meet across faces through the point, found by their edge opposite it.
  std::vector<Link> &links = links_;
  links.clear ();
  for (const auto &[c, face] : boundary)
  {
    const int t = newTet ();
    tets_[t] = tets_[c];
    tets_[t][face] = v;
    const int u = neighbours_[c][face];
    neighbours_[t] = {-1, -1, -1, -1};
    neighbours_[t][face] = u;
    if (u >= 0)
      for (int j = 0; j < 4; ++j)
        if (neighbours_[u][j] == c)
        {
          neighbours_[u][j] = t;
          break;
        }
    for (int j = 0; j < 4; ++j)
    {
      if (j == face)
        continue;
      int a = -1, b = -1;
      for (int k = 0; k < 4; ++k)
        if (k != face && k != j)
          (a < 0 ? a : b) = tets_[t][k];
      if (a > b)
        std::swap (a, b);
      links.push_back ({a, b, t, j});
    }
    created_.push_back (t);
  }
  // Pair them through a small open-addressing table on the edge (a, b), cleared by stamping.
  std::size_t size = 16;
  while (size < 2 * links.size ())
    size *= 2;
  if (slots_.size () < size)
    slots_.assign (size, {0u, 0});
  ++slot_stamp_;
  for (std::size_t i = 0; i < links.size (); ++i)
  {
    const Link &l = links[i];
    std::size_t h = ((std::uint64_t (std::uint32_t (l.a)) * 0x9e3779b1u) ^ (std::uint64_t (std::uint32_t (l.b)) * 0x85ebca77u)) & (size - 1);
    for (;; h = (h + 1) & (size - 1))
    {
      auto &slot = slots_[h];
      if (slot.first != slot_stamp_)
      {
        slot = {slot_stamp_, static_cast<int> (i)};
        break;
      }
      const Link &m = links[slot.second];
      if (m.a == l.a && m.b == l.b)
      {
        neighbours_[l.tet][l.face] = m.tet;
        neighbours_[m.tet][m.face] = l.tet;
        break;
      }
    }
  }
  for (const int c : cavity)
  {
    alive_[c] = 0;
    free_.push_back (c);
  }
  for (const int t : created_)
    for (const int w : tets_[t])
      vertex_tet_[w] = t;
  hint_ = created_.back ();
  return v;
}

}  // namespace bayesmesh
