#pragma once

#include <array>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <bayesmesh/unit_frame.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace bayesmesh {

// One-line, user-facing error, e.g. "cannot read 'x.ply': not a PLY file"
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads points from .pcd (ascii, binary, binary_compressed), .ply (ascii and binary, any vertex element
// incl. meshes and Stanford range scans with `element range_grid`), .xyz / .txt (ASCII lines "x y z ...",
// extra columns ignored, blank lines and '#' lines skipped), .off (ASCII OFF/COFF/NOFF..., vertices only) and
// .conf (Stanford range-scan alignment: the listed scans, each moved into the common frame in double, merged;
// .conf files may list .conf files, up to 8 deep, but not in a cycle).
// The extension decides the format, case-insensitive. Coordinates are read in double (where the format has
// them) and rounded to float last; points that are not finite, or beyond float's range, are dropped; the result
// is unorganized (height 1) and dense. Throws IoError when the file is missing, is a directory, is empty, is
// not a well-formed file of that format (malformed lines are errors naming the line; a file that ends before
// the elements its header declares is truncated, for loadPoints as for loadMesh), has an unknown extension, or
// has no finite point.
pcl::PointCloud<pcl::PointXYZ>::Ptr loadPoints(const std::string& path);

// The files merged, in the unit frame of all their points (unit_frame.h): the cloud is centred and scaled to
// unit size in double before the cast to float, so that clouds far from the origin (georeferenced scans) or at
// extreme scales keep their detail; `frame` maps it back (frame.fromUnit). What the apps read. Throws IoError as
// loadPoints, and when the points span more than double's range.
pcl::PointCloud<pcl::PointXYZ>::Ptr loadPoints(const std::vector<std::string>& paths, UnitFrame& frame);

// Writes .pcd (binary) or .ply (binary) by extension, with all fields and all points (NaN ones too) of the
// blob. Writes a temporary file in the same directory and renames it over `path`, so a failure never leaves
// a partial or clobbered file. Throws IoError (unknown extension, directory missing or not writable, path is
// a directory or not a regular file, empty or inconsistent cloud, write failed).
void savePoints(const std::string& path, const pcl::PCLPointCloud2& cloud);

// The same for a cloud in `frame` (from loadPoints (paths, frame)): x, y, z are written out of the frame, as
// double where float would lose detail (far from the origin, see UnitFrame::floatKeepsDetail), the other fields
// as they are.
void savePoints(const std::string& path, const pcl::PCLPointCloud2& cloud, const UnitFrame& frame);

template <typename PointT>
void savePoints(const std::string& path, const pcl::PointCloud<PointT>& cloud, const UnitFrame& frame = UnitFrame())
{
  pcl::PCLPointCloud2 blob;
  pcl::toPCLPointCloud2(cloud, blob);
  savePoints(path, blob, frame);
}

// Throws IoError if `path` cannot be written (directory missing or not writable, path is a directory or not
// a regular file, the name too long, extension not among `allowed_extensions`, compared case-insensitively,
// with or without the leading dot). Proves it by creating and removing the temporary file the write will use;
// `path` itself is not created. Apps call it before doing any work.
void checkWritable(const std::string& path, const std::vector<std::string>& allowed_extensions);

// Throws IoError if `output` is one of `inputs` (the same file, also through symbolic or hard links), or a file
// a .conf among them lists: writing it would replace an input. Apps call it before doing any work.
void checkNotAnInput(const std::string& output, const std::vector<std::string>& inputs);

// Throws IoError if the format of `path` cannot hold coordinates in `frame` to float's detail: .stl (float only)
// for a frame far from the origin. Apps call it once the input is read, before the work.
void checkCoordinates(const std::string& path, const UnitFrame& frame);

// Writes a triangle mesh with per-vertex normals as .ply (binary), .obj, .stl (binary) or .vtk (legacy ASCII),
// by extension, through a temporary file renamed over `path`. Throws IoError.
void saveMesh(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals, const std::vector<std::array<int, 3>>& triangles);

// The same for vertices in `frame`: written out of it, as double where float would lose detail (.ply double
// properties, 17 digits in .obj and .vtk); .stl then throws (checkCoordinates).
void saveMesh(const std::string& path, const std::vector<Eigen::Vector3f>& vertices,
              const std::vector<Eigen::Vector3f>& normals, const std::vector<std::array<int, 3>>& triangles,
              const UnitFrame& frame);

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> triangles;  // 0-based vertex indices
};

// Reads a triangle mesh, by extension (case-insensitive): .ply (ascii, binary little and big endian; the `face`
// element's `vertex_indices` or `vertex_index` list, other properties and elements skipped), .obj (v and f lines,
// f a, a/t, a//n, a/t/n, negative indices), .off (ASCII), .stl (binary and ASCII; corners at exactly the same
// position merged into one vertex) and legacy ASCII .vtk POLYDATA (POINTS and POLYGONS or TRIANGLE_STRIPS, classic
// or 5.x OFFSETS/CONNECTIVITY layout): everything saveMesh writes. Polygons are fan-triangulated; faces of fewer
// than 3 vertices are skipped. All vertices are kept, in file order. Throws IoError with a one-line message when
// the file is missing, a directory, empty, malformed or truncated, has an unknown extension, a non-finite vertex,
// an index out of range, or no triangle.
TriangleMesh loadMesh(const std::string& path);

// The same with the vertices in their unit frame (read in double, centred and scaled before the cast to float);
// `frame` maps them back.
TriangleMesh loadMesh(const std::string& path, UnitFrame& frame);

// Whether `path` is a mesh for loadMesh rather than a cloud for loadPoints: always for .obj, .stl and .vtk (the
// file is not read), for .ply when it declares a non-empty `face` element, for .off when its face count is not 0;
// false for other extensions. Throws IoError when a .ply or .off cannot be read or its header is malformed.
bool hasFaces(const std::string& path);

// The temporary-file pattern of savePoints and saveMesh for other writers: checks `path` as checkWritable does,
// calls `write` with the name of a new empty file in the same directory, and renames that file over `path` once
// `write` returns. If `write` throws, the temporary file is removed and IoError "cannot write '<path>': <what>"
// is thrown; an existing `path` is left untouched.
void writeThroughTempFile(const std::string& path, const std::vector<std::string>& allowed_extensions,
                          const std::function<void(const std::string& temporary_path)>& write);

}  // namespace bayesmesh
