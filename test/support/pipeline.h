#pragma once
// The chain a user runs before meshing, for the tests: density filter, then the shrink (weights inside, and
// its final filter) on the kept points with their densities.

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>

#include <pcl/common/io.h>

namespace bayesmesh::test {

// \a survivors (if given): the input indices of the output points, in order; \a filtered (if given): the
// density filter's output, the shrink's input.
template <typename PointOutT>
pcl::PointCloud<PointOutT> filterAndShrink (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud,
                                            BayesianShrink<pcl::PointXYZ, PointOutT> &shrink,
                                            pcl::Indices *survivors = nullptr,
                                            pcl::PointCloud<pcl::PointXYZ>::Ptr *filtered = nullptr)
{
  DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setInputCloud (cloud);
  pcl::Indices kept;
  filter.filter (kept);
  auto clean = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  pcl::copyPointCloud (*cloud, kept, *clean);
  std::vector<float> densities;
  for (const auto i : kept)
    densities.push_back (filter.getDensities ()[i]);
  shrink.setInputCloud (clean);
  shrink.setDensities (densities, filter.getSigma ());
  pcl::PointCloud<PointOutT> out;
  shrink.process (out);
  if (filtered)
    *filtered = clean;
  if (survivors)
  {
    std::vector<char> removed (kept.size (), 0);
    for (const auto j : shrink.getRemovedIndices ())
      removed[j] = 1;
    survivors->clear ();
    for (std::size_t j = 0; j < kept.size (); ++j)
      if (!removed[j])
        survivors->push_back (kept[j]);
  }
  return out;
}

}  // namespace bayesmesh::test
