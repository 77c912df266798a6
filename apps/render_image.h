#pragma once
// Pictures for bayesmesh_render: a small deterministic software renderer and a PNG writer.
//
// Why not VTK's renderer: Debian 12's VTK 9.1 is built for X/GLX only (vtkRenderingOpenGLConfigure.h has VTK_USE_X
// and neither VTK_OPENGL_HAS_EGL nor VTK_OPENGL_HAS_OSMESA; libvtkRenderingOpenGL2 has no vtkEGLRenderWindow or
// vtkOSOpenGLRenderWindow). A vtkRenderWindow with SetOffScreenRendering(1) is still a vtkXOpenGLRenderWindow:
// with DISPLAY unset it logs "bad X server connection" and aborts. CI runs headless, as root, with no X server,
// and depending on xvfb would only move the problem. So the picture is rasterised here, into a byte buffer:
// triangles through a z-buffer with two-sided Lambert shading from the triangle normal, points as discs with a
// depth test, edges as lines with a depth bias, all at twice the resolution and averaged down. Only the PNG file
// is written by VTK (vtkPNGWriter from VTK::IOImage, which needs no display), through point_io's temporary file.

#include <bayesmesh/unit_frame.h>

#include <Eigen/Core>

#include <pcl/PCLPointCloud2.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace bayesmesh::render {

using Rgb = std::array<std::uint8_t, 3>;

constexpr Rgb kBackground{255, 255, 255};
constexpr Rgb kOutlierColour{220, 20, 20};
constexpr Rgb kPlainColour{70, 110, 190};  // points with -color none

/** Where the camera looks from. Front looks along -z with y up (VTK's default camera); back along +z; left and
  * right from -x and +x; top from +y and bottom from -y, with x to the right; iso from (1, 1, 1), y up. */
enum class View { Iso, Front, Back, Left, Right, Top, Bottom };

/** "iso", "front", ...; throws std::runtime_error on any other name. */
View parseView (const std::string &name);

struct Scene
{
  /** A cloud: one colour per point, drawn as discs (depth-cued: farther points a little darker). Points whose
    * colour is kOutlierColour are drawn 1.5 times larger and not darkened. */
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb> point_colours;
  /** Disc diameter in pixels; 0 chooses one from the number of points and the size of the picture. */
  float point_size = 0.0f;

  /** A mesh, shaded and two-sided; edges optionally drawn over it. */
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> triangles;
  bool edges = false;
};

struct Image
{
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major, top row first
};

/** Renders \a scene orthographically; the camera fits the bounding box of the finite data with a margin. */
Image renderScene (const Scene &scene, View view, int width, int height);

/** Writes \a image as PNG through a temporary file renamed over \a path (bayesmesh::writeThroughTempFile), so
  * a failure leaves no file. Throws bayesmesh::IoError. */
void savePng (const std::string &path, const Image &image);

/** A cloud with, for a .pcd, all its fields: the points as loadPoints reads them (which validates the file: PCL's
  * own reader crashes on some garbage), then PCL's PCD reader for the fields, row by row alongside the points. */
struct FieldCloud
{
  std::string path;
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz;  // in its unit frame
  bayesmesh::UnitFrame frame;
  pcl::PCLPointCloud2 blob;       // empty unless a .pcd
  std::vector<std::size_t> rows;  // blob row of each point
  std::string field_names = "x y z";

  const pcl::PCLPointField *field (const std::string &name) const;
  bool has (const std::string &name) const { return field (name) != nullptr; }
};

/** Throws bayesmesh::IoError or std::runtime_error with a one-line message. */
FieldCloud loadFieldCloud (const std::string &path);

/** One colour per point by \a name: "none" (kPlainColour), "rgb"/"rgba" (a packed colour field), "z", or any
  * scalar field of the cloud, mapped through colourMap; \a values (one per point), when given, replace the field.
  * The 1st to 99th percentile of the points with \a reference set span the map (printed). Throws
  * std::runtime_error when the cloud has no such field. */
std::vector<Rgb> colourPoints (const FieldCloud &cloud, const std::string &name, const std::vector<float> *values,
                               const std::vector<bool> &reference);

/** A viridis-like map from t in [0, 1] (dark purple, blue, green, yellow; no red, so outliers stand out). */
Rgb colourMap (float t);

}  // namespace bayesmesh::render
