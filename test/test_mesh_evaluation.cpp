// The accuracy measures of the comparison (test support) against cases whose answer is known in closed form.
#include <mesh_evaluation.h>
#include <synthetic_shapes.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace bayesmesh;
using bayesmesh::test::Shape;

namespace {

// The synthetic box (half-extents 0.5, 0.4, 0.3) as 12 outward triangles, scaled by s.
void boxMesh (double s, std::vector<Eigen::Vector3f> &v, test::Triangles &t)
{
  v.clear ();
  for (int i = 0; i < 8; ++i)
    v.emplace_back ((i & 1 ? 0.5f : -0.5f) * s, (i & 2 ? 0.4f : -0.4f) * s, (i & 4 ? 0.3f : -0.3f) * s);
  t = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
       {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
}

}  // namespace

TEST (MeshEvaluation, ClosestPointOnTriangleRegions)
{
  const Eigen::Vector3d a (0, 0, 0), b (1, 0, 0), c (0, 1, 0);
  EXPECT_TRUE (test::closestPointOnTriangle ({0.2, 0.2, 3}, a, b, c).isApprox (Eigen::Vector3d (0.2, 0.2, 0)));
  EXPECT_TRUE (test::closestPointOnTriangle ({-1, -1, 0}, a, b, c).isApprox (a));
  EXPECT_TRUE (test::closestPointOnTriangle ({2, -0.5, 1}, a, b, c).isApprox (b));
  EXPECT_TRUE (test::closestPointOnTriangle ({0.5, -2, 0}, a, b, c).isApprox (Eigen::Vector3d (0.5, 0, 0)));
  EXPECT_TRUE (test::closestPointOnTriangle ({1, 1, 0}, a, b, c).isApprox (Eigen::Vector3d (0.5, 0.5, 0)));
}

TEST (MeshEvaluation, ExactBoxScoresPerfectly)
{
  std::vector<Eigen::Vector3f> v;
  test::Triangles t;
  boxMesh (1.0, v, t);
  test::EvaluationOptions o;
  o.samples = 20000;
  const auto truth = test::syntheticTruth (Shape::Box);
  const test::MeshAccuracy a = test::evaluateMesh (*truth, v, t, o);
  EXPECT_LT (a.mean, 1e-6);
  EXPECT_DOUBLE_EQ (a.precision, 1.0);
  EXPECT_DOUBLE_EQ (a.completeness, 1.0);
  EXPECT_DOUBLE_EQ (a.fscore, 1.0);
  EXPECT_LT (a.normal_error, 1e-3);
  EXPECT_EQ (a.edge_triangles, 0u);  // the 12 triangles' centroids are far from the edges
  EXPECT_TRUE (std::isnan (a.edge_normal_error));

  // The same mesh as the ground truth: its 12 sharp edges are found, not the faces' diagonals (the +z centre is 0.4 from the nearest).
  const auto mesh_truth = test::meshTruth (v, t);
  EXPECT_NEAR (mesh_truth->diagonal (), test::diagonal (Shape::Box), 1e-6);
  EXPECT_NEAR (mesh_truth->distanceToSharpEdge ({0.0, 0.0, 0.3}), 0.4, 1e-3);
  EXPECT_NEAR (mesh_truth->distanceToSharpEdge ({0.5, 0.1, 0.3}), 0.0, 1e-3);
  EXPECT_NEAR (mesh_truth->distance ({0.0, 0.0, 0.35}), 0.05, 1e-6);
  EXPECT_NEAR (std::abs (mesh_truth->normal ({0.0, 0.0, 0.35}).z ()), 1.0, 1e-9);
  const test::MeshAccuracy m = test::evaluateMesh (*mesh_truth, v, t, o);
  EXPECT_DOUBLE_EQ (m.fscore, 1.0);
  EXPECT_LT (m.mean, 1e-6);
}

TEST (MeshEvaluation, ScaledAndPartialBoxes)
{
  const auto truth = test::syntheticTruth (Shape::Box);
  const double diagonal = test::diagonal (Shape::Box);
  test::EvaluationOptions o;
  o.samples = 20000;
  std::vector<Eigen::Vector3f> v;
  test::Triangles t;

  // 2 % larger: the x, y and z faces lie 0.010, 0.008 and 0.006 off, on areas 0.999, 1.248 and 1.665, so the
  // area mean is 0.00766 (a little more at the rims); only the z faces are within tau = 0.5 % of 1.414 = 0.0071.
  boxMesh (1.02, v, t);
  const test::MeshAccuracy big = test::evaluateMesh (*truth, v, t, o);
  EXPECT_NEAR (big.mean * diagonal, 0.00766, 0.0003);
  EXPECT_NEAR (big.precision, 1.665 / 3.912, 0.02);
  EXPECT_LT (big.normal_error, 1e-3);

  // Only the two z faces (area 1.6 of 3.76): precision 1; completeness that share plus the side-face bands
  // within tau of their rims (2 x perimeter 3.6 x 0.0071).
  boxMesh (1.0, v, t);
  const test::Triangles caps (t.begin (), t.begin () + 4);
  const test::MeshAccuracy part = test::evaluateMesh (*truth, v, caps, o);
  EXPECT_DOUBLE_EQ (part.precision, 1.0);
  EXPECT_NEAR (part.completeness, (1.6 + 2 * 3.6 * 0.005 * diagonal) / 3.76, 0.01);

  // A chamfer across the edge x = 0.5, y = 0.4: its normal is 45 degrees off either face's.
  const std::vector<Eigen::Vector3f> chamfer = {{0.5f, 0.39f, -0.1f}, {0.5f, 0.39f, 0.1f}, {0.49f, 0.4f, 0.0f}};
  const test::MeshAccuracy cut = test::evaluateMesh (*truth, chamfer, {{0, 1, 2}}, o);
  EXPECT_EQ (cut.edge_triangles, 1u);
  EXPECT_NEAR (cut.edge_normal_error, 45.0, 1e-3);
  EXPECT_NEAR (cut.normal_error, 45.0, 1e-3);
}

TEST (MeshEvaluation, MeshSurfaceSamplesLikeTheShape)
{
  // The box as a mesh, sampled with noise, outliers and a ramp: on the box, the noise a fraction of its diagonal.
  std::vector<Eigen::Vector3f> v;
  test::Triangles t;
  boxMesh (1.0, v, t);
  const test::SurfaceModel model = test::meshSurface (v, t);
  EXPECT_NEAR (model.area, test::area (Shape::Box), 1e-6);  // float vertices
  test::SampleOptions o;
  o.num_points = 50000;
  o.noise = 0.002;
  o.outlier_fraction = 0.1;
  o.sampling = test::Sampling::Ramp;
  o.sampling_ratio = 20.0;
  const test::SampledCloud s = test::sampleSurface (model, o);
  ASSERT_EQ (s.cloud->size (), 50000u);
  const double sigma = 0.002 * test::diagonal (Shape::Box);
  std::size_t outliers = 0;
  double sum = 0.0;
  for (std::size_t i = 0; i < s.cloud->size (); ++i)
  {
    outliers += s.is_outlier[i];
    if (s.is_outlier[i])
      continue;
    ASSERT_LT (test::distanceToSurface (Shape::Box, s.true_point[i].cast<double> ()), 1e-6);
    const double d = ((*s.cloud)[i].getVector3fMap () - s.true_point[i]).cast<double> ().norm ();
    sum += d * d;
  }
  EXPECT_EQ (outliers, 5000u);
  EXPECT_NEAR (std::sqrt (sum / 45000 / 3) / sigma, 1.0, 0.02);  // per-axis noise
  EXPECT_NEAR (s.surface_density ({0, 0, 0.3}, {0, 0, 1}) / s.surface_density ({0, 0, -0.3}, {0, 0, -1}), 20.0, 1e-4);
}
