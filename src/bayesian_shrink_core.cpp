#include <bayesmesh/bayesian_shrink_core.h>
#include <bayesmesh/kernel_density.h>
#include <bayesmesh/neighbours.h>

#include <Eigen/Eigenvalues>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace bayesmesh {

namespace {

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

}  // namespace

void shrinkPoints (ShrinkState &state, const std::vector<float> &densities, double sigma, const ShrinkOptions &o)
{
  const std::size_t n = state.points.size ();
  state.iterations = 0;
  state.last_displacement = 0.0;
  state.converged = false;
  UniquePoints unique = mergeDuplicates (std::move (state.points));
  const std::size_t m = unique.size ();
  const int k = std::max (1, o.neighbours);

  using Clock = std::chrono::steady_clock;
  auto since = [] (Clock::time_point start) { return std::chrono::duration<double> (Clock::now () - start).count (); };
  auto start = Clock::now ();
  state.graph_seconds = state.frames_seconds = state.updates_seconds = 0.0;

  // The neighbour graph SPT(p) is found once, on the input: points move by about the noise, far less than a
  // neighbourhood, and a kd-tree per iteration would cost more than the iteration itself.
  std::vector<std::uint32_t> graph (m * k);
  std::vector<int> degree (m, 0);
  forEachNearestNeighbours (unique.xyz, k, o.threads, [&] (std::size_t u, const int *nb, const float *, int count) {
    std::copy (nb, nb + count, &graph[u * k]);
    degree[u] = count;
  });

  state.graph_seconds = since (start);
  std::vector<Eigen::Vector3f> x (m), next (m);
  for (std::size_t u = 0; u < m; ++u)
    x[u] = unique.point (u);
  std::vector<float> ds (m, 0.0f);
  for (std::size_t i = 0; i < n; ++i)
    ds[unique.point_to_unique[i]] = densities[i];
  std::vector<LocalFrame> frame (m);
  std::vector<float> weight (m);

  const float alpha = static_cast<float> (std::clamp (2.0 * o.epsilon * o.epsilon, 0.0, 1.0));
  const float inv_two_h2 = static_cast<float> (1.0 / (2.0 * std::pow (o.robust_scale * sigma, 2)));
  float typical_penalty = 1.0f;
  const double stop = o.stop_fraction * sigma;
  const int threads = threadCount (o.threads);

  auto refreshFrames = [&] {
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::ptrdiff_t u = 0; u < static_cast<std::ptrdiff_t> (m); ++u)
    {
      frame[u] = degree[u] >= 2 ? pca (x, u, &graph[u * k], degree[u]) : LocalFrame{Eigen::Vector3f::Zero (), 0.f, 0.f};
      weight[u] = ds[u] * frame[u].penalty;  // (5), recomputed as the points settle
    }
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
      std::vector<float> sorted_penalty (m);
      for (std::size_t u = 0; u < m; ++u)
        sorted_penalty[u] = frame[u].penalty;
      std::nth_element (sorted_penalty.begin (), sorted_penalty.begin () + m / 2, sorted_penalty.end ());
      typical_penalty = std::max (1e-6f, sorted_penalty[m / 2]);
      state.frames_seconds += since (start);
    }
    start = Clock::now ();
    const float step_scale = it < o.full_steps ? 1.0f : std::ldexp (1.0f, 2 * (o.full_steps - it));
    double max_move = 0.0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(max : max_move)
    for (std::ptrdiff_t u = 0; u < static_cast<std::ptrdiff_t> (m); ++u)
    {
      next[u] = x[u];
      if (degree[u] < 2)
        continue;

      // (7) prior phi_x = sum_i (w_i n_i . (x - p_i))^2 over the neighbours' planes, each weighted also by how
      // well x already fits it (robust weight g_i, scale sigma), so that a point beside an edge is held by its
      // own face's planes. As a quadric in y = x - x_u: A = sum c_i n_i n_i^T, b = sum c_i n_i (n_i . d_i),
      // d_i = p_i - x_u, c_i = w_i^2 g_i.
      Eigen::Matrix3f a_prior = Eigen::Matrix3f::Zero ();
      Eigen::Vector3f b_prior = Eigen::Vector3f::Zero (), centroid = Eigen::Vector3f::Zero ();
      float c_sum = 0.0f, w_sum = 0.0f;
      for (int j = -1; j < degree[u]; ++j)
      {
        const std::size_t i = j < 0 ? static_cast<std::size_t> (u) : graph[u * k + j];
        const Eigen::Vector3f &ni = frame[i].normal;
        const Eigen::Vector3f d = x[i] - x[u];
        const float wi = weight[i];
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
        continue;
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
      max_move = std::max (max_move, static_cast<double> ((target - x[u]).norm ()));
    }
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

  refreshFrames ();

  // Paper 2.2 and 4: points that could not move onto the surface stay sparse; the density filter takes them.
  // Its support sets come from the graph, re-sorted at the final positions: the points moved by about the
  // noise, so the nearest kDefaultSupportSize of the graph's k are the support set a new kd-tree would find.
  start = Clock::now ();
  std::vector<float> point_density;
  state.final_sigma = 0.0;
  double threshold = -1.0;
  if (o.final_filter)
  {
    const int support = std::min (kDefaultSupportSize, k);
    const bool has_duplicates = m < n;
    std::vector<float> sq_dist (m * support, std::numeric_limits<float>::infinity ());
    std::vector<std::uint32_t> neighbour_mult (has_duplicates ? m * support : 0, 0);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (std::ptrdiff_t u = 0; u < static_cast<std::ptrdiff_t> (m); ++u)
    {
      std::pair<float, std::uint32_t> row[256];
      const int count = std::min (degree[u], 256);
      for (int j = 0; j < count; ++j)
      {
        const std::uint32_t i = graph[u * k + j];
        row[j] = {(x[i] - x[u]).squaredNorm (), i};
      }
      const int keep = std::min (count, support);
      std::partial_sort (row, row + keep, row + count);
      for (int j = 0; j < keep; ++j)
      {
        sq_dist[u * support + j] = row[j].first;
        if (has_duplicates)
          neighbour_mult[u * support + j] = unique.multiplicity[row[j].second];
      }
    }
    std::vector<std::uint32_t> ().swap (graph);
    const KernelDensity density (unique.point_to_unique, unique.multiplicity, std::move (sq_dist),
                                 std::move (neighbour_mult), support, o.threads);
    KernelDensity::Decision decision = density.decide (0.0, kDefaultWidthFactor);
    state.final_sigma = decision.sigma;
    threshold = kDefaultThresholdRatio * decision.mean;
    point_density = std::move (decision.densities);
  }
  state.filter_seconds = since (start);

  state.points.resize (n);
  state.normals.resize (n);
  state.penalty.resize (n);
  state.curvature.resize (n);
  state.kept.resize (n);
  state.final_density.resize (n);
  for (std::size_t i = 0; i < n; ++i)
  {
    const std::uint32_t u = unique.point_to_unique[i];
    state.points[i] = x[u];
    state.normals[i] = frame[u].normal;
    state.penalty[i] = frame[u].penalty;
    state.curvature[i] = frame[u].curvature;
    state.final_density[i] = o.final_filter ? point_density[i] : densities[i];
    state.kept[i] = !o.final_filter || point_density[i] > threshold;
  }
}

}  // namespace bayesmesh
