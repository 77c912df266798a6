#pragma once

#include <bayesmesh/bayesian_shrink_core.h>
#include <bayesmesh/point_types.h>

#include <pcl/surface/processing.h>

#include <utility>
#include <vector>

namespace bayesmesh {

/** \brief Moves every point to the most probable surface: the Bayesian shrinking iteration of paper sections
  * 3-4, then the density filter again for the detached outliers.
  *
  * Each iteration, over a fixed graph of the k nearest neighbours (found once on the input; k by default from the
  * noise: 48, or 20 x (noise deviation / spacing)^2 rounded down to 64, 96 or 128 where the noise spans several
  * spacings, measured on the input by PCA at a sample of its points; above 384, up to 512, rows of 128 drawn
  * from a thinned subset of the points, so that the neighbourhood is as wide at the cost of 128):
  * - recomputed during the full steps: every point's PCA normal and curvature penalty (3)-(4), and so its
  *   weight w = Ds * Cur (5), from the current positions: as the noise goes the neighbourhoods flatten and Cur
  *   rises. The densities Ds stay those of the input (the points move by about the noise, which barely
  *   changes a kernel sum of width sigma), and so does the graph (a kd-tree a pass would cost more than it).
  * - the update: every point goes to the minimiser of alpha (n . (x - c))^2 + (1 - alpha) phi_x / sum c_i, the
  *   manifold term (10) and the prior (7) as shares of one step, alpha = 2 eps^2, lowered where the point's Cur
  *   is below the cloud's median (beside edges); the derivation from (12)-(15) is at the update in
  *   src/bayesian_shrink_core.cpp.
  * - cooling: after fullSteps iterations (4 by default) each step is a quarter of the previous one (halving
  *   gave the same accuracy in 4 more iterations); at full length points beside edges slide into the creases
  *   for ever.
  * It stops when every point moved less than 1e-2 sigma in an iteration, or at maxIterations (30), reported as
  * not converged. sigma is the density filter's window width. Measured on a 100,000-point box with 0.5 %
  * noise: RMS distance to the truth 0.095 % of the diagonal (PCL MLS 0.122 %), 0.164 % within 1 % of an edge
  * (MLS 0.281 %).
  *
  * Input: any xyz cloud, already rid of its gross outliers (DensityOutlierFilter). Densities: setDensities()
  * with the filter's, or computed here. Output: the shrunk points that survive the final density filter (the
  * decision of DensityOutlierFilter, KernelDensity::keep, at the shrunk positions), with their PCA normals
  * (unoriented); getRemovedIndices() lists the input points that did not.
  */
template <typename PointInT, typename PointOutT = PointWeighted>
class BayesianShrink : public pcl::CloudSurfaceProcessing<PointInT, PointOutT>
{
public:
  using Ptr = std::shared_ptr<BayesianShrink<PointInT, PointOutT>>;
  using ConstPtr = std::shared_ptr<const BayesianShrink<PointInT, PointOutT>>;

  /** eps of (10), 0.4-0.6 (default 0.5: the curvature biases of the two terms cancel). */
  void setEpsilon (double epsilon) { options_.epsilon = epsilon; }
  double getEpsilon () const { return options_.epsilon; }
  /** k of the neighbour graph; 0 (default): from the measured noise (48-128 nearest, or 128 of a thinned subset). */
  void setNeighbours (int k) { options_.neighbours = k; }
  int getNeighbours () const { return options_.neighbours; }
  /** The last run's neighbourhood, in points: the k set, or the one chosen from the noise. */
  int getNeighboursUsed () const { return neighbours_used_; }
  /** The last run's graph rows: getNeighboursUsed (), or 128 drawn from a thinned subset of the points when the
    * noise asked for a wider neighbourhood. */
  int getRowNeighbours () const { return row_neighbours_; }
  /** The last run's measured (noise deviation / spacing)^2 (0 when k was set). */
  double getNoiseOverSpacingSquared () const { return noise_ratio_; }
  /** The last run's noisy sheet, its deviation across the surface as the noise measure saw it (both faces of a
    * thin part within its probe), in the cloud's units (0 when k was set): what SphereCoverMesher::setNoiseDeviation
    * takes. */
  double getNoiseDeviation () const { return noise_deviation_; }
  void setMaxIterations (int iterations) { options_.max_iterations = iterations; }
  int getMaxIterations () const { return options_.max_iterations; }
  /** Iterations at full step length before the cooling (default 4). */
  void setFullSteps (int steps) { options_.full_steps = steps; }
  /** Run the density filter on the shrunk points (default true). */
  void setFinalFilter (bool enabled) { final_filter_ = enabled; }
  void setNumberOfThreads (int threads) { options_.threads = threads; }
  /** Called after every iteration with its number (from 1) and its largest move over sigma (progress). */
  void setIterationCallback (const std::function<void (int, double)> &callback) { options_.on_iteration = callback; }

  /** Densities Ds (1), one per point of the input cloud, and their window width sigma (moved in if given as an
    * rvalue: no second copy). */
  void setDensities (std::vector<float> densities, double sigma)
  {
    densities_ = std::move (densities);
    sigma_ = sigma;
  }

  int getIterations () const { return iterations_; }
  double getLastDisplacement () const { return last_displacement_; }
  bool hasConverged () const { return converged_; }
  double getSigma () const { return sigma_; }
  /** Seconds of the last run: neighbour graph, PCA frames, updates, final filter. */
  struct Timings
  {
    double graph = 0.0, frames = 0.0, updates = 0.0, final_filter = 0.0;
  };
  const Timings &getTimings () const { return timings_; }
  /** Input points not in the output: non-finite, or removed by the final filter. */
  const pcl::Indices &getRemovedIndices () const { return removed_; }

protected:
  void performProcessing (pcl::PointCloud<PointOutT> &output) override;

private:
  ShrinkOptions options_;
  bool final_filter_ = true;
  std::vector<float> densities_;
  double sigma_ = 0.0;
  int iterations_ = 0;
  int neighbours_used_ = 0;
  int row_neighbours_ = 0;
  double noise_ratio_ = 0.0;
  double noise_deviation_ = 0.0;
  double last_displacement_ = 0.0;
  bool converged_ = false;
  pcl::Indices removed_;
  Timings timings_;
};

}  // namespace bayesmesh

#ifdef PCL_NO_PRECOMPILE
#include <bayesmesh/impl/bayesian_shrink.hpp>
#endif
