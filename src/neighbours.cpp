#include <bayesmesh/neighbours.h>

#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <omp.h>
#include <sys/mman.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <new>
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

double widestAngularGap (std::vector<double> &angles)
{
  if (angles.empty ())
    return 2.0 * M_PI;
  std::sort (angles.begin (), angles.end ());
  double widest = angles.front () + 2.0 * M_PI - angles.back ();
  for (std::size_t i = 1; i < angles.size (); ++i)
    widest = std::max (widest, angles[i] - angles[i - 1]);
  return widest;
}

int threadCount (int requested) { return requested > 0 ? requested : omp_get_max_threads (); }

void releaseFreedMemory ()
{
#if defined(__GLIBC__)
  malloc_trim (0);
#endif
}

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
  // By code in six stable passes of 11 bits (a third of the time std::sort takes), then the rare runs of equal
  // codes by coordinates and index.
  {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> spare (n);
    std::vector<std::size_t> start (2049);
    for (int shift = 0; shift < 64; shift += 11)
    {
      std::fill (start.begin (), start.end (), 0);
      for (const auto &e : order)
        ++start[1 + ((e.first >> shift) & 2047)];
      if (std::any_of (start.begin () + 1, start.end (), [n] (std::size_t c) { return c == n; }))
        continue;  // every code has this digit
      for (std::size_t d = 1; d < start.size (); ++d)
        start[d] += start[d - 1];
      for (const auto &e : order)
        spare[start[(e.first >> shift) & 2047]++] = e;
      order.swap (spare);
    }
  }
  auto before = [&points] (const auto &a, const auto &b) {
    if (a.first != b.first) return a.first < b.first;
    const Eigen::Vector3f &p = points[a.second], &q = points[b.second];
    if (p.x () != q.x ()) return p.x () < q.x ();
    if (p.y () != q.y ()) return p.y () < q.y ();
    if (p.z () != q.z ()) return p.z () < q.z ();
    return a.second < b.second;
  };
  for (std::size_t i = 0; i < n;)
  {
    std::size_t j = i + 1;
    while (j < n && order[j].first == order[i].first)
      ++j;
    if (j - i > 1)
      std::sort (order.begin () + i, order.begin () + j, before);
    i = j;
  }

  UniquePoints out;
  out.point_to_unique.resize (n);
  out.xyz.reserve (3 * n);
  out.multiplicity.reserve (n);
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
  out.multiplicity.shrink_to_fit ();
  return out;
}

namespace {

using KdTree = flann::KDTreeSingleIndex<flann::L2_Simple<float>>;

// FLANN's knnSearch into int indices copies every column of an uninitialised size_t buffer, found or not, and
// leaves the distances of the neighbours it did not find as they were: where fewer than knn are found (distances
// that overflow to infinity are never added) the indices past them are garbage, which read a point out of range
// (measured: a segmentation fault on a cloud at 1e30). So the distances are set to infinity first, and an index
// counts only with a finite distance, in range; the others become -1.
void knnSearchChecked (const KdTree &index, const flann::Matrix<float> &queries, flann::Matrix<int> &indices,
                       flann::Matrix<float> &dists, std::size_t knn, const flann::SearchParams &params)
{
  const float inf = std::numeric_limits<float>::infinity ();
  for (std::size_t q = 0; q < queries.rows; ++q)
    std::fill (dists[q], dists[q] + knn, inf);
  index.knnSearch (queries, indices, dists, knn, params);
  const auto rows = static_cast<long long> (index.size ());
  for (std::size_t q = 0; q < queries.rows; ++q)
    for (std::size_t j = 0; j < knn; ++j)
      if (!(dists[q][j] < inf) || indices[q][j] < 0 || indices[q][j] >= rows)
      {
        indices[q][j] = -1;
        dists[q][j] = inf;
      }
}

// One FLANN batch: the kq nearest of queries begin .. begin + count, then row (u, neighbours, squared distances,
// found) with the point itself (and FLANN's -1 fillers) left out, at most k, nearest first.
template <typename Row>
void searchChunk (KdTree &index, const flann::Matrix<float> &data, std::size_t begin, std::size_t count, int k, int kq,
                  const flann::SearchParams &params, std::vector<int> &idx, std::vector<float> &dist, Row &&row)
{
  flann::Matrix<float> queries (data[begin], count, 3);
  flann::Matrix<int> idx_m (idx.data (), count, kq);
  flann::Matrix<float> dist_m (dist.data (), count, kq);
  knnSearchChecked (index, queries, idx_m, dist_m, kq, params);
  for (std::size_t q = 0; q < count; ++q)
  {
    const std::size_t u = begin + q;
    int *nb = idx_m[q];
    float *d2 = dist_m[q];
    int found = 0;
    for (int j = 0; j < kq && found < k; ++j)  // compacted in place: found <= j
      if (nb[j] >= 0 && static_cast<std::size_t> (nb[j]) != u)
      {
        nb[found] = nb[j];
        d2[found] = d2[j];
        ++found;
      }
    row (u, nb, d2, found);
  }
}

}  // namespace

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
  KdTree index (data, flann::KDTreeSingleIndexParams (15, false));
  index.buildIndex ();

  // k + 1 because the query point finds itself; chunks bound the result buffers.
  const int kq = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (k) + 1, m));
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
  params.cores = threadCount (threads);  // FLANN takes 0 literally
  const std::size_t chunk = 1 << 13;  // result buffers of 8192 x (k + 1): a few MB whatever the cloud
  std::vector<int> idx (chunk * kq);
  std::vector<float> dist (chunk * kq);
  for (std::size_t begin = 0; begin < m; begin += chunk)
    searchChunk (index, data, begin, std::min (chunk, m - begin), k, kq, params, idx, dist, visit);
}

MappedBytes::MappedBytes (std::size_t size)
{
  if (size == 0)
    return;
  void *p = mmap (nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED)
    throw std::bad_alloc ();
  data_ = static_cast<std::uint8_t *> (p);
  size_ = size;
}

MappedBytes::~MappedBytes ()
{
  if (data_)
    munmap (data_, size_);
}

NeighbourGraph::NeighbourGraph (std::size_t rows)
  : rows_ (rows), blocks_ ((rows + kBlock - 1) / kBlock), group_offset_ ((rows + kGroup - 1) / kGroup, 0),
    block_max_degree_ (blocks_.size (), 0)
{
}

int NeighbourGraph::maxDegree () const
{
  int d = 0;
  for (const int b : block_max_degree_)
    d = std::max (d, b);
  return d;
}

std::size_t NeighbourGraph::bytes () const
{
  std::size_t total = group_offset_.capacity () * sizeof (std::uint32_t) + blocks_.capacity () * sizeof (blocks_[0]);
  for (const auto &b : blocks_)
    total += b.size ();
  return total;
}

NeighbourGraph::Writer::Writer (NeighbourGraph &graph, std::size_t first_row) : graph_ (graph), row_ (first_row)
{
  if (first_row % kBlock != 0)
    throw std::invalid_argument ("NeighbourGraph::Writer: a block starts at a multiple of kBlock");
}

namespace {

void putVarint (std::vector<std::uint8_t> &out, std::uint64_t value)
{
  while (value >= 0x80)
  {
    out.push_back (static_cast<std::uint8_t> (value | 0x80));
    value >>= 7;
  }
  out.push_back (static_cast<std::uint8_t> (value));
}

}  // namespace

void NeighbourGraph::Writer::addRow ()
{
  if (row_ >= graph_.rows_)
    throw std::out_of_range ("NeighbourGraph::Writer: more rows than the graph has");
  if (row_ % kGroup == 0)
    graph_.group_offset_[row_ / kGroup] = static_cast<std::uint32_t> (buffer_.size ());
  const int count = static_cast<int> (zigzag_.size ());
  max_degree_ = std::max (max_degree_, count);
  // count, the second base, groups of 8 entries each after its mask byte (bit t: entry t is near the second base),
  // then the escaped entries' full differences. The second base is the centre of the window of 255 indices that
  // holds the most of the neighbours not within 127 of the row's own.
  auto zigzag = [] (std::int64_t d) { return (static_cast<std::uint64_t> (d) << 1) ^ static_cast<std::uint64_t> (d >> 63); };
  auto unzigzag = [] (std::uint64_t z) { return static_cast<std::int64_t> (z >> 1) ^ -static_cast<std::int64_t> (z & 1); };
  std::vector<std::uint8_t> &row = row_bytes_, &escapes = escapes_;
  row.clear ();
  escapes.clear ();
  far_.clear ();
  for (const std::uint64_t z : zigzag_)
    if (z >= kEscape)
      far_.push_back (unzigzag (z));
  std::sort (far_.begin (), far_.end ());
  std::int64_t second = 0;
  std::size_t best = 0;
  for (std::size_t a = 0, b = 0; a < far_.size (); ++a)
  {
    while (b < far_.size () && far_[b] - far_[a] <= 254)
      ++b;
    if (b - a > best)
    {
      best = b - a;
      second = far_[a] + 127;
    }
  }
  putVarint (row, static_cast<std::uint64_t> (count));
  putVarint (row, zigzag (second));
  std::size_t mask = 0;
  for (int j = 0; j < count; ++j)
  {
    if (j % 8 == 0)
    {
      mask = row.size ();
      row.push_back (0);
    }
    const std::uint64_t z = zigzag_[j];
    if (z < kEscape)
      row.push_back (static_cast<std::uint8_t> (z));
    else if (zigzag (unzigzag (z) - second) < kEscape)
    {
      row[mask] |= static_cast<std::uint8_t> (1u << (j % 8));
      row.push_back (static_cast<std::uint8_t> (zigzag (unzigzag (z) - second)));
    }
    else
    {
      row.push_back (static_cast<std::uint8_t> (kEscape));
      putVarint (escapes, z);
    }
  }
  row.insert (row.end (), escapes.begin (), escapes.end ());
  if (buffer_.capacity () == 0)  // room for the block's rows at about this size: no growth copies
    buffer_.reserve ((std::min (kBlock - row_ % kBlock, graph_.rows_ - row_) * (row.size () + 2)) * 5 / 4 + kPadding);
  buffer_.insert (buffer_.end (), row.begin (), row.end ());
  ++row_;
  if (row_ % kBlock == 0 || row_ == graph_.rows_)
    flush ();
}

void NeighbourGraph::Writer::flush ()
{
  if (buffer_.empty ())
    return;
  const std::size_t block = (row_ - 1) / kBlock;
  buffer_.resize (buffer_.size () + kPadding, 0);
  graph_.blocks_[block] = MappedBytes (buffer_.size ());
  std::memcpy (graph_.blocks_[block].data (), buffer_.data (), buffer_.size ());
  graph_.block_max_degree_[block] = max_degree_;
  buffer_.clear ();
  max_degree_ = 0;
}

NeighbourGraph::Cursor::Cursor (const NeighbourGraph &graph, std::size_t row) : graph_ (graph), row_ (row)
{
  if (row >= graph.rows_)
    return;
  p_ = graph.blocks_[row / kBlock].data () + graph.group_offset_[row / kGroup];
  row_ = row / kGroup * kGroup;
  if (row_ == row)
    return;
  std::vector<std::uint32_t> skip (static_cast<std::size_t> (graph.maxDegree ()));
  while (row_ < row)
    next (skip.data ());
}


NeighbourTable::NeighbourTable (std::size_t rows, int width)
  : rows_ (rows), width_ (width), offsets_ (rows * static_cast<std::size_t> (std::max (0, width)) * sizeof (std::int16_t)),
    escapes_ ((rows + kBlock - 1) / kBlock)
{
}

std::size_t NeighbourTable::bytes () const
{
  std::size_t total = offsets_.size ();
  for (const auto &e : escapes_)
    total += e.capacity () * sizeof (std::uint32_t);
  return total;
}

void NeighbourTable::setRow (std::size_t u, const std::uint32_t *neighbours, int count)
{
  std::int16_t *o = offsets () + u * static_cast<std::size_t> (width_);
  for (int j = 0; j < count; ++j)
  {
    const std::int64_t d = static_cast<std::int64_t> (neighbours[j]) - static_cast<std::int64_t> (u);
    if (d > kEscape && d <= 32767 && d != 0)
      o[j] = static_cast<std::int16_t> (d);
    else
    {
      o[j] = kEscape;
      escapes_[u / kBlock].push_back (neighbours[j]);
    }
  }
  std::fill (o + count, o + width_, 0);
}

NeighbourTable::Reader::Reader (const NeighbourTable &table, std::size_t row) : table_ (table), row_ (row)
{
  if (row % kBlock != 0)
    throw std::invalid_argument ("NeighbourTable::Reader: a block starts at a multiple of kBlock");
}

void forEachNearestNeighbourBlock (const float *xyz, std::size_t m, int k, int threads,
                                   const std::function<void (std::size_t, std::size_t, const std::uint32_t *, const int *)> &visit)
{
  const std::size_t block = NeighbourGraph::kBlock;
  const long long blocks = static_cast<long long> ((m + block - 1) / block);
  if (m < 2 || k < 1)
  {
    const std::vector<int> none (block, 0);
    for (long long b = 0; b < blocks; ++b)
      visit (static_cast<std::size_t> (b) * block, std::min (m, static_cast<std::size_t> (b + 1) * block), nullptr, none.data ());
    return;
  }
  // FLANN's searches are independent of each other: every thread queries its own blocks (so that none waits for
  // the caller's use of the rows). No copy of the points in tree order (reorder): 5 % faster, 12 bytes a point.
  flann::Matrix<float> data (const_cast<float *> (xyz), m, 3);
  KdTree index (data, flann::KDTreeSingleIndexParams (15, false));
  index.buildIndex ();
  const int kq = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (k) + 1, m));
#pragma omp parallel num_threads(threadCount (threads))
  {
    constexpr std::size_t chunk = 1024;  // result buffers of 1024 x (k + 1)
    std::vector<int> idx (chunk * kq), counts (block);
    std::vector<float> dist (chunk * kq);
    std::vector<std::uint32_t> rows (block * static_cast<std::size_t> (k));
    flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
    params.cores = 1;
#pragma omp for schedule(static)
    for (long long b = 0; b < blocks; ++b)
    {
      const std::size_t block_begin = static_cast<std::size_t> (b) * block;
      const std::size_t block_end = std::min (m, block_begin + block);
      for (std::size_t begin = block_begin; begin < block_end; begin += chunk)
        searchChunk (index, data, begin, std::min (chunk, block_end - begin), k, kq, params, idx, dist,
                     [&] (std::size_t u, const int *nb, const float *, int found) {
                       std::copy (nb, nb + found, &rows[(u - block_begin) * k]);
                       counts[u - block_begin] = found;
                     });
      visit (block_begin, block_end, rows.data (), counts.data ());
    }
  }
}

NeighbourGraph nearestNeighbourGraph (const float *xyz, std::size_t m, int k, int threads)
{
  NeighbourGraph graph (m);
  const int width = std::max (0, k);
  forEachNearestNeighbourBlock (xyz, m, k, threads, [&] (std::size_t begin, std::size_t end, const std::uint32_t *rows, const int *counts) {
    NeighbourGraph::Writer writer (graph, begin);
    for (std::size_t u = begin; u < end; ++u)
      writer.add (rows ? rows + (u - begin) * width : rows, counts[u - begin]);
  });
  return graph;
}

NeighbourGraph nearestAmongGraph (const float *xyz, std::size_t m, const std::vector<std::uint32_t> &targets, int k,
                                  int threads)
{
  NeighbourGraph graph (m);
  const std::size_t t = targets.size ();
  if (t == 0 || k < 1)
  {
    NeighbourGraph::Writer writer (graph, 0);
    for (std::size_t u = 0; u < m; ++u)
      writer.add (static_cast<const std::uint32_t *> (nullptr), 0);
    return graph;
  }
  std::vector<float> target_xyz (3 * t);
  for (std::size_t j = 0; j < t; ++j)
    std::copy (xyz + 3 * targets[j], xyz + 3 * targets[j] + 3, &target_xyz[3 * j]);
  flann::Matrix<float> data (target_xyz.data (), t, 3);
  KdTree index (data, flann::KDTreeSingleIndexParams (15, false));
  index.buildIndex ();
  const int kq = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (k) + 1, t));
  const std::size_t block = NeighbourGraph::kBlock;
  const long long blocks = static_cast<long long> ((m + block - 1) / block);
#pragma omp parallel num_threads(threadCount (threads))
  {
    constexpr std::size_t chunk = 1024;
    std::vector<int> idx (chunk * kq);
    std::vector<float> dist (chunk * kq);
    std::vector<std::uint32_t> row (kq);
    flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
    params.cores = 1;
#pragma omp for schedule(static)
    for (long long b = 0; b < blocks; ++b)
    {
      const std::size_t block_begin = static_cast<std::size_t> (b) * block;
      const std::size_t block_end = std::min (m, block_begin + block);
      NeighbourGraph::Writer writer (graph, block_begin);
      for (std::size_t begin = block_begin; begin < block_end; begin += chunk)
      {
        const std::size_t count = std::min (chunk, block_end - begin);
        flann::Matrix<float> queries (const_cast<float *> (xyz + 3 * begin), count, 3);
        flann::Matrix<int> idx_m (idx.data (), count, kq);
        flann::Matrix<float> dist_m (dist.data (), count, kq);
        knnSearchChecked (index, queries, idx_m, dist_m, kq, params);
        for (std::size_t q = 0; q < count; ++q)
        {
          int found = 0;
          for (int j = 0; j < kq && found < k; ++j)
            if (idx_m[q][j] >= 0 && targets[idx_m[q][j]] != begin + q)
              row[found++] = static_cast<std::uint32_t> (idx_m[q][j]);
          writer.add (row.data (), found);
        }
      }
    }
  }
  return graph;
}

NeighbourTable nearestNeighbourTable (const float *xyz, std::size_t m, int k, int threads)
{
  NeighbourTable table (m, std::max (0, k));
  const int width = std::max (0, k);
  forEachNearestNeighbourBlock (xyz, m, k, threads, [&] (std::size_t begin, std::size_t end, const std::uint32_t *rows, const int *counts) {
    for (std::size_t u = begin; u < end; ++u)
      table.setRow (u, rows ? rows + (u - begin) * width : rows, counts[u - begin]);
  });
  return table;
}

struct PointIndex::Tree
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

PointIndex::PointIndex (const std::vector<float> &xyz) : tree_ (std::make_unique<Tree> (xyz)) {}

PointIndex::~PointIndex () = default;

std::size_t PointIndex::size () const { return tree_->data.rows; }

// Single queries go to the tree's findNeighbors directly: FLANN's knnSearch and radiusSearch open an OpenMP
// region for every call, which inside our own parallel loops cost more than the search (measured: a third of
// the mesher's time on the merged dragon scans in libgomp and the kernel's futex calls).
namespace {

template <typename ResultSet>
void collect (const flann::KDTreeSingleIndex<flann::L2_Simple<float>> &index, ResultSet &result,
              const Eigen::Vector3f &query, float slack, bool sorted, std::vector<int> &indices,
              std::vector<float> *sq_distances)
{
  const float q[3] = {query.x (), query.y (), query.z ()};
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED, slack);
  index.findNeighbors (result, q, params);
  const std::size_t n = result.size ();
  thread_local std::vector<std::size_t> found;
  thread_local std::vector<float> d2;
  found.resize (n);
  d2.resize (n);
  if (n > 0)
    result.copy (found.data (), d2.data (), n, sorted);
  indices.assign (found.begin (), found.end ());
  if (sq_distances)
    sq_distances->assign (d2.begin (), d2.end ());
}

}  // namespace

void PointIndex::within (const Eigen::Vector3f &query, float radius, std::vector<int> &indices,
                         std::vector<float> &sq_distances) const
{
  indices.clear ();
  sq_distances.clear ();
  if (tree_->data.rows == 0)
    return;
  flann::RadiusResultSet<float> result (radius * radius);
  collect (tree_->index, result, query, 0.0f, false, indices, &sq_distances);
}

void PointIndex::nearest (const Eigen::Vector3f &query, int k, std::vector<int> &indices, float slack) const
{
  indices.clear ();
  k = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (std::max (k, 0)), tree_->data.rows));
  if (k == 0)
    return;
  flann::KNNSimpleResultSet<float> result (static_cast<std::size_t> (k));
  collect (tree_->index, result, query, slack, true, indices, nullptr);
}

void PointIndex::nearestWithin (const Eigen::Vector3f &query, int k, float radius, std::vector<int> &indices,
                                float slack) const
{
  indices.clear ();
  if (tree_->data.rows == 0 || k <= 0)
    return;
  flann::KNNRadiusResultSet<float> result (radius * radius, static_cast<std::size_t> (k));
  collect (tree_->index, result, query, slack, true, indices, nullptr);
}

namespace {

void nearestOfEachIn (const flann::KDTreeSingleIndex<flann::L2_Simple<float>> &index, std::size_t m,
                      const std::vector<float> &queries, int k, int threads, std::vector<int> &indices,
                      std::vector<float> &sq_distances)
{
  const std::size_t n = queries.size () / 3;
  indices.assign (n * static_cast<std::size_t> (k), -1);
  sq_distances.assign (n * static_cast<std::size_t> (k), std::numeric_limits<float>::infinity ());
  if (m == 0 || n == 0 || k <= 0)
    return;
  const int kq = static_cast<int> (std::min<std::size_t> (static_cast<std::size_t> (k), m));
  flann::SearchParams params (flann::FLANN_CHECKS_UNLIMITED);
  params.cores = threadCount (threads);
  if (kq == k)
  {
    flann::Matrix<float> q (const_cast<float *> (queries.data ()), n, 3);
    flann::Matrix<int> found (indices.data (), n, static_cast<std::size_t> (k));
    flann::Matrix<float> d2 (sq_distances.data (), n, static_cast<std::size_t> (k));
    knnSearchChecked (index, q, found, d2, static_cast<std::size_t> (k), params);
    return;
  }
  std::vector<int> found (n * static_cast<std::size_t> (kq));
  std::vector<float> d2 (n * static_cast<std::size_t> (kq));
  flann::Matrix<float> q (const_cast<float *> (queries.data ()), n, 3);
  flann::Matrix<int> fm (found.data (), n, static_cast<std::size_t> (kq));
  flann::Matrix<float> dm (d2.data (), n, static_cast<std::size_t> (kq));
  knnSearchChecked (index, q, fm, dm, static_cast<std::size_t> (kq), params);
  for (std::size_t i = 0; i < n; ++i)
    for (int j = 0; j < kq; ++j)
    {
      indices[i * k + j] = found[i * kq + j];
      sq_distances[i * k + j] = d2[i * kq + j];
    }
}

}  // namespace

void PointIndex::nearestOfEach (const std::vector<float> &queries, int k, int threads, std::vector<int> &indices,
                                std::vector<float> &sq_distances) const
{
  nearestOfEachIn (tree_->index, tree_->data.rows, queries, k, threads, indices, sq_distances);
}

void nearestTargets (const std::vector<float> &targets, const std::vector<float> &queries, int k, int threads,
                     std::vector<int> &indices, std::vector<float> &sq_distances)
{
  const std::size_t m = targets.size () / 3;
  flann::Matrix<float> data (const_cast<float *> (targets.data ()), m, 3);
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> index (data, flann::KDTreeSingleIndexParams (15, false));
  if (m > 0)
    index.buildIndex ();
  nearestOfEachIn (index, m, queries, k, threads, indices, sq_distances);
}

}  // namespace bayesmesh
