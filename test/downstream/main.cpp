// Uses the installed bayesmesh like any PCL user would, with the README's example: a noisy sphere with a few far
// outliers goes in, a closed triangle mesh must come out, stage by stage and in one call. Exit code 0 only then.
#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/pipeline.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <utility>

namespace {

// Every edge in exactly two triangles: closed, and no edge with more than two.
bool closed (const pcl::PolygonMesh &mesh)
{
  std::map<std::pair<int, int>, int> uses;
  for (const auto &polygon : mesh.polygons)
    for (std::size_t e = 0; e < polygon.vertices.size (); ++e)
    {
      const int a = polygon.vertices[e], b = polygon.vertices[(e + 1) % polygon.vertices.size ()];
      ++uses[{std::min (a, b), std::max (a, b)}];
    }
  for (const auto &entry : uses)
    if (entry.second != 2)
      return false;
  return mesh.polygons.size () > 100;
}

}  // namespace

int main ()
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  std::mt19937 rng (5);
  std::normal_distribution<float> gauss (0.f, 1.f);
  std::uniform_real_distribution<float> u (-1.5f, 1.5f);
  for (int i = 0; i < 20000; ++i)
  {
    Eigen::Vector3f p (gauss (rng), gauss (rng), gauss (rng));
    p = p.normalized () * (1.0f + 0.005f * gauss (rng));
    cloud->push_back ({p.x (), p.y (), p.z ()});
  }
  for (int i = 0; i < 50; ++i)
    cloud->push_back ({u (rng), u (rng), 2.0f + u (rng)});  // far above the sphere

  // The README's example.
  bayesmesh::DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setInputCloud (cloud);
  auto clean = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  filter.filter (*clean);
  bayesmesh::BayesianShrink<pcl::PointXYZ> shrink;
  shrink.setInputCloud (clean);
  auto shrunk = std::make_shared<pcl::PointCloud<bayesmesh::PointWeighted>> ();
  shrink.process (*shrunk);
  bayesmesh::SphereCoverMesher<bayesmesh::PointWeighted> mesher;
  mesher.setInputCloud (shrunk);
  pcl::PolygonMesh mesh;
  mesher.reconstruct (mesh);

  bayesmesh::Pipeline pipeline;
  pcl::PolygonMesh one_call;
  pipeline.reconstruct (cloud, one_call);

  std::printf ("kept %zu of %zu; stages: %zu triangles, %s; pipeline: %zu triangles, %s\n", clean->size (),
               cloud->size (), mesh.polygons.size (), closed (mesh) ? "closed" : "NOT closed",
               one_call.polygons.size (), closed (one_call) ? "closed" : "NOT closed");
  const bool outliers_gone = clean->size () <= 20000 && clean->size () > 19800;
  return outliers_gone && closed (mesh) && closed (one_call) ? 0 : 1;
}
