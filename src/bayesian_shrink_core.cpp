#include <bayesmesh/bayesian_shrink_core.h>
#include <bayesmesh/kernel_density.h>
#include <bayesmesh/neighbours.h>
#include <bayesmesh/unit_frame.h>

#include <Eigen/Eigenvalues>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <utility>

namespace bayesmesh {

namespace {

// The graph's k when it is not given (ShrinkOptions::neighbours 0): at least 48 (the paper's neighbourhoods,
// and what the accuracy on lightly noisy inputs was measured with), and kNeighboursPerNoise x (noise deviation /
// spacing)^2 where the noise spans more of the sampling: a disk of that many points is sqrt (20 / pi) = 2.5
// noise deviations in radius. Narrower, the PCA frames (3) tilt with the noise and the points slide along
// wrong normals; wider, the frames blend across creases. Measured (100,000 points, RMS distance to the truth,
// % of the diagonal), torus 1 % noise 20 % outliers: k 48, 96, 192: 0.30, 0.16, 0.09; fandisk 1 % noise: 128
// 0.22, 192 0.25, 223 0.26; 20 x the ratio against 38 x: torus 0.5 % 0.086 / 0.054, box 1 % 0.167 / 0.178,
// fandisk 1 % 0.261 / 0.293. At most 128: the graph's memory and the time grow with k (the shrink takes about
// twice as long at 128 as at 48; its peak, 1M points: 308 against 174 bytes a point). Rounded down to a step:
// a widening by less than a third buys nothing measurable (fandisk, 0.5 % noise: k 53 against 48, RMS 0.110
// against 0.113 %) and costs time, and the mesher is not yet stable under such changes (issue 10: that run's
// mesh had an edge normal error of 24 against 16 degrees).
//
// Where the noise asks for more than three times the widest step, the rows hold 128 neighbours drawn from a thinned
// subset of the points (every point still moves; the subset's points are the ones whose planes the others see):
// a neighbourhood as wide, at the cost of 128 (less memory than a full row of the same width, but more than one
// of 128 nearest: the subset's entries compress worse). Its radius is bounded (kWidestRadius, see
// neighbourhoodForNoise). Measured (RMS distance to the truth, % of the diagonal): box, 1,000,000 points, 1 % noise
// (7 spacings, 947 asked for): 0.136 % at 512 and 0.134 % at 947, 2.0 % of the surface removed by both filters,
// against 0.49 % and 7.1 % with the 128 nearest (MLS 0.59 %); 100,000 points, 2 % noise, at 512 / all it asked
// for / the 128 nearest: fandisk 0.598 / 0.909 (1,200) / 0.770, torus 0.255 / 0.267 (961) / 0.692, box 0.407
// (471) / 0.487; rows of 48 from a subset lost against the 128 nearest at 1 % noise (box 0.204 against 0.173,
// fandisk 0.282 against 0.225), and so did a subset at 1 % (fandisk, 216 asked for: 0.265; from 256 on the
// octahedron's mesh lost a run of the matrix). The measure alone cannot tell a thin part from noise: see
// kOneSheetKurtosis.
constexpr int kNeighbourSteps[] = {48, 64, 96, 128};
constexpr double kNeighboursPerNoise = 20.0;
constexpr double kWidestRadius = 0.033;          // the neighbourhood at most 0.033 x the diagonal in radius
constexpr int kNoiseRounds = 5;                  // widenings of the noise measure at most
constexpr double kSettledGrowth = 1.3;           // see neighbourhoodForNoise
constexpr double kOneSheetKurtosis = 2.4;        // see neighbourhoodForNoise
constexpr double kTwoSheetBimodality = 0.5;      // see neighbourhoodForNoise
constexpr double kRobustPerNoise = 1.0;          // the robust weights' scale at least the noise deviation
constexpr int kNoiseProbe = 96;                  // the first measurement's neighbourhood
constexpr std::size_t kNoiseSamples = 2000;      // points it is measured at
constexpr std::size_t kNoiseAnswers = 4000000;   // neighbours found for it at most (as far as the samples allow)

// What the updates read of every neighbour, side by side: one cache line holds both.
struct Frame
{
  Eigen::Vector3f normal;
  float penalty;  // (4)
};

struct LocalFrame
{
  Eigen::Vector3f normal;
  float penalty;    // (4)
  float curvature;  // l1 / (l1 + l2 + l3)
};

// (3): PCA of the point and its graph neighbours about their centre. Coordinates are taken relative to the
// point, so that float keeps the small eigenvalues of scans far from the origin.
LocalFrame pca (const std::vector<Eigen::Vector3f> &x, std::size_t u, const std::uint32_t *nb, int count)
{
  Eigen::Vector3f q = Eigen::Vector3f::Zero ();
  for (int j = 0; j < count; ++j)
    q += x[nb[j]] - x[u];
  q /= static_cast<float> (count + 1);
  Eigen::Matrix3f m = q * q.transpose ();  // the point itself, at -q from the centre
  for (int j = 0; j < count; ++j)
  {
    const Eigen::Vector3f d = x[nb[j]] - x[u] - q;
    m.noalias () += d * d.transpose ();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig;
  eig.computeDirect (m);
  const Eigen::Vector3f l = eig.eigenvalues ().cwiseMax (0.0f);
  LocalFrame f;
  f.normal = eig.eigenvectors ().col (0).normalized ();
  f.penalty = l[2] > 0.0f ? (l[1] - l[0]) / l[2] : 0.0f;
  f.curvature = l.sum () > 0.0f ? l[0] / l.sum () : 0.0f;
  return f;
}

// Minimiser of the quadric y^T A y - 2 b^T y near y = 0: a Newton step in the directions the quadric constrains
// (eigenvalues above a tenth of the largest). On a plane A has rank one and the point moves along the normal
// only; beside a crease rank two; at a corner three. Weak directions would send it along the surface.
Eigen::Vector3f minimiseNearZero (const Eigen::Matrix3f &a, const Eigen::Vector3f &b)
{
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig;
  eig.computeDirect (a);
  const Eigen::Vector3f l = eig.eigenvalues ();
  Eigen::Vector3f step = Eigen::Vector3f::Zero ();
  for (int j = 2; j >= 0; --j)
    if (l[j] > 0.1f * l[2] && l[j] > 0.0f)
      step += eig.eigenvectors ().col (j) * (eig.eigenvectors ().col (j).dot (b) / l[j]);
  return step;
}

// The (size / 2)-th smallest value, the one std::nth_element places there, without sorting a copy (peak memory):
// a radix selection over the bit patterns, mapped so that they order like the values.
template <typename Value>
float medianOf (std::size_t size, Value &&value)
{
  if (size == 0)
    return 0.0f;
  auto key = [] (float v) {
    std::uint32_t b;
    std::memcpy (&b, &v, sizeof b);
    return (b & 0x80000000u) ? ~b : (b | 0x80000000u);
  };
  std::size_t rank = size / 2;
  std::uint32_t prefix = 0, mask = 0;
  std::vector<std::size_t> count (1u << 11);
  for (const auto &[shift, width] : {std::pair<int, int> {21, 11}, {10, 11}, {0, 10}})
  {
    const std::uint32_t digits = (1u << width) - 1;
    std::fill (count.begin (), count.end (), 0);
    for (std::size_t i = 0; i < size; ++i)
    {
      const std::uint32_t k = key (value (i));
      if ((k & mask) == prefix)
        ++count[(k >> shift) & digits];
    }
    std::uint32_t digit = 0;
    while (rank >= count[digit])
      rank -= count[digit++];
    prefix |= digit << shift;
    mask |= digits << shift;
  }
  const std::uint32_t b = (prefix & 0x80000000u) ? (prefix & 0x7fffffffu) : ~prefix;
  float v;
  std::memcpy (&v, &b, sizeof v);
  return v;
}

// Visits every row of \a graph on \a threads threads, group by group (a cursor decodes a group's rows in order):
// visit (u, neighbours, count). A thinned graph's entries are positions in \a subset, mapped to points here.
template <typename Visit>
void forEachRow (const NeighbourGraph &graph, const std::vector<std::uint32_t> &subset, int threads, Visit &&visit)
{
  const std::size_t m = graph.size ();
  const long long groups = static_cast<long long> ((m + NeighbourGraph::kGroup - 1) / NeighbourGraph::kGroup);
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint32_t> nb (std::max (1, graph.maxDegree ()));
#pragma omp for schedule(static)
    for (long long g = 0; g < groups; ++g)
    {
      const std::size_t begin = static_cast<std::size_t> (g) * NeighbourGraph::kGroup;
      NeighbourGraph::Cursor cursor (graph, begin);
      for (std::size_t u = begin, end = std::min (m, begin + NeighbourGraph::kGroup); u < end; ++u)
      {
        const int count = cursor.next (nb.data ());
        if (!subset.empty ())
          for (int j = 0; j < count; ++j)
            nb[j] = subset[nb[j]];
        visit (u, nb.data (), count);
      }
    }
  }
}

// The noise across the surface relative to the sampling, (deviation / spacing)^2, as the median over a sample
// of the points of the PCA of their k nearest: the smallest eigenvalue is the noise's variance (with the
// curvature's), the other two the in-plane spread, which the noise (isotropic) enlarges by as much.
struct NoiseMeasure
{
  double ratio = 0.0;      // (deviation / spacing)^2
  double deviation = 0.0;  // across the surface, in the cloud's units
  double kurtosis = 0.0;   // of the spread across the surface
  double bimodality = 0.0; // of the same: (skewness^2 + 1) / kurtosis
};

NoiseMeasure measureNoise (const std::vector<float> &xyz, int k, int threads)
{
  const std::size_t m = xyz.size () / 3;
  // Fewer samples in wide neighbourhoods: the answers' memory bounded (the median settles long before).
  const std::size_t samples_wanted = std::clamp<std::size_t> (kNoiseAnswers / std::max (1, k), 200, kNoiseSamples);
  const std::size_t stride = std::max<std::size_t> (1, m / samples_wanted);
  std::vector<float> queries;
  for (std::size_t u = stride / 2; u < m; u += stride)
    queries.insert (queries.end (), &xyz[3 * u], &xyz[3 * u] + 3);
  std::vector<int> indices;
  std::vector<float> sq_distances;
  nearestTargets (xyz, queries, k, threads, indices, sq_distances);
  const std::size_t samples = queries.size () / 3;
  std::vector<double> ratio (samples, -1.0), variance (samples, -1.0), kurtosis (samples, -1.0),
      bimodality (samples, -1.0);
#pragma omp parallel for schedule(static) num_threads(threadCount (threads))
  for (std::ptrdiff_t q = 0; q < static_cast<std::ptrdiff_t> (samples); ++q)
  {
    const Eigen::Vector3d origin (queries[3 * q], queries[3 * q + 1], queries[3 * q + 2]);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero ();
    Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero ();
    int count = 0;
    for (int j = 0; j < k; ++j)
    {
      const int i = indices[static_cast<std::size_t> (q) * k + j];
      if (i < 0)
        break;
      const Eigen::Vector3d d = Eigen::Vector3d (xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]) - origin;
      sum += d;
      sum2 += d * d.transpose ();
      ++count;
    }
    if (count < 8)
      continue;
    const Eigen::Matrix3d covariance = sum2 / count - (sum / count) * (sum / count).transpose ();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect (covariance);
    const Eigen::Vector3d l = eig.eigenvalues ();
    if (l[0] > 0.0)
    {
      // The spread across the surface, as its kurtosis (3 for one noisy sheet, about 2.5 cut by the ball; about 2
      // for two sheets 3 deviations apart) and its skewness (one sheet and a slice of another): see
      // neighbourhoodForNoise.
      const Eigen::Vector3d normal = eig.eigenvectors ().col (0), centre = sum / count;
      double third = 0.0, fourth = 0.0;
      for (int j = 0; j < count; ++j)
      {
        const int i = indices[static_cast<std::size_t> (q) * k + j];
        const double z = normal.dot (Eigen::Vector3d (xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]) - origin - centre);
        third += z * z * z;
        fourth += z * z * z * z;
      }
      kurtosis[q] = fourth / count / (l[0] * l[0]);
      const double skewness = third / count / std::pow (l[0], 1.5);
      bimodality[q] = (skewness * skewness + 1.0) / kurtosis[q];
    }
    // A disk of radius R holds the count points on pi R^2 = 2 pi (l1 + l2 - 2 l0) of surface.
    const double in_plane = l[1] + l[2] - 2.0 * l[0];
    if (in_plane > 0.0)
    {
      ratio[q] = std::max (0.0, l[0]) * count / (2.0 * M_PI * in_plane);
      variance[q] = std::max (0.0, l[0]);
    }
  }
  auto median = [] (std::vector<double> &v) {
    v.erase (std::remove (v.begin (), v.end (), -1.0), v.end ());
    if (v.empty ())
      return 0.0;
    std::nth_element (v.begin (), v.begin () + v.size () / 2, v.end ());
    return v[v.size () / 2];
  };
  NoiseMeasure noise;
  noise.ratio = median (ratio);
  noise.deviation = std::sqrt (median (variance));
  noise.kurtosis = median (kurtosis);
  noise.bimodality = median (bimodality);
  return noise;
}

// The neighbourhood the noise asks for (see kNeighboursPerNoise), in points: measured again in the neighbourhood
// it asked for while that is wider than the one measured in (narrower than the noise, the smallest eigenvalue
// underestimates it), until a widening raises the measure by less than kSettledGrowth (noise is the same at every
// width once the neighbourhood is wider than it) or asks for no wider one. Its radius, sqrt (kNeighboursPerNoise /
// pi) = 2.5 noise deviations, is at most kWidestRadius x the diagonal: wider, the frames blend across creases
// (fandisk at 2 % noise: RMS 0.91 % with all it asked for, 1,200; 0.71 % at this bound, 820; 0.60 % at 512). Not
// settled within kNoiseRounds, no wider neighbourhood than the widest step is asked for. At 2M points the noise
// spans 11 spacings: the first measure was 9x too low and settled after three widenings; 2M torus, 1 % noise: RMS
// to the truth 0.078 % against 0.55 % with the earlier two widenings and at most 512 points.
//
// The measure alone cannot tell a thin part from noise: the plate (faces 3 % of the diagonal apart) at 1 % noise was
// measured as a thicker sheet and asked for a neighbourhood that merged its faces (RMS 1.30 %); sparsely sampled at
// 0.2 % noise, its faces 3.7 spacings apart, likewise (15,000 points: 128 neighbours, RMS 1.16 %). The spread's shape
// can: across one noisy sheet, cut by the neighbourhood's ball, its kurtosis was 2.50-2.97 (15,000 to 2,000,000 points)
// and its bimodality coefficient (skewness^2 + 1) / kurtosis 0.37-0.44 (sphere, cylinder, box, torus, fandisk,
// octahedron, 15,000 to 100,000 points, 0.2-2 % noise); across both faces the kurtosis was 1.4-2.2, and where the ball
// held one face and a slice of the other (skewed) the coefficient was 0.56-0.87 (a uniform spread has 0.56). Either way
// the noise is measured again among the support set's neighbours. Measured (RMS, seed 21): plate 15,000 points at 0.2 %
// noise 1.16 -> 0.44 %, 30,000 points at 0.5 % noise 0.39 -> 0.20 %, 100,000 points at 1 % noise 0.50 -> 0.46 % (128 ->
// 48 neighbours).
double neighbourhoodForNoise (const std::vector<float> &xyz, int threads, NoiseMeasure &noise, double &sheet)
{
  Bounds box;
  for (std::size_t i = 0; i + 2 < xyz.size (); i += 3)
    box.add (xyz[i], xyz[i + 1], xyz[i + 2]);
  const double widest_radius = box.empty () ? 0.0 : kWidestRadius * (box.max () - box.min ()).norm ();
  auto wanted = [&] (const NoiseMeasure &at) {
    const double radius = std::sqrt (kNeighboursPerNoise / M_PI) * at.deviation;
    const double narrowed = radius > widest_radius ? std::pow (widest_radius / radius, 2) : 1.0;
    return std::max (1.0, kNeighboursPerNoise * at.ratio * narrowed);
  };
  int probe = kNoiseProbe;
  noise = measureNoise (xyz, probe, threads);
  bool settled = wanted (noise) <= probe;
  for (int round = 0; round < kNoiseRounds && !settled; ++round)
  {
    probe = static_cast<int> (std::ceil (wanted (noise)));
    const double previous = noise.ratio;
    noise = measureNoise (xyz, probe, threads);
    settled = !(noise.ratio >= kSettledGrowth * previous) || wanted (noise) <= probe;
  }
  const double widest_step = kNeighbourSteps[std::size (kNeighbourSteps) - 1];
  // Two faces of a thin part within the probe, not one noisy sheet: the noise is measured again among the
  // support set's neighbours, within one face where the sampling resolves it.
  const bool two_faces = noise.kurtosis < kOneSheetKurtosis || noise.bimodality > kTwoSheetBimodality;
  sheet = noise.deviation;
  if (two_faces)
    noise = measureNoise (xyz, kDefaultSupportSize, threads);
  const double asked = wanted (noise);
  return std::max (double (kNeighbourSteps[0]), settled && !two_faces ? asked : std::min (asked, widest_step));
}

// The row length for a neighbourhood of \a wanted points: its step rounded down, at most the widest step.
int rowForNeighbourhood (double wanted)
{
  int k = kNeighbourSteps[0];
  for (const int step : kNeighbourSteps)
    if (step <= wanted)
      k = step;
  return k;
}

// The points of a thinned subset: a fraction of them chosen by a hash of the index (spread over the surface
// whatever the order; the same for every run and thread count).
std::vector<std::uint32_t> thinnedSubset (std::size_t m, double fraction)
{
  std::vector<std::uint32_t> subset;
  subset.reserve (static_cast<std::size_t> (fraction * m) + 16);
  for (std::size_t u = 0; u < m; ++u)
  {
    std::uint64_t z = u + 0x9e3779b97f4a7c15ull;  // splitmix64's finaliser
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    if (static_cast<double> (z >> 11) * 0x1.0p-53 < fraction)
      subset.push_back (static_cast<std::uint32_t> (u));
  }
  return subset;
}

}  // namespace

void shrinkPoints (ShrinkState &state, const std::vector<float> &densities, double sigma, const ShrinkOptions &o)
{
  const std::size_t n = state.points.size ();
  state.iterations = 0;
  state.last_displacement = 0.0;
  state.converged = false;
  UniquePoints unique = mergeDuplicates (std::move (state.points));
  releaseFreedMemory ();  // the input positions and the sort
  const std::size_t m = unique.size ();
  using Clock = std::chrono::steady_clock;
  auto since = [] (Clock::time_point start) { return std::chrono::duration<double> (Clock::now () - start).count (); };
  auto start = Clock::now ();
  state.graph_seconds = state.frames_seconds = state.updates_seconds = 0.0;
  state.noise_ratio = state.noise_deviation = 0.0;
  NoiseMeasure noise;
  double sheet = 0.0;
  const double wanted = o.neighbours > 0 ? o.neighbours
                        : m >= 3       ? neighbourhoodForNoise (unique.xyz, o.threads, noise, sheet)
                                       : kNeighbourSteps[0];
  state.noise_ratio = noise.ratio;
  state.noise_deviation = sheet;
  // Given, k is the row; from the noise, a neighbourhood over three times the widest step is a thinned subset's.
  const bool thinned = o.neighbours <= 0 && wanted > 3 * kNeighbourSteps[std::size (kNeighbourSteps) - 1];
  const int k = o.neighbours > 0 ? o.neighbours : rowForNeighbourhood (wanted);
  const std::vector<std::uint32_t> subset = thinned ? thinnedSubset (m, k / wanted) : std::vector<std::uint32_t> ();
  state.neighbours = thinned ? static_cast<int> (std::lround (wanted)) : k;
  state.row_neighbours = k;

  // The neighbour graph SPT(p) is found once, on the input: points move by about the noise, far less than a
  // neighbourhood, and a kd-tree per iteration would cost more than the iteration itself. Compact (about 1.4
  // bytes a neighbour): with k >= 48 it is the largest array of the stage.
  NeighbourGraph graph = thinned ? nearestAmongGraph (unique.xyz.data (), m, subset, k, o.threads)
                                 : nearestNeighbourGraph (unique.xyz, k, o.threads);
  const int max_degree = std::max (1, graph.maxDegree ());
  releaseFreedMemory ();  // the kd-tree

  state.graph_seconds = since (start);
  // next is only written by the updates: its pages cost nothing until then.
  std::vector<Eigen::Vector3f> x (m), next (m);
  for (std::size_t u = 0; u < m; ++u)
    x[u] = unique.point (u);
  std::vector<float> ().swap (unique.xyz);
  // Without duplicates every multiplicity is 1: made again for the final filter, not kept through the iterations.
  const bool has_duplicates = m < n;
  if (!has_duplicates)
    std::vector<std::uint32_t> ().swap (unique.multiplicity);
  std::vector<float> ds (m, 0.0f);
  for (std::size_t i = 0; i < n; ++i)
    ds[unique.point_to_unique[i]] = densities[i];
  // The frames: normal and Cur (4); the weight (5) w = Ds * Cur is formed where it is used. The surface
  // variation is only an output, computed at the final positions.
  std::vector<Frame> frame (m);
  std::vector<float> curvature;

  const float alpha = static_cast<float> (std::clamp (2.0 * o.epsilon * o.epsilon, 0.0, 1.0));
  const double robust_width = std::max (o.robust_scale * sigma, kRobustPerNoise * noise.deviation);
  const float inv_two_h2 = static_cast<float> (1.0 / (2.0 * robust_width * robust_width));
  float typical_penalty = 1.0f;
  const double stop = o.stop_fraction * sigma;
  const int threads = threadCount (o.threads);

  auto refreshFrames = [&] {
    forEachRow (graph, subset, threads, [&] (std::size_t u, const std::uint32_t *nb, int count) {
      const LocalFrame f = count >= 2 ? pca (x, u, nb, count) : LocalFrame{Eigen::Vector3f::Zero (), 0.f, 0.f};
      frame[u] = {f.normal, f.penalty};  // with Ds the weight (5): recomputed as the points settle
      if (!curvature.empty ())
        curvature[u] = f.curvature;
    });
  };

  // Fewer than three distinct points, or no window width (all points equal), leave nothing to move towards.
  const bool movable = m >= 3 && sigma > 0.0;
  state.converged = !movable;
  for (int it = 0; movable && it < o.max_iterations; ++it)
  {
    // Frames follow the points during the full steps; the cooling steps move them too little to matter.
    if (it <= o.full_steps)
    {
      start = Clock::now ();
      refreshFrames ();
      // Cur of a smooth surface sits below 1 where it bends; an edge is a Cur well below the cloud's own.
      typical_penalty = std::max (1e-6f, medianOf (m, [&] (std::size_t u) { return frame[u].penalty; }));
      state.frames_seconds += since (start);
    }
    start = Clock::now ();
    const float step_scale = it < o.full_steps ? 1.0f : std::ldexp (1.0f, 2 * (o.full_steps - it));
    forEachRow (graph, subset, threads, [&] (std::size_t u, const std::uint32_t *nb, int degree) {
      next[u] = x[u];
      if (degree < 2)
        return;

      // (7) prior phi_x = sum_i (w_i n_i . (x - p_i))^2 over the neighbours' planes, each weighted also by how
      // well x already fits it (robust weight g_i, scale sigma), so that a point beside an edge is held by its
      // own face's planes. As a quadric in y = x - x_u: A = sum c_i n_i n_i^T, b = sum c_i n_i (n_i . d_i),
      // d_i = p_i - x_u, c_i = w_i^2 g_i.
      Eigen::Matrix3f a_prior = Eigen::Matrix3f::Zero ();
      Eigen::Vector3f b_prior = Eigen::Vector3f::Zero (), centroid = Eigen::Vector3f::Zero ();
      float c_sum = 0.0f, w_sum = 0.0f;
      for (int j = -1; j < degree; ++j)
      {
        const std::size_t i = j < 0 ? u : nb[j];
        const Eigen::Vector3f &ni = frame[i].normal;
        const Eigen::Vector3f d = x[i] - x[u];
        const float wi = ds[i] * frame[i].penalty;
        centroid += wi * d;
        w_sum += wi;
        const float r = ni.dot (d);
        // Robust weight: exp(-t) approximated by (1 - t/4)^4, t = r^2 / 2h^2; the same accuracy measured,
        // a third less time for the updates, and no tail beyond 2.8 h.
        const float t = r * r * inv_two_h2;
        const float g = t < 4.0f ? (1.0f - 0.25f * t) * (1.0f - 0.25f * t) * (1.0f - 0.25f * t) * (1.0f - 0.25f * t) : 0.0f;
        const float c = wi * wi * g;
        a_prior.noalias () += c * ni * ni.transpose ();
        b_prior += (c * r) * ni;
        c_sum += c;
      }
      if (!(c_sum > 0.0f) || !(w_sum > 0.0f))
        return;
      centroid /= w_sum;
      const Eigen::Vector3f &nu = frame[u].normal;

      // (10) manifold term phi(x) = eps n(x) . (x - c), c the weighted centroid, n(x) the point's PCA normal.
      // Update (15), derived. (12) is ascended by descending phi(x)^2 and phi_x; both are quadratic in x, and
      // the factors 2 eps^2 and 1 / sum w_i^2 of (13)-(15) are their gradient scales. Printed as is, the step is
      // the prior's whole projection plus 2 eps^2 of the manifold's: 1.5 projections, which overshoots and never
      // settles. Here the two are shares of one step, alpha = 2 eps^2 and 1 - alpha, and the step goes to the
      // minimiser of
      //   E(x) = alpha (n . (x - c))^2 + (1 - alpha) phi_x / sum_i c_i,
      // so neither term's residual can grow: the point moves toward the weighted tangent planes, never away
      // (a test checks it). On a sphere the neighbours' tangent planes lie outside the surface and the centroid
      // inside by the same amount; equal shares (eps = 0.5) cancel them, which is why a larger eps shrinks.
      // The point's own PCA normal and centroid are blends across an edge: where its Cur falls below the
      // cloud's typical (median) Cur the manifold term steps back (as the cube of the ratio: measured on a box,
      // linear kept the edges no better than MLS) and the neighbours' planes of the prior hold the point.
      const float alpha_u = alpha * std::pow (std::min (1.0f, frame[u].penalty / typical_penalty), 3.0f);
      const Eigen::Matrix3f a = alpha_u * nu * nu.transpose () + (1.0f - alpha_u) / c_sum * a_prior;
      const Eigen::Vector3f b = alpha_u * nu.dot (centroid) * nu + (1.0f - alpha_u) / c_sum * b_prior;
      Eigen::Vector3f target = x[u] + minimiseNearZero (a, b);

      // Cooling: from iteration full_steps on, each step is a quarter of the one before. At full length points
      // beside edges keep sliding into the creases, one ring after another (measured: 1.3 sigma per iteration
      // after 40 iterations, and the edges' error growing), so the stopping rule would never be met.
      target = x[u] + (target - x[u]) * step_scale;
      next[u] = target;
    });
    // The largest move (a max: the same whatever the order).
    double max_move = 0.0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(max : max_move)
    for (std::ptrdiff_t u = 0; u < static_cast<std::ptrdiff_t> (m); ++u)
      max_move = std::max (max_move, static_cast<double> ((next[u] - x[u]).norm ()));
    state.updates_seconds += since (start);
    x.swap (next);
    state.iterations = it + 1;
    state.last_displacement = max_move;
    if (o.on_iteration)
      o.on_iteration (it + 1, max_move / sigma);
    if (max_move < stop)
    {
      state.converged = true;
      break;
    }
  }
  std::vector<Eigen::Vector3f> ().swap (next);
  releaseFreedMemory ();

  curvature.resize (m);
  refreshFrames ();

  // Paper 2.2 and 4: points that could not move onto the surface stay sparse; the density filter takes them (but
  // not the sheet's own sparse points: KernelDensity::keep's on_sheet).
  // Its support sets come from the graph, re-sorted at the final positions: the points moved by about the
  // noise, so the nearest kDefaultSupportSize of the graph's k are the support set a new kd-tree would find.
  start = Clock::now ();
  state.final_sigma = 0.0;
  state.kept.assign (m, 1);
  if (o.final_filter)
  {
    std::vector<float> ().swap (ds);
    if (!has_duplicates)
      unique.multiplicity.assign (m, 1);
    const int support = std::min (kDefaultSupportSize, k);
    NeighbourTable nearest (m, support);
    if (thinned)  // the support sets are the nearest points of all, not of the subset: a kd-tree again
    {
      graph.clear ();
      releaseFreedMemory ();
      nearest = nearestNeighbourTable (x.front ().data (), m, support, o.threads);
    }
    else
    {
      const long long blocks = static_cast<long long> ((m + NeighbourGraph::kBlock - 1) / NeighbourGraph::kBlock);
#pragma omp parallel num_threads(threads)
      {
        std::vector<std::uint32_t> nb (max_degree), kept (support);
        std::vector<std::pair<float, std::uint32_t>> row (max_degree);
#pragma omp for schedule(static)
        for (long long b = 0; b < blocks; ++b)
        {
          const std::size_t begin = static_cast<std::size_t> (b) * NeighbourGraph::kBlock;
          NeighbourGraph::Cursor cursor (graph, begin);
          for (std::size_t u = begin, end = std::min (m, begin + NeighbourGraph::kBlock); u < end; ++u)
          {
            const int count = cursor.next (nb.data ());
            for (int j = 0; j < count; ++j)
              row[j] = {(x[nb[j]] - x[u]).squaredNorm (), nb[j]};
            // The rows were sorted at the input positions and the points moved by about the noise: nearly sorted,
            // so insertion sort is quicker than a partial sort for the 48 of light noise; the long rows of heavy
            // noise are far from sorted, and there it costs k^2 (the pairs are distinct: the same order either way).
            const int keep = std::min (count, support);
            if (count <= 2 * kNeighbourSteps[0])
              for (int j = 1; j < count; ++j)
                for (int i = j; i > 0 && row[i] < row[i - 1]; --i)
                  std::swap (row[i], row[i - 1]);
            else
              std::partial_sort (row.begin (), row.begin () + keep, row.begin () + count);
            for (int j = 0; j < keep; ++j)
              kept[j] = row[j].second;
            nearest.setRow (u, kept.data (), keep);
          }
          graph.releaseBlock (static_cast<std::size_t> (b));  // the support sets replace the graph block by block
        }
      }
    }
    graph.clear ();
    releaseFreedMemory ();
    const KernelDensity density (std::move (unique.point_to_unique), std::move (unique.multiplicity),
                                 x.front ().data (), std::move (nearest), KernelDensity::DistanceSum::EigenNorm,
                                 o.threads);
    KernelDensity::Decision decision = density.decide (0.0, kDefaultWidthFactor, true);
    state.final_sigma = decision.sigma;
    const std::vector<std::uint8_t> kept =
        density.keep (decision.densities, decision.sigma, decision.mean, kDefaultThresholdRatio, nullptr, false, true);
    state.kept.assign (kept.begin (), kept.end ());
    state.final_density = std::move (decision.densities);
    state.point_to_unique = density.pointToUnique ();
  }
  else
  {
    state.final_density = std::move (ds);
    state.point_to_unique = std::move (unique.point_to_unique);
  }
  state.filter_seconds = since (start);
  state.shrunk = std::move (x);
  state.normals.resize (m);
  state.penalty.resize (m);
  for (std::size_t u = 0; u < m; ++u)
  {
    state.normals[u] = frame[u].normal;
    state.penalty[u] = frame[u].penalty;
  }
  state.curvature = std::move (curvature);
}

}  // namespace bayesmesh
