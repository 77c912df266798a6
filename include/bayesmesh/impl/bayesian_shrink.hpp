#pragma once

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>

#include <chrono>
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
  shrinkPoints (state, ds, sigma_, options_);
  timings_.graph = state.graph_seconds;
  timings_.frames = state.frames_seconds;
  timings_.updates = state.updates_seconds;
  iterations_ = state.iterations;
  last_displacement_ = state.last_displacement;
  converged_ = state.converged;

  // Paper 2.2 and 4: the points that could not move onto the surface are left sparse; the filter takes them.
  auto shrunk = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  shrunk->resize (state.points.size ());
  for (std::size_t j = 0; j < state.points.size (); ++j)
    (*shrunk)[j].getVector3fMap () = state.points[j];
  DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setInputCloud (shrunk);
  filter.setNumberOfThreads (options_.threads);
  pcl::Indices kept;
  const auto filter_start = std::chrono::steady_clock::now ();
  if (final_filter_)
    filter.filter (kept);
  else
  {
    kept.resize (shrunk->size ());
    for (std::size_t j = 0; j < kept.size (); ++j)
      kept[j] = static_cast<int> (j);
  }
  timings_.final_filter = std::chrono::duration<double> (std::chrono::steady_clock::now () - filter_start).count ();
  std::vector<char> is_kept (shrunk->size (), 0);
  for (const auto j : kept)
    is_kept[j] = 1;
  for (std::size_t j = 0; j < shrunk->size (); ++j)
    if (!is_kept[j])
      removed_.push_back (origin[j]);

  output.resize (kept.size ());
  for (std::size_t o = 0; o < kept.size (); ++o)
  {
    const int j = kept[o];
    PointOutT &p = output[o];
    pcl::copyPoint (cloud[origin[j]], p);  // carries colour, intensity, ... where both types have them
    p.getVector3fMap () = state.points[j];
    const float density = final_filter_ ? filter.getDensities ()[j] : ds[j];
    detail::writeShrunk (p, state.normals[j], state.curvature[j], state.penalty[j], density);
  }
  output.width = static_cast<std::uint32_t> (output.size ());
  output.height = 1;
  output.is_dense = true;
  for (const auto &p : output)
    output.is_dense = output.is_dense && std::isfinite (p.normal_x);
}
