#pragma once
// Neighbourhoods shared by the stages: exact duplicates merged, points in Morton order, and one exact k-nearest
// neighbour pass over them. Non-template, compiled once.

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <cstring>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <functional>
#include <memory>
#include <utility>
#include <vector>

namespace bayesmesh {

/** The distinct points of a cloud. A kd-tree over many identical points degrades to a linear scan per query
  * (PCL issue #1146) and a neighbour list full of copies says nothing about the surface, so the stages work on
  * distinct points and carry how many input points each one stands for. Morton (Z-order) order keeps
  * neighbours in space close in memory. */
struct UniquePoints
{
  std::vector<float> xyz;                      // 3 floats per distinct point
  std::vector<std::uint32_t> multiplicity;     // input points per distinct point
  std::vector<std::uint32_t> point_to_unique;  // distinct point of each input point
  std::size_t size () const { return multiplicity.size (); }
  Eigen::Map<const Eigen::Vector3f> point (std::size_t u) const { return Eigen::Map<const Eigen::Vector3f> (&xyz[3 * u]); }
};

/** Merges exact duplicates; \a points is released before returning (peak memory). */
UniquePoints mergeDuplicates (std::vector<Eigen::Vector3f> points);

/** Calls visit (u, neighbours, squared_distances, count) for every point u of \a xyz (3 floats a point) with
  * its count <= k nearest other points, nearest first. Exact (FLANN single kd-tree), queried in chunks on
  * \a threads threads (0 = OpenMP's default); visit itself runs on the calling thread, in order of u. */
void forEachNearestNeighbours (const std::vector<float> &xyz, int k, int threads,
                               const std::function<void (std::size_t, const int *, const float *, int)> &visit);

/** Zeroed memory mapped from the system on its own, for the large arrays of the neighbour lists: its pages are
  * committed only as they are written, and freed they go back at once, whichever thread made them (glibc keeps
  * freed heap blocks, per thread). */
class MappedBytes
{
public:
  MappedBytes () = default;
  explicit MappedBytes (std::size_t size);
  ~MappedBytes ();
  MappedBytes (MappedBytes &&other) noexcept { swap (other); }
  MappedBytes &operator= (MappedBytes &&other) noexcept
  {
    MappedBytes gone (std::move (other));
    swap (gone);
    return *this;
  }
  std::uint8_t *data () const { return data_; }
  std::size_t size () const { return size_; }

private:
  void swap (MappedBytes &other) noexcept
  {
    std::swap (data_, other.data_);
    std::swap (size_, other.size_);
  }
  std::uint8_t *data_ = nullptr;
  std::size_t size_ = 0;
};

/** Fixed neighbour lists (one row of point indices per point), stored compactly. An entry is one byte: the
  * zigzag-coded difference of the neighbour's index from one of two bases, the row's own index or a second base
  * the row chooses (a mask byte ahead of every 8 entries tells which), or an escape to the full difference after
  * the row (7-bit groups, LEB128). Over Morton-ordered points neighbours lie within 127 indices of the point or in
  * one other run (where the curve left the neighbourhood and came back), and the escapes are about 4 %: 48-neighbour
  * rows of the merged dragon scans take 62 bytes instead of 192 as int32 (LEB128 for every entry: 67 bytes, and a
  * decoding chain from each entry's length to the next load, measured 6 ns an entry against about 1 here). Rows are
  * read in order through a Cursor, which starts cheaply at any multiple of kGroup; blocks of kBlock rows have
  * buffers of their own, sized exactly, so that a graph is built without reallocation copies, in parallel block by
  * block, and released block by block. */
class NeighbourGraph
{
public:
  static constexpr std::size_t kGroup = 64;     // rows per entry of the offset table
  static constexpr std::size_t kBlock = 8192;   // rows per buffer

  NeighbourGraph () = default;
  explicit NeighbourGraph (std::size_t rows);

  std::size_t size () const { return rows_; }
  bool empty () const { return rows_ == 0; }
  /** Longest row (the size a buffer for Cursor::next needs). */
  int maxDegree () const;
  /** Bytes held. */
  std::size_t bytes () const;
  void clear () { *this = NeighbourGraph (); }
  /** Frees the rows of block \a block (rows block * kBlock ...), which must not be read again. */
  void releaseBlock (std::size_t block) { blocks_[block] = MappedBytes (); }

  /** Writes the rows of one block in order (one Writer per block at a time, any number of blocks in parallel),
    * or of the whole graph when started at row 0 and fed every row (it moves on from block to block). */
  class Writer
  {
  public:
    Writer (NeighbourGraph &graph, std::size_t first_row);
    ~Writer () { flush (); }
    Writer (const Writer &) = delete;
    Writer &operator= (const Writer &) = delete;
    template <typename Index>
    void add (const Index *neighbours, int count)
    {
      zigzag_.resize (static_cast<std::size_t> (count));
      for (int j = 0; j < count; ++j)
      {
        const std::int64_t d = static_cast<std::int64_t> (neighbours[j]) - static_cast<std::int64_t> (row_);
        zigzag_[j] = (static_cast<std::uint64_t> (d) << 1) ^ static_cast<std::uint64_t> (d >> 63);
      }
      addRow ();
    }

  private:
    void addRow ();
    void flush ();
    NeighbourGraph &graph_;
    std::size_t row_;
    int max_degree_ = 0;
    std::vector<std::uint64_t> zigzag_;
    std::vector<std::uint8_t> buffer_, row_bytes_, escapes_;
    std::vector<std::int64_t> far_;
  };

  /** Reads the rows in order from a start row. */
  class Cursor
  {
  public:
    Cursor (const NeighbourGraph &graph, std::size_t row);

    /** Decodes the current row into \a out (maxDegree () entries at least), returns its length, moves on. */
    int next (std::uint32_t *out)
    {
      if (row_ % kBlock == 0)
        p_ = graph_.blocks_[row_ / kBlock].data ();
      const int count = static_cast<int> (readVarint (p_));
      // Indices fit 32 bits: the sums are taken modulo 2^32.
      const std::uint32_t own = static_cast<std::uint32_t> (row_);
      const std::uint32_t second = static_cast<std::uint32_t> (unzigzag (readVarint (p_)));
      const std::uint8_t *p = p_, *escapes = p_ + count + (count + 7) / 8;
      int j = 0;
      // Groups: a mask (bit t: entry t is near the second base), then one byte an entry.
#if defined(__SSE2__)
      // Eight entries at once; a group with an escape goes entry by entry (the escapes are read in order).
      const __m128i zero = _mm_setzero_si128 (), one = _mm_set1_epi32 (1), escape = _mm_set1_epi8 (-1);
      const __m128i low_bits = _mm_setr_epi32 (1, 2, 4, 8), high_bits = _mm_setr_epi32 (16, 32, 64, 128);
      const __m128i own_v = _mm_set1_epi32 (static_cast<int> (own)), second_v = _mm_set1_epi32 (static_cast<int> (second));
      for (; j + 8 <= count; j += 8, p += 9)
      {
        const __m128i bytes = _mm_loadl_epi64 (reinterpret_cast<const __m128i *> (p + 1));
        if (_mm_movemask_epi8 (_mm_cmpeq_epi8 (bytes, escape)) & 0xff)
        {
          for (int t = 0; t < 8; ++t)
            out[j + t] = entry (p[1 + t], (p[0] >> t) & 1u, own, second, escapes);
          continue;
        }
        const __m128i mask = _mm_set1_epi32 (p[0]);
        const __m128i words = _mm_unpacklo_epi8 (bytes, zero);
        const __m128i halves[2] = {_mm_unpacklo_epi16 (words, zero), _mm_unpackhi_epi16 (words, zero)};
        const __m128i bits[2] = {low_bits, high_bits};
        for (int h = 0; h < 2; ++h)
        {
          const __m128i z = halves[h];
          const __m128i d = _mm_xor_si128 (_mm_srli_epi32 (z, 1), _mm_sub_epi32 (zero, _mm_and_si128 (z, one)));
          const __m128i far = _mm_cmpeq_epi32 (_mm_and_si128 (mask, bits[h]), bits[h]);
          const __m128i v = _mm_add_epi32 (_mm_add_epi32 (own_v, _mm_and_si128 (second_v, far)), d);
          _mm_storeu_si128 (reinterpret_cast<__m128i *> (out + j + 4 * h), v);
        }
      }
#else
      for (; j + 8 <= count; j += 8, p += 9)
        for (int t = 0; t < 8; ++t)
          out[j + t] = entry (p[1 + t], (p[0] >> t) & 1u, own, second, escapes);
#endif
      for (int t = 0; j + t < count; ++t)
        out[j + t] = entry (p[1 + t], (p[0] >> t) & 1u, own, second, escapes);
      p_ = escapes;  // the escapes end the row
      ++row_;
      return count;
    }

  private:
    static std::int64_t unzigzag (std::uint64_t z)
    {
      return static_cast<std::int64_t> (z >> 1) ^ -static_cast<std::int64_t> (z & 1);
    }
    static std::uint32_t entry (std::uint32_t byte, std::uint32_t far, std::uint32_t own, std::uint32_t second,
                                const std::uint8_t *&escapes)
    {
      if (byte == kEscape)
        return own + static_cast<std::uint32_t> (unzigzag (readVarint (escapes)));
      return own + (second & (0u - far)) + ((byte >> 1) ^ (0u - (byte & 1u)));
    }
    static std::uint64_t readVarint (const std::uint8_t *&p)
    {
      std::uint64_t v = *p++;
      if (v < 0x80)
        return v;
      v &= 0x7f;
      int shift = 7;
      std::uint64_t b;
      do
      {
        b = *p++;
        v |= (b & 0x7f) << shift;
        shift += 7;
      } while (b >= 0x80);
      return v;
    }

    const NeighbourGraph &graph_;
    std::size_t row_;
    const std::uint8_t *p_ = nullptr;
  };

private:
  static constexpr std::size_t kPadding = 8;  // bytes after the last row (room for loads of 8)
  static constexpr unsigned kEscape = 255;    // an entry byte: the neighbour is among the row's escapes
  std::size_t rows_ = 0;
  std::vector<MappedBytes> blocks_;
  std::vector<std::uint32_t> group_offset_;  // byte offset of every kGroup-th row in its block
  std::vector<int> block_max_degree_;
};

/** Fixed-width neighbour lists, \a width entries a row, as 16-bit differences from the row's own index: larger
  * than a NeighbourGraph (48 bytes a row of 24 against 32) but read in a fifth of the time, for lists that are
  * read many times over (the densities of the entropy search). A difference beyond 16 bits is an escape: the
  * index is in the list of its block (about 1 % of the 24 nearest over Morton-ordered scans). The rows of one block
  * of kBlock rows are set in order, by one thread at a time; different blocks concurrently. */
class NeighbourTable
{
public:
  static constexpr std::size_t kBlock = 4096;  // rows per escape list (a Reader starts at one)

  NeighbourTable () = default;
  NeighbourTable (std::size_t rows, int width);

  std::size_t size () const { return rows_; }
  int width () const { return width_; }
  std::size_t bytes () const;

  /** Row u: its count <= width () neighbours. */
  void setRow (std::size_t u, const std::uint32_t *neighbours, int count);

  /** Reads the rows in order from a start row that begins a block. */
  class Reader
  {
  public:
    Reader (const NeighbourTable &table, std::size_t row);
    /** Decodes the current row into \a out (width () entries), returns its length, moves on. */
    int next (std::uint32_t *out)
    {
      if (row_ % kBlock == 0)
        escape_ = table_.escapes_[row_ / kBlock].data ();
      const std::int16_t *o = table_.offsets () + row_ * static_cast<std::size_t> (table_.width_);
      const std::uint32_t own = static_cast<std::uint32_t> (row_);
      int count = 0;
      for (; count < table_.width_ && o[count] != 0; ++count)
        out[count] = o[count] != kEscape ? own + static_cast<std::uint32_t> (static_cast<std::int32_t> (o[count]))
                                         : *escape_++;
      ++row_;
      return count;
    }

    /** Calls take (index) for the current row's entries in order while it returns true, then moves on. */
    template <typename Take>
    void nextWhile (Take &&take)
    {
      if (row_ % kBlock == 0)
        escape_ = table_.escapes_[row_ / kBlock].data ();
      const std::int16_t *o = table_.offsets () + row_ * static_cast<std::size_t> (table_.width_);
      const std::uint32_t own = static_cast<std::uint32_t> (row_);
      const int width = table_.width_;
      int j = 0;
      for (; j < width && o[j] != 0; ++j)
        if (!take (o[j] != kEscape ? own + static_cast<std::uint32_t> (static_cast<std::int32_t> (o[j])) : *escape_++))
        {
          ++j;
          break;
        }
      for (; j < width && o[j] != 0; ++j)  // the escapes of the entries not taken
        escape_ += o[j] == kEscape ? 1 : 0;
      ++row_;
    }

  private:
    const NeighbourTable &table_;
    std::size_t row_;
    const std::uint32_t *escape_ = nullptr;
  };

private:
  static constexpr std::int16_t kEscape = -32768;  // 0 ends a row early (a point is not its own neighbour)
  std::size_t rows_ = 0;
  int width_ = 0;
  MappedBytes offsets_;  // rows x width int16
  std::vector<std::vector<std::uint32_t>> escapes_;  // per block, in the order of the entries
  std::int16_t *offsets () const { return reinterpret_cast<std::int16_t *> (offsets_.data ()); }
};

/** The rows of forEachNearestNeighbours over \a m points of \a xyz (3 floats a point), block by block of
  * NeighbourGraph::kBlock rows on all threads at once: visit (begin, end, rows, counts), rows[(u - begin) * k + j]
  * being the j-th nearest of point u and counts[u - begin] their number; blocks in any order, concurrently. */
void forEachNearestNeighbourBlock (const float *xyz, std::size_t m, int k, int threads,
                                   const std::function<void (std::size_t, std::size_t, const std::uint32_t *, const int *)> &visit);

/** The k nearest neighbours of every point of \a xyz (forEachNearestNeighbours) as a NeighbourGraph. */
NeighbourGraph nearestNeighbourGraph (const float *xyz, std::size_t m, int k, int threads);
inline NeighbourGraph nearestNeighbourGraph (const std::vector<float> &xyz, int k, int threads)
{
  return nearestNeighbourGraph (xyz.data (), xyz.size () / 3, k, threads);
}

/** The same as a NeighbourTable. */
NeighbourTable nearestNeighbourTable (const float *xyz, std::size_t m, int k, int threads);

/** The k nearest of every point of \a xyz (\a m points) among the points \a targets (indices into xyz, in
  * increasing order), the point itself left out, nearest first, as a NeighbourGraph whose entries are positions
  * in \a targets (dense, so that they stay as compact as a full graph's): neighbourhoods as wide as
  * (m / targets) x k nearest, with rows of k. */
NeighbourGraph nearestAmongGraph (const float *xyz, std::size_t m, const std::vector<std::uint32_t> &targets, int k,
                                  int threads);

/** A kd-tree over a point array (3 floats a point; the array must outlive it) for repeated queries, each
  * thread-safe. */
class PointIndex
{
public:
  explicit PointIndex (const std::vector<float> &xyz);
  ~PointIndex ();
  PointIndex (const PointIndex &) = delete;
  PointIndex &operator= (const PointIndex &) = delete;

  std::size_t size () const;
  /** The points within \a radius of \a query (unsorted), with their squared distances. */
  void within (const Eigen::Vector3f &query, float radius, std::vector<int> &indices,
               std::vector<float> &sq_distances) const;
  /** The \a k points nearest to \a query (fewer if there are fewer), nearest first. With \a slack > 0 each may
    * be up to 1 + slack times farther than the true one (far from the points an exact search visits most of
    * the tree). */
  void nearest (const Eigen::Vector3f &query, int k, std::vector<int> &indices, float slack = 0.0f) const;
  /** The same among the points within \a radius of \a query: cheap however far the query is from the points. */
  void nearestWithin (const Eigen::Vector3f &query, int k, float radius, std::vector<int> &indices,
                      float slack = 0.0f) const;
  /** nearestTargets over this index's points: no second tree. */
  void nearestOfEach (const std::vector<float> &queries, int k, int threads, std::vector<int> &indices,
                      std::vector<float> &sq_distances) const;

private:
  struct Tree;
  std::unique_ptr<Tree> tree_;
};

/** For every query point (3 floats each) its \a k nearest \a targets (3 floats each), nearest first: rows of k
  * indices (-1 past the number of targets) and squared distances. Exact (one FLANN single kd-tree over the
  * targets), queried on \a threads threads (0 = OpenMP's default). */
void nearestTargets (const std::vector<float> &targets, const std::vector<float> &queries, int k, int threads,
                     std::vector<int> &indices, std::vector<float> &sq_distances);

/** The widest angle between consecutive directions \a angles (radians, as std::atan2 gives them, in any order),
  * the turn from the last back to the first included: how far a point's neighbours, seen from it in a plane,
  * leave it open (a border's point: about pi). Sorts \a angles; 2 pi when there is one. */
double widestAngularGap (std::vector<double> &angles);

/** The number of threads an OpenMP region of ours uses for a user setting (0 = OpenMP's default). */
int threadCount (int requested);

/** Hands the pages of freed memory back to the system. glibc keeps freed blocks below its mmap threshold (which
  * rises with every large block freed) in its heaps, one per thread that allocated; the stages call this after
  * freeing the large arrays of a phase, so that the resident peak is that of the data alive at once. */
void releaseFreedMemory ();

}  // namespace bayesmesh
