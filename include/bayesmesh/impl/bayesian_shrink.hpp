#pragma once

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/density_outlier_filter.h>

#include <bayesmesh/neighbours.h>
#include <bayesmesh/unit_frame.h>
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
  neighbours_used_ = 0;
  row_neighbours_ = 0;
  noise_ratio_ = noise_deviation_ = 0.0;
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

  // The points that take part: finite, with a finite density. When they are the whole cloud in order (the usual
  // case), neither the indices nor the densities are copied (peak memory); otherwise origin maps them back.
  auto usable = [&] (pcl::index_t i) {
    const PointInT &p = cloud[i];
    return std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z) && std::isfinite (densities_[i]);
  };
  bool whole_cloud = selected.size () == cloud.size ();
  for (std::size_t j = 0; whole_cloud && j < selected.size (); ++j)
    whole_cloud = selected[j] == static_cast<pcl::index_t> (j) && usable (selected[j]);
  ShrinkState state;
  pcl::Indices origin;
  std::vector<float> ds;
  state.points.reserve (selected.size ());
  for (const auto i : selected)
  {
    if (!whole_cloud && !usable (i))
    {
      removed_.push_back (i);
      continue;
    }
    state.points.emplace_back (cloud[i].x, cloud[i].y, cloud[i].z);
    if (!whole_cloud)
    {
      origin.push_back (i);
      ds.push_back (densities_[i]);
    }
  }
  if (state.points.empty ())
    return;
  auto source = [&] (std::size_t j) { return whole_cloud ? static_cast<pcl::index_t> (j) : origin[j]; };
  // Fewer than two distinct points have no sigma: shrinkPoints then moves nothing. It works in the unit frame
  // (unit_frame.h); the densities (1) and the moves over sigma are the same there.
  options_.final_filter = final_filter_;
  const UnitFrame frame = toWorkingFrame (state.points);
  shrinkPoints (state, whole_cloud ? densities_ : ds, sigma_ / frame.scale, options_);
  timings_.graph = state.graph_seconds;
  timings_.frames = state.frames_seconds;
  timings_.updates = state.updates_seconds;
  iterations_ = state.iterations;
  neighbours_used_ = state.neighbours;
  row_neighbours_ = state.row_neighbours;
  noise_ratio_ = state.noise_ratio;
  noise_deviation_ = state.noise_deviation * frame.scale;
  last_displacement_ = state.last_displacement * frame.scale;
  converged_ = state.converged;

  timings_.final_filter = state.filter_seconds;
  releaseFreedMemory ();  // the stage's own arrays, before the output cloud
  const std::size_t count = state.point_to_unique.size ();
  std::size_t kept = 0;
  for (std::size_t j = 0; j < count; ++j)
    kept += state.kept[state.point_to_unique[j]] ? 1 : 0;
  output.reserve (kept);  // exactly: a growing cloud copies itself
  for (std::size_t j = 0; j < count; ++j)
  {
    const std::uint32_t u = state.point_to_unique[j];
    if (!state.kept[u])
    {
      removed_.push_back (source (j));
      continue;
    }
    PointOutT p;
    pcl::copyPoint (cloud[source (j)], p);  // carries colour, intensity, ... where both types have them
    p.getVector3fMap () = frame.isIdentity () ? state.shrunk[u] : frame.fromUnitFloat (state.shrunk[u]);
    detail::writeShrunk (p, state.normals[u], state.curvature[u], state.penalty[u], state.final_density[u]);
    output.push_back (p);
  }
  output.width = static_cast<std::uint32_t> (output.size ());
  output.height = 1;
  output.is_dense = true;
  for (const auto &p : output)
    output.is_dense = output.is_dense && std::isfinite (p.normal_x);
}
