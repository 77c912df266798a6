// The compact neighbour lists (neighbours.h) must give back exactly the rows they were given: the shrink and the
// density filters read every neighbour through them.

#include <gtest/gtest.h>

#include <bayesmesh/neighbours.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

namespace bayesmesh {
namespace {

using Rows = std::vector<std::vector<std::uint32_t>>;

// Rows like those of Morton-ordered scans: most entries within 127 of the row, some in a second run farther off,
// a few anywhere (the escapes), some rows short or empty; indices distinct within a row and never the row itself.
Rows mixedRows (std::size_t count, int width, std::uint32_t seed)
{
  std::mt19937 rng (seed);
  Rows rows (count);
  for (std::size_t u = 0; u < count; ++u)
  {
    const int length = u % 97 == 0 ? 0 : u % 13 == 0 ? static_cast<int> (rng () % width) : width;
    const std::int64_t second = static_cast<std::int64_t> (rng () % count);
    std::vector<std::uint32_t> &row = rows[u];
    while (static_cast<int> (row.size ()) < length)
    {
      const unsigned kind = rng () % 100;
      std::int64_t i = kind < 80   ? static_cast<std::int64_t> (u) + static_cast<int> (rng () % 255) - 127
                       : kind < 95 ? second + static_cast<int> (rng () % 255) - 127
                                   : static_cast<std::int64_t> (rng () % count);
      if (i < 0 || i >= static_cast<std::int64_t> (count) || i == static_cast<std::int64_t> (u) ||
          std::find (row.begin (), row.end (), static_cast<std::uint32_t> (i)) != row.end ())
        continue;
      row.push_back (static_cast<std::uint32_t> (i));
    }
  }
  return rows;
}

TEST (Neighbours, GraphGivesBackEveryRowFromAnyStart)
{
  const std::size_t count = 3 * NeighbourGraph::kBlock + 123;  // several blocks, the last one partial
  const Rows rows = mixedRows (count, 48, 7);
  NeighbourGraph graph (count);
  for (std::size_t begin = 0; begin < count; begin += NeighbourGraph::kBlock)
  {
    NeighbourGraph::Writer writer (graph, begin);
    for (std::size_t u = begin; u < std::min (count, begin + NeighbourGraph::kBlock); ++u)
      writer.add (rows[u].data (), static_cast<int> (rows[u].size ()));
  }
  EXPECT_EQ (graph.maxDegree (), 48);
  EXPECT_LT (graph.bytes (), count * 48 * 2);  // well under 16-bit entries
  std::vector<std::uint32_t> out (graph.maxDegree ());
  for (const std::size_t start : {std::size_t{0}, std::size_t{64 * 37}, std::size_t{64 * 37 + 5},
                                  NeighbourGraph::kBlock - 1, count - 1})
  {
    NeighbourGraph::Cursor cursor (graph, start);
    for (std::size_t u = start; u < count; ++u)
    {
      const int length = cursor.next (out.data ());
      ASSERT_EQ (std::vector<std::uint32_t> (out.begin (), out.begin () + length), rows[u]) << "row " << u << " from " << start;
    }
  }
}

TEST (Neighbours, TableGivesBackEveryRowAndStopsEarly)
{
  // Indices up to 200,000 apart: differences beyond 16 bits are escapes.
  const std::size_t count = 200000;
  const Rows rows = mixedRows (count, 24, 11);
  NeighbourTable table (count, 24);
  for (std::size_t u = 0; u < count; ++u)
    table.setRow (u, rows[u].data (), static_cast<int> (rows[u].size ()));
  std::vector<std::uint32_t> out (24);
  NeighbourTable::Reader all (table, 0);
  for (std::size_t u = 0; u < count; ++u)
  {
    const int length = all.next (out.data ());
    ASSERT_EQ (std::vector<std::uint32_t> (out.begin (), out.begin () + length), rows[u]) << "row " << u;
  }
  // Taking only the first entries of every row must leave the reader in step for the next row.
  NeighbourTable::Reader partial (table, NeighbourTable::kBlock);
  for (std::size_t u = NeighbourTable::kBlock; u < count; ++u)
  {
    const std::size_t take = u % 5;
    std::vector<std::uint32_t> taken;
    partial.nextWhile ([&] (std::uint32_t i) {
      taken.push_back (i);
      return taken.size () < take;
    });
    const std::size_t expected = std::min (std::max<std::size_t> (take, 1), rows[u].size ());
    ASSERT_EQ (taken, std::vector<std::uint32_t> (rows[u].begin (), rows[u].begin () + expected)) << "row " << u;
  }
}

TEST (Neighbours, GraphAndTableHoldTheExactNearestNeighbours)
{
  std::mt19937 rng (3);
  std::uniform_real_distribution<float> unit (0.0f, 1.0f);
  std::vector<float> xyz (3 * 20000);
  for (auto &c : xyz)
    c = unit (rng);
  Rows expected (xyz.size () / 3);
  forEachNearestNeighbours (xyz, 16, 2, [&] (std::size_t u, const int *nb, const float *, int count) {
    expected[u].assign (nb, nb + count);
  });
  const NeighbourGraph graph = nearestNeighbourGraph (xyz, 16, 2);
  const NeighbourTable table = nearestNeighbourTable (xyz.data (), xyz.size () / 3, 16, 2);
  NeighbourGraph::Cursor cursor (graph, 0);
  NeighbourTable::Reader reader (table, 0);
  std::vector<std::uint32_t> out (16);
  for (std::size_t u = 0; u < expected.size (); ++u)
  {
    ASSERT_EQ (expected[u].size (), 16u);
    int length = cursor.next (out.data ());
    ASSERT_EQ (std::vector<std::uint32_t> (out.begin (), out.begin () + length), expected[u]) << "graph row " << u;
    length = reader.next (out.data ());
    ASSERT_EQ (std::vector<std::uint32_t> (out.begin (), out.begin () + length), expected[u]) << "table row " << u;
  }
}

// The thinned graph of the shrink: every point's nearest among a subset, by brute force, as positions in it.
TEST (Neighbours, GraphAmongASubsetHoldsItsNearest)
{
  std::mt19937 rng (5);
  std::uniform_real_distribution<float> unit (0.0f, 1.0f);
  const std::size_t m = 3000;
  std::vector<float> xyz (3 * m);
  for (auto &c : xyz)
    c = unit (rng);
  std::vector<std::uint32_t> subset;
  for (std::uint32_t u = 0; u < m; ++u)
    if (rng () % 4 == 0)
      subset.push_back (u);
  const int k = 12;
  const NeighbourGraph graph = nearestAmongGraph (xyz.data (), m, subset, k, 2);
  NeighbourGraph::Cursor cursor (graph, 0);
  std::vector<std::uint32_t> out (k);
  for (std::size_t u = 0; u < m; ++u)
  {
    std::vector<std::pair<float, std::uint32_t>> all;
    for (std::uint32_t j = 0; j < subset.size (); ++j)
    {
      if (subset[j] == u)
        continue;  // never the point itself
      float d2 = 0.0f;
      for (int c = 0; c < 3; ++c)
        d2 += (xyz[3 * subset[j] + c] - xyz[3 * u + c]) * (xyz[3 * subset[j] + c] - xyz[3 * u + c]);
      all.emplace_back (d2, j);
    }
    std::partial_sort (all.begin (), all.begin () + k, all.end ());
    const int length = cursor.next (out.data ());
    ASSERT_EQ (length, k) << u;
    for (int j = 0; j < k; ++j)
      ASSERT_EQ (out[j], all[j].second) << "row " << u << " entry " << j;
  }
}

}  // namespace
}  // namespace bayesmesh
