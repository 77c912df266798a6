#include "render_image.h"

#include <bayesmesh/point_io.h>

#include <pcl/io/pcd_io.h>

#include <vtkErrorCode.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace bayesmesh::render {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity ();

// Orthographic camera: screen x along right, screen y against up, depth along dir (larger is farther).
struct Camera
{
  Eigen::Vector3f right, up, dir;
  float scale = 1.0f, centre_x = 0.0f, centre_y = 0.0f, half_w = 0.0f, half_h = 0.0f;
  float depth_min = 0.0f, depth_max = 0.0f, extent_x = 0.0f, extent_y = 0.0f;

  Eigen::Vector3f project (const Eigen::Vector3f &p) const
  {
    return {half_w + (p.dot (right) - centre_x) * scale, half_h - (p.dot (up) - centre_y) * scale, p.dot (dir)};
  }
};

Camera fitCamera (View view, const Scene &scene, int width, int height)
{
  Camera c;
  Eigen::Vector3f up (0, 1, 0);
  switch (view)
  {
    case View::Iso: c.dir = -Eigen::Vector3f (1, 1, 1).normalized (); break;
    case View::Front: c.dir = {0, 0, -1}; break;
    case View::Back: c.dir = {0, 0, 1}; break;
    case View::Left: c.dir = {1, 0, 0}; break;
    case View::Right: c.dir = {-1, 0, 0}; break;
    case View::Top: c.dir = {0, -1, 0}; up = {0, 0, -1}; break;
    case View::Bottom: c.dir = {0, 1, 0}; up = {0, 0, 1}; break;
  }
  c.right = c.dir.cross (up).normalized ();
  c.up = c.right.cross (c.dir);

  Eigen::Vector3f lo = Eigen::Vector3f::Constant (kInf), hi = Eigen::Vector3f::Constant (-kInf);
  for (const auto *set : {&scene.points, &scene.vertices})
    for (const auto &p : *set)
      if (p.allFinite ())
      {
        lo = lo.cwiseMin (p);
        hi = hi.cwiseMax (p);
      }
  if (!(lo.array () <= hi.array ()).all ())
    throw std::runtime_error ("nothing to render (no finite point)");
  Eigen::Vector3f min_s = Eigen::Vector3f::Constant (kInf), max_s = Eigen::Vector3f::Constant (-kInf);
  for (int corner = 0; corner < 8; ++corner)
  {
    const Eigen::Vector3f p ((corner & 1) ? hi.x () : lo.x (), (corner & 2) ? hi.y () : lo.y (),
                             (corner & 4) ? hi.z () : lo.z ());
    const Eigen::Vector3f s (p.dot (c.right), p.dot (c.up), p.dot (c.dir));
    min_s = min_s.cwiseMin (s);
    max_s = max_s.cwiseMax (s);
  }
  c.extent_x = max_s.x () - min_s.x ();
  c.extent_y = max_s.y () - min_s.y ();
  const float sx = c.extent_x > 0 ? 0.9f * width / c.extent_x : kInf;
  const float sy = c.extent_y > 0 ? 0.9f * height / c.extent_y : kInf;
  c.scale = std::min (sx, sy);
  if (!std::isfinite (c.scale))
    c.scale = 1.0f;  // a single position: drawn in the middle
  c.centre_x = 0.5f * (min_s.x () + max_s.x ());
  c.centre_y = 0.5f * (min_s.y () + max_s.y ());
  c.half_w = 0.5f * width;
  c.half_h = 0.5f * height;
  c.depth_min = min_s.z ();
  c.depth_max = max_s.z ();
  return c;
}

struct Frame
{
  int w, h;
  std::vector<float> depth;
  std::vector<Eigen::Vector3f> colour;  // 0..255

  Frame (int width, int height)
    : w (width), h (height), depth (std::size_t (width) * height, kInf),
      colour (std::size_t (width) * height, Eigen::Vector3f (kBackground[0], kBackground[1], kBackground[2]))
  {
  }
  void put (int x, int y, float z, const Eigen::Vector3f &rgb, float bias = 0.0f)
  {
    if (x < 0 || y < 0 || x >= w || y >= h)
      return;
    const std::size_t i = std::size_t (y) * w + x;
    if (z < depth[i] + bias)
    {
      if (bias == 0.0f)
        depth[i] = z;
      colour[i] = rgb;
    }
  }
};

Eigen::Vector3f toVector (const Rgb &c) { return {float (c[0]), float (c[1]), float (c[2])}; }

float edgeFunction (const Eigen::Vector3f &a, const Eigen::Vector3f &b, float x, float y)
{
  return (b.x () - a.x ()) * (y - a.y ()) - (b.y () - a.y ()) * (x - a.x ());
}

void drawTriangles (const Scene &scene, const Camera &cam, int supersampling, Frame &frame)
{
  const Eigen::Vector3f light = (-cam.dir + 0.35f * cam.up - 0.25f * cam.right).normalized ();
  const Eigen::Vector3f base (205, 208, 218);
  std::vector<Eigen::Vector3f> screen (scene.vertices.size ());
  for (std::size_t v = 0; v < screen.size (); ++v)
    screen[v] = cam.project (scene.vertices[v]);
  for (const auto &t : scene.triangles)
  {
    const Eigen::Vector3f n = (scene.vertices[t[1]] - scene.vertices[t[0]]).cross (scene.vertices[t[2]] - scene.vertices[t[0]]);
    const Eigen::Vector3f &a = screen[t[0]], &b = screen[t[1]], &c = screen[t[2]];
    const float area = edgeFunction (a, b, c.x (), c.y ());
    if (!(n.norm () > 0) || !(std::abs (area) > 0) || !std::isfinite (area))
      continue;
    const Eigen::Vector3f rgb = base * (0.18f + 0.82f * std::abs (n.normalized ().dot (light)));  // two-sided
    const float sign = area > 0 ? 1.0f : -1.0f;
    // Clamped as floats first: rounding in the projection of far-off coordinates must not overflow an int.
    const auto clampTo = [] (float v, int hi) { return int (std::clamp (v, -1.0f, float (hi))); };
    const int x0 = std::max (0, clampTo (std::floor (std::min ({a.x (), b.x (), c.x ()})), frame.w));
    const int x1 = std::min (frame.w - 1, clampTo (std::ceil (std::max ({a.x (), b.x (), c.x ()})), frame.w));
    const int y0 = std::max (0, clampTo (std::floor (std::min ({a.y (), b.y (), c.y ()})), frame.h));
    const int y1 = std::min (frame.h - 1, clampTo (std::ceil (std::max ({a.y (), b.y (), c.y ()})), frame.h));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
      {
        const float px = x + 0.5f, py = y + 0.5f;
        const float w0 = sign * edgeFunction (b, c, px, py), w1 = sign * edgeFunction (c, a, px, py),
                    w2 = sign * edgeFunction (a, b, px, py);
        if (w0 >= 0 && w1 >= 0 && w2 >= 0)
          frame.put (x, y, (w0 * a.z () + w1 * b.z () + w2 * c.z ()) / (sign * area), rgb);
      }
  }
  if (!scene.edges)
    return;
  // Edges after all triangles, drawn where they are not behind the surface by more than a small bias.
  const float bias = 0.004f * std::max (cam.depth_max - cam.depth_min, 1e-20f);
  const int thickness = supersampling;  // one pixel of the picture
  const Eigen::Vector3f dark (40, 42, 52);
  for (const auto &t : scene.triangles)
    for (int e = 0; e < 3; ++e)
    {
      const Eigen::Vector3f &p = screen[t[e]], &q = screen[t[(e + 1) % 3]];
      const float steps = std::ceil (std::max (std::abs (q.x () - p.x ()), std::abs (q.y () - p.y ())));
      if (!std::isfinite (steps) || steps > 4.0f * (frame.w + frame.h))
        continue;
      for (int i = 0; i <= int (steps); ++i)
      {
        const Eigen::Vector3f s = steps > 0 ? Eigen::Vector3f (p + (q - p) * (i / steps)) : p;
        for (int oy = 0; oy < thickness; ++oy)
          for (int ox = 0; ox < thickness; ++ox)
            frame.put (int (std::floor (s.x ())) + ox - thickness / 2, int (std::floor (s.y ())) + oy - thickness / 2,
                       s.z (), dark, bias);
      }
    }
}

void drawPoints (const Scene &scene, const Camera &cam, float supersampling, Frame &frame)
{
  float diameter = scene.point_size;
  if (!(diameter > 0))
  {
    const float area = cam.extent_x * cam.extent_y * (cam.scale / supersampling) * (cam.scale / supersampling);
    const float covered = area > 0 ? area : 0.05f * frame.w * frame.h / (supersampling * supersampling);
    diameter = std::clamp (1.6f * std::sqrt (covered / std::max<std::size_t> (scene.points.size (), 1)), 1.5f, 8.0f);
  }
  const float depth_range = std::max (cam.depth_max - cam.depth_min, 1e-20f);
  for (std::size_t i = 0; i < scene.points.size (); ++i)
  {
    const Eigen::Vector3f s = cam.project (scene.points[i]);
    const bool outlier = scene.point_colours[i] == kOutlierColour;
    const float r = 0.5f * diameter * supersampling * (outlier ? 1.5f : 1.0f);
    if (!s.allFinite () || s.x () < -r - 1 || s.y () < -r - 1 || s.x () > frame.w + r + 1 || s.y () > frame.h + r + 1)
      continue;
    const float cue = outlier ? 1.0f : 1.0f - 0.3f * std::clamp ((s.z () - cam.depth_min) / depth_range, 0.0f, 1.0f);
    const Eigen::Vector3f rgb = toVector (scene.point_colours[i]) * cue;
    for (int y = int (std::floor (s.y () - r)); y <= int (std::ceil (s.y () + r)); ++y)
      for (int x = int (std::floor (s.x () - r)); x <= int (std::ceil (s.x () + r)); ++x)
      {
        const float dx = x + 0.5f - s.x (), dy = y + 0.5f - s.y ();
        if (dx * dx + dy * dy <= r * r)
          frame.put (x, y, s.z (), rgb);
      }
  }
}

bool isPcd (const std::string &path)
{
  std::string ext = std::filesystem::path (path).extension ().string ();
  for (char &c : ext)
    c = char (std::tolower (static_cast<unsigned char> (c)));
  return ext == ".pcd";
}

double fieldValue (const pcl::PCLPointCloud2 &blob, const pcl::PCLPointField &f, std::size_t row)
{
  const std::uint8_t *p = blob.data.data () + row * blob.point_step + f.offset;
  const auto get = [p] (auto v) {
    std::memcpy (&v, p, sizeof v);
    return double (v);
  };
  switch (f.datatype)
  {
    case pcl::PCLPointField::INT8: return get (std::int8_t ());
    case pcl::PCLPointField::UINT8: return get (std::uint8_t ());
    case pcl::PCLPointField::INT16: return get (std::int16_t ());
    case pcl::PCLPointField::UINT16: return get (std::uint16_t ());
    case pcl::PCLPointField::INT32: return get (std::int32_t ());
    case pcl::PCLPointField::UINT32: return get (std::uint32_t ());
    case pcl::PCLPointField::FLOAT32: return get (float ());
    case pcl::PCLPointField::FLOAT64: return get (double ());
    default: return std::numeric_limits<double>::quiet_NaN ();
  }
}

// The value of a named scalar field per point.
std::vector<float> scalarField (const FieldCloud &c, const std::string &name)
{
  std::vector<float> values;
  if (name == "z")
  {
    for (const auto &p : *c.xyz)
      values.push_back (p.z);
    return values;
  }
  const pcl::PCLPointField *f = c.field (name);
  if (!f)
    throw std::runtime_error ("'" + c.path + "' has no field '" + name + "' (it has: " + c.field_names + ")");
  if (f->count != 1)
    throw std::runtime_error ("field '" + name + "' has " + std::to_string (f->count) + " values per point, not one");
  for (const std::size_t row : c.rows)
    values.push_back (float (fieldValue (c.blob, *f, row)));
  return values;
}

// Colours by value: the 1st to the 99th percentile of the reference points span the colour map.
std::vector<Rgb> mapColours (const std::vector<float> &values, const std::vector<bool> &reference, const std::string &name)
{
  std::vector<float> sorted;
  for (std::size_t i = 0; i < values.size (); ++i)
    if (reference[i] && std::isfinite (values[i]))
      sorted.push_back (values[i]);
  std::sort (sorted.begin (), sorted.end ());
  const float lo = sorted.empty () ? 0.0f : sorted[sorted.size () / 100];
  const float hi = sorted.empty () ? 0.0f : sorted[sorted.size () - 1 - sorted.size () / 100];
  std::vector<Rgb> colours;
  for (const float v : values)
    colours.push_back (!std::isfinite (v) ? Rgb{150, 150, 150} : hi > lo ? colourMap ((v - lo) / (hi - lo)) : colourMap (0.5f));
  std::printf ("colour: %s from %g to %g (1st to 99th percentile)\n", name.c_str (), lo, hi);
  return colours;
}

}  // namespace

const pcl::PCLPointField *FieldCloud::field (const std::string &name) const
{
  for (const auto &f : blob.fields)
    if (f.name == name)
      return &f;
  return nullptr;
}

FieldCloud loadFieldCloud (const std::string &path)
{
  FieldCloud c;
  c.path = path;
  // Validates the file (PCL's own reader crashes on some garbage); in the unit frame, so that a cloud far from
  // the origin is drawn with its detail.
  c.xyz = loadPoints ({path}, c.frame);
  if (!isPcd (path) || pcl::io::loadPCDFile (path, c.blob) != 0)
    return c;
  const pcl::PCLPointField *axes[3] = {c.field ("x"), c.field ("y"), c.field ("z")};
  const std::size_t n = std::size_t (c.blob.width) * c.blob.height;
  if (!axes[0] || !axes[1] || !axes[2] || c.blob.data.size () < n * c.blob.point_step)
    throw std::runtime_error ("PCL's reader cannot read '" + path + "'");
  for (std::size_t row = 0; row < n; ++row)
  {
    bool finite = true;
    for (const auto *a : axes)
    {
      const double v = fieldValue (c.blob, *a, row);
      finite = finite && std::isfinite (v);
    }
    if (finite)
      c.rows.push_back (row);
  }
  if (c.rows.size () != c.xyz->size ())
    throw std::runtime_error ("PCL's reader and loadPoints disagree on the points of '" + path + "'");
  c.field_names.clear ();
  for (const auto &f : c.blob.fields)
    c.field_names += (c.field_names.empty () ? "" : " ") + f.name;
  return c;
}

std::vector<Rgb> colourPoints (const FieldCloud &cloud, const std::string &name, const std::vector<float> *values,
                               const std::vector<bool> &reference)
{
  if (values)
    return mapColours (*values, reference, name);
  if (name == "none")
    return std::vector<Rgb> (cloud.xyz->size (), kPlainColour);
  const pcl::PCLPointField *packed = cloud.field (name);
  if ((name == "rgb" || name == "rgba") && packed && packed->count == 1 &&
      (packed->datatype == pcl::PCLPointField::FLOAT32 || packed->datatype == pcl::PCLPointField::UINT32))
  {
    std::vector<Rgb> colours;
    for (const std::size_t row : cloud.rows)
    {
      std::uint32_t bits;
      std::memcpy (&bits, cloud.blob.data.data () + row * cloud.blob.point_step + packed->offset, 4);
      colours.push_back ({std::uint8_t (bits >> 16), std::uint8_t (bits >> 8), std::uint8_t (bits)});
    }
    return colours;
  }
  return mapColours (scalarField (cloud, name), reference, name);
}

View parseView (const std::string &name)
{
  const std::pair<const char *, View> views[] = {{"iso", View::Iso},     {"front", View::Front}, {"back", View::Back},
                                                 {"left", View::Left},   {"right", View::Right}, {"top", View::Top},
                                                 {"bottom", View::Bottom}};
  for (const auto &[n, v] : views)
    if (name == n)
      return v;
  throw std::runtime_error ("unknown view '" + name + "' (expected iso, front, back, left, right, top or bottom)");
}

Rgb colourMap (float t)
{
  static const float stops[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},  {44, 113, 142}, {33, 144, 141},
                                    {39, 173, 129}, {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  t = std::isfinite (t) ? std::clamp (t, 0.0f, 1.0f) * 8.0f : 0.0f;
  const int i = std::min (int (t), 7);
  const float f = t - i;
  Rgb c;
  for (int k = 0; k < 3; ++k)
    c[k] = std::uint8_t (std::lround (stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  return c;
}

Image renderScene (const Scene &scene, View view, int width, int height)
{
  if (scene.point_colours.size () != scene.points.size ())
    throw std::runtime_error ("one colour per point expected");
  for (const auto &t : scene.triangles)
    for (const int v : t)
      if (v < 0 || std::size_t (v) >= scene.vertices.size ())
        throw std::runtime_error ("a triangle names a vertex that is not there");
  // Twice the resolution, averaged down, unless the picture is very large.
  const int ss = std::int64_t (width) * height <= 2048 * 2048 ? 2 : 1;
  const Camera cam = fitCamera (view, scene, width * ss, height * ss);
  Frame frame (width * ss, height * ss);
  drawTriangles (scene, cam, ss, frame);
  drawPoints (scene, cam, float (ss), frame);

  Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize (std::size_t (width) * height * 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
    {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero ();
      for (int oy = 0; oy < ss; ++oy)
        for (int ox = 0; ox < ss; ++ox)
          sum += frame.colour[std::size_t (y * ss + oy) * frame.w + x * ss + ox];
      sum /= float (ss * ss);
      for (int k = 0; k < 3; ++k)
        image.rgb[(std::size_t (y) * width + x) * 3 + k] = std::uint8_t (std::lround (std::clamp (sum[k], 0.0f, 255.0f)));
    }
  return image;
}

void savePng (const std::string &path, const Image &image)
{
  if (image.width <= 0 || image.height <= 0 || image.rgb.size () != std::size_t (image.width) * image.height * 3)
    throw std::runtime_error ("inconsistent image");
  writeThroughTempFile (path, {"png"}, [&] (const std::string &file) {
    vtkNew<vtkImageData> data;
    data->SetDimensions (image.width, image.height, 1);
    data->AllocateScalars (VTK_UNSIGNED_CHAR, 3);
    auto *pixels = static_cast<unsigned char *> (data->GetScalarPointer ());
    const std::size_t row = std::size_t (image.width) * 3;
    for (int y = 0; y < image.height; ++y)  // VTK's rows go bottom-up
      std::memcpy (pixels + std::size_t (image.height - 1 - y) * row, image.rgb.data () + std::size_t (y) * row, row);
    vtkNew<vtkPNGWriter> writer;
    writer->SetFileName (file.c_str ());
    writer->SetInputData (data);
    const int warnings = vtkObject::GetGlobalWarningDisplay ();
    vtkObject::GlobalWarningDisplayOff ();  // our one-line error instead of VTK's report
    writer->Write ();
    vtkObject::SetGlobalWarningDisplay (warnings);
    if (writer->GetErrorCode () != vtkErrorCode::NoError)
      throw std::runtime_error (std::string ("PNG write failed (") +
                                vtkErrorCode::GetStringFromErrorCode (writer->GetErrorCode ()) + ")");
    // A complete PNG ends with the IEND chunk; a short file (disk full) does not.
    std::ifstream in (file, std::ios::binary | std::ios::ate);
    char tail[8] = {};
    const bool long_enough = in && in.tellg () >= 8;
    if (long_enough)
    {
      in.seekg (-8, std::ios::end);
      in.read (tail, 8);
    }
    if (!long_enough || !in || std::memcmp (tail, "IEND\xAE\x42\x60\x82", 8) != 0)
      throw std::runtime_error ("PNG write failed: the written file is incomplete (disk full?)");
  });
}

}  // namespace bayesmesh::render
