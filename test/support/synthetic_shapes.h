#pragma once

// Synthetic shapes whose true surface is known exactly, for tests. All sampling is seeded and uses only
// std::mt19937_64 (fully specified by the standard) plus our own uniform/normal transforms, so a seed gives
// the same cloud with every standard library.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace bayesmesh::test {

// All centred at the origin, at scale 1:
//   Sphere   radius 1
//   Box      half-extents (0.5, 0.4, 0.3) (a non-cube, so axis mix-ups show)
//   Cylinder radius 0.4, z in [-0.5, 0.5], both caps
//   Torus    major radius 0.5, minor radius 0.2, axis z
//   Plane    the open square [-0.5, 0.5]^2 at z = 0
enum class Shape { Sphere, Box, Cylinder, Torus, Plane };

// "sphere", "box", "cylinder", "torus", "plane" (case-insensitive); throws std::invalid_argument otherwise.
Shape shapeFromName(const std::string& name);
const char* shapeName(Shape shape);  // the inverse, lower case

// How the surface samples are spread over the surface (noise and outliers come on top, unchanged).
//   Uniform  area-uniform.
//   Ramp     a linear ramp along sampling_axis: sampling_ratio times denser at the far end than at the near one.
//   Scan     as a range scanner looking along -sampling_axis sees it: the density follows the facing,
//            1/ratio + (1 - 1/ratio) max(0, n . axis), so faces turned to the scanner are sampling_ratio times
//            denser than grazing parts and the far side.
enum class Sampling { Uniform, Ramp, Scan };

struct SampleOptions {
  Shape shape = Shape::Box;
  std::size_t num_points = 100000;  // total, outliers included
  double noise = 0.0;               // Gaussian noise std per axis (isotropic in 3D), fraction of the bbox diagonal
  double outlier_fraction = 0.0;    // fraction of num_points that are uniform outliers in the grown bbox
  double outlier_margin = 0.1;      // growth of the bbox on each side, fraction of the diagonal
  double scale = 1.0;               // multiplies all coordinates (for scale-invariance tests)
  std::uint64_t seed = 1;
  Sampling sampling = Sampling::Uniform;
  double sampling_ratio = 1.0;      // densest / sparsest sampling density, >= 1 (Ramp, Scan)
  Eigen::Vector3d sampling_axis = Eigen::Vector3d::UnitZ();  // the ramp's direction, or toward the scanner
};

struct SampledCloud {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  std::vector<std::uint8_t> is_outlier;     // per point
  std::vector<Eigen::Vector3f> true_point;  // noise-free surface sample each point came from (outliers: the point)
  // Surface samples per unit area the cloud was drawn with, at a true surface point p with unit normal n oriented
  // as the surface's draw gives it (outward: a scan's far side is sparse, and the normal tells which side p is on):
  // the local sampling density, whose 1 / sqrt is the local spacing.
  std::function<double(const Eigen::Vector3d& p, const Eigen::Vector3d& n)> surface_density;
};

// A surface to sample: draw(uniform) returns one area-uniform point of it and the unit normal there, uniform()
// giving numbers in [0, 1); lo and hi bound it (the outliers fill that box grown by the margin, the noise is a
// fraction of its diagonal), area is its area.
struct SurfaceModel {
  std::function<std::pair<Eigen::Vector3d, Eigen::Vector3d>(const std::function<double()>& uniform)> draw;
  Eigen::Vector3d lo, hi;
  double area = 0.0;
};

// sampleShape on any surface (sampleShape is this on the shape's model; options.shape is not read).
SampledCloud sampleSurface(const SurfaceModel& surface, const SampleOptions& options);

// Area-uniform surface samples plus noise, with round(outlier_fraction * num_points) outliers shuffled in
// among them. Throws std::invalid_argument for negative noise/margin, a fraction outside [0, 1] or scale <= 0.
SampledCloud sampleShape(const SampleOptions& options);

// The issues' standard noisy input: noise 0.5 % of the diagonal, 5 % outliers.
SampledCloud sampleNoisy(Shape shape, std::size_t num_points, std::uint64_t seed);

// Bounding-box diagonal of the true surface.
double diagonal(Shape shape, double scale = 1.0);

// Area of the true surface.
double area(Shape shape, double scale = 1.0);

// The issues' harder inputs: noise (fraction of the diagonal) and uniform outliers (fraction of the points).
SampledCloud sampleHeavy(Shape shape, std::size_t num_points, double noise, double outliers, std::uint64_t seed);

// Exact unsigned distance from p to the true surface.
double distanceToSurface(Shape shape, const Eigen::Vector3d& p, double scale = 1.0);

// Unit normal of the true surface at the point closest to p, pointing outward (plane: +z). Where the closest
// point is on a box edge/corner or cylinder rim, the normal of the face p is farthest outside of (or, inside,
// closest to) is returned, so the result is always a true face normal.
Eigen::Vector3d closestSurfaceNormal(Shape shape, const Eigen::Vector3d& p, double scale = 1.0);

// Distance to the nearest sharp edge curve: box: its 12 edges; cylinder: its 2 rim circles; plane: its 4
// border edges; sphere and torus: +infinity.
double distanceToSharpEdge(Shape shape, const Eigen::Vector3d& p, double scale = 1.0);

// n area-uniform noise-free samples of the true surface (for recall / F-score).
std::vector<Eigen::Vector3f> sampleTrueSurface(Shape shape, std::size_t n, std::uint64_t seed, double scale = 1.0);

}  // namespace bayesmesh::test
