// bayesmesh::Pipeline: the whole chain in one call on a synthetic shape with a known surface.
#include <bayesmesh/pipeline.h>

#include <synthetic_shapes.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>

using namespace bayesmesh;
using bayesmesh::test::Shape;


TEST (Pipeline, ClosedTorusWithConsistentReport)
{
  const auto s = test::sampleNoisy (Shape::Torus, 60000, 2);
  const pcl::PointCloud<pcl::PointXYZ> before = *s.cloud;
  Pipeline pipeline;
  std::vector<Pipeline::Stage> stages;
  bool fractions_in_range = true;
  pipeline.setProgressCallback ([&] (Pipeline::Stage stage, double fraction, const std::string &) {
    stages.push_back (stage);
    fractions_in_range = fractions_in_range && fraction >= 0.0 && fraction <= 1.0;
  });
  const TriangleMeshData mesh = pipeline.reconstruct (s.cloud);
  const PipelineReport &r = pipeline.getReport ();

  // The input is untouched.
  ASSERT_EQ (s.cloud->size (), before.size ());
  for (std::size_t i = 0; i < before.size (); ++i)
    ASSERT_EQ ((*s.cloud)[i].getVector3fMap (), before[i].getVector3fMap ());

  // A closed genus-1 manifold whose vertices lie on the true torus.
  EXPECT_EQ (r.mesh.non_manifold_edges, 0u);
  EXPECT_EQ (r.mesh.boundary_edges, 0u);
  EXPECT_EQ (r.mesh.inconsistent_edges, 0u);
  EXPECT_EQ (r.mesh.components, 1u);
  EXPECT_EQ (r.mesh.euler, 0);
  EXPECT_EQ (r.mesh.triangles, mesh.triangles.size ());
  const double diagonal = test::diagonal (Shape::Torus);
  double worst = 0.0;
  for (const auto &v : mesh.vertices)
    worst = std::max (worst, test::distanceToSurface (Shape::Torus, v.cast<double> ()) / diagonal);
  EXPECT_LT (worst, 0.01);

  // The report adds up: the 5 % outliers go in the first filter, few surface points later.
  EXPECT_EQ (r.input_points, before.size ());
  EXPECT_LT (r.filtered_points, r.input_points);
  EXPECT_GT (r.filtered_points, 0.93 * r.input_points);
  EXPECT_LE (r.shrunk_points, r.filtered_points);
  EXPECT_TRUE (r.converged);
  EXPECT_GT (r.sigma, 0.0);
  EXPECT_GE (r.total_seconds, r.filter_seconds + r.shrink_seconds + r.mesh_seconds - 1e-6);
  EXPECT_TRUE (fractions_in_range);
  ASSERT_FALSE (stages.empty ());
  EXPECT_EQ (stages.front (), Pipeline::Stage::Filter);
  EXPECT_EQ (stages.back (), Pipeline::Stage::Mesh);
  EXPECT_TRUE (std::is_sorted (stages.begin (), stages.end ()));
  // Stages are not kept unless asked.
  EXPECT_FALSE (pipeline.getFilteredCloud ());
  EXPECT_FALSE (pipeline.getShrunkCloud ());

  // The PolygonMesh overload gives the same mesh.
  pcl::PolygonMesh polygon_mesh;
  pipeline.reconstruct (s.cloud, polygon_mesh);
  EXPECT_EQ (polygon_mesh.polygons.size (), mesh.triangles.size ());
  EXPECT_EQ (static_cast<std::size_t> (polygon_mesh.cloud.width) * polygon_mesh.cloud.height, mesh.vertices.size ());
}

TEST (Pipeline, KeptStagesPartitionTheInput)
{
  const auto s = test::sampleNoisy (Shape::Torus, 30000, 5);
  Pipeline pipeline;
  pipeline.setKeepStages (true);
  pipeline.reconstruct (s.cloud);
  const PipelineReport &r = pipeline.getReport ();
  ASSERT_TRUE (pipeline.getFilteredCloud () && pipeline.getRemovedCloud ());
  EXPECT_EQ (pipeline.getFilteredCloud ()->size (), r.filtered_points);
  EXPECT_EQ (pipeline.getFilteredCloud ()->size () + pipeline.getRemovedCloud ()->size (), s.cloud->size ());
  ASSERT_TRUE (pipeline.getWeightedCloud () && pipeline.getShrunkCloud ());
  EXPECT_EQ (pipeline.getWeightedCloud ()->size (), r.filtered_points);
  EXPECT_EQ (pipeline.getShrunkCloud ()->size (), r.shrunk_points);
  // The removed points are the sparse ones: every kept density is above every removed one's threshold share.
  float lowest_kept = 1e30f, highest_removed = 0.0f;
  for (const auto &p : *pipeline.getFilteredCloud ())
    lowest_kept = std::min (lowest_kept, p.density);
  for (const auto &p : *pipeline.getRemovedCloud ())
    highest_removed = std::max (highest_removed, p.density);
  EXPECT_LT (highest_removed, lowest_kept);
  // The filter's clouds carry a density only: every other field is zero, not stale memory (issue 13, row 4).
  for (const auto *cloud : {pipeline.getFilteredCloud ().get (), pipeline.getRemovedCloud ().get ()})
    for (const auto &p : *cloud)
      ASSERT_TRUE (p.weight == 0.0f && p.penalty == 0.0f && p.curvature == 0.0f &&
                   p.getNormalVector4fMap () == Eigen::Vector4f::Zero () && p.data[3] == 1.0f);
  // Most removed points are the sampled outliers.
  std::size_t outliers = 0;
  for (const bool o : s.is_outlier)
    outliers += o;
  EXPECT_GT (pipeline.getRemovedCloud ()->size (), outliers / 2);
}

TEST (Pipeline, RejectsWhatCannotBeMeshed)
{
  Pipeline pipeline;
  EXPECT_THROW (pipeline.reconstruct (std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ()), std::runtime_error);
  auto two = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  two->push_back ({0.0f, 0.0f, 0.0f});
  two->push_back ({1.0f, 0.0f, 0.0f});
  EXPECT_THROW (pipeline.reconstruct (two), std::runtime_error);
}

// Issue 13, row 4: PointWeighted is zero-initialised by its constructor, as PCL's own point types are.
TEST (Pipeline, PointWeightedStartsAtZero)
{
  alignas (PointWeighted) unsigned char memory[sizeof (PointWeighted)];
  std::memset (memory, 0xa5, sizeof memory);
  const PointWeighted *p = new (memory) PointWeighted;
  EXPECT_EQ (p->getVector4fMap (), Eigen::Vector4f (0, 0, 0, 1));
  EXPECT_EQ (p->getNormalVector4fMap (), Eigen::Vector4f::Zero ());
  EXPECT_EQ (p->curvature, 0.0f);
  EXPECT_EQ (p->penalty, 0.0f);
  EXPECT_EQ (p->density, 0.0f);
  EXPECT_EQ (p->weight, 0.0f);
}

// Issue 13, rows 1 and 3: the whole chain at 2^-100, 2^100 (~1e30: the filter never returned) and 2^126 (near
// FLT_MAX: FLANN recursed without end). Every stage works in the unit frame, which is the same cloud at these
// exact scalings: the same mesh, scaled.
TEST (Pipeline, ExtremeScalesGiveTheSameMesh)
{
  const auto s = test::sampleNoisy (Shape::Box, 40000, 6);
  std::vector<TriangleMeshData> meshes;
  const int exponents[] = {-100, 100, 126};
  for (const int e : exponents)
  {
    auto scaled = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> (*s.cloud);
    for (auto &p : *scaled)
      p.getVector3fMap () = p.getVector3fMap ().unaryExpr ([e] (float v) { return std::ldexp (v, e); });
    Pipeline pipeline;
    meshes.push_back (pipeline.reconstruct (scaled));
    EXPECT_EQ (pipeline.getReport ().mesh.boundary_edges, 0u) << e;
    EXPECT_EQ (pipeline.getReport ().mesh.components, 1u) << e;
  }
  const double diagonal = test::diagonal (Shape::Box);
  for (std::size_t k = 1; k < meshes.size (); ++k)
  {
    ASSERT_EQ (meshes[k].triangles, meshes[0].triangles) << exponents[k];
    ASSERT_EQ (meshes[k].vertices.size (), meshes[0].vertices.size ());
    double worst = 0.0;
    for (std::size_t v = 0; v < meshes[0].vertices.size (); ++v)
      worst = std::max (worst, (meshes[k].vertices[v].cast<double> () * std::ldexp (1.0, -exponents[k]) -
                                meshes[0].vertices[v].cast<double> () * std::ldexp (1.0, -exponents[0]))
                                   .norm ());
    EXPECT_LE (worst, 1e-4 * diagonal) << exponents[k];
  }
}
