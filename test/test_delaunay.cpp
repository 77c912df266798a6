// The exact Delaunay tetrahedralisation under the mesher: structure, the empty-sphere property, degenerate inputs.
#include <bayesmesh/delaunay.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <set>

using bayesmesh::DelaunayTetrahedralisation;

namespace {

// Every check that does not depend on the points being in general position: orientation, neighbour symmetry,
// V - E + F - T = 1 for the triangulated bounding tetrahedron, and no inserted point inside a circumsphere.
void expectValid (const DelaunayTetrahedralisation &dt)
{
  std::set<std::array<int, 2>> edges;
  std::set<std::array<int, 3>> faces;
  std::size_t tets = 0;
  for (int t = 0; t < dt.tetCapacity (); ++t)
  {
    if (!dt.alive (t))
      continue;
    ++tets;
    const auto &q = dt.tet (t);
    const Eigen::Vector3d a = dt.position (q[0]), b = dt.position (q[1]), c = dt.position (q[2]), d = dt.position (q[3]);
    ASSERT_GT ((b - a).cross (c - a).dot (d - a), 0.0) << "tetrahedron " << t << " not positively oriented";
    for (int i = 0; i < 4; ++i)
    {
      std::array<int, 3> f;
      for (int k = 0, j = 0; k < 4; ++k)
        if (k != i)
          f[j++] = q[k];
      std::sort (f.begin (), f.end ());
      faces.insert (f);
      const int u = dt.neighbours (t)[i];
      if (u < 0)
        continue;
      ASSERT_TRUE (dt.alive (u));
      const auto &r = dt.tet (u);
      int shared = 0, back = 0;
      for (int k = 0; k < 4; ++k)
      {
        shared += std::count (f.begin (), f.end (), r[k]) > 0;
        back += dt.neighbours (u)[k] == t;
      }
      ASSERT_EQ (shared, 3);
      ASSERT_EQ (back, 1);
    }
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j)
        edges.insert ({std::min (q[i], q[j]), std::max (q[i], q[j])});
    if (dt.touchesBoundingVertex (t))
      continue;
    const Eigen::Vector3d centre = dt.circumcentre (t);
    const double r2 = (a - centre).squaredNorm ();
    for (const int k : q)
      EXPECT_NEAR ((dt.position (k) - centre).squaredNorm (), r2, 1e-9 * r2);
    for (int v = DelaunayTetrahedralisation::kBoundingVertices; v < dt.vertexCount (); ++v)
      ASSERT_GE ((dt.position (v) - centre).squaredNorm (), r2 * (1.0 - 1e-9)) << "vertex " << v << " in sphere " << t;
  }
  const long euler = long (dt.vertexCount ()) - long (edges.size ()) + long (faces.size ()) - long (tets);
  EXPECT_EQ (euler, 1);
}

}  // namespace

TEST (Delaunay, RandomPointsGiveAValidDelaunayTetrahedralisation)
{
  std::mt19937_64 rng (3);
  std::uniform_real_distribution<double> u (-1.0, 1.0);
  std::vector<Eigen::Vector3d> points;
  DelaunayTetrahedralisation dt (Eigen::Vector3d::Constant (-1.0), Eigen::Vector3d::Constant (1.0));
  for (int i = 0; i < 400; ++i)
  {
    points.emplace_back (u (rng), u (rng), u (rng));
    EXPECT_EQ (dt.insert (points.back ()), i + DelaunayTetrahedralisation::kBoundingVertices);
    EXPECT_FALSE (dt.created ().empty ());
  }
  expectValid (dt);
  EXPECT_EQ (dt.vertexCount (), 404);
}

TEST (Delaunay, CosphericalCoplanarAndDuplicatePoints)
{
  // A cubic grid (every cell's eight corners on one sphere), a plane of exactly coplanar points through it,
  // and every point twice: the predicates meet exact zeros everywhere.
  std::vector<Eigen::Vector3d> points;
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < 6; ++y)
      for (int z = 0; z < 6; ++z)
        points.emplace_back (x, y, z);
  for (int x = 0; x < 15; ++x)
    for (int y = 0; y < 15; ++y)
      points.emplace_back (0.37 * x, 0.37 * y, 2.5);
  DelaunayTetrahedralisation dt (Eigen::Vector3d::Zero (), Eigen::Vector3d::Constant (5.5));
  std::vector<int> ids;
  for (const auto &p : points)
    ids.push_back (dt.insert (p));
  for (std::size_t i = 0; i < points.size (); ++i)
  {
    EXPECT_EQ (dt.insert (points[i]), ids[i]) << "a duplicate is the vertex already there";
    EXPECT_TRUE (dt.created ().empty ());
  }
  std::set<int> distinct (ids.begin (), ids.end ());
  EXPECT_EQ (distinct.size (), ids.size ());  // the grid and the plane share no point
  expectValid (dt);
}

TEST (Delaunay, PointsOnASphereAndDeterminism)
{
  // Points on a sphere: every tetrahedron's circumsphere is close to the sphere itself (the hard case for the
  // floating-point filter), and two runs give the same tetrahedra.
  std::mt19937_64 rng (5);
  std::normal_distribution<double> g;
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 300; ++i)
    points.push_back (Eigen::Vector3d (g (rng), g (rng), g (rng)).normalized ());
  auto build = [&] {
    DelaunayTetrahedralisation dt (Eigen::Vector3d::Constant (-1.0), Eigen::Vector3d::Constant (1.0));
    for (const auto &p : points)
      dt.insert (p);
    std::vector<std::array<int, 4>> tets;
    for (int t = 0; t < dt.tetCapacity (); ++t)
      if (dt.alive (t))
        tets.push_back (dt.tet (t));
    return std::make_pair (tets, dt.vertexCount ());
  };
  const auto first = build (), second = build ();
  EXPECT_EQ (first, second);
  DelaunayTetrahedralisation dt (Eigen::Vector3d::Constant (-1.0), Eigen::Vector3d::Constant (1.0));
  for (const auto &p : points)
    dt.insert (p);
  expectValid (dt);
}
