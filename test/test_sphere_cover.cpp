// The adaptive sphere cover (first half of the mesher, paper section 5) on noise-free shapes with their true
// normals, so that only the cover itself is under test.
#include <bayesmesh/mesh_checks.h>
#include <bayesmesh/sphere_cover.h>

#include <synthetic_shapes.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

using namespace bayesmesh;
using bayesmesh::test::Shape;

namespace {

struct Input
{
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<float> weights;
};

Input input (Shape shape, std::size_t n)
{
  Input in;
  in.points = test::sampleTrueSurface (shape, n, 5);
  for (const auto &p : in.points)
    in.normals.push_back (test::closestSurfaceNormal (shape, p.cast<double> ()).cast<float> ());
  in.weights.assign (in.points.size (), 1.0f);
  return in;
}

std::vector<CoverSphere> cover (const Input &in, double tolerance)
{
  SphereCoverOptions o;
  o.tolerance = tolerance;
  return coverBySpheres (in.points, in.normals, in.weights, o);
}

double median (std::vector<double> v)
{
  std::nth_element (v.begin (), v.begin () + v.size () / 2, v.end ());
  return v[v.size () / 2];
}

}  // namespace

TEST (SphereCover, PlaneVerticesLieOnThePlaneAndCoverEveryPoint)
{
  const Input in = input (Shape::Plane, 20000);
  const auto spheres = cover (in, 0.002);
  ASSERT_FALSE (spheres.empty ());
  EXPECT_LT (spheres.size (), in.points.size () / 10);
  for (const auto &s : spheres)
  {
    EXPECT_LT (std::abs (s.vertex.z ()), 1e-5f);
    EXPECT_LE ((s.vertex - in.points[s.centre]).norm (), s.radius);
  }
  for (const auto &p : in.points)
  {
    bool inside = false;
    for (const auto &s : spheres)
      inside = inside || (p - in.points[s.centre]).norm () <= s.radius;
    ASSERT_TRUE (inside);
  }
}

TEST (SphereCover, ToleranceControlsTheSize)
{
  const Input in = input (Shape::Torus, 40000);
  std::size_t last = static_cast<std::size_t> (-1);
  for (const double tolerance : {0.0002, 0.0005, 0.001, 0.002})
  {
    const std::size_t count = cover (in, tolerance).size ();
    EXPECT_LT (count, last) << tolerance;
    last = count;
  }
}

TEST (SphereCover, CreaseVerticesLandOnTheCrease)
{
  // With exact normals the quadric of a sphere that straddles a box edge is minimised on the edge itself: the
  // sharp feature comes back from the planes, whatever the sphere's size.
  const Input in = input (Shape::Box, 60000);
  const double diag = test::diagonal (Shape::Box);
  const double tolerance = 0.001;
  const auto spheres = cover (in, tolerance);
  std::size_t straddling = 0;
  for (const auto &s : spheres)
  {
    EXPECT_LE (test::distanceToSurface (Shape::Box, s.vertex.cast<double> ()), tolerance * diag);
    const double centre_to_edge = test::distanceToSharpEdge (Shape::Box, in.points[s.centre].cast<double> ());
    if (centre_to_edge < 0.5 * s.radius)
    {
      ++straddling;
      EXPECT_LE (test::distanceToSharpEdge (Shape::Box, s.vertex.cast<double> ()), tolerance * diag);
    }
  }
  EXPECT_GT (straddling, 4u);
}

TEST (SphereCover, LargeWhereFlatSmallWhereCurved)
{
  // The plane's spheres reach the radius cap (a tenth of the diagonal); the unit sphere's stop where its
  // sagitta exceeds the tolerance, so they shrink as the square root of it.
  const double tolerance = 0.0002;
  auto medianRadius = [&] (Shape shape) {
    const Input in = input (shape, 40000);
    std::vector<double> r;
    for (const auto &s : cover (in, tolerance))
      r.push_back (s.radius / test::diagonal (shape));
    return median (r);
  };
  const double flat = medianRadius (Shape::Plane), curved = medianRadius (Shape::Sphere);
  EXPECT_GT (flat, 3.0 * curved);
}

// The tangent planes of a curved patch meet off it, on its convex side, by about a quarter of the sagitta
// (r^2 / 4R on a sphere of radius R): a smooth patch's vertex is placed midway between that point and the points'
// mean height, on the surface. Noise-free samples with their true normals; measured, the vertices' median distance
// to the surface over r^2 / 4R (the tube's R on the torus): the planes' point alone 1.00 on the sphere at both
// tolerances and 0.53 on the torus, midway 0.005-0.01 and 0.002. (At 0.005 the torus's spheres reach 0.6 of the
// tube's radius, where the quadric constrains two directions and the vertex stays the planes' point.)
TEST (SphereCover, CurvedVerticesLieOnTheSurface)
{
  const std::pair<Shape, double> cases[] = {{Shape::Sphere, 0.002}, {Shape::Sphere, 0.005}, {Shape::Torus, 0.002}};
  for (const auto &[shape, tolerance] : cases)
  {
    const Input in = input (shape, 40000);
    const double curvature = shape == Shape::Sphere ? 1.0 : 1.0 / 0.2;
    std::vector<double> off, bias;
    for (const auto &s : cover (in, tolerance))
    {
      off.push_back (test::distanceToSurface (shape, s.vertex.cast<double> ()));
      bias.push_back (static_cast<double> (s.radius) * s.radius * curvature / 4.0);
    }
    ASSERT_FALSE (off.empty ());
    EXPECT_LT (median (off), 0.1 * median (bias)) << test::shapeName (shape) << " at " << tolerance;
  }
}

TEST (SphereCover, DeterministicAndDegenerate)
{
  const Input in = input (Shape::Cylinder, 10000);
  const auto a = cover (in, 0.002), b = cover (in, 0.002);
  ASSERT_EQ (a.size (), b.size ());
  for (std::size_t i = 0; i < a.size (); ++i)
  {
    EXPECT_EQ (a[i].centre, b[i].centre);
    EXPECT_EQ (a[i].vertex, b[i].vertex);
  }
  EXPECT_TRUE (coverBySpheres ({}, {}, {}, {}).empty ());
  EXPECT_TRUE (coverBySpheres ({Eigen::Vector3f::Zero (), Eigen::Vector3f::Ones ()}, {Eigen::Vector3f::UnitZ (),
               Eigen::Vector3f::UnitZ ()}, {1.f, 1.f}, {}).empty ());
}

// --- Connectivity (meshSphereCover) and the mesh checks. Work in progress: the box does not close yet (see
// the issue note); what holds so far is asserted here.

TEST (MeshChecks, SeeWhatTheyShouldSee)
{
  const std::vector<Eigen::Vector3f> v = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  const auto tetra = checkMesh (v, {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}});
  EXPECT_EQ (tetra.boundary_edges, 0u);
  EXPECT_EQ (tetra.inconsistent_edges, 0u);
  EXPECT_EQ (tetra.euler, 2);
  EXPECT_EQ (tetra.isolated_vertices, 1u);
  EXPECT_EQ (checkMesh (v, {{0, 1, 2}, {0, 1, 3}}).inconsistent_edges, 1u);
  EXPECT_EQ (checkMesh (v, {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}).non_manifold_edges, 1u);
  EXPECT_EQ (checkMesh (v, {{0, 1, 2}, {0, 3, 4}}).non_fan_vertices, 1u);
  EXPECT_EQ (checkMesh (v, {{0, 1, 1}}).degenerate_triangles, 1u);
  EXPECT_EQ (tetra.intersecting_pairs, 0u);
  // Two triangles that pierce each other, sharing no vertex, and two that lie apart.
  const std::vector<Eigen::Vector3f> w = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}, {0.5f, 0.5f, -1}, {0.5f, 0.5f, 1}, {1.5f, 1.5f, 1},
                                          {5, 5, 5}, {6, 5, 5}, {5, 6, 5}};
  EXPECT_EQ (countSelfIntersections (w, {{0, 1, 2}, {3, 4, 5}}), 1u);
  EXPECT_EQ (countSelfIntersections (w, {{0, 1, 2}, {6, 7, 8}}), 0u);
}

// The grid finds what testing every pair finds, on a soup of triangles of mixed sizes (a few spanning many
// cells), and with flags only the pairs that have a flagged triangle.
TEST (MeshChecks, GridFindsEveryCuttingPair)
{
  std::mt19937 random (7);
  std::uniform_real_distribution<float> unit (0.0f, 1.0f);
  std::vector<Eigen::Vector3f> v;
  std::vector<std::array<int, 3>> triangles;
  for (int t = 0; t < 400; ++t)
  {
    const Eigen::Vector3f corner (unit (random), unit (random), unit (random));
    const float size = t % 50 == 0 ? 0.6f : 0.15f;
    for (int c = 0; c < 3; ++c)
      v.push_back (corner + size * Eigen::Vector3f (unit (random), unit (random), unit (random)));
    triangles.push_back ({3 * t, 3 * t + 1, 3 * t + 2});
  }
  std::vector<std::pair<std::size_t, std::size_t>> every;
  for (std::size_t a = 0; a < triangles.size (); ++a)
    for (std::size_t b = a + 1; b < triangles.size (); ++b)
      if (!findSelfIntersections (v, {triangles[a], triangles[b]}).empty ())
        every.emplace_back (a, b);
  ASSERT_GT (every.size (), 20u);
  EXPECT_EQ (findSelfIntersections (v, triangles), every);
  std::vector<char> flagged (triangles.size (), 0);
  for (std::size_t t = 0; t < triangles.size (); t += 3)
    flagged[t] = 1;
  std::vector<std::pair<std::size_t, std::size_t>> with_flag;
  for (const auto &p : every)
    if (flagged[p.first] || flagged[p.second])
      with_flag.push_back (p);
  EXPECT_EQ (findSelfIntersections (v, triangles, flagged, 2), with_flag);
}

namespace {

MeshReport meshOf (const Input &in, double tolerance, CoverMesh *out = nullptr)
{
  SphereCoverOptions o;
  o.tolerance = tolerance;
  const SphereCover sphere_cover (in.points, in.normals, in.weights, o);
  CoverMesh mesh = meshSphereCover (sphere_cover, sphere_cover.cover (), {});
  const MeshReport r = checkMesh (mesh.vertices, mesh.triangles);
  if (out)
    *out = std::move (mesh);
  return r;
}

void expectClosedManifold (const MeshReport &r, long euler)
{
  EXPECT_EQ (r.non_manifold_edges, 0u);
  EXPECT_EQ (r.boundary_edges, 0u);
  EXPECT_EQ (r.inconsistent_edges, 0u);
  EXPECT_EQ (r.degenerate_triangles, 0u);
  EXPECT_EQ (r.non_fan_vertices, 0u);
  EXPECT_EQ (r.isolated_vertices, 0u);
  EXPECT_EQ (r.components, 1u);
  EXPECT_EQ (r.euler, euler);
}

}  // namespace

TEST (SphereCoverMesh, ClosedShapesGiveClosedManifolds)
{
  CoverMesh sphere;
  expectClosedManifold (meshOf (input (Shape::Sphere, 100000), 0.002, &sphere), 2);
  expectClosedManifold (meshOf (input (Shape::Sphere, 100000), 0.0005), 2);
  expectClosedManifold (meshOf (input (Shape::Torus, 100000), 0.002), 0);
  expectClosedManifold (meshOf (input (Shape::Cylinder, 100000), 0.002), 2);
  // Outward: the normals of a sphere point away from its centre.
  for (std::size_t i = 0; i < sphere.vertices.size (); ++i)
    ASSERT_GT (sphere.normals[i].dot (sphere.vertices[i]), 0.0f);
}

TEST (SphereCoverMesh, FlatPatchStaysOpenWithOneBorder)
{
  const MeshReport r = meshOf (input (Shape::Plane, 50000), 0.002);
  EXPECT_EQ (r.non_manifold_edges, 0u);
  EXPECT_EQ (r.inconsistent_edges, 0u);
  EXPECT_GT (r.boundary_edges, 0u);
  EXPECT_EQ (r.components, 1u);
  EXPECT_EQ (r.euler, 1);  // a disc: one boundary loop, no holes
}
