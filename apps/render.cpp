// bayesmesh_render: a PNG picture of a cloud (coloured by a field, optionally with its density outliers in red) or
// of a triangle mesh (shaded, edges optional), rendered without a display (see render_image.h for why).
#include "app_common.h"
#include "render_image.h"

#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/point_io.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

using namespace bayesmesh;

namespace {

int parseSide (const std::string &text, const std::string &what)
{
  const bool digits = !text.empty () && text.size () < 6 &&
                      std::all_of (text.begin (), text.end (), [] (char c) { return std::isdigit (static_cast<unsigned char> (c)); });
  const int v = digits ? std::stoi (text) : 0;
  if (v < 16 || v > 4096)
    throw std::runtime_error (what + " '" + text + "' must be a whole number of pixels from 16 to 4096");
  return v;
}

}  // namespace

int main (int argc, char **argv)
{
  const std::vector<app::Option> options = {
      {"-view", "V", "iso|front|back|left|right|top|bottom (front looks along -z, y up)", "iso"},
      {"-size", "WxH", "picture size in pixels", "800x600"},
      {"-width", "W", "picture width, overrides -size", "from -size"},
      {"-height", "H", "picture height, overrides -size", "from -size"},
      {"-color", "F", "clouds: z|density|weight|curvature|penalty|none|rgb|any scalar PCD field",
       "density with -outliers 1 or if the cloud has it, else z"},
      {"-outliers", "0|1", "clouds: run DensityOutlierFilter, colour the kept points by density, removed ones red", "0"},
      {"-edges", "0|1", "meshes: draw the triangle edges", "0"},
      {"-point_size", "P", "clouds: point diameter in pixels, 0 = from the number of points and the picture size", "0"},
      {"-threads", "N", "OpenMP threads for the density filter, 0 = all cores", "0"},
  };
  return app::run ([&] {
    const app::Arguments args (argc, argv, options);
    if (args.help () || args.positional ().size () != 2)
    {
      app::printUsage ("bayesmesh_render", "IN OUT.png [options]",
                       "Renders a triangle mesh (.obj, .stl, .vtk, or a .ply/.off with faces), shaded, or a cloud "
                       "(.pcd, .ply, .xyz, .txt, .off, .conf) coloured by a field, to a PNG picture, with no "
                       "display needed.",
                       options);
      return args.help () ? 0 : 1;
    }
    const std::string in = args.positional ()[0], out = args.positional ()[1];
    app::checkOutput (out, {"png"}, {in});
    const render::View view = render::parseView (args.text ("-view", "iso"));
    const std::string size = args.text ("-size", "800x600");
    const std::size_t x = size.find ('x');
    if (x == std::string::npos)
      throw std::runtime_error ("-size '" + size + "' is not WxH");
    const int width = args.has ("-width") ? parseSide (args.text ("-width", ""), "-width")
                                          : parseSide (size.substr (0, x), "-size width");
    const int height = args.has ("-height") ? parseSide (args.text ("-height", ""), "-height")
                                            : parseSide (size.substr (x + 1), "-size height");
    const bool outliers = args.integer ("-outliers", 0) != 0, edges = args.integer ("-edges", 0) != 0;
    const double point_size = args.number ("-point_size", 0.0);
    if (point_size < 0 || point_size > 64)
      throw std::runtime_error ("-point_size must be from 0 to 64");
    const int threads = args.integer ("-threads", 0);

    app::Stopwatch watch;
    render::Scene scene;
    scene.point_size = float (point_size);
    if (hasFaces (in))
    {
      UnitFrame frame;  // drawn in its unit frame: far from the origin float would lose the detail
      TriangleMesh mesh = loadMesh (in, frame);
      std::printf ("loaded a mesh of %zu vertices and %zu triangles from %s in %.3f s\n", mesh.vertices.size (),
                   mesh.triangles.size (), in.c_str (), watch.seconds ());
      if (args.has ("-color") || outliers)
        std::printf ("note: -color and -outliers apply to clouds only\n");
      scene.vertices = std::move (mesh.vertices);
      scene.triangles = std::move (mesh.triangles);
      scene.edges = edges;
    }
    else
    {
      const render::FieldCloud cloud = render::loadFieldCloud (in);
      const std::size_t n = cloud.xyz->size ();
      std::printf ("loaded %zu points from %s in %.3f s\n", n, in.c_str (), watch.seconds ());
      const std::string colour = args.text ("-color", outliers || cloud.has ("density") ? "density" : "z");

      // The density filter: for -outliers, or for density colours of a cloud without a density field.
      std::vector<bool> kept (n, true);
      std::vector<float> densities;
      if (outliers || (colour == "density" && !cloud.has ("density")))
      {
        app::Stopwatch filter_time;
        DensityOutlierFilter<pcl::PointXYZ> filter;
        filter.setNumberOfThreads (threads);
        filter.setInputCloud (cloud.xyz);
        pcl::Indices indices;
        filter.filter (indices);
        densities = filter.getDensities ();
        if (outliers)
        {
          kept.assign (n, false);
          for (const auto i : indices)
            kept[i] = true;
          std::printf ("outliers: %zu of %zu removed (red), sigma %g, %.3f s\n", n - indices.size (), n,
                       filter.getSigma (), filter_time.seconds ());
        }
        else
          std::printf ("densities: sigma %g, %.3f s\n", filter.getSigma (), filter_time.seconds ());
      }

      std::vector<render::Rgb> colours = render::colourPoints (
          cloud, colour, colour == "density" && !densities.empty () ? &densities : nullptr, kept);
      for (std::size_t i = 0; i < n; ++i)
        if (!kept[i])
          colours[i] = render::kOutlierColour;
        else if (colours[i] == render::kOutlierColour)
          colours[i][0] -= 1;  // the red stays the outliers' own
      if (edges)
        std::printf ("note: -edges applies to meshes only\n");
      scene.points.reserve (n);
      for (const auto &p : *cloud.xyz)
        scene.points.push_back (p.getVector3fMap ());
      scene.point_colours = std::move (colours);
    }

    app::Stopwatch render_time;
    const render::Image image = render::renderScene (scene, view, width, height);
    render::savePng (out, image);
    std::printf ("rendered %dx%d, view %s, in %.3f s\n", width, height, args.text ("-view", "iso").c_str (),
                 render_time.seconds ());
    std::printf ("wrote %s\n", out.c_str ());
    return 0;
  });
}
