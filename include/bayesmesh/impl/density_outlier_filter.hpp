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
  KernelDensity::Decision decision =
      KernelDensity (std::move (points), k_, threads_).decide (user_sigma_ / frame.scale, width_factor_);
  releaseFreedMemory ();  // the neighbour lists and the merged points
  sigma_ = decision.sigma * frame.scale;
  entropy_sigma_ = decision.entropy_sigma * frame.scale;
  mean_density_ = decision.mean;
  curve_ = std::move (decision.curve);
  for (auto &sample : curve_)
    sample.sigma *= frame.scale;
  const std::vector<float> &ds = decision.densities;
  const double xi = ratio_ * mean_density_;

  densities_.assign (cloud.size (), std::numeric_limits<float>::quiet_NaN ());
  indices.reserve (ds.size ());  // no growth copies
  for (std::size_t j = 0; j < ds.size (); ++j)
  {
    const pcl::index_t i = whole_cloud ? static_cast<pcl::index_t> (j) : origin[j];
    densities_[i] = ds[j];
    const bool dense = ds[j] > xi;
    if (dense != this->negative_)
      indices.push_back (i);
    else if (this->extract_removed_indices_)
      this->removed_indices_->push_back (i);
  }
}
