#include <bayesmesh/kernel_density.h>

#include <bayesmesh/neighbours.h>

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
  point_to_unique_ = std::move (unique.point_to_unique);
  multiplicity_ = std::move (unique.multiplicity);
  const std::size_t m = multiplicity_.size ();
  const bool has_duplicates = m < n;
  sq_dist_.assign (m * k_, std::numeric_limits<float>::infinity ());
  if (has_duplicates)
    neighbour_mult_.assign (m * k_, 0);
  if (m < 2)
    return;
  forEachNearestNeighbours (unique.xyz, k_, threads_, [&] (std::size_t u, const int *nb, const float *d2, int count) {
    std::copy (d2, d2 + count, &sq_dist_[u * k_]);
    if (has_duplicates)
      for (int j = 0; j < count; ++j)
        neighbour_mult_[u * k_ + j] = multiplicity_[nb[j]];
  });

  summarise ();
}

KernelDensity::KernelDensity (std::vector<std::uint32_t> point_to_unique, std::vector<std::uint32_t> multiplicity,
                              std::vector<float> sq_dist, std::vector<std::uint32_t> neighbour_multiplicity,
                              int neighbours, int threads)
  : k_ (neighbours), threads_ (threads), point_to_unique_ (std::move (point_to_unique)),
    multiplicity_ (std::move (multiplicity)), sq_dist_ (std::move (sq_dist)),
    neighbour_mult_ (std::move (neighbour_multiplicity))
{
  if (k_ < 1 || sq_dist_.size () != multiplicity_.size () * k_ ||
      (!neighbour_mult_.empty () && neighbour_mult_.size () != sq_dist_.size ()))
    throw std::invalid_argument ("KernelDensity: the neighbour table does not match");
  if (multiplicity_.size () >= 2)
    summarise ();
}

KernelDensity::Decision KernelDensity::decide (double user_sigma, double width_factor) const
{
  Decision d;
  if (user_sigma > 0.0)
    d.sigma = user_sigma;
  else if (uniqueSize () >= 2)
  {
    d.entropy_sigma = minimiseEntropy (&d.curve);
    d.sigma = width_factor * d.entropy_sigma;
  }
  if (d.sigma > 0.0)
    d.densities = densities (d.sigma);
  else
    d.densities.assign (size (), 1.0f);
  double sum = 0.0;
  for (const float v : d.densities)
    sum += v;
  d.mean = d.densities.empty () ? 0.0 : sum / static_cast<double> (d.densities.size ());
  return d;
}

void KernelDensity::summarise ()
{
  const std::size_t m = multiplicity_.size ();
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
#pragma omp parallel for schedule(static) num_threads(threadCount (threads_))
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
  while (b - a > 4e-3)  // log sigma: sigma to 0.2 %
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
