#pragma once

#include <bayesmesh/kernel_density.h>

#include <pcl/filters/filter_indices.h>

#include <vector>

namespace bayesmesh {

/** \brief Removes outliers by kernel density, paper sections 2.1-2.2.
  *
  * Every point gets the Gaussian kernel density (1) over its support set, the point itself and its k nearest
  * distinct neighbours (found once, in one kd-tree pass). The window width is chosen without a hand-picked
  * kernel size: sigma* minimises the density entropy (2) over a log-spaced scan refined by Brent's method.
  * A point is kept when Ds > xi = ratio * mean Ds (ratio 0.4 by default), or when, sparser than that, it lies on
  * a coherent surface (KernelDensity::keep: its neighbours flat beyond chance and the point on their plane, or on
  * the planes of its coherent neighbours at creases).
  *
  * Where this departs from the paper. A global xi treats a sparsely sampled region like an outlier cloud, and
  * range scans are 5-20x sparser at grazing angles and far from the scanner than facing it: on a sphere sampled
  * 20x more densely at one pole than at the other, xi alone removed half the points of the sparsest fifth. A
  * sparse point is therefore removed only when it is also off any surface its neighbours describe; outliers,
  * scattered in a volume, are neither flat nor on the plane of the surface they sit beside. The other way round,
  * a cluster of outliers as dense as the surface passes xi; a small group of kept points lying apart from the
  * rest that fills a volume (no sheet, as wide every way, its neighbourhoods not flat) is removed as well
  * (KernelDensity::kClumpShare).
  *
  * How "the mean density when the data is evenly distributed" is read: the plain mean of Ds over the
  * evaluated (finite, selected) points. The paper sets xi after shrinking, when the surface is thin; the mean
  * then is that of the evenly sampled surface plus a few outliers. Readings that leave the outliers out of the
  * mean (a trimmed mean, the median) were measured and moved the result by less than the sampling scatter.
  *
  * The decision width. At sigma* itself each point's kernel covers about one neighbour spacing, so a point's
  * density counts only a handful of neighbours; on raw scans whose noise exceeds the spacing, that scatter
  * alone puts 2-4 % of true surface points below 0.4 of the mean (measured on a box with 1 % noise). The
  * decision is therefore taken at sigma = widthFactor * sigma* (2 by default), where the count is several
  * times larger: measured 0.5 % of surface points removed with every outlier beyond the noise band gone.
  * getSigma() is that decision width; getEntropyOptimalSigma() is sigma* itself.
  *
  * Exact duplicates are merged and counted by their multiplicity (a kd-tree over many identical points
  * degrades to a linear scan per query: PCL issue #1146). Non-finite points are always removed (counted in
  * getNumberOfNonFinite()); negative mode returns the low-density finite points. Fewer than two distinct
  * points: every finite point is kept and sigma is 0.
  */
template <typename PointT>
class DensityOutlierFilter : public pcl::FilterIndices<PointT>
{
public:
  using Ptr = std::shared_ptr<DensityOutlierFilter<PointT>>;
  using ConstPtr = std::shared_ptr<const DensityOutlierFilter<PointT>>;

  explicit DensityOutlierFilter (bool extract_removed_indices = false)
    : pcl::FilterIndices<PointT> (extract_removed_indices)
  {
    this->filter_name_ = "DensityOutlierFilter";
  }

  /** Window width of (1); 0 (default) chooses it by minimising the entropy (2). */
  void setSigma (double sigma) { user_sigma_ = sigma; }
  /** The window width used by the last run (the decision width, see the class comment). */
  double getSigma () const { return sigma_; }
  /** The entropy minimiser sigma* of the last run (0 when sigma was set by the user). */
  double getEntropyOptimalSigma () const { return entropy_sigma_; }

  /** With automatic sigma, the decision width is this factor times sigma* (default 2). */
  void setWidthFactor (double factor) { width_factor_ = factor; }
  double getWidthFactor () const { return width_factor_; }

  /** xi = ratio * mean density (default 0.4, as in the paper). */
  void setThresholdRatio (double ratio) { ratio_ = ratio; }
  double getThresholdRatio () const { return ratio_; }

  /** Size k of the support set (default 24). */
  void setNeighbours (int k) { k_ = k; }
  int getNeighbours () const { return k_; }

  /** OpenMP threads, 0 (default) = OpenMP's choice. */
  void setNumberOfThreads (int threads) { threads_ = threads; }

  /** Ds of (1) at getSigma(), one per input point; NaN for points not evaluated (non-finite or not in
    * the indices). */
  const std::vector<float> &getDensities () const { return densities_; }
  /** The scanned entropy curve (2), sorted by sigma; empty when sigma was set by the user. */
  const std::vector<EntropySample> &getEntropyCurve () const { return curve_; }
  double getMeanDensity () const { return mean_density_; }
  double getThreshold () const { return ratio_ * mean_density_; }
  std::size_t getNumberOfNonFinite () const { return non_finite_; }
  /** Distinct points of the last run sparser than xi but kept on a coherent surface. */
  std::size_t getNumberOfSparseSurfacePoints () const { return sparse_kept_; }

  using pcl::FilterIndices<PointT>::filter;

protected:
  using pcl::FilterIndices<PointT>::applyFilter;
  void applyFilter (pcl::Indices &indices) override;

private:
  double user_sigma_ = 0.0;
  double width_factor_ = kDefaultWidthFactor;
  double ratio_ = kDefaultThresholdRatio;
  int k_ = kDefaultSupportSize;
  int threads_ = 0;

  double sigma_ = 0.0;
  double entropy_sigma_ = 0.0;
  double mean_density_ = 0.0;
  std::size_t non_finite_ = 0;
  std::size_t sparse_kept_ = 0;
  std::vector<float> densities_;
  std::vector<EntropySample> curve_;
};

}  // namespace bayesmesh

#ifdef PCL_NO_PRECOMPILE
#include <bayesmesh/impl/density_outlier_filter.hpp>
#endif
