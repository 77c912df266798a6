// bayesmesh_weights: density filter, then PCA normals, curvature penalty and weights (paper 2.3).
#include "app_common.h"

#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>

#include <cstdio>

using namespace bayesmesh;

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-filter", "0|1", "remove low-density outliers first", "1"},
      {"-k", "K", "PCA neighbourhood: K nearest neighbours instead of a radius", "0 (radius)"},
      {"-radius", "R", "PCA neighbourhood radius; 0 = 6 x the density window width", "0"},
      {"-threads", "N", "OpenMP threads, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () != 2)
    {
      app::printUsage ("bayesmesh_weights", "IN.{pcd,ply,xyz,txt,off} OUT.{pcd,ply} [options]",
                       "Writes every point with its PCA normal, curvature penalty (l2-l1)/l3, kernel density "
                       "and weight w = Ds x Cur (paper section 2.3). Open OUT.pcd in pcl_viewer and colour "
                       "it by 'weight', 'penalty' or 'density'.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string in = args.positional ()[0], out = args.positional ()[1];
    app::checkOutput (out, {"pcd", "ply"}, {in});
    const int threads = args.integer ("-threads", 0);

    app::Stopwatch load_time;
    UnitFrame frame;  // the cloud is read into its unit frame; -radius and sigma are in the file's units
    auto cloud = loadPoints ({in}, frame);
    std::printf ("loaded %zu points from %s in %.3f s\n", cloud->size (), in.c_str (), load_time.seconds ());

    std::vector<float> densities;
    double sigma = 0.0;
    if (args.integer ("-filter", 1) != 0)
    {
      app::FilteredCloud filtered = app::filterOutliers (cloud, threads);
      std::printf ("density filter: sigma %.6g, kept %zu of %zu points in %.3f s\n", filtered.sigma * frame.scale,
                   filtered.cloud->size (), cloud->size (), filtered.seconds);
      cloud = filtered.cloud;
      densities = std::move (filtered.densities);
      sigma = filtered.sigma;
    }
    else
    {
      app::Stopwatch watch;
      DensityOutlierFilter<pcl::PointXYZ> filter;
      filter.setNumberOfThreads (threads);
      filter.setInputCloud (cloud);
      pcl::Indices kept;
      filter.filter (kept);
      densities = filter.getDensities ();
      sigma = filter.getSigma ();
      std::printf ("densities: sigma %.6g in %.3f s\n", sigma * frame.scale, watch.seconds ());
    }
    if (!(sigma > 0.0) && !args.has ("-k") && !args.has ("-radius"))
      throw std::runtime_error ("all points coincide: there is no neighbourhood to fit a plane to");

    app::Stopwatch weight_time;
    CurvatureWeightEstimation<pcl::PointXYZ> weights;
    weights.setInputCloud (cloud);
    weights.setDensities (densities, sigma);
    weights.setNumberOfThreads (threads);
    weights.setKSearch (args.integer ("-k", 0));
    weights.setRadiusSearch (args.number ("-radius", 0.0) / frame.scale);
    pcl::PointCloud<PointWeighted> result;
    weights.compute (result);
    if (result.empty ())
      throw std::runtime_error ("weight estimation failed: check -k / -radius");
    std::printf ("weights: %zu points in %.3f s\n", result.size (), weight_time.seconds ());
    savePoints (out, result, frame);
    std::printf ("wrote %s\n", out.c_str ());
    return 0;
  });
}
