#pragma once
// Kernel density (1) and its entropy (2) over a fixed neighbour table: the non-template core shared by
// DensityOutlierFilter and CurvatureWeightEstimation (compiled once, whatever the point type).

#include <bayesmesh/neighbours.h>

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

/** Kernel densities over each point's k nearest distinct neighbours, found once (one kd-tree pass).
  *
  * Exact duplicates are merged first and carried as a multiplicity: a kd-tree over many identical points
  * degrades to a linear scan per query (PCL issue #1146), and a neighbour list full of copies of the point
  * itself says nothing about the density around it. Densities for any sigma are then sums over these
  * neighbours, so searching sigma costs no further tree queries. The neighbours are kept as a NeighbourTable
  * (16-bit index differences) and their squared distances recomputed from the positions at every evaluation,
  * exactly as first summed: a table of k floats a point was the largest array of the filter (96 bytes a point
  * at k = 24, against 48).
  */
class KernelDensity
{
public:
  /** How the squared distances of the neighbour lists were summed: recomputed the same way they are bitwise the
    * same, and so are the densities. */
  enum class DistanceSum
  {
    KdTree,     // FLANN's L2_Simple: ((dx^2 + dy^2) + dz^2), the kd-tree pass's order
    EigenNorm,  // Eigen's (p - q).squaredNorm () on Vector3f: dx^2 + (dy^2 + dz^2)
  };

  /** \param points finite points, released as soon as the duplicates are merged (peak memory);
    * \param neighbours k (distinct neighbours per point); \param threads 0 = OpenMP default. */
  KernelDensity (std::vector<Eigen::Vector3f> points, int neighbours, int threads);

  /** From neighbour lists another stage already has: row u of \a support lists distinct point u's nearest
    * distinct neighbours, nearest first; \a xyz holds 3 floats a distinct point and must outlive this object;
    * \a sum says how the order of \a support was measured. */
  KernelDensity (std::vector<std::uint32_t> point_to_unique, std::vector<std::uint32_t> multiplicity,
                 const float *xyz, NeighbourTable support, DistanceSum sum, int threads);

  // The positions may be this object's own: a copy would read the original's.
  KernelDensity (const KernelDensity &) = delete;
  KernelDensity &operator= (const KernelDensity &) = delete;
  KernelDensity (KernelDensity &&) = default;

  std::size_t size () const { return point_to_unique_.size (); }
  std::size_t uniqueSize () const { return multiplicity_.size (); }
  int neighbours () const { return k_; }
  /** The distinct point of each input point, and how many input points each distinct point stands for. */
  const std::vector<std::uint32_t> &pointToUnique () const { return point_to_unique_; }
  const std::vector<std::uint32_t> &multiplicity () const { return multiplicity_; }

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

  /** Minimises (2) over sigma: a log-spaced scan from spacing()/64 to reach(), then Brent's method around the
    * best sample. Every sample (sorted by sigma) goes to \a curve. */
  double minimiseEntropy (std::vector<EntropySample> *curve = nullptr) const;

  /** The outlier decision of DensityOutlierFilter: the window width (\a user_sigma if positive, else
    * \a width_factor times the entropy minimiser), the densities (1) there and their mean. With fewer than two
    * distinct points and no user sigma, sigma is 0 and every density 1 (nothing is sparser than the rest). */
  struct Decision
  {
    double sigma = 0.0;
    double entropy_sigma = 0.0;
    double mean = 0.0;
    std::vector<float> densities;  // per input point, or per distinct point if asked
    std::vector<EntropySample> curve;
  };
  Decision decide (double user_sigma, double width_factor, bool per_distinct_point = false) const;

  /** Which distinct points the filter keeps, given their densities (1) (\a distinct_densities, one a distinct
    * point), their \a mean and the ratio of the paper's threshold xi = \a threshold_ratio x mean. A point denser
    * than xi is kept, as in the paper. A sparser one is kept only where the sampling itself is sparse (its
    * neighbours' mean density at most kSparseSurroundings x the mean), it is not isolated (its density above
    * threshold_ratio x its neighbours' mean) and it lies on a coherent surface: so a sparsely scanned region
    * (grazing angles, far from the scanner: 5-20x sparser) survives while sparse clouds off the surface go, and a
    * sparse point among dense ones (a noise tail, an outlier beside the surface) goes as in the paper. Coherent:
    * the plane of its k neighbours is flat beyond what points scattered in a volume give by chance (smallest
    * covariance eigenvalue below kFlatRatio of the middle one; the plane itself fitted again without the
    * neighbours beyond 3 robust deviations), no thicker than the kernel width \a sigma the densities were taken
    * at (the sampling's own scale; a sheet of outliers along the outlier cloud's bounding box is thicker), and
    * the point lies on it within 3 of its deviations; or, at creases and borders, it lies on the planes of at
    * least a third of its coherent neighbours (and of 3 at least). Last, clumps go however dense they are
    * (kClumpShare): small groups apart from the rest that fill a volume. Sets \a sparse_kept (if given) to the
    * number of sparse distinct points kept. With \a amid_band, a point whose neighbours' mean density is above
    * kSparseSurroundings but at most kAmidSurroundings x the mean is a candidate too, where it lies amid its
    * neighbours (kSurroundedGap). Where a candidate's own neighbours are not flat (noise about as wide as the sparse
    * region's spacing), the plane of its neighbours' neighbours decides (kRingFlatRatio). With \a on_sheet (the
    * final filter, on shrunk points), a point below xi among dense neighbours is kept too where it lies on their
    * flat plane and amid them (kAmidOffset): after the shrink a surface is a thin sheet, and the kernel the entropy
    * picks there is about two spacings wide, so xi takes the sparsest points of the sampling's own random gaps
    * (box, 1 % noise, 10 % outliers: both filters took 1.80 % of its surface, 0.80 % with this; in the faces'
    * middles as much as at the edges), not just the points the shrink left detached, which lie off every sheet. */
  std::vector<std::uint8_t> keep (const std::vector<float> &distinct_densities, double sigma, double mean,
                                  double threshold_ratio, std::size_t *sparse_kept = nullptr,
                                  bool amid_band = false, bool on_sheet = false) const;

  /** Where the neighbours' mean density is at most this share of the mean, the sampling there is sparse. A
    * uniformly sampled surface's borders and corners lie above it: at 0.75 their stragglers were kept and the
    * mesher then closed a small open fragment and filled a large hole with coarse triangles (its tests); on a
    * sampling ramp the points at the edge of the sparse part, where the local density is 0.5-0.75 of the mean,
    * went by xi (about 2 % of the sparsest fifth): see kAmidSurroundings. */
  static constexpr double kSparseSurroundings = 0.5;

  /** The band between the sparse and the dense (keep's amid_band, the first filter's): on a sampling ramp the
    * noise tails where the density crosses xi have neighbours at 0.5-0.75 of the mean, and xi took them as it
    * keeps their likes in the denser part (the 20x sphere ramp, 0.3 % noise: 785 removed, 529 of them where the
    * sampling is 0.1-0.3 of the way up). A border's or corner's straggler has its neighbours to one side, an angle
    * of at least kSurroundedGap without any seen from it in their plane, and it still goes. Not in the final
    * filter: there the band's points are stragglers the shrink left (fandisk at tolerance 0.0005: 5 of its 10
    * matrix runs on seeds 1-5 closed with a handle, against none). Keeping there only the band's points on their
    * own flat plane (no crease rule) took 1.8 -> 0.8 % of a 20x box ramp at 0.3 % noise, where the shrunk cloud's
    * kernel is narrower than the ramp's middle spacing, but fandisk at 1 % noise and 0.0005 closed with a handle
    * on seeds 1 and 3. */
  static constexpr double kAmidSurroundings = 0.75;

  /** The band's straggler test, in degrees: a half-disk's neighbours leave 180 free. Before it the band used the
    * offset of the neighbours' centre (kAmidOffset), which a density gradient shifts too: on the 20x sphere ramp
    * the sparsest fifth lost 1.73 % of its points, 259 of its 345 losses band points failing that test (median
    * noise offset 2.2 deviations, on their surface), so both filters took 0.640 % of the sphere; with the gap
    * 0.586 %. The final filter's sheet rule keeps the offset test: with the gap there it kept more (the sphere ramp
    * 0.490 %) but the plate at 1 % noise closed with handles on 3 more of its 20 matrix runs. */
  static constexpr double kSurroundedGap = 150.0;

  /** The final filter's sheet rule (keep's on_sheet): a point lies amid its dense neighbours when the in-plane
    * offset of their centre from it is below this share of their in-plane RMS distance from it (a half-disk's:
    * 0.6). */
  static constexpr double kAmidOffset = 0.35;

  /** A plane of k nearest neighbours is flat when its smallest covariance eigenvalue is below this share of the
    * middle one. Measured over 20,000 draws of 24 points uniform in a ball (what sparse outliers look like): the
    * smallest was 0.185 (the median 0.67). A disk sampled at spacing s with Gaussian noise 0.3 s stays below 0.16
    * in 999 draws of 1,000, with noise 0.5 s below 0.15 in half: a sparse region much noisier than its spacing is
    * not told from outliers. (At 0.2, which 2 of the 20,000 draws reached, more of such a region was kept, but
    * also more outliers: box scanned 50x sparser behind, 10 % outliers, recall beyond 5 noise deviations 0.973
    * against 0.984.) */
  static constexpr double kFlatRatio = 0.15;

  /** Where a candidate's own neighbours are not flat (a sparse region's noise about as wide as its spacing), the
    * plane of them and their neighbours (80-150 points, about twice as wide) decides: its smallest covariance
    * eigenvalue below kRingFlatRatio of the middle one, at most kRingThickness x sigma^2, and the point within
    * kRingDeviations of its deviations. Measured on the candidates that their neighbours' plane rejected
    * (100,000 points; sphere and box, 20x ramps and scans, 0.5-1 % noise, 0-20 % outliers; torus 1 % noise 20 %
    * outliers): the surface points' ratio 0.21-0.23 at the median (95th percentile 0.32-0.44), the outliers'
    * 0.61-0.69 (5th percentile 0.27-0.32); thickness 1.2-1.5 sigma^2 (outliers' 5th percentile 2.9-4.4). Of the
    * outliers that passed (52 of 2,445 beside the box's sparse faces), all lay 3-4.5 noise deviations off the
    * surface; within 2.5 of the plane's deviations instead of 3 kept 32 of them and 99 % of the surface points.
    * Not in the band (kAmidSurroundings): a uniformly sampled box's corner points are candidates there, and their
    * wider plane, across an edge, is flat enough to keep a few by chance. */
  static constexpr double kRingFlatRatio = 0.3;
  static constexpr double kRingThickness = 2.0;
  static constexpr double kRingDeviations = 2.5;
  /** A point that only that wider plane keeps needs this share of its neighbours on the surface (above xi, on
    * their own flat plane or on a wider one): a sparse region's points pass together, points scattered in a
    * volume one here and there. Without it, 111 of the thin plate's 12,280 outlier candidates (1 % noise, 20 %
    * outliers) passed, most of them where the outliers' box ends (its face makes their sets half-balls, flat
    * to 0.26 and 1.85 sigma^2 thick at the median); over the matrix (seeds 1-5) the plate at 1 % noise lost 6
    * valid meshes and gained 5, fandisk lost one (at kRingThickness 1.75: 28 of the 40 plate and fandisk meshes
    * at 1 % noise changed, 4 lost, 4 gained). With it 8 of those 40 changed (2 lost, 2 gained) and the sparse
    * regions kept as much (sphere scanned 20x at 1 % noise: 3.37 -> 3.39 % removed by both filters). */
  static constexpr double kRingSupport = 0.5;

  /** Clumps: a group of kept points apart from the rest (a component of the graph of their neighbour lists other
    * than the largest), of kMinClumpPoints to kClumpShare of the kept points, that fills a volume (its smallest
    * covariance eigenvalue at least kClumpRoundness of its largest, and at least kClumpCore of its points within
    * half its RMS radius of its centroid, where a closed surface is hollow) is a cluster of outliers, however
    * dense: it is removed. Measured: 30 clusters of 150 points (Gaussian, deviation 0.02) 0.15-0.5 off a sphere
    * of radius 1 were all kept by xi, each as dense as the surface; the shrink flattened them into disks and the
    * mesh joined them to the sphere (32 boundary edges). Their roundness was 0.54-0.75; a piece of surface is a
    * sheet (a 150-point disk at 0.5 % noise: about 0.2). Small spheres of radius 0.08 at 0.2-0.5 % noise, as
    * round, have 0-0.8 % of their points in the core (a first rule, fewer than half the points' neighbourhoods
    * flat, removed them: such noise is over half their spacing). */
  static constexpr double kClumpShare = 0.01;
  static constexpr std::size_t kMinClumpPoints = 8;
  static constexpr double kClumpRoundness = 0.3;
  static constexpr double kClumpCore = 0.03;

private:
  // Removes the clumps (kClumpShare) from \a kept.
  void dropVolumeClumps (std::vector<std::uint8_t> &kept) const;

  void summarise ();
  template <DistanceSum Sum>
  void summariseWith ();

  // Per distinct point, (1) without its 1/n (times n), as float, for each sigma: visit (block, begin, end, sums)
  // once a block of rows, sums[(u - begin) * count + s].
  template <typename Visit>
  void forEachUniqueDensity (const double *sigmas, int count, Visit &&visit) const;
  template <DistanceSum Sum, typename Visit>
  void densityPass (const double *sigmas, int count, Visit &visit) const;

  // Per distinct point, (1) at sigma, as the float the per-point value is.
  std::vector<float> distinctDensities (double sigma) const;

  // (2) for several sigmas in one pass over the neighbours.
  std::vector<double> entropies (const std::vector<double> &sigmas) const;

  int k_;
  int threads_;
  std::vector<std::uint32_t> point_to_unique_;
  std::vector<std::uint32_t> multiplicity_;
  std::vector<float> own_xyz_;  // the merged points, when this object merged them
  const float *xyz_ = nullptr;
  NeighbourTable support_;      // nearest first; rows shorter than k only when fewer points exist
  DistanceSum sum_ = DistanceSum::KdTree;
  double spacing_ = 0.0;
  double reach_ = 0.0;
};

}  // namespace bayesmesh
