#pragma once
// Point types of bayesmesh, registered with PCL so that clouds of them save to PCD with every field and
// pcl_viewer can colour them by `density`, `penalty` or `weight`.

#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

namespace bayesmesh {

/** A point with its PCA normal and the section 2 quantities of the paper.
  * - normal: v1, eigenvector of the smallest eigenvalue of the neighbourhood covariance (3); unoriented.
  * - curvature: PCL's surface variation l1 / (l1 + l2 + l3), as pcl::NormalEstimation writes it.
  * - penalty: the curvature penalty Cur = (l2 - l1) / l3 of (4): near 1 where flat, near 0 at edges and noise.
  * - density: the kernel density Ds of (1).
  * - weight: w = Ds * Cur of (5).
  * Default-constructed every field is 0 (and the homogeneous coordinate 1), as with PCL's own point types: a
  * point built field by field must not carry stale memory into a file.
  */
struct EIGEN_ALIGN16 PointWeighted
{
  constexpr PointWeighted () : data{0.0f, 0.0f, 0.0f, 1.0f}, data_n{0.0f, 0.0f, 0.0f, 0.0f}, data_c{0.0f, 0.0f, 0.0f, 0.0f} {}

  PCL_ADD_POINT4D;
  PCL_ADD_NORMAL4D;
  union {
    struct {
      float curvature;
      float penalty;
      float density;
      float weight;
    };
    float data_c[4];
  };
  PCL_MAKE_ALIGNED_OPERATOR_NEW
};

}  // namespace bayesmesh

POINT_CLOUD_REGISTER_POINT_STRUCT (bayesmesh::PointWeighted,
    (float, x, x) (float, y, y) (float, z, z)
    (float, normal_x, normal_x) (float, normal_y, normal_y) (float, normal_z, normal_z)
    (float, curvature, curvature) (float, penalty, penalty) (float, density, density)
    (float, weight, weight))
