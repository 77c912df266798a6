#include <bayesmesh/pipeline.h>

#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/sphere_cover_mesher.h>

#include <pcl/common/io.h>
#include <pcl/conversions.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace bayesmesh {

namespace {

double secondsSince (std::chrono::steady_clock::time_point start)
{
  return std::chrono::duration<double> (std::chrono::steady_clock::now () - start).count ();
}

std::string format (const char *pattern, double a, double b = 0.0)
{
  char text[160];
  std::snprintf (text, sizeof text, pattern, a, b);
  return text;
}

}  // namespace

pcl::PolygonMesh TriangleMeshData::toPolygonMesh () const
{
  pcl::PointCloud<pcl::PointNormal> cloud;
  for (std::size_t v = 0; v < vertices.size (); ++v)
  {
    pcl::PointNormal p;
    p.getVector3fMap () = vertices[v];
    p.getNormalVector3fMap () = v < normals.size () ? normals[v] : Eigen::Vector3f::Zero ();
    p.curvature = 0.0f;
    cloud.push_back (p);
  }
  pcl::PolygonMesh mesh;
  pcl::toPCLPointCloud2 (cloud, mesh.cloud);
  for (const auto &t : triangles)
  {
    pcl::Vertices polygon;
    polygon.vertices = {t[0], t[1], t[2]};
    mesh.polygons.push_back (polygon);
  }
  return mesh;
}

void Pipeline::report (Stage stage, double fraction, const std::string &message) const
{
  if (progress_)
    progress_ (stage, std::clamp (fraction, 0.0, 1.0), message);
}

void Pipeline::reconstruct (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud, pcl::PolygonMesh &mesh)
{
  mesh = reconstruct (cloud).toPolygonMesh ();
}

TriangleMeshData Pipeline::reconstruct (const pcl::PointCloud<pcl::PointXYZ>::ConstPtr &cloud)
{
  using Clock = std::chrono::steady_clock;
  const PipelineParameters &p = parameters_;
  const auto start = Clock::now ();
  report_ = PipelineReport ();
  filtered_.reset ();
  removed_.reset ();
  weighted_.reset ();
  shrunk_.reset ();
  if (!cloud || cloud->empty ())
    throw std::runtime_error ("the input cloud is empty");
  report_.input_points = cloud->size ();

  // Paper 2.1-2.2: the gross outliers go before anything is fitted to the points.
  report (Stage::Filter, 0.0, std::to_string (cloud->size ()) + " points");
  DensityOutlierFilter<pcl::PointXYZ> filter;
  filter.setNumberOfThreads (p.threads);
  filter.setThresholdRatio (p.filter_ratio);
  filter.setSigma (p.filter_sigma);
  filter.setInputCloud (cloud);
  pcl::Indices kept;
  filter.filter (kept);
  auto clean = std::make_shared<pcl::PointCloud<pcl::PointXYZ>> ();
  pcl::copyPointCloud (*cloud, kept, *clean);
  std::vector<float> densities (kept.size ());
  for (std::size_t j = 0; j < kept.size (); ++j)
    densities[j] = filter.getDensities ()[kept[j]];
  report_.sigma = filter.getSigma ();
  report_.filtered_points = kept.size ();
  report_.filter_seconds = secondsSince (start);
  if (keep_stages_)
  {
    const auto densityCloud = [&] (const pcl::Indices &indices) {
      auto out = std::make_shared<WeightedCloud> ();
      for (const auto i : indices)
      {
        PointWeighted q;
        q.getVector3fMap () = (*cloud)[i].getVector3fMap ();
        q.density = filter.getDensities ()[i];
        out->push_back (q);
      }
      return out;
    };
    filtered_ = densityCloud (kept);
    std::vector<char> is_kept (cloud->size (), 0);
    for (const auto i : kept)
      is_kept[i] = 1;
    pcl::Indices removed;
    for (std::size_t i = 0; i < cloud->size (); ++i)
      if (!is_kept[i] && (*cloud)[i].getVector3fMap ().allFinite ())
        removed.push_back (static_cast<pcl::index_t> (i));
    removed_ = densityCloud (removed);
  }
  report (Stage::Filter, 1.0,
          "removed " + std::to_string (cloud->size () - kept.size ()) + format (", sigma %.4g", report_.sigma));
  if (clean->size () < 3)
    throw std::runtime_error ("fewer than 3 points left after the density filter: nothing to mesh");

  if (keep_stages_)
  {
    CurvatureWeightEstimation<pcl::PointXYZ> weights;
    weights.setNumberOfThreads (p.threads);
    weights.setDensities (densities, report_.sigma);
    weights.setInputCloud (clean);
    weighted_ = std::make_shared<WeightedCloud> ();
    weights.compute (*weighted_);
  }

  // Paper 3-4 (the weights of 2.3 are recomputed inside, as the points move), then the final filter.
  const auto shrink_start = Clock::now ();
  BayesianShrink<pcl::PointXYZ> shrink;
  shrink.setEpsilon (p.epsilon);
  shrink.setNeighbours (p.shrink_neighbours);
  shrink.setMaxIterations (p.max_iterations);
  shrink.setFinalFilter (p.final_filter);
  shrink.setNumberOfThreads (p.threads);
  shrink.setDensities (densities, report_.sigma);
  shrink.setIterationCallback ([&] (int iteration, double move) {
    // The largest move falls towards the stopping rule (1e-2 sigma): the fraction is that fall, on a log scale.
    const double done = std::log (std::max (move, 1e-2)) / std::log (1e-2);
    report (Stage::Shrink, std::max (done, static_cast<double> (iteration) / p.max_iterations),
            "iteration " + std::to_string (iteration) + format (", largest move %.3g sigma", move));
  });
  shrink.setInputCloud (clean);
  report (Stage::Shrink, 0.0, std::to_string (clean->size ()) + " points");
  shrunk_ = std::make_shared<WeightedCloud> ();
  shrink.process (*shrunk_);
  report_.iterations = shrink.getIterations ();
  report_.shrink_neighbours = shrink.getNeighboursUsed ();
  report_.noise_deviation = shrink.getNoiseDeviation ();
  report_.converged = shrink.hasConverged ();
  report_.last_displacement = shrink.getLastDisplacement ();
  report_.shrunk_points = shrunk_->size ();
  report_.shrink_seconds = secondsSince (shrink_start);
  report (Stage::Shrink, 1.0,
          std::to_string (report_.iterations) + " iterations" + (report_.converged ? "" : " (NOT converged)") +
              ", k " + std::to_string (report_.shrink_neighbours) +
              ", final filter removed " + std::to_string (clean->size () - shrunk_->size ()));
  if (shrunk_->size () < 3)
    throw std::runtime_error ("fewer than 3 points left after the final filter: nothing to mesh");

  // Paper 5.
  const auto mesh_start = Clock::now ();
  report (Stage::Mesh, 0.0, std::to_string (shrunk_->size ()) + " points");
  SphereCoverMesher<PointWeighted> mesher;
  mesher.setErrorTolerance (p.tolerance);
  mesher.setMaxHoleEdges (p.max_hole_edges);
  mesher.setNumberOfThreads (p.threads);
  mesher.setNoiseDeviation (report_.noise_deviation);
  mesher.setInputCloud (shrunk_);
  pcl::PointCloud<PointWeighted> vertices;
  std::vector<pcl::Vertices> polygons;
  mesher.reconstruct (vertices, polygons);
  if (!keep_stages_)
    shrunk_.reset ();
  if (polygons.empty ())
    throw std::runtime_error ("no triangle could be made");

  TriangleMeshData mesh;
  for (const auto &v : vertices)
  {
    mesh.vertices.push_back (v.getVector3fMap ());
    mesh.normals.push_back (v.getNormalVector3fMap ());
  }
  for (const auto &poly : polygons)
    mesh.triangles.push_back ({static_cast<int> (poly.vertices[0]), static_cast<int> (poly.vertices[1]),
                               static_cast<int> (poly.vertices[2])});
  report_.spheres = mesher.getNumberOfSpheres ();
  report_.tolerance_used = mesher.getToleranceUsed ();
  report_.holes_filled = mesher.getHolesFilled ();
  report_.holes_left = mesher.getHolesLeft ();
  report_.holes_over_limit = mesher.getHolesOverLimit ();
  report_.open_borders = mesher.getOpenBorders ();
  report_.holes_unfilled = mesher.getHolesUnfilled ();
  report_.mesh = checkMesh (mesh.vertices, mesh.triangles);
  report_.mesh_seconds = secondsSince (mesh_start);
  report_.total_seconds = secondsSince (start);
  report (Stage::Mesh, 1.0,
          std::to_string (report_.spheres) + " spheres, " + std::to_string (report_.mesh.triangles) +
              " triangles, " + std::to_string (report_.holes_filled) + " holes filled, " +
              std::to_string (report_.holes_left) + " left open (" + std::to_string (report_.holes_over_limit) +
              " over the size limit, " + std::to_string (report_.open_borders) + " open borders, " +
              std::to_string (report_.holes_unfilled) + " not fillable)");
  return mesh;
}

}  // namespace bayesmesh
