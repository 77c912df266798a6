#pragma once

#include <bayesmesh/sphere_cover_mesher.h>
#include <bayesmesh/unit_frame.h>

#include <pcl/conversions.h>

#include <chrono>
#include <cmath>

namespace bayesmesh {
namespace detail {

inline float weightOf (const PointWeighted &p) { return p.weight; }
inline double diagonalFraction (float distance, float diagonal) { return diagonal > 0.0f ? distance / diagonal : 0.0; }
template <typename PointT>
float weightOf (const PointT &)
{
  return 1.0f;
}

}  // namespace detail
}  // namespace bayesmesh

template <typename PointNT>
bayesmesh::CoverMesh bayesmesh::SphereCoverMesher<PointNT>::build ()
{
  std::vector<Eigen::Vector3f> points, normals;
  std::vector<float> weights;
  for (const auto i : *this->indices_)
  {
    const PointNT &p = (*this->input_)[i];
    const Eigen::Vector3f n (p.normal_x, p.normal_y, p.normal_z);
    if (!p.getVector3fMap ().allFinite () || !n.allFinite () || !(n.squaredNorm () > 0.0f))
      continue;
    points.push_back (p.getVector3fMap ());
    normals.push_back (n.normalized ());
    weights.push_back (std::isfinite (detail::weightOf (p)) ? detail::weightOf (p) : 0.0f);
  }
  // The cover and the mesh are made in the unit frame (unit_frame.h), the vertices moved back after.
  const UnitFrame frame = toWorkingFrame (points);
  using Clock = std::chrono::steady_clock;
  const auto seconds = [] (Clock::time_point since) {
    return std::chrono::duration<double> (Clock::now () - since).count ();
  };
  auto start = Clock::now ();
  const SphereCover cover (points, normals, weights, cover_);
  timings_.cover_setup = seconds (start);
  start = Clock::now ();
  const std::vector<CoverSphere> spheres = cover.cover ();
  timings_.spheres = seconds (start);
  spheres_ = spheres.size ();
  tolerance_used_ = detail::diagonalFraction (cover.tolerance (), cover.diagonal ());
  CoverMeshOptions in_frame = mesh_;
  in_frame.noise_deviation = mesh_.noise_deviation / frame.scale;
  CoverMesh mesh = meshSphereCover (cover, spheres, in_frame);
  if (!frame.isIdentity ())
    for (auto &v : mesh.vertices)
      v = frame.fromUnitFloat (v);
  timings_.connect = mesh.timings;
  mesh_report_ = mesh;
  mesh_report_.vertices.clear ();
  mesh_report_.normals.clear ();
  mesh_report_.triangles.clear ();
  return mesh;
}

template <typename PointNT>
void bayesmesh::SphereCoverMesher<PointNT>::performReconstruction (pcl::PolygonMesh &output)
{
  const CoverMesh mesh = build ();
  pcl::PointCloud<pcl::PointNormal> vertices;
  for (std::size_t v = 0; v < mesh.vertices.size (); ++v)
  {
    pcl::PointNormal p;
    p.getVector3fMap () = mesh.vertices[v];
    p.getNormalVector3fMap () = mesh.normals[v];
    p.curvature = 0.0f;
    vertices.push_back (p);
  }
  pcl::toPCLPointCloud2 (vertices, output.cloud);  // replaces the input the base class put there
  output.polygons.clear ();
  for (const auto &t : mesh.triangles)
  {
    pcl::Vertices polygon;
    polygon.vertices = {t[0], t[1], t[2]};
    output.polygons.push_back (polygon);
  }
}

template <typename PointNT>
void bayesmesh::SphereCoverMesher<PointNT>::performReconstruction (pcl::PointCloud<PointNT> &points,
                                                                   std::vector<pcl::Vertices> &polygons)
{
  const CoverMesh mesh = build ();
  points.clear ();
  for (std::size_t v = 0; v < mesh.vertices.size (); ++v)
  {
    PointNT p;
    p.getVector3fMap () = mesh.vertices[v];
    p.getNormalVector3fMap () = mesh.normals[v];
    points.push_back (p);
  }
  polygons.clear ();
  for (const auto &t : mesh.triangles)
  {
    pcl::Vertices polygon;
    polygon.vertices = {t[0], t[1], t[2]};
    polygons.push_back (polygon);
  }
}
