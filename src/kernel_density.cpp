#include <bayesmesh/kernel_density.h>

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace bayesmesh {

namespace {

// Fixed-size blocks make every parallel sum add up in the same order whatever the thread count.
constexpr std::size_t kBlock = 4096;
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

// 21 bits per axis of a point in the unit cube, interleaved.
std::uint64_t mortonCode (const Eigen::Vector3d &unit)
{
  auto spread = [] (double t) {
    std::uint64_t v = static_cast<std::uint64_t> (std::clamp (t, 0.0, 1.0) * 2097151.0);
    v = (v | (v << 32)) & 0x1f00000000ffffULL;
    v = (v | (v << 16)) & 0x1f0000ff0000ffULL;
    v = (v | (v << 8)) & 0x100f00f00f00f00fULL;
    v = (v | (v << 4)) & 0x10c30c30c30c30c3ULL;
    v = (v | (v << 2)) & 0x1249249249249249ULL;
    return v;
  };
  return spread (unit.x ()) | (spread (unit.y ()) << 1) | (spread (unit.z ()) << 2);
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

  // Merge exact duplicates: sort along a Morton (Z-order) curve, exact coordinates breaking ties, so that
  // copies are adjacent and neighbouring rows of the table are neighbours in space (cache-friendly queries).
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order (n);
  {
    Eigen::Vector3f lo = Eigen::Vector3f::Constant (std::numeric_limits<float>::max ()), hi = -lo;
    for (const auto &p : points)
    {
      lo = lo.cwiseMin (p);
      hi = hi.cwiseMax (p);
    }
    const Eigen::Vector3f extent = (hi - lo).cwiseMax (std::numeric_limits<float>::min ());
    for (std::size_t i = 0; i < n; ++i)
      order[i] = {mortonCode (((points[i] - lo).cwiseQuotient (extent)).cast<double> ()),
                  static_cast<std::uint32_t> (i)};
  }
  std::sort (order.begin (), order.end (), [&points] (const auto &a, const auto &b) {
    if (a.first != b.first) return a.first < b.first;
    const Eigen::Vector3f &p = points[a.second], &q = points[b.second];
    if (p.x () != q.x ()) return p.x () < q.x ();
    if (p.y () != q.y ()) return p.y () < q.y ();
    if (p.z () != q.z ()) return p.z () < q.z ();
    return a.second < b.second;
  });

  point_to_unique_.resize (n);
  std::vector<float> unique_xyz;
  unique_xyz.reserve (3 * n);
  for (std::size_t i = 0; i < n; ++i)
  {
    const Eigen::Vector3f &p = points[order[i].second];
    if (i == 0 || p != points[order[i - 1].second])
    {
      unique_xyz.insert (unique_xyz.end (), {p.x (), p.y (), p.z ()});
      multiplicity_.push_back (0);
    }
    ++multiplicity_.back ();
    point_to_unique_[order[i].second] = static_cast<std::uint32_t> (multiplicity_.size () - 1);
  }
  std::vector<std::pair<std::uint64_t, std::uint32_t>> ().swap (order);
  std::vector<Eigen::Vector3f> ().swap (points);

  const std::size_t m = multiplicity_.size ();
  const bool has_duplicates = m < n;
  sq_dist_.assign (m * k_, std::numeric_limits<float>::infinity ());
  if (has_duplicates)
    neighbour_mult_.assign (m * k_, 0);
  if (m < 2)
    return;

  flann::Matrix<float> data (unique_xyz.data (), m, 3);
  // No reordered copy inside FLANN: the Morton order already gives the locality, and it saves 12 bytes a point.
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> index (data, flann::KDTreeSingleIndexParams (15, false));
  index.buildIndex ();

  // k + 1 because the query point finds itself; queried in chunks to bound the result buffers.
  const int kq = static_cast<int> (std::min<std::size_t> (k_ + 1, m));
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
  params.cores = threads_ > 0 ? threads_ : omp_get_max_threads ();  // FLANN takes 0 literally
  const std::size_t chunk = 1 << 16;
  std::vector<int> idx (chunk * kq);
  std::vector<float> dist (chunk * kq);
  for (std::size_t begin = 0; begin < m; begin += chunk)
  {
    const std::size_t count = std::min (chunk, m - begin);
    flann::Matrix<float> queries (unique_xyz.data () + 3 * begin, count, 3);
    flann::Matrix<int> idx_m (idx.data (), count, kq);
    flann::Matrix<float> dist_m (dist.data (), count, kq);
    index.knnSearch (queries, idx_m, dist_m, kq, params);
    for (std::size_t q = 0; q < count; ++q)
    {
      const std::size_t u = begin + q;
      int out = 0;
      for (int j = 0; j < kq && out < k_; ++j)
      {
        const int nb = idx_m[q][j];
        if (nb < 0 || static_cast<std::size_t> (nb) == u)
          continue;
        sq_dist_[u * k_ + out] = dist_m[q][j];
        if (has_duplicates)
          neighbour_mult_[u * k_ + out] = multiplicity_[nb];
        ++out;
      }
    }
  }

  std::vector<float> nearest (m), kth (m);
  for (std::size_t u = 0; u < m; ++u)
  {
    nearest[u] = std::sqrt (sq_dist_[u * k_]);
    // The k-th neighbour, or the farthest one there is when fewer than k points exist.
    int last = k_ - 1;
    while (last > 0 && !std::isfinite (sq_dist_[u * k_ + last]))
      --last;
    kth[u] = std::sqrt (sq_dist_[u * k_ + last]);
  }
  spacing_ = median (std::move (nearest));
  reach_ = median (std::move (kth));
}

void KernelDensity::uniqueDensities (double sigma, std::vector<double> &out) const
{
  const std::size_t m = multiplicity_.size ();
  out.resize (m);
  const float inv_two_sigma2 = static_cast<float> (1.0 / (2.0 * sigma * sigma));
  const float cutoff = static_cast<float> (kCutoffSigmas * kCutoffSigmas * sigma * sigma);
  const bool weighted = !neighbour_mult_.empty ();
  const long long blocks = static_cast<long long> ((m + kBlock - 1) / kBlock);
#pragma omp parallel for schedule(static) num_threads(threads_ > 0 ? threads_ : omp_get_max_threads ())
  for (long long b = 0; b < blocks; ++b)
  {
    const std::size_t end = std::min<std::size_t> (m, (b + 1) * kBlock);
    for (std::size_t u = static_cast<std::size_t> (b) * kBlock; u < end; ++u)
    {
      const float *d = &sq_dist_[u * k_];
      // The point itself (and its copies) weigh exp(0) = 1 each; at most k terms, so float suffices.
      float sum = static_cast<float> (multiplicity_[u]);
      for (int j = 0; j < k_ && d[j] <= cutoff; ++j)
        sum += (weighted ? static_cast<float> (neighbour_mult_[u * k_ + j]) : 1.0f) * std::exp (-d[j] * inv_two_sigma2);
      out[u] = sum;
    }
  }
}

std::vector<float> KernelDensity::densities (double sigma) const
{
  std::vector<double> unique;
  uniqueDensities (sigma, unique);
  const double inv_n = 1.0 / static_cast<double> (point_to_unique_.size ());
  std::vector<float> out (point_to_unique_.size ());
  for (std::size_t i = 0; i < out.size (); ++i)
    out[i] = static_cast<float> (unique[point_to_unique_[i]] * inv_n);
  return out;
}

double KernelDensity::entropy (double sigma) const
{
  if (point_to_unique_.empty ())
    return 0.0;
  std::vector<double> d;
  uniqueDensities (sigma, d);
  // En = log S - (1/S) sum_k D_k log D_k with S = sum_k D_k; the 1/n of (1) cancels. Summed per block.
  const std::size_t m = d.size ();
  const std::size_t blocks = (m + kBlock - 1) / kBlock;
  double s = 0.0, t = 0.0;
  for (std::size_t b = 0; b < blocks; ++b)
  {
    double sb = 0.0, tb = 0.0;
    for (std::size_t u = b * kBlock, end = std::min (m, (b + 1) * kBlock); u < end; ++u)
    {
      sb += multiplicity_[u] * d[u];
      tb += multiplicity_[u] * d[u] * std::log (d[u]);
    }
    s += sb;
    t += tb;
  }
  return std::log (s) - t / s;
}

double KernelDensity::minimiseEntropy (std::vector<EntropySample> *curve) const
{
  std::vector<EntropySample> samples;
  if (uniqueSize () < 2 || !(spacing_ > 0.0) || !(reach_ > 0.0))
  {
    if (curve)
      curve->clear ();
    return 0.0;
  }
  auto sample = [&] (double sigma) {
    samples.push_back ({sigma, entropy (sigma)});
    return samples.back ().entropy;
  };

  // Scan: two samples an octave from far below the spacing (En ~ log n) up to the table's reach.
  const double lo = spacing_ / 64.0, hi = std::max (reach_, 2.0 * spacing_);
  const double step = std::sqrt (2.0);
  for (double s = lo; s <= hi * 1.0001; s *= step)
    sample (s);
  std::size_t best = 0;
  for (std::size_t i = 1; i < samples.size (); ++i)
    if (samples[i].entropy < samples[best].entropy)
      best = i;

  // Golden-section search on log sigma inside the bracket around the best scanned sample.
  double a = std::log (samples[best > 0 ? best - 1 : 0].sigma);
  double b = std::log (samples[std::min (best + 1, samples.size () - 1)].sigma);
  const double g = 0.5 * (std::sqrt (5.0) - 1.0);
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double f1 = sample (std::exp (x1)), f2 = sample (std::exp (x2));
  while (b - a > 1e-3)
  {
    if (f1 < f2)
    {
      b = x2; x2 = x1; f2 = f1;
      x1 = b - g * (b - a);
      f1 = sample (std::exp (x1));
    }
    else
    {
      a = x1; x1 = x2; f1 = f2;
      x2 = a + g * (b - a);
      f2 = sample (std::exp (x2));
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
