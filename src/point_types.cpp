#include <bayesmesh/point_types.h>

// PCL precompiles its base and search classes only for its own point types; every stage that takes
// PointWeighted as input needs them, so they are instantiated here once.
#include <pcl/impl/pcl_base.hpp>
#include <pcl/kdtree/impl/kdtree_flann.hpp>
#include <pcl/search/impl/kdtree.hpp>
#include <pcl/search/impl/organized.hpp>
#include <pcl/search/impl/search.hpp>

template class pcl::PCLBase<bayesmesh::PointWeighted>;
template class pcl::KdTreeFLANN<bayesmesh::PointWeighted>;
template class pcl::search::Search<bayesmesh::PointWeighted>;
template class pcl::search::KdTree<bayesmesh::PointWeighted>;
template class pcl::search::OrganizedNeighbor<bayesmesh::PointWeighted>;
