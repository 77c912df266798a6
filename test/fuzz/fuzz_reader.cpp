// libFuzzer target of one reader format (kFuzzFormat, the file extension, from the target's own one-line source
// format_FORMAT.cpp, so that this file compiles once for all of them). The readers take paths, so
// each input is written to a file of that extension, then read as a cloud (loadPoints, also into the unit frame)
// and, for the mesh formats, as a mesh (loadMesh). Besides the sanitizers' reports, a broken promise of
// point_io.h is a crash: an error that is not one line, a cloud with a non-finite point, a mesh index out of
// range, or the two readers disagreeing about a PLY or OFF file.
#include <bayesmesh/point_io.h>

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

extern const char *const kFuzzFormat;

namespace {

namespace fs = std::filesystem;
using bayesmesh::IoError;

const std::string kFormat = kFuzzFormat;

[[noreturn]] void broken (const char *what)
{
  std::fprintf (stderr, "broken promise: %s\n", what);
  __builtin_trap ();
}

void require (bool ok, const char *what)
{
  if (!ok)
    broken (what);
}

void requireOneLine (const IoError &e)
{
  const std::string m = e.what ();
  require (!m.empty () && m.find ('\n') == std::string::npos, "an error message of one line");
}

// A scratch directory per process: the input file and, for .conf inputs, files it may list (a scan, and a .conf
// that lists the input back: a cycle through two files).
struct Scratch
{
  fs::path dir, input;
  Scratch ()
  {
    dir = fs::temp_directory_path () / ("bayesmesh_fuzz_" + kFormat + "_" + std::to_string (::getpid ()));
    fs::create_directories (dir);
    input = dir / ("in." + kFormat);
    std::ofstream (dir / "scan.xyz") << "0 0 0\n1 0 0\n0 1 0\n";
    std::ofstream (dir / "loop.conf") << "bmesh in.conf 0 0 0 0 0 0 1\n";
  }
  ~Scratch ()
  {
    std::error_code ec;
    fs::remove_all (dir, ec);
  }
};

bool hasMeshes () { return kFormat == "ply" || kFormat == "off" || kFormat == "obj" || kFormat == "stl" || kFormat == "vtk"; }
bool hasClouds () { return kFormat != "obj" && kFormat != "stl" && kFormat != "vtk"; }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput (const std::uint8_t *data, std::size_t size)
{
  static Scratch scratch;
  {
    std::ofstream out (scratch.input, std::ios::binary | std::ios::trunc);
    out.write (reinterpret_cast<const char *> (data), static_cast<std::streamsize> (size));
  }
  const std::string path = scratch.input.string ();

  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  if (hasClouds ())
  {
    try
    {
      cloud = bayesmesh::loadPoints (path);
      require (!cloud->empty () && cloud->is_dense && cloud->height == 1 && cloud->width == cloud->size (),
               "a dense, unorganized, non-empty cloud");
      for (const auto &p : *cloud)
        require (std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z), "finite points");
    }
    catch (const IoError &e)
    {
      requireOneLine (e);
    }
    try
    {
      bayesmesh::UnitFrame frame;
      const auto unit = bayesmesh::loadPoints ({path}, frame);
      require (std::isfinite (frame.scale) && frame.scale > 0.0 && frame.centre.allFinite (), "a finite frame");
      require (!cloud || unit->size () >= cloud->size (), "the unit frame keeps every point float keeps");
      for (const auto &p : *unit)
        require (p.getVector3fMap ().allFinite () && p.getVector3fMap ().cwiseAbs ().maxCoeff () <= 2.0f,
                 "unit-frame points within the unit box");
    }
    catch (const IoError &e)
    {
      requireOneLine (e);
    }
  }

  if (hasMeshes ())
  {
    try
    {
      (void) bayesmesh::hasFaces (path);
    }
    catch (const IoError &e)
    {
      requireOneLine (e);
    }
    try
    {
      const bayesmesh::TriangleMesh mesh = bayesmesh::loadMesh (path);
      require (!mesh.triangles.empty (), "a mesh has a triangle");
      for (const auto &t : mesh.triangles)
        for (const int v : t)
          require (v >= 0 && static_cast<std::size_t> (v) < mesh.vertices.size (), "indices in range");
      for (const auto &v : mesh.vertices)
        require (v.allFinite (), "finite vertices");
      // One rule for both readers: a file that is a mesh is a cloud of its vertices.
      if (hasClouds ())
      {
        require (cloud != nullptr, "loadPoints takes what loadMesh takes");
        require (cloud->size () == mesh.vertices.size (), "the same vertices");
        for (std::size_t i = 0; i < mesh.vertices.size (); ++i)
          require ((*cloud)[i].getVector3fMap () == mesh.vertices[i], "the same vertices");
      }
    }
    catch (const IoError &e)
    {
      requireOneLine (e);
    }
  }
  return 0;
}
