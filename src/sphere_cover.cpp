#include <bayesmesh/neighbours.h>
#include <bayesmesh/sphere_cover.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace bayesmesh {

namespace {

struct Fit
{
  Eigen::Vector3f vertex;
  Eigen::Vector3f normal;
  float error = 0.0f;
  bool valid = false;
};

// The quadric (7) of the points in \a inside, about the centre c: A = sum w^2 n n^T, b = sum w^2 n (n . d),
// d = p - c. Its minimiser is found in the directions it constrains (eigenvalues above 5 % of the largest),
// so that on a plane the vertex is c projected onto it rather than a point far along it.
Fit fitQuadric (const std::vector<Eigen::Vector3f> &points, const std::vector<Eigen::Vector3f> &normals,
                const std::vector<float> &weights, const Eigen::Vector3f &c, const std::vector<int> &inside)
{
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero ();
  Eigen::Vector3d b = Eigen::Vector3d::Zero ();
  double constant = 0.0, total = 0.0;
  for (const int i : inside)
  {
    const double w2 = static_cast<double> (weights[i]) * weights[i];
    if (!(w2 > 0.0) || !normals[i].allFinite ())
      continue;
    const Eigen::Vector3d n = normals[i].cast<double> ();
    const double r = n.dot ((points[i] - c).cast<double> ());
    a.noalias () += w2 * n * n.transpose ();
    b += w2 * r * n;
    constant += w2 * r * r;
    total += w2;
  }
  Fit fit;
  if (!(total > 0.0) || inside.size () < 3)
    return fit;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (a);
  const Eigen::Vector3d l = eig.eigenvalues ();
  Eigen::Vector3d y = Eigen::Vector3d::Zero ();
  for (int j = 2; j >= 0; --j)
    if (l[j] > 0.05 * l[2] && l[j] > 0.0)
      y += eig.eigenvectors ().col (j) * (eig.eigenvectors ().col (j).dot (b) / l[j]);
  // E(y) = y^T A y - 2 b^T y + sum w^2 r^2, divided by sum w^2.
  const double e = std::max (0.0, (y.dot (a * y) - 2.0 * b.dot (y) + constant) / total);
  fit.vertex = c + y.cast<float> ();
  fit.normal = eig.eigenvectors ().col (2).cast<float> ();
  fit.error = static_cast<float> (std::sqrt (e));
  fit.valid = true;
  return fit;
}

}  // namespace

std::vector<CoverSphere> coverBySpheres (const std::vector<Eigen::Vector3f> &points,
                                         const std::vector<Eigen::Vector3f> &normals,
                                         const std::vector<float> &weights, const SphereCoverOptions &o)
{
  std::vector<CoverSphere> spheres;
  const std::size_t n = points.size ();
  if (n < 3)
    return spheres;

  std::vector<float> xyz;
  xyz.reserve (3 * n);
  Eigen::Vector3f lo = points[0], hi = points[0];
  for (const auto &p : points)
  {
    xyz.insert (xyz.end (), {p.x (), p.y (), p.z ()});
    lo = lo.cwiseMin (p);
    hi = hi.cwiseMax (p);
  }
  const double diagonal = (hi - lo).norm ();
  std::vector<float> nearest;
  nearest.reserve (n);
  forEachNearestNeighbours (xyz, 1, 0, [&] (std::size_t, const int *, const float *d2, int count) {
    if (count)
      nearest.push_back (std::sqrt (d2[0]));
  });
  std::nth_element (nearest.begin (), nearest.begin () + nearest.size () / 2, nearest.end ());
  const float r_min = static_cast<float> (std::max (o.min_radius * nearest[nearest.size () / 2], 1e-9 * diagonal));
  const float r_max = static_cast<float> (std::max<double> (o.max_radius * diagonal, r_min));
  const float eps = static_cast<float> (o.tolerance * diagonal);

  // A fixed order that follows the surface: the Morton order of the merged points.
  std::vector<Eigen::Vector3f> copy (points);
  const UniquePoints order_source = mergeDuplicates (std::move (copy));
  std::vector<std::size_t> order (n);
  std::iota (order.begin (), order.end (), std::size_t{0});
  std::stable_sort (order.begin (), order.end (), [&] (std::size_t a, std::size_t b) {
    return order_source.point_to_unique[a] < order_source.point_to_unique[b];
  });

  const RadiusIndex index (xyz);
  std::vector<char> covered (n, 0);
  std::vector<int> inside;
  std::vector<float> d2;
  for (const std::size_t centre : order)
  {
    if (covered[centre])
      continue;
    const Eigen::Vector3f &c = points[centre];
    auto fitAt = [&] (float r) {
      index.within (c, r, inside, d2);
      return fitQuadric (points, normals, weights, c, inside);
    };
    // Grow by doubling while the error stays within the tolerance, then bisect the last step.
    float good = r_min;
    Fit best = fitAt (r_min);
    for (float r = 2.0f * r_min; r <= r_max; r *= 2.0f)
    {
      const Fit f = fitAt (r);
      if (!f.valid || f.error > eps)
        break;
      good = r;
      best = f;
    }
    for (float lo_r = good, hi_r = std::min (2.0f * good, r_max), step = 0; step < 4 && hi_r > lo_r; ++step)
    {
      const float mid = 0.5f * (lo_r + hi_r);
      const Fit f = fitAt (mid);
      if (f.valid && f.error <= eps)
      {
        lo_r = good = mid;
        best = f;
      }
      else
        hi_r = mid;
    }
    if (!best.valid)
    {
      // Too few weighted points even at the smallest radius: the point stands alone.
      covered[centre] = 1;
      continue;
    }
    index.within (c, o.cover_fraction * good, inside, d2);
    for (const int i : inside)
      covered[i] = 1;
    covered[centre] = 1;
    spheres.push_back ({centre, good, best.vertex, best.normal, best.error});
  }
  return spheres;
}

}  // namespace bayesmesh
