#include <bayesmesh/bayesian_shrink.h>
#include <bayesmesh/impl/bayesian_shrink.hpp>

// PCL precompiles CloudSurfaceProcessing for none of these pairs.
#include <pcl/common/impl/copy_point.hpp>
#include <pcl/surface/impl/processing.hpp>

#define BAYESMESH_INSTANTIATE_SHRINK(IN)                                   \
  template class pcl::CloudSurfaceProcessing<IN, bayesmesh::PointWeighted>; \
  template class pcl::CloudSurfaceProcessing<IN, pcl::PointNormal>;        \
  template class bayesmesh::BayesianShrink<IN, bayesmesh::PointWeighted>;   \
  template class bayesmesh::BayesianShrink<IN, pcl::PointNormal>;

BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZ)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZI)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZRGB)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZRGBA)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointNormal)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZRGBNormal)
BAYESMESH_INSTANTIATE_SHRINK (pcl::PointXYZINormal)
BAYESMESH_INSTANTIATE_SHRINK (bayesmesh::PointWeighted)
