#pragma once
// Neighbourhoods shared by the stages: exact duplicates merged, points in Morton order, and one exact k-nearest
// neighbour pass over them. Non-template, compiled once.

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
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

/** A kd-tree over a point array for repeated radius queries (the array must outlive it). */
class RadiusIndex
{
public:
  explicit RadiusIndex (const std::vector<float> &xyz);
  ~RadiusIndex ();
  RadiusIndex (const RadiusIndex &) = delete;
  RadiusIndex &operator= (const RadiusIndex &) = delete;

  /** The points within \a radius of \a query (unsorted), with their squared distances. */
  void within (const Eigen::Vector3f &query, float radius, std::vector<int> &indices,
               std::vector<float> &sq_distances) const;

private:
  struct Tree;
  std::unique_ptr<Tree> tree_;
};

/** The number of threads an OpenMP region of ours uses for a user setting (0 = OpenMP's default). */
int threadCount (int requested);

}  // namespace bayesmesh
