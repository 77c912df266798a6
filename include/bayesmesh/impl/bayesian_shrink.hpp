#pragma once

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>

#include <cmath>
#include <limits>

namespace bayesmesh {
namespace detail {

inline void writeShrunk (PointWeighted &p, const Eigen::Vector3f &normal, float curvature, float penalty,
                         float density)
{
  p.getNormalVector3fMap () = normal;
  p.curvature = curvature;
  p.penalty = penalty;
  p.density = density;
  p.weight = density * penalty;
}

template <typename PointT>
void writeShrunk (PointT &p, const Eigen::Vector3f &normal, float curvature, float, float)
{
  p.getNormalVector3fMap () = normal;
  p.curvature = curvature;
}

}  // namespace detail
}  // namespace bayesmesh

template <typename PointInT, typename PointOutT>
void bayesmesh::BayesianShrink<PointInT, PointOutT>::performProcessing (pcl::PointCloud<PointOutT> &output)
{
  const auto &cloud = *this->input_;
  const pcl::Indices &selected = *this->indices_;
  iterations_ = 0;
  last_displacement_ = 0.0;
  converged_ = false;
  removed_.clear ();
  output.clear ();

  if (!densities_.empty () && densities_.size () != cloud.size ())
  {
    PCL_ERROR ("[bayesmesh::BayesianShrink] %zu densities given for %zu input points\n", densities_.size (),
               cloud.size ());
    densities_.clear ();
  }
  if (densities_.empty ())
  {
    DensityOutlierFilter<PointInT> filter;
    filter.setInputCloud (this->input_);
    filter.setIndices (this->indices_);
    filter.setNumberOfThreads (options_.threads);
    pcl::Indices kept;
    filter.filter (kept);
    densities_ = filter.getDensities ();
    sigma_ = filter.getSigma ();
  }

  ShrinkState state;
  pcl::Indices origin;
  std::vector<float> ds;
  for (const auto i : selected)
  {
    const PointInT &p = cloud[i];
    if (std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z) && std::isfinite (densities_[i]))
    {
      state.points.emplace_back (p.x, p.y, p.z);
      origin.push_back (i);
      ds.push_back (densities_[i]);
    }
    else
      removed_.push_back (i);
  }
  if (state.points.empty ())
    return;
  // Fewer than two distinct points have no sigma: shrinkPoints then moves nothing.
  options_.final_filter = final_filter_;
  shrinkPoints (state, ds, sigma_, options_);
  timings_.graph = state.graph_seconds;
  timings_.frames = state.frames_seconds;
  timings_.updates = state.updates_seconds;
  iterations_ = state.iterations;
  last_displacement_ = state.last_displacement;
  converged_ = state.converged;

  timings_.final_filter = state.filter_seconds;
  for (std::size_t j = 0; j < state.points.size (); ++j)
  {
    if (!state.kept[j])
    {
      removed_.push_back (origin[j]);
      continue;
    }
    PointOutT p;
    pcl::copyPoint (cloud[origin[j]], p);  // carries colour, intensity, ... where both types have them
    p.getVector3fMap () = state.points[j];
    detail::writeShrunk (p, state.normals[j], state.curvature[j], state.penalty[j], state.final_density[j]);
    output.push_back (p);
  }
  output.width = static_cast<std::uint32_t> (output.size ());
  output.height = 1;
  output.is_dense = true;
  for (const auto &p : output)
    output.is_dense = output.is_dense && std::isfinite (p.normal_x);
}
