#pragma once

#include <bayesmesh/point_types.h>

#include <pcl/features/feature.h>

#include <vector>

namespace bayesmesh {

/** \brief PCA normals, the curvature penalty and the point weights of paper section 2.3.
  *
  * For every point: the covariance M of its neighbourhood about the neighbourhood's centre (3), its
  * eigenvalues l1 <= l2 <= l3 with eigenvectors v1, v2, v3; the normal is v1 (unoriented), the curvature
  * penalty is Cur = (l2 - l1) / l3 (4), near 1 on a flat, clean neighbourhood and small near edges, corners and
  * noise; the weight is w = Ds * Cur (5), Ds being the kernel density (1) of DensityOutlierFilter.
  *
  * Densities: pass the filter's with setDensities() (one per input point, with the filter's sigma), or let
  * the estimator run a DensityOutlierFilter on the input itself.
  * Neighbourhood: as any pcl::Feature, setKSearch() or setRadiusSearch(); when neither is set, a radius of
  * radiusFactor * sigma (default 6) is used, so that no size is hand-picked. Why that large: (4) is sensitive to
  * noise across the surface (a flat disc of radius R with noise s across it has Cur ~ 1 - 4 s^2 / R^2), and on
  * scans whose noise exceeds the spacing sigma follows the noise (about 1.4 s measured); at 6 sigma the median
  * Cur of a box face with 0.5 % noise is 0.84, at 3 sigma only 0.59.
  * Points that are not finite, or have fewer than 3 neighbours, get NaN normals and a zero penalty and weight.
  */
template <typename PointInT, typename PointOutT = PointWeighted>
class CurvatureWeightEstimation : public pcl::Feature<PointInT, PointOutT>
{
public:
  using Ptr = std::shared_ptr<CurvatureWeightEstimation<PointInT, PointOutT>>;
  using ConstPtr = std::shared_ptr<const CurvatureWeightEstimation<PointInT, PointOutT>>;
  using PointCloudOut = typename pcl::Feature<PointInT, PointOutT>::PointCloudOut;

  CurvatureWeightEstimation () { this->feature_name_ = "CurvatureWeightEstimation"; }

  /** Densities Ds (1), one per point of the input cloud, and the window width they were taken at. */
  void setDensities (const std::vector<float> &densities, double sigma)
  {
    densities_ = densities;
    sigma_ = sigma;
  }
  /** The densities and sigma used by the last run (computed when none were given). */
  const std::vector<float> &getDensities () const { return densities_; }
  double getSigma () const { return sigma_; }

  /** Radius = factor * sigma when neither k nor a radius is set (default 6). */
  void setRadiusFactor (double factor) { radius_factor_ = factor; }
  double getRadiusFactor () const { return radius_factor_; }

  /** OpenMP threads, 0 (default) = OpenMP's choice. */
  void setNumberOfThreads (int threads) { threads_ = threads; }

protected:
  bool initCompute () override;
  bool deinitCompute () override;

private:
  void computeFeature (PointCloudOut &output) override;

  std::vector<float> densities_;
  double sigma_ = 0.0;
  double radius_factor_ = 6.0;
  int threads_ = 0;
  bool radius_derived_ = false;
  // The caller's clouds and radius while compute () works on unit-frame copies.
  bool in_unit_frame_ = false;
  typename pcl::PointCloud<PointInT>::ConstPtr given_input_, given_surface_;
  double given_radius_ = 0.0;
};

}  // namespace bayesmesh

#ifdef PCL_NO_PRECOMPILE
#include <bayesmesh/impl/curvature_weight_estimation.hpp>
#endif
