#pragma once

#include <bayesmesh/density_outlier_filter.h>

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

  // Only finite points take part; the kd-tree would otherwise search garbage (PCL issue #5531).
  std::vector<Eigen::Vector3f> points;
  pcl::Indices origin;
  points.reserve (selected.size ());
  origin.reserve (selected.size ());
  for (const auto i : selected)
  {
    const PointT &p = cloud[i];
    if (std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z))
    {
      points.emplace_back (p.x, p.y, p.z);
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

  KernelDensity::Decision decision =
      KernelDensity (std::move (points), k_, threads_).decide (user_sigma_, width_factor_);
  sigma_ = decision.sigma;
  entropy_sigma_ = decision.entropy_sigma;
  mean_density_ = decision.mean;
  curve_ = std::move (decision.curve);
  const std::vector<float> &ds = decision.densities;
  const double xi = ratio_ * mean_density_;

  densities_.assign (cloud.size (), std::numeric_limits<float>::quiet_NaN ());
  for (std::size_t j = 0; j < origin.size (); ++j)
  {
    densities_[origin[j]] = ds[j];
    const bool dense = ds[j] > xi;
    if (dense != this->negative_)
      indices.push_back (origin[j]);
    else if (this->extract_removed_indices_)
      this->removed_indices_->push_back (origin[j]);
  }
}

