// Uses the installed bayesmesh like any PCL user would: a noisy plane with a few far outliers goes in, the
// outliers must come out. Exit code 0 only if they did.
#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>

#include <cstdio>
#include <random>

int main ()
{
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  std::mt19937 rng (5);
  std::uniform_real_distribution<float> u (0.f, 1.f);
  for (int i = 0; i < 20000; ++i)
    cloud->push_back ({u (rng), u (rng), 0.002f * (u (rng) - 0.5f)});
  for (int i = 0; i < 50; ++i)  // far above the plane
    cloud->push_back ({u (rng), u (rng), 0.2f + u (rng)});

  bayesmesh::DensityOutlierFilter<pcl::PointXYZ> filter (true);
  filter.setInputCloud (cloud);
  pcl::Indices kept;
  filter.filter (kept);
  std::size_t outliers_removed = 0;
  for (const int i : *filter.getRemovedIndices ())
    outliers_removed += i >= 20000;

  bayesmesh::CurvatureWeightEstimation<pcl::PointXYZ> weights;
  weights.setInputCloud (cloud);
  weights.setDensities (filter.getDensities (), filter.getSigma ());
  pcl::PointCloud<bayesmesh::PointWeighted> out;
  weights.compute (out);

  std::printf ("kept %zu of %zu, %zu of 50 outliers removed, %zu weighted points\n", kept.size (), cloud->size (),
               outliers_removed, out.size ());
  return outliers_removed == 50 && kept.size () > 19800 && out.size () == cloud->size () ? 0 : 1;
}
