#include <bayesmesh/kernel_density.h>

#include <bayesmesh/neighbours.h>

#include <omp.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace bayesmesh {

namespace {

// Fixed-size blocks make every parallel sum add up in the same order whatever the thread count; a block starts a
// block of the neighbour table.
constexpr std::size_t kBlock = 4096;
static_assert (kBlock % NeighbourTable::kBlock == 0, "a density block starts a block of the table");
// Terms beyond 4 sigma weigh less than exp(-8) = 3e-4 of the point's own: they no longer matter.
constexpr double kCutoffSigmas = 4.0;

double median (std::vector<float> values)
{
  if (values.empty ())
    return 0.0;
  auto mid = values.begin () + values.size () / 2;
  std::nth_element (values.begin (), mid, values.end ());
  return *mid;
}

}  // namespace

KernelDensity::KernelDensity (std::vector<Eigen::Vector3f> points, int neighbours, int threads)
  : k_ (neighbours), threads_ (threads)
{
  if (k_ < 1)
    throw std::invalid_argument ("KernelDensity: the number of neighbours must be at least 1");
  const std::size_t n = points.size ();
  if (n > std::numeric_limits<std::uint32_t>::max ())
    throw std::invalid_argument ("KernelDensity: too many points");

  UniquePoints unique = mergeDuplicates (std::move (points));
  releaseFreedMemory ();  // the input positions and the sort
  point_to_unique_ = std::move (unique.point_to_unique);
  multiplicity_ = std::move (unique.multiplicity);
  own_xyz_ = std::move (unique.xyz);
  xyz_ = own_xyz_.data ();
  if (multiplicity_.size () < 2)
    return;
  support_ = nearestNeighbourTable (own_xyz_.data (), multiplicity_.size (), k_, threads_);
  summarise ();
}

KernelDensity::KernelDensity (std::vector<std::uint32_t> point_to_unique, std::vector<std::uint32_t> multiplicity,
                              const float *xyz, NeighbourTable support, DistanceSum sum, int threads)
  : k_ (support.width ()), threads_ (threads), point_to_unique_ (std::move (point_to_unique)),
    multiplicity_ (std::move (multiplicity)), xyz_ (xyz), support_ (std::move (support)), sum_ (sum)
{
  if (support_.size () != multiplicity_.size ())
    throw std::invalid_argument ("KernelDensity: the neighbour lists do not match the points");
  if (multiplicity_.size () >= 2 && k_ >= 1)
    summarise ();
}

namespace {

// The two ways the neighbour lists' squared distances were first summed (DistanceSum), reproduced bitwise.
template <KernelDensity::DistanceSum Sum>
inline float squaredDistanceOf (const float *p, const float *q)
{
  if (Sum == KernelDensity::DistanceSum::EigenNorm)
    return (Eigen::Map<const Eigen::Vector3f> (q) - Eigen::Map<const Eigen::Vector3f> (p)).squaredNorm ();
  float d = 0.0f;
  for (int c = 0; c < 3; ++c)
  {
    const float t = p[c] - q[c];
    d += t * t;
  }
  return d;
}

}  // namespace

KernelDensity::Decision KernelDensity::decide (double user_sigma, double width_factor, bool per_distinct_point) const
{
  Decision d;
  if (user_sigma > 0.0)
    d.sigma = user_sigma;
  else if (uniqueSize () >= 2)
  {
    d.entropy_sigma = minimiseEntropy (&d.curve);
    d.sigma = width_factor * d.entropy_sigma;
  }
  std::vector<float> distinct =
      d.sigma > 0.0 ? distinctDensities (d.sigma) : std::vector<float> (uniqueSize (), 1.0f);
  // The mean over the input points, summed in their order.
  double sum = 0.0;
  for (const std::uint32_t u : point_to_unique_)
    sum += distinct[u];
  d.mean = point_to_unique_.empty () ? 0.0 : sum / static_cast<double> (point_to_unique_.size ());
  if (per_distinct_point)
    d.densities = std::move (distinct);
  else
  {
    d.densities.resize (point_to_unique_.size ());
    for (std::size_t i = 0; i < d.densities.size (); ++i)
      d.densities[i] = distinct[point_to_unique_[i]];
  }
  return d;
}

namespace {

// The plane of a point's neighbours (kept by KernelDensity::keep for the sparse points and their neighbours).
struct LocalPlane
{
  float normal[3] = {0.0f, 0.0f, 1.0f};
  float offset = 0.0f;     // n . x on the plane
  float tolerance = 0.0f;  // how far off it a point still lies on it
  bool flat = false;

  float distance (const float *p) const
  {
    return std::abs (normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2] - offset);
  }
};

// Buffers of fitLocalPlane, one set a thread.
struct PlaneBuffers
{
  std::vector<char> inlier;
  std::vector<double> residual, sorted;
};

// The plane of the points nb[0..count) (without the point itself: an outlier beside a surface does not tilt it).
// Fitted twice, the second time without the points farther than 3 robust deviations (1.4826 x the median
// distance) from the first plane, so that outliers among a sparse region's points (where both are about as
// dense) neither tilt nor thicken the plane a point is measured against. Flat is judged on all of them (what
// kFlatRatio was measured on: the refit's inliers, cut along the first normal, would make a ball of outliers look
// flat) and the refit no thicker than sigma.
LocalPlane fitLocalPlane (const float *xyz, const std::uint32_t *nb, int count, double flat_ratio, double sigma,
                          PlaneBuffers &buffers)
{
  LocalPlane plane;
  if (count < 5)
    return plane;  // too few to tell a plane from chance
  auto point = [&] (int j) {
    return Eigen::Map<const Eigen::Vector3f> (xyz + 3 * static_cast<std::size_t> (nb[j])).cast<double> ();
  };
  std::vector<char> &inlier = buffers.inlier;
  inlier.assign (count, 1);
  int inliers = count;
  Eigen::Vector3d centroid, n, lambda;
  bool flat_shape = false;
  for (int pass = 0; pass < 2; ++pass)
  {
    centroid.setZero ();
    for (int j = 0; j < count; ++j)
      if (inlier[j])
        centroid += point (j);
    centroid /= inliers;
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero ();
    for (int j = 0; j < count; ++j)
      if (inlier[j])
      {
        const Eigen::Vector3d d = point (j) - centroid;
        covariance.noalias () += d * d.transpose ();
      }
    covariance /= inliers;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect (covariance);
    lambda = eig.eigenvalues ().cwiseMax (0.0);
    n = eig.eigenvectors ().col (0);
    if (pass == 1)
      break;
    flat_shape = lambda[0] < flat_ratio * lambda[1];
    if (!flat_shape)
      return plane;
    buffers.residual.resize (count);
    for (int j = 0; j < count; ++j)
      buffers.residual[j] = std::abs (n.dot (point (j) - centroid));
    buffers.sorted = buffers.residual;
    std::nth_element (buffers.sorted.begin (), buffers.sorted.begin () + count / 2, buffers.sorted.end ());
    const double limit = 3.0 * 1.4826 * buffers.sorted[count / 2];
    inliers = 0;
    for (int j = 0; j < count; ++j)
    {
      inlier[j] = buffers.residual[j] <= limit;
      inliers += inlier[j];
    }
    if (inliers == count || inliers < 5)
      break;  // nothing to drop, or too few left to refit: the first plane
  }
  plane.normal[0] = static_cast<float> (n.x ());
  plane.normal[1] = static_cast<float> (n.y ());
  plane.normal[2] = static_cast<float> (n.z ());
  plane.offset = static_cast<float> (n.dot (centroid));
  // 3 deviations across the plane, and a tenth of the spread along it for rounding and curvature.
  plane.tolerance = static_cast<float> (3.0 * std::sqrt (lambda[0]) + 0.1 * std::sqrt (lambda[1]));
  plane.flat = flat_shape && lambda[0] <= sigma * sigma;
  return plane;
}

// Calls visit (u, neighbours, count) for the rows u of \a table with select (u), block by block on \a threads
// threads (a Reader starts at a block); the other rows are skipped without decoding.
template <typename Select, typename Visit>
void forEachSelectedRow (const NeighbourTable &table, int threads, Select &&select, Visit &&visit)
{
  const std::size_t m = table.size ();
  const int width = std::max (1, table.width ());
  const long long blocks = static_cast<long long> ((m + NeighbourTable::kBlock - 1) / NeighbourTable::kBlock);
#pragma omp parallel num_threads(threadCount (threads))
  {
    std::vector<std::uint32_t> nb (width);
#pragma omp for schedule(static)
    for (long long b = 0; b < blocks; ++b)
    {
      const std::size_t begin = static_cast<std::size_t> (b) * NeighbourTable::kBlock;
      NeighbourTable::Reader cursor (table, begin);
      for (std::size_t u = begin, end = std::min (m, begin + NeighbourTable::kBlock); u < end; ++u)
      {
        if (!select (u))
        {
          cursor.nextWhile ([] (std::uint32_t) { return false; });
          continue;
        }
        const int count = cursor.next (nb.data ());
        visit (u, nb.data (), count);
      }
    }
  }
}

// Whether point u lies amid its neighbours nb[0..count) on plane q: the in-plane offset of their centre from it is
// below kAmidOffset of their in-plane RMS distance from it.
bool amidNeighbours (const float *xyz, std::size_t u, const std::uint32_t *nb, int count, const LocalPlane &q)
{
  if (count == 0)
    return false;
  const Eigen::Map<const Eigen::Vector3f> x (xyz + 3 * u), normal (q.normal);
  Eigen::Vector3d offset = Eigen::Vector3d::Zero ();
  double spread = 0.0;
  for (int j = 0; j < count; ++j)
  {
    Eigen::Vector3f d = Eigen::Map<const Eigen::Vector3f> (xyz + 3 * static_cast<std::size_t> (nb[j])) - x;
    d -= normal.dot (d) * normal;
    offset += d.cast<double> ();
    spread += d.squaredNorm ();
  }
  return offset.norm () / count < KernelDensity::kAmidOffset * std::sqrt (spread / count);
}

// Whether point u has neighbours nb[0..count) all around it on plane q: no angle between consecutive ones, seen
// from it in the plane, wider than kSurroundedGap.
bool surroundedByNeighbours (const float *xyz, std::size_t u, const std::uint32_t *nb, int count,
                             const LocalPlane &q)
{
  const Eigen::Map<const Eigen::Vector3f> x (xyz + 3 * u), normal (q.normal);
  const Eigen::Vector3f across = normal.unitOrthogonal (), along = normal.cross (across);
  thread_local std::vector<double> angle;
  angle.clear ();
  for (int j = 0; j < count; ++j)
  {
    const Eigen::Vector3f d = Eigen::Map<const Eigen::Vector3f> (xyz + 3 * static_cast<std::size_t> (nb[j])) - x;
    const double a = across.dot (d), b = along.dot (d);
    if (a != 0.0 || b != 0.0)
      angle.push_back (std::atan2 (b, a));
  }
  return angle.size () >= 3 && widestAngularGap (angle) < KernelDensity::kSurroundedGap * (2.0 * M_PI) / 360.0;
}

inline Eigen::Vector3d pointOf (const float *xyz, std::size_t i)
{
  return Eigen::Map<const Eigen::Vector3f> (xyz + 3 * i).cast<double> ();
}

// The centroid and covariance of the points \a indices, summed in their order.
struct Spread
{
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero ();
};

Spread spreadOf (const float *xyz, const std::vector<std::uint32_t> &indices)
{
  Spread s;
  for (const std::uint32_t i : indices)
    s.centroid += pointOf (xyz, i);
  s.centroid /= static_cast<double> (indices.size ());
  for (const std::uint32_t i : indices)
  {
    const Eigen::Vector3d d = pointOf (xyz, i) - s.centroid;
    s.covariance.noalias () += d * d.transpose ();
  }
  s.covariance /= static_cast<double> (indices.size ());
  return s;
}

// Whether point u lies on the plane of the points \a ring (sorted: the sums in one order whatever the threads)
// and that plane is flat and thin (KernelDensity::kRingFlatRatio).
bool onRingPlane (const float *xyz, std::size_t u, const std::vector<std::uint32_t> &ring, double sigma)
{
  if (ring.size () < 5)
    return false;
  const Spread spread = spreadOf (xyz, ring);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect (spread.covariance);
  const Eigen::Vector3d lambda = eig.eigenvalues ().cwiseMax (0.0);
  const double distance = std::abs (eig.eigenvectors ().col (0).dot (pointOf (xyz, u) - spread.centroid));
  return lambda[0] < KernelDensity::kRingFlatRatio * lambda[1] &&
         lambda[0] <= KernelDensity::kRingThickness * sigma * sigma &&
         distance <= KernelDensity::kRingDeviations * std::sqrt (lambda[0]);
}

}  // namespace

std::vector<std::uint8_t> KernelDensity::keep (const std::vector<float> &distinct_densities, double sigma,
                                              double mean, double threshold_ratio, std::size_t *sparse_kept,
                                              bool amid_band, bool on_sheet) const
{
  const double threshold = threshold_ratio * mean;  // xi
  const std::size_t m = multiplicity_.size ();
  if (distinct_densities.size () != m)
    throw std::invalid_argument ("KernelDensity::keep: one density a distinct point is needed");
  if (sparse_kept)
    *sparse_kept = 0;
  std::vector<std::uint8_t> kept (m);
  for (std::size_t u = 0; u < m; ++u)
    kept[u] = distinct_densities[u] > threshold;
  if (support_.size () != m || m < 2)
    return kept;  // no neighbour lists (fewer than two distinct points): the paper's rule alone

  // Candidates: sparse points whose surroundings are sparse too (their neighbours' mean density at most
  // kSparseSurroundings x the mean: a sparse point among dense ones, a noise tail, a corner or an outlier beside
  // the surface, goes as in the paper) and which are not isolated (denser than threshold_ratio x their neighbours'
  // mean: an outlier beside a sparse region is sparser than that region's points). Only they and their neighbours
  // need a plane.
  constexpr std::uint8_t kCandidate = 1, kNeedsPlane = 2, kInBand = 4, kAmongDense = 8;
  const double surroundings_limit = amid_band ? kAmidSurroundings : kSparseSurroundings;
  std::vector<std::uint8_t> role (m, 0);
  // On one thread: a candidate marks its neighbours.
  forEachSelectedRow (support_, 1, [&] (std::size_t u) { return !kept[u]; },
                      [&] (std::size_t u, const std::uint32_t *nb, int count) {
    double around = 0.0;
    for (int j = 0; j < count; ++j)
      around += distinct_densities[nb[j]];
    const bool sparse_surroundings = around <= surroundings_limit * mean * count;
    if (count > 0 && on_sheet && !sparse_surroundings)
    {  // a gap in a shrunk sheet's sampling if it lies on its neighbours' plane: only its own plane is needed
      role[u] |= kCandidate | kNeedsPlane | kAmongDense;
      return;
    }
    const bool isolated = !(distinct_densities[u] * count > threshold_ratio * around);
    if (count == 0 || !sparse_surroundings || isolated)
      return;
    role[u] |= kCandidate | kNeedsPlane;
    if (around > kSparseSurroundings * mean * count)
      role[u] |= kInBand;
    for (int j = 0; j < count; ++j)
      role[nb[j]] |= kNeedsPlane;
  });

  std::vector<std::uint32_t> plane_of (m, std::numeric_limits<std::uint32_t>::max ());
  std::uint32_t planes = 0;
  for (std::size_t u = 0; u < m; ++u)
    if (role[u] & kNeedsPlane)
      plane_of[u] = planes++;
  if (planes == 0)
  {
    dropVolumeClumps (kept);  // no candidate
    return kept;
  }
  std::vector<LocalPlane> plane (planes);
  std::vector<std::uint8_t> coherent (planes, 0);  // the point lies on its own neighbours' flat plane
  // The rows of the points with a plane, for the candidates' neighbours' neighbours (rings).
  const int width = support_.width ();
  std::vector<std::uint32_t> row (static_cast<std::size_t> (planes) * width);
  std::vector<int> row_count (planes, 0);
  forEachSelectedRow (support_, threads_, [&] (std::size_t u) { return (role[u] & kNeedsPlane) != 0; },
                      [&] (std::size_t u, const std::uint32_t *nb, int count) {
    std::copy (nb, nb + count, row.begin () + static_cast<std::ptrdiff_t> (plane_of[u]) * width);
    row_count[plane_of[u]] = count;
    thread_local PlaneBuffers buffers;
    LocalPlane &q = plane[plane_of[u]];
    q = fitLocalPlane (xyz_, nb, count, kFlatRatio, sigma, buffers);
    coherent[plane_of[u]] = q.flat && q.distance (xyz_ + 3 * u) <= q.tolerance;
  });

  // Per point with a plane: kOnSurface (a candidate on its own flat plane or at a crease), kOnWiderPlane (a
  // candidate on the plane of its neighbours' neighbours only), 0 (neither, or no candidate).
  constexpr std::uint8_t kOnSurface = 1, kOnWiderPlane = 2;
  std::vector<std::uint8_t> verdict (planes, 0);
  forEachSelectedRow (support_, threads_, [&] (std::size_t u) { return (role[u] & kCandidate) != 0; },
                      [&] (std::size_t u, const std::uint32_t *nb, int count) {
    if ((role[u] & kInBand) && !surroundedByNeighbours (xyz_, u, nb, count, plane[plane_of[u]]))
      return;  // a border's or corner's straggler
    bool on_surface = coherent[plane_of[u]] != 0;
    if (role[u] & kAmongDense)
    {
      verdict[plane_of[u]] = on_surface && amidNeighbours (xyz_, u, nb, count, plane[plane_of[u]]) ? kOnSurface : 0;
      return;
    }
    if (!on_surface)
    {
      // Creases and borders: the point's own neighbours span two faces (not flat), but it lies on the planes of
      // the coherent ones on either side.
      int coherent_neighbours = 0, containing = 0;
      for (int j = 0; j < count; ++j)
      {
        const std::uint32_t i = plane_of[nb[j]];
        if (!coherent[i])
          continue;
        ++coherent_neighbours;
        containing += plane[i].distance (xyz_ + 3 * u) <= plane[i].tolerance;
      }
      on_surface = containing >= 3 && 3 * containing >= coherent_neighbours;
    }
    if (on_surface)
    {
      verdict[plane_of[u]] = kOnSurface;
      return;
    }
    if (!(role[u] & kInBand) && !plane[plane_of[u]].flat)
    {
      // Too noisy for its own neighbours' plane: the plane of its neighbours' neighbours, twice as wide.
      thread_local std::vector<std::uint32_t> ring;
      ring.clear ();
      for (int j = 0; j < count; ++j)
      {
        const std::size_t i = plane_of[nb[j]];
        ring.push_back (nb[j]);
        for (int k = 0; k < row_count[i]; ++k)
          if (row[i * width + k] != u)
            ring.push_back (row[i * width + k]);
      }
      std::sort (ring.begin (), ring.end ());
      ring.erase (std::unique (ring.begin (), ring.end ()), ring.end ());
      if (onRingPlane (xyz_, u, ring, sigma))
        verdict[plane_of[u]] = kOnWiderPlane;
    }
  });
  // A point that only the wider plane keeps lies in a region of surface (kRingSupport).
  forEachSelectedRow (support_, threads_, [&] (std::size_t u) { return (role[u] & kCandidate) != 0; },
                      [&] (std::size_t u, const std::uint32_t *nb, int count) {
    const std::uint8_t v = verdict[plane_of[u]];
    if (v != kOnWiderPlane)
    {
      kept[u] = v == kOnSurface;
      return;
    }
    int supporting = 0;
    for (int j = 0; j < count; ++j)
      supporting += distinct_densities[nb[j]] > threshold || coherent[plane_of[nb[j]]] || verdict[plane_of[nb[j]]];
    kept[u] = supporting >= kRingSupport * count;
  });
  if (sparse_kept)
    for (std::size_t u = 0; u < m; ++u)
      *sparse_kept += (role[u] & kCandidate) && kept[u];
  dropVolumeClumps (kept);
  return kept;
}

namespace {

std::uint32_t findRoot (std::vector<std::uint32_t> &parent, std::uint32_t u)
{
  while (parent[u] != u)
  {
    parent[u] = parent[parent[u]];
    u = parent[u];
  }
  return u;
}

}  // namespace

void KernelDensity::dropVolumeClumps (std::vector<std::uint8_t> &kept) const
{
  // The kept points' components in the (undirected) graph of their neighbour lists: a sparse region joins the
  // dense one its rows reach, so only what lies apart from all the rest is a component of its own.
  const std::size_t m = kept.size ();
  std::vector<std::uint32_t> parent (m);
  std::iota (parent.begin (), parent.end (), 0u);
  forEachSelectedRow (support_, 1, [&] (std::size_t u) { return kept[u] != 0; },
                      [&] (std::size_t u, const std::uint32_t *nb, int count) {
    for (int j = 0; j < count; ++j)
      if (kept[nb[j]])
      {
        const std::uint32_t a = findRoot (parent, static_cast<std::uint32_t> (u)), b = findRoot (parent, nb[j]);
        if (a != b)
          parent[std::max (a, b)] = std::min (a, b);  // the smaller root: the same components in any order
      }
  });
  std::vector<std::uint32_t> size (m, 0);
  std::size_t total = 0;
  for (std::size_t u = 0; u < m; ++u)
    if (kept[u])
    {
      ++size[findRoot (parent, static_cast<std::uint32_t> (u))];
      ++total;
    }
  const std::uint32_t largest = *std::max_element (size.begin (), size.end ());
  const double most = kClumpShare * static_cast<double> (total);
  // Candidates: components apart from a larger one, small, of enough points for a shape.
  std::vector<std::vector<std::uint32_t>> members;
  std::vector<std::uint32_t> member_of (m, std::numeric_limits<std::uint32_t>::max ());
  for (std::size_t u = 0; u < m; ++u)
  {
    if (!kept[u])
      continue;
    const std::uint32_t r = findRoot (parent, static_cast<std::uint32_t> (u));
    if (size[r] < kMinClumpPoints || size[r] >= largest || static_cast<double> (size[r]) > most)
      continue;
    if (member_of[r] == std::numeric_limits<std::uint32_t>::max ())
    {
      member_of[r] = static_cast<std::uint32_t> (members.size ());
      members.emplace_back ();
    }
    members[member_of[r]].push_back (static_cast<std::uint32_t> (u));
  }
  if (members.empty ())
    return;
  // A clump fills a volume: as wide in every direction as in its widest (a surface's piece is a sheet, a thin
  // part a strand), and full at its centre. A small closed surface (a ball scanned all round) is as wide every
  // way, but hollow: its points lie about its radius from its centroid, so next to none within half its RMS radius
  // (a Gaussian cluster has 14 % there, points uniform in a ball 6 %, a sphere's points with noise of a quarter of
  // its radius 1.5 %, of 0.3 of it 3 %: beyond that a small noisy ball is a clump too).
  for (const auto &clump : members)
  {
    const Spread spread = spreadOf (xyz_, clump);
    const Eigen::Vector3d &centroid = spread.centroid;
    const Eigen::Matrix3d &covariance = spread.covariance;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect (covariance);
    const Eigen::Vector3d lambda = eig.eigenvalues ().cwiseMax (0.0);
    if (!(lambda[0] >= kClumpRoundness * lambda[2]))
      continue;
    const double core = 0.25 * covariance.trace ();  // (half the RMS radius) squared
    std::size_t central = 0;
    for (const std::uint32_t u : clump)
      central += (pointOf (xyz_, u) - centroid).squaredNorm () < core;
    if (static_cast<double> (central) >= kClumpCore * static_cast<double> (clump.size ()))
      for (const std::uint32_t u : clump)
        kept[u] = 0;
  }
}

void KernelDensity::summarise ()
{
  if (sum_ == DistanceSum::EigenNorm)
    summariseWith<DistanceSum::EigenNorm> ();
  else
    summariseWith<DistanceSum::KdTree> ();
}

template <KernelDensity::DistanceSum Sum>
void KernelDensity::summariseWith ()
{
  const std::size_t m = multiplicity_.size ();
  std::vector<float> nearest (m), kth (m);
  std::vector<std::uint32_t> nb (static_cast<std::size_t> (std::max (1, support_.width ())));
  NeighbourTable::Reader cursor (support_, 0);
  const float inf = std::numeric_limits<float>::infinity ();
  for (std::size_t u = 0; u < m; ++u)
  {
    const int count = cursor.next (nb.data ());
    const float *p = xyz_ + 3 * u;
    auto d2 = [&] (int j) { return squaredDistanceOf<Sum> (p, xyz_ + 3 * static_cast<std::size_t> (nb[j])); };
    nearest[u] = std::sqrt (count > 0 ? d2 (0) : inf);
    // The k-th neighbour, or the farthest one there is when fewer than k points exist.
    int last = count - 1;
    while (last > 0 && !std::isfinite (d2 (last)))
      --last;
    kth[u] = std::sqrt (last >= 0 ? d2 (last) : inf);
  }
  spacing_ = median (std::move (nearest));
  reach_ = median (std::move (kth));
}

template <typename Visit>
void KernelDensity::forEachUniqueDensity (const double *sigmas, int count, Visit &&visit) const
{
  if (sum_ == DistanceSum::EigenNorm)
    densityPass<DistanceSum::EigenNorm> (sigmas, count, visit);
  else
    densityPass<DistanceSum::KdTree> (sigmas, count, visit);
}

template <KernelDensity::DistanceSum Sum, typename Visit>
void KernelDensity::densityPass (const double *sigmas, int count, Visit &visit) const
{
  const std::size_t m = multiplicity_.size ();
  std::vector<float> inv_two_sigma2 (count), cutoff (count);
  float max_cutoff = 0.0f;
  for (int s = 0; s < count; ++s)
  {
    inv_two_sigma2[s] = static_cast<float> (1.0 / (2.0 * sigmas[s] * sigmas[s]));
    cutoff[s] = static_cast<float> (kCutoffSigmas * kCutoffSigmas * sigmas[s] * sigmas[s]);
    max_cutoff = std::max (max_cutoff, cutoff[s]);
  }
  const bool weighted = multiplicity_.size () < point_to_unique_.size ();
  const int degree = std::max (1, support_.width ());
  const long long blocks = static_cast<long long> ((m + kBlock - 1) / kBlock);
#pragma omp parallel num_threads(threadCount (threads_))
  {
    std::vector<std::uint32_t> nb (degree);
    std::vector<float> d (degree), w (degree), block_sums (kBlock * static_cast<std::size_t> (count));
    float *dk = d.data (), *wk = w.data ();
#pragma omp for schedule(static)
    for (long long b = 0; b < blocks; ++b)
    {
      const std::size_t begin = static_cast<std::size_t> (b) * kBlock, end = std::min<std::size_t> (m, begin + kBlock);
      NeighbourTable::Reader cursor (support_, begin);
      for (std::size_t u = begin; u < end; ++u)
      {
        // Nearest first: the distances past the widest cutoff are not needed.
        const float *p = xyz_ + 3 * u;
        if (count == 1)
        {
          // One width (the refinement's steps): each term as its neighbour is read, no arrays (a third faster).
          const float c = cutoff[0], f = inv_two_sigma2[0];
          float sum = static_cast<float> (multiplicity_[u]);
          cursor.nextWhile ([&] (std::uint32_t i) {
            const float di = squaredDistanceOf<Sum> (p, xyz_ + 3 * static_cast<std::size_t> (i));
            if (!(di <= c))
              return false;
            sum += (weighted ? static_cast<float> (multiplicity_[i]) : 1.0f) * std::exp (-di * f);
            return true;
          });
          block_sums[u - begin] = sum;
          continue;
        }
        const int row = cursor.next (nb.data ());
        int known = 0;
        while (known < row)
        {
          const std::uint32_t i = nb[known];
          const float di = squaredDistanceOf<Sum> (p, xyz_ + 3 * static_cast<std::size_t> (i));
          if (!(di <= max_cutoff))
            break;
          dk[known] = di;
          wk[known] = weighted ? static_cast<float> (multiplicity_[i]) : 1.0f;
          ++known;
        }
        for (int s = 0; s < count; ++s)
        {
          // The point itself (and its copies) weigh exp(0) = 1 each; at most k terms, so float suffices.
          const float c = cutoff[s], f = inv_two_sigma2[s];
          float sum = static_cast<float> (multiplicity_[u]);
          for (int j = 0; j < known && dk[j] <= c; ++j)
            sum += wk[j] * std::exp (-dk[j] * f);
          block_sums[(u - begin) * count + s] = sum;
        }
      }
      visit (static_cast<std::size_t> (b), begin, end, block_sums.data ());
    }
  }
}

std::vector<float> KernelDensity::distinctDensities (double sigma) const
{
  const double inv_n = 1.0 / static_cast<double> (point_to_unique_.size ());
  std::vector<float> out (multiplicity_.size ());
  forEachUniqueDensity (&sigma, 1, [&] (std::size_t, std::size_t begin, std::size_t end, const float *sums) {
    for (std::size_t u = begin; u < end; ++u)
      out[u] = static_cast<float> (static_cast<double> (sums[u - begin]) * inv_n);
  });
  return out;
}

std::vector<float> KernelDensity::densities (double sigma) const
{
  const std::vector<float> distinct = distinctDensities (sigma);
  std::vector<float> out (point_to_unique_.size ());
  for (std::size_t i = 0; i < out.size (); ++i)
    out[i] = distinct[point_to_unique_[i]];
  return out;
}

double KernelDensity::entropy (double sigma) const
{
  return entropies ({sigma})[0];
}

std::vector<double> KernelDensity::entropies (const std::vector<double> &sigmas) const
{
  const int count = static_cast<int> (sigmas.size ());
  std::vector<double> out (count, 0.0);
  if (point_to_unique_.empty () || count == 0)
    return out;
  // En = log S - (1/S) sum_k D_k log D_k with S = sum_k D_k; the 1/n of (1) cancels. Summed per block in the
  // order of the points, then over the blocks in order: the same sums whatever the thread count.
  const std::size_t m = multiplicity_.size ();
  const std::size_t blocks = (m + kBlock - 1) / kBlock;
  std::vector<double> s_block (blocks * count, 0.0), t_block (blocks * count, 0.0);
  forEachUniqueDensity (sigmas.data (), count, [&] (std::size_t b, std::size_t begin, std::size_t end, const float *sums) {
    for (int s = 0; s < count; ++s)
    {
      double sb = 0.0, tb = 0.0;
      for (std::size_t u = begin; u < end; ++u)
      {
        const double d = sums[(u - begin) * count + s];
        sb += multiplicity_[u] * d;
        tb += multiplicity_[u] * d * std::log (d);
      }
      s_block[b * count + s] = sb;
      t_block[b * count + s] = tb;
    }
  });
  for (int s = 0; s < count; ++s)
  {
    double total_s = 0.0, total_t = 0.0;
    for (std::size_t b = 0; b < blocks; ++b)
    {
      total_s += s_block[b * count + s];
      total_t += t_block[b * count + s];
    }
    out[s] = std::log (total_s) - total_t / total_s;
  }
  return out;
}

double KernelDensity::minimiseEntropy (std::vector<EntropySample> *curve) const
{
  std::vector<EntropySample> samples;
  // Non-finite distances (coordinates near float's limits: the stages work in the unit frame so that this does
  // not happen) leave no width to scan.
  if (uniqueSize () < 2 || !(spacing_ > 0.0) || !(reach_ > 0.0) || !std::isfinite (spacing_) || !std::isfinite (reach_))
  {
    if (curve)
      curve->clear ();
    return 0.0;
  }
  auto sample = [&] (double sigma) {
    samples.push_back ({sigma, entropy (sigma)});
    return samples.back ().entropy;
  };

  // Scan: two samples an octave from far below the spacing (En ~ log n) up to the table's reach, in one pass.
  const double lo = spacing_ / 64.0, hi = std::max (reach_, 2.0 * spacing_);
  const double step = std::sqrt (2.0);
  // Bounded by a count as well, so that no spacing or reach can make it endless: 256 half-octave steps span a
  // ratio of 2^128, far beyond any neighbour table's.
  constexpr std::size_t kMaxScan = 256;
  std::vector<double> scan;
  for (double s = lo; s <= hi * 1.0001 && scan.size () < kMaxScan; s *= step)
    scan.push_back (s);
  const std::vector<double> scanned = entropies (scan);
  for (std::size_t i = 0; i < scan.size (); ++i)
    samples.push_back ({scan[i], scanned[i]});
  std::size_t best = 0;
  for (std::size_t i = 1; i < samples.size (); ++i)
    if (samples[i].entropy < samples[best].entropy)
      best = i;

  // Brent's minimisation on log sigma inside the bracket around the best scanned sample (parabolic steps through
  // the three best points so far, golden-section steps where those fail), starting from that sample. Every
  // evaluation is a pass over all neighbour lists; on the merged dragon scans this takes 5-6 of them where golden
  // sections alone took 13 to the same bracket (log sigma to 4e-3, sigma to 0.2 %).
  double a = std::log (samples[best > 0 ? best - 1 : 0].sigma);
  double b = std::log (samples[std::min (best + 1, samples.size () - 1)].sigma);
  const double golden = 0.5 * (3.0 - std::sqrt (5.0));
  const double tol = 1e-3;
  double x = std::log (samples[best].sigma), w = x, v = x;
  double fx = samples[best].entropy, fw = fx, fv = fx;
  double d = 0.0, e = 0.0;
  for (int evaluations = 0; evaluations < 50; ++evaluations)
  {
    const double mid = 0.5 * (a + b);
    if (std::abs (x - mid) <= 2.0 * tol - 0.5 * (b - a))
      break;
    bool parabolic = false;
    if (std::abs (e) > tol)
    {
      // The minimum of the parabola through (v, fv), (w, fw), (x, fx), as x + p / q.
      const double r = (x - w) * (fx - fv);
      double q = (x - v) * (fx - fw);
      double p = (x - v) * q - (x - w) * r;
      q = 2.0 * (q - r);
      if (q > 0.0)
        p = -p;
      else
        q = -q;
      // Taken only inside the bracket and moving less than half the step before last (else it may cycle).
      if (std::abs (p) < std::abs (0.5 * q * e) && p > q * (a - x) && p < q * (b - x))
      {
        e = d;
        d = p / q;
        if ((x + d) - a < 2.0 * tol || b - (x + d) < 2.0 * tol)
          d = x < mid ? tol : -tol;
        parabolic = true;
      }
    }
    if (!parabolic)
    {
      e = x < mid ? b - x : a - x;
      d = golden * e;
    }
    const double u = std::abs (d) >= tol ? x + d : x + (d > 0.0 ? tol : -tol);
    const double fu = sample (std::exp (u));
    if (fu <= fx)
    {
      (u < x ? b : a) = x;
      v = w; fv = fw;
      w = x; fw = fx;
      x = u; fx = fu;
    }
    else
    {
      (u < x ? a : b) = u;
      if (fu <= fw || w == x)
      {
        v = w; fv = fw;
        w = u; fw = fu;
      }
      else if (fu <= fv || v == x || v == w)
      {
        v = u; fv = fu;
      }
    }
  }

  std::sort (samples.begin (), samples.end (),
             [] (const EntropySample &p, const EntropySample &q) { return p.sigma < q.sigma; });
  auto min_it = std::min_element (samples.begin (), samples.end (),
      [] (const EntropySample &p, const EntropySample &q) { return p.entropy < q.entropy; });
  const double sigma = min_it->sigma;
  if (curve)
    *curve = std::move (samples);
  return sigma;
}

}  // namespace bayesmesh
