#pragma once
// Kernel density (1) and its entropy (2) over a fixed neighbour table: the non-template core shared by
// DensityOutlierFilter and CurvatureWeightEstimation (compiled once, whatever the point type).

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace bayesmesh {

/** One sample of the entropy curve En(sigma), eq. (2). */
/** Defaults of the density filter, shared by every stage that runs it. */
constexpr int kDefaultSupportSize = 24;       // k of the support set SPT(p)
constexpr double kDefaultWidthFactor = 2.0;   // decision width = factor x the entropy minimiser
constexpr double kDefaultThresholdRatio = 0.4;

struct EntropySample
{
  double sigma;
  double entropy;
};

/** Squared distances from every point to its k nearest distinct neighbours, found in one kd-tree pass.
  *
  * Exact duplicates are merged first and carried as a multiplicity: a kd-tree over many identical points
  * degrades to a linear scan per query (PCL issue #1146), and a neighbour list full of copies of the point
  * itself says nothing about the density around it. Densities for any sigma are then sums over this table,
  * so searching sigma costs no further tree queries.
  */
class KernelDensity
{
public:
  /** \param points finite points, released as soon as the duplicates are merged (peak memory);
    * \param neighbours k (distinct neighbours per point); \param threads 0 = OpenMP default. */
  KernelDensity (std::vector<Eigen::Vector3f> points, int neighbours, int threads);

  /** From a neighbour table another stage already has: row u of \a sq_dist (k entries) holds the squared
    * distances from distinct point u to its nearest distinct neighbours, ascending, +inf past the last;
    * \a neighbour_multiplicity has the same shape, or is empty when every point is distinct. */
  KernelDensity (std::vector<std::uint32_t> point_to_unique, std::vector<std::uint32_t> multiplicity,
                 std::vector<float> sq_dist, std::vector<std::uint32_t> neighbour_multiplicity, int neighbours,
                 int threads);

  std::size_t size () const { return point_to_unique_.size (); }
  std::size_t uniqueSize () const { return multiplicity_.size (); }
  int neighbours () const { return k_; }

  /** Median distance to the nearest distinct neighbour: the sampling scale the sigma search starts from. */
  double spacing () const { return spacing_; }
  /** Median distance to the k-th distinct neighbour: beyond this the table truncates the kernel sum. */
  double reach () const { return reach_; }

  /** (1): Ds(p) = 1/n sum_i exp(-|p - p_i|^2 / (2 sigma^2)) over the support set SPT(p) = the point itself
    * and its k nearest distinct neighbours (with their copies); terms beyond 4 sigma (below exp(-8)) are
    * skipped. One value per input point. */
  std::vector<float> densities (double sigma) const;

  /** (2): En = -sum_k Ds_k / S log(Ds_k / S), S = sum_k Ds_k, over all n points. */
  double entropy (double sigma) const;

  /** Minimises (2) over sigma: a log-spaced scan from spacing()/64 to reach(), then golden-section
    * refinement around the best sample. The scanned samples (sorted by sigma) go to \a curve. */
  double minimiseEntropy (std::vector<EntropySample> *curve = nullptr) const;

  /** The outlier decision of DensityOutlierFilter: the window width (\a user_sigma if positive, else
    * \a width_factor times the entropy minimiser), the densities (1) there and their mean. With fewer than two
    * distinct points and no user sigma, sigma is 0 and every density 1 (nothing is sparser than the rest). */
  struct Decision
  {
    double sigma = 0.0;
    double entropy_sigma = 0.0;
    double mean = 0.0;
    std::vector<float> densities;
    std::vector<EntropySample> curve;
  };
  Decision decide (double user_sigma, double width_factor) const;

private:
  void summarise ();

  // Density per unique point, times n (the 1/n of (1) is applied by the callers that need it).
  void uniqueDensities (double sigma, std::vector<double> &out) const;

  int k_;
  int threads_;
  std::vector<std::uint32_t> point_to_unique_;
  std::vector<std::uint32_t> multiplicity_;
  std::vector<float> sq_dist_;               // uniqueSize() x k, ascending per row, +inf where none
  std::vector<std::uint32_t> neighbour_mult_; // same shape; empty when every point is distinct
  double spacing_ = 0.0;
  double reach_ = 0.0;
};

}  // namespace bayesmesh
