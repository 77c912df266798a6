#include <bayesmesh/neighbours.h>

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <omp.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace bayesmesh {

namespace {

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

int threadCount (int requested) { return requested > 0 ? requested : omp_get_max_threads (); }

UniquePoints mergeDuplicates (std::vector<Eigen::Vector3f> points)
{
  const std::size_t n = points.size ();
  if (n > std::numeric_limits<std::uint32_t>::max ())
    throw std::invalid_argument ("bayesmesh: more than 2^32 points");

  // Sort along the Morton curve, exact coordinates breaking ties, so that copies end up adjacent.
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

  UniquePoints out;
  out.point_to_unique.resize (n);
  out.xyz.reserve (3 * n);
  for (std::size_t i = 0; i < n; ++i)
  {
    const Eigen::Vector3f &p = points[order[i].second];
    if (i == 0 || p != points[order[i - 1].second])
    {
      out.xyz.insert (out.xyz.end (), {p.x (), p.y (), p.z ()});
      out.multiplicity.push_back (0);
    }
    ++out.multiplicity.back ();
    out.point_to_unique[order[i].second] = static_cast<std::uint32_t> (out.multiplicity.size () - 1);
  }
  out.xyz.shrink_to_fit ();
  return out;
}

void forEachNearestNeighbours (const std::vector<float> &xyz, int k, int threads,
                               const std::function<void (std::size_t, const int *, const float *, int)> &visit)
{
  const std::size_t m = xyz.size () / 3;
  if (m < 2 || k < 1)
  {
    for (std::size_t u = 0; u < m; ++u)
      visit (u, nullptr, nullptr, 0);
    return;
  }
  // The index reads the caller's array: no reordered copy (12 bytes a point), the Morton order gives locality.
  flann::Matrix<float> data (const_cast<float *> (xyz.data ()), m, 3);
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> index (data, flann::KDTreeSingleIndexParams (15, false));
  index.buildIndex ();

  // k + 1 because the query point finds itself; chunks bound the result buffers.
  const int kq = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (k) + 1, m));
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
  params.cores = threadCount (threads);  // FLANN takes 0 literally
  const std::size_t chunk = 1 << 13;  // result buffers of 8192 x (k + 1): a few MB whatever the cloud
  std::vector<int> idx (chunk * kq), kept_idx (kq);
  std::vector<float> dist (chunk * kq), kept_dist (kq);
  for (std::size_t begin = 0; begin < m; begin += chunk)
  {
    const std::size_t count = std::min (chunk, m - begin);
    flann::Matrix<float> queries (data[begin], count, 3);
    flann::Matrix<int> idx_m (idx.data (), count, kq);
    flann::Matrix<float> dist_m (dist.data (), count, kq);
    index.knnSearch (queries, idx_m, dist_m, kq, params);
    for (std::size_t q = 0; q < count; ++q)
    {
      const std::size_t u = begin + q;
      int found = 0;
      for (int j = 0; j < kq && found < k; ++j)
      {
        const int nb = idx_m[q][j];
        if (nb < 0 || static_cast<std::size_t> (nb) == u)
          continue;
        kept_idx[found] = nb;
        kept_dist[found] = dist_m[q][j];
        ++found;
      }
      visit (u, kept_idx.data (), kept_dist.data (), found);
    }
  }
}

struct RadiusIndex::Tree
{
  flann::Matrix<float> data;
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> index;
  explicit Tree (const std::vector<float> &xyz)
    : data (const_cast<float *> (xyz.data ()), xyz.size () / 3, 3),
      index (data, flann::KDTreeSingleIndexParams (15, false))
  {
    if (!xyz.empty ())
      index.buildIndex ();
  }
};

RadiusIndex::RadiusIndex (const std::vector<float> &xyz) : tree_ (std::make_unique<Tree> (xyz)) {}

RadiusIndex::~RadiusIndex () = default;

void RadiusIndex::within (const Eigen::Vector3f &query, float radius, std::vector<int> &indices,
                          std::vector<float> &sq_distances) const
{
  indices.clear ();
  sq_distances.clear ();
  if (tree_->data.rows == 0)
    return;
  float q[3] = {query.x (), query.y (), query.z ()};
  std::vector<std::vector<int>> idx (1);
  std::vector<std::vector<float>> dist (1);
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
  params.sorted = false;
  tree_->index.radiusSearch (flann::Matrix<float> (q, 1, 3), idx, dist, radius * radius, params);
  indices.swap (idx[0]);
  sq_distances.swap (dist[0]);
}

}  // namespace bayesmesh
