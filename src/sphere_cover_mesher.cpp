#include <bayesmesh/sphere_cover_mesher.h>
#include <bayesmesh/impl/sphere_cover_mesher.hpp>

// PCL precompiles its surface bases only for its own point types.
#include <pcl/surface/impl/reconstruction.hpp>

template class pcl::SurfaceReconstruction<bayesmesh::PointWeighted>;

template class bayesmesh::SphereCoverMesher<pcl::PointNormal>;
template class bayesmesh::SphereCoverMesher<pcl::PointXYZRGBNormal>;
template class bayesmesh::SphereCoverMesher<pcl::PointXYZINormal>;
template class bayesmesh::SphereCoverMesher<bayesmesh::PointWeighted>;
