#include <bayesmesh/neighbours.h>
#include <bayesmesh/sphere_cover.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace bayesmesh {

namespace {

// A sphere's quadric (7) solves for up to 3 directions; its error says whether the points agree on a surface only
// with as many planes again. A sphere of fewer points is no fit: at heavy noise such spheres sit on stragglers the
// shrink left beside the surface and in gaps between its points, and their vertices made handles (measured:
// fandisk and octahedron, 1 % noise, 20 % outliers, tolerances 0.0005 and 0.001, seeds 1-2: 5 of 8 meshes valid
// with no bound, 8 of 8 at 5 or 6 points, 6 of 8 at 8, whose covers also thin out).
constexpr std::size_t kMinSpherePoints = 6;
// The quadric constrains the directions whose eigenvalues exceed this share of the largest.
constexpr double kConstrained = 0.05;
// A smooth patch's vertex goes midway between its planes' point and its points' mean height (fitAmong) in spheres
// of at least this many points; in fewer the two are noise more than curvature (measured with every sphere: one
// dragon range scan at tolerance 0.0002 had 1.80 % of its shrunk points over 0.5 % of the diagonal from the mesh,
// 0.92 % at 32; fandisk at 0.5 % noise and 0.0005 gained a handle on seeds 3 and 5, none at 32).
constexpr std::size_t kMidwayPoints = 32;

}  // namespace

struct SphereCover::Fit
{
  Eigen::Vector3f vertex;
  Eigen::Vector3f normal;
  float error = 0.0f;
  bool valid = false;
  bool inside = false;  // the quadric's full minimiser lies within the sphere, near its points
  std::size_t points = 0;  // within the sphere
};

// The quadric (7) of the points within r of the centre c: A = sum w^2 n n^T, b = sum w^2 n (n . d), d = p - c.
// Its minimiser is sought in the directions it constrains (eigenvalues above 5 % of the largest), so that on a
// plane the vertex is c projected onto it rather than a point far along it. A minimiser outside the sphere
// (noise making a direction look constrained) is no vertex of this sphere: the fit then falls back to the
// strongest direction alone, the projection onto the points' plane, and says so.
SphereCover::Fit SphereCover::fitAt (const Eigen::Vector3f &c, float r, std::vector<int> &inside,
                                     std::vector<float> &d2) const
{
  index_->within (c, r, inside, d2);
  return fitAmong (c, r, inside);
}

SphereCover::Fit SphereCover::fitAmong (const Eigen::Vector3f &c, float r, const std::vector<int> &inside) const
{
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero ();
  Eigen::Vector3d b = Eigen::Vector3d::Zero ();
  Eigen::Vector3d offset = Eigen::Vector3d::Zero ();  // sum w^2 d: the points' weighted mean, for the midway step
  double constant = 0.0, total = 0.0;
  for (const int i : inside)
  {
    const double w2 = static_cast<double> (weights_[i]) * weights_[i];
    if (!(w2 > 0.0) || !normals_[i].allFinite ())
      continue;
    const Eigen::Vector3d n = normals_[i].cast<double> ();
    const Eigen::Vector3d d = (points_[i] - c).cast<double> ();
    const double rr = n.dot (d);
    offset += w2 * d;
    a.noalias () += w2 * n * n.transpose ();
    b += w2 * rr * n;
    constant += w2 * rr * rr;
    total += w2;
  }
  Fit fit;
  if (!(total > 0.0) || inside.size () < 3)
    return fit;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (a);
  const Eigen::Vector3d l = eig.eigenvalues ();
  auto solve = [&] (int lowest) {
    Eigen::Vector3d y = Eigen::Vector3d::Zero ();
    for (int j = 2; j >= lowest; --j)
      if (l[j] > kConstrained * l[2] && l[j] > 0.0)
        y += eig.eigenvectors ().col (j) * (eig.eigenvectors ().col (j).dot (b) / l[j]);
    return y;
  };
  // The vertex must lie near the points it stands for: within the sphere, and no farther from the nearest of
  // them than a few spacings (a crease or corner that the shrink rounded) plus the tolerance. On a strongly
  // curved patch the planes' minimiser leaves the surface along the directions the curvature constrains
  // (measured: vertices in a coarse torus's hole, 0.15 of the diagonal off); fewer directions are then solved
  // for, down to the projection onto the points' plane, and the sphere may grow no further.
  const double reach = this->reach ();
  auto nearPoints = [&] (const Eigen::Vector3d &y) {
    if (y.norm () > r)
      return false;
    const Eigen::Vector3f x = c + y.cast<float> ();
    for (const int i : inside)
      if ((points_[i] - x).squaredNorm () <= reach * reach)
        return true;
    return false;
  };
  Eigen::Vector3d y = solve (0);
  fit.inside = nearPoints (y);
  int lowest = 0;
  while (lowest < 2 && !nearPoints (y))
    y = solve (++lowest);
  if (y.norm () > r)
    y *= r / y.norm ();
  // E(y) = y^T A y - 2 b^T y + sum w^2 r^2, divided by sum w^2.
  const double e = std::max (0.0, (y.dot (a * y) - 2.0 * b.dot (y) + constant) / total);
  // On a curved patch the tangent planes meet on its convex side, about a quarter of the cap's sagitta (r^2 / 4R
  // for a sphere of radius R) off the surface, and the points' mean height lies as far on the other side. Where
  // the quadric constrains one direction only (a smooth or flat patch; at creases and corners the planes' meeting
  // point is the feature) and the sphere holds kMidwayPoints, the vertex is midway between the two: on the
  // surface. Measured with the planes' minimiser alone: the uneven sphere's mesh (1 % noise, tolerance 0.001) lay
  // outward by a median of 0.08 % of the diagonal, its shrunk points by 0.02 %; the sphere at 0.5 % noise and
  // tolerance 0.005 had an F-score at 0.2 % of 0.047 (midway: 0.393). The error above stays the planes'
  // minimiser's, so the cover's spheres are the same (with the midway point's error they were smaller, and fandisk
  // gained handles).
  if (lowest == 0 && !(l[1] > kConstrained * l[2]) && inside.size () >= kMidwayPoints)
  {
    const Eigen::Vector3d n = eig.eigenvectors ().col (2);
    y += n * (0.5 * (n.dot (offset) / total - n.dot (y)));
    if (y.norm () > r)
      y *= r / y.norm ();
  }
  fit.vertex = c + y.cast<float> ();
  fit.normal = eig.eigenvectors ().col (2).cast<float> ();
  fit.error = static_cast<float> (std::sqrt (e));
  fit.valid = true;
  fit.points = inside.size ();
  return fit;
}

SphereCover::SphereCover (const std::vector<Eigen::Vector3f> &points, const std::vector<Eigen::Vector3f> &normals,
                          const std::vector<float> &weights, const SphereCoverOptions &options)
  : points_ (points), normals_ (normals), weights_ (weights), options_ (options)
{
  const std::size_t n = points.size ();
  if (n < 3)
    return;
  xyz_.reserve (3 * n);
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto &p : points)
  {
    xyz_.insert (xyz_.end (), {p.x (), p.y (), p.z ()});
    lo = lo.cwiseMin (p);
    hi = hi.cwiseMax (p);
  }
  diagonal_ = (hi - lo).norm ();
  index_ = std::make_unique<PointIndex> (xyz_);

  // A fixed order that follows the surface: the Morton order of the merged points.
  {
    std::vector<Eigen::Vector3f> copy (points);
    const UniquePoints merged = mergeDuplicates (std::move (copy));
    order_.resize (n);
    std::iota (order_.begin (), order_.end (), std::size_t{0});
    std::stable_sort (order_.begin (), order_.end (), [&] (std::size_t a, std::size_t b) {
      return merged.point_to_unique[a] < merged.point_to_unique[b];
    });
  }

  // The spacing and the scatter from an even sample of some thousands of points along that order: the median
  // distance to the nearest other point, and the median RMS residual of the smallest spheres.
  const std::size_t stride = std::max<std::size_t> (1, n / 4000);
  std::vector<float> sample;
  for (std::size_t i = 0; i < n; i += stride)
    sample.insert (sample.end (), xyz_.begin () + 3 * order_[i], xyz_.begin () + 3 * order_[i] + 3);
  {
    std::vector<int> nearest;
    std::vector<float> d2;
    index_->nearestOfEach (sample, 8, options.threads, nearest, d2);
    std::vector<float> gaps;
    for (std::size_t q = 0; q < d2.size () / 8; ++q)
      for (int j = 0; j < 8; ++j)
        if (d2[8 * q + j] > 0.0f && std::isfinite (d2[8 * q + j]))
        {
          gaps.push_back (std::sqrt (d2[8 * q + j]));
          break;
        }
    if (gaps.empty ())
      gaps.push_back (1e-9f * std::max (diagonal_, 1e-30f));
    std::nth_element (gaps.begin (), gaps.begin () + gaps.size () / 2, gaps.end ());
    spacing_ = gaps[gaps.size () / 2];
  }
  r_min_ = static_cast<float> (std::max (options.min_radius * spacing_, 1e-9 * diagonal_));
  r_max_ = static_cast<float> (std::max<double> (options.max_radius * diagonal_, r_min_));
  {
    const std::size_t count = sample.size () / 3;
    std::vector<float> fitted (count, std::numeric_limits<float>::quiet_NaN ()), errors;
#pragma omp parallel for schedule(static) num_threads(threadCount (options.threads))
    for (std::size_t q = 0; q < count; ++q)
    {
      thread_local std::vector<int> inside;
      thread_local std::vector<float> d2;
      const Fit f = fitAt (Eigen::Vector3f (sample[3 * q], sample[3 * q + 1], sample[3 * q + 2]), r_min_, inside, d2);
      if (f.valid)
        fitted[q] = f.error;
    }
    for (const float e : fitted)
      if (!std::isnan (e))
        errors.push_back (e);
    if (!errors.empty ())
    {
      std::nth_element (errors.begin (), errors.begin () + errors.size () / 2, errors.end ());
      scatter_ = errors[errors.size () / 2];
    }
  }
  // Below the scatter no sphere can meet the tolerance and the cover would be all smallest spheres, each a
  // noisy vertex (measured: a torus with 1 % noise at tolerance 0.0005, 895 components): a quarter above it
  // lets flat parts grow.
  eps_ = std::max (static_cast<float> (options.tolerance * diagonal_), 1.25f * scatter_);
}

SphereCover::~SphereCover () = default;

bool SphereCover::sphereAt (std::size_t centre, CoverSphere &sphere) const
{
  if (!index_)
    return false;
  std::vector<int> inside;
  std::vector<float> d2;
  const Eigen::Vector3f &c = points_[centre];
  auto good = [&] (const Fit &f) { return f.valid && f.inside && f.error <= eps_; };
  // Grow by doubling while the fit stays good, then bisect the last step.
  float radius = r_min_, searched = r_min_;
  Fit best = fitAt (c, r_min_, inside, d2);
  for (float r = 2.0f * r_min_; r <= r_max_; r *= 2.0f)
  {
    const Fit f = fitAt (c, r, inside, d2);
    searched = r;
    if (!good (f))
      break;
    radius = r;
    best = f;
  }
  // The bisection's radii lie within the last one tried: its points, in the search's order, filtered by
  // distance, are the points (in the same order: the kd-tree visits its cells in one order whatever the
  // radius) that a search at the smaller radius would find, without searching again.
  if (searched != std::min (2.0f * radius, r_max_))
    index_->within (c, std::min (2.0f * radius, r_max_), inside, d2);
  std::vector<int> reached;
  std::vector<float> reached_d2;
  reached.swap (inside);
  reached_d2.swap (d2);
  for (float lo_r = radius, hi_r = std::min (2.0f * radius, r_max_), step = 0; step < 4 && hi_r > lo_r; ++step)
  {
    const float mid = 0.5f * (lo_r + hi_r);
    inside.clear ();
    for (std::size_t j = 0; j < reached.size (); ++j)
      if (reached_d2[j] < mid * mid)  // (as the search compares)
        inside.push_back (reached[j]);
    const Fit f = fitAmong (c, mid, inside);
    if (good (f))
    {
      lo_r = radius = mid;
      best = f;
    }
    else
      hi_r = mid;
  }
  if (!best.valid)
    return false;  // too few weighted points even at the smallest radius: the point stands alone
  if (best.points < kMinSpherePoints)
    return false;  // a straggler the shrink left off the surface, or a gap: its neighbours' spheres cover it
  sphere = {centre, radius, best.vertex, best.normal, best.error};
  return true;
}

void SphereCover::within (const Eigen::Vector3f &centre, float radius, std::vector<int> &indices) const
{
  indices.clear ();
  std::vector<float> d2;
  if (index_)
    index_->within (centre, radius, indices, d2);
}

std::vector<CoverSphere> SphereCover::cover () const
{
  std::vector<CoverSphere> spheres;
  if (!index_)
    return spheres;
  std::vector<char> covered (points_.size (), 0);
  std::vector<int> inside;
  std::vector<float> d2;
  for (const std::size_t centre : order_)
  {
    if (covered[centre])
      continue;
    covered[centre] = 1;
    CoverSphere s;
    if (!sphereAt (centre, s))
      continue;
    index_->within (points_[centre], static_cast<float> (options_.cover_fraction) * s.radius, inside, d2);
    for (const int i : inside)
      covered[i] = 1;
    spheres.push_back (s);
  }
  return spheres;
}

std::vector<CoverSphere> coverBySpheres (const std::vector<Eigen::Vector3f> &points,
                                         const std::vector<Eigen::Vector3f> &normals,
                                         const std::vector<float> &weights, const SphereCoverOptions &options)
{
  return SphereCover (points, normals, weights, options).cover ();
}

}  // namespace bayesmesh
