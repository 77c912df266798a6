#pragma once

#include <bayesmesh/density_outlier_filter.h>

#include <bayesmesh/neighbours.h>
#include <bayesmesh/unit_frame.h>
#include <cmath>
#include <limits>

template <typename PointT>
void bayesmesh::DensityOutlierFilter<PointT>::applyFilter (pcl::Indices &indices)
{
  const auto &cloud = *this->input_;
  const pcl::Indices &selected = *this->indices_;
  indices.clear ();
  this->removed_indices_->clear ();
  densities_.clear ();
  curve_.clear ();
  sigma_ = entropy_sigma_ = mean_density_ = 0.0;
  non_finite_ = 0;
  sparse_kept_ = 0;

  // Only finite points take part; the kd-tree would otherwise search garbage (PCL issue #5531). When they are the
  // whole cloud in order (the usual case), origin (which maps them back) is not made (peak memory).
  auto finite = [&] (pcl::index_t i) {
    const PointT &p = cloud[i];
    return std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z);
  };
  bool whole_cloud = selected.size () == cloud.size ();
  for (std::size_t j = 0; whole_cloud && j < selected.size (); ++j)
    whole_cloud = selected[j] == static_cast<pcl::index_t> (j) && finite (selected[j]);
  std::vector<Eigen::Vector3f> points;
  pcl::Indices origin;
  points.reserve (selected.size ());
  for (const auto i : selected)
  {
    if (whole_cloud || finite (i))
    {
      points.emplace_back (cloud[i].x, cloud[i].y, cloud[i].z);
      if (!whole_cloud)
        origin.push_back (i);
    }
    else
    {
      ++non_finite_;
      if (this->extract_removed_indices_)
        this->removed_indices_->push_back (i);
    }
  }
  if (points.empty ())
  {
    densities_.assign (cloud.size (), std::numeric_limits<float>::quiet_NaN ());
    return;
  }

  // The densities (1) depend on distances over sigma only: in the unit frame they are the same, and sigma
  // scales with the frame.
  const UnitFrame frame = toWorkingFrame (points);
  std::vector<float> ds;
  std::vector<std::uint8_t> keep;
  {
    const KernelDensity density (std::move (points), k_, threads_);
    KernelDensity::Decision decision = density.decide (user_sigma_ / frame.scale, width_factor_, true);
    sigma_ = decision.sigma * frame.scale;
    entropy_sigma_ = decision.entropy_sigma * frame.scale;
    mean_density_ = decision.mean;
    curve_ = std::move (decision.curve);
    // The paper's xi, except where the sampling itself is sparse (KernelDensity::keep).
    const std::vector<std::uint8_t> kept =
        density.keep (decision.densities, decision.sigma, mean_density_, ratio_, &sparse_kept_, true);
    // Per input point, through its distinct point.
    const auto &to_unique = density.pointToUnique ();
    ds.resize (to_unique.size ());
    keep.resize (to_unique.size ());
    for (std::size_t j = 0; j < ds.size (); ++j)
    {
      ds[j] = decision.densities[to_unique[j]];
      keep[j] = kept[to_unique[j]];
    }
  }
  releaseFreedMemory ();  // the neighbour lists and the merged points
  for (auto &sample : curve_)
    sample.sigma *= frame.scale;

  densities_.assign (cloud.size (), std::numeric_limits<float>::quiet_NaN ());
  indices.reserve (ds.size ());  // no growth copies
  for (std::size_t j = 0; j < ds.size (); ++j)
  {
    const pcl::index_t i = whole_cloud ? static_cast<pcl::index_t> (j) : origin[j];
    densities_[i] = ds[j];
    if ((keep[j] != 0) != this->negative_)
      indices.push_back (i);
    else if (this->extract_removed_indices_)
      this->removed_indices_->push_back (i);
  }
}
