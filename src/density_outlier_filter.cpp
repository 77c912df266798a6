#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/impl/density_outlier_filter.hpp>
#include <bayesmesh/point_types.h>

// PCL precompiles its filter bases for its own point types only; PointWeighted needs the bodies.
#include <pcl/filters/impl/filter.hpp>
#include <pcl/filters/impl/filter_indices.hpp>

template class pcl::Filter<bayesmesh::PointWeighted>;
template class pcl::FilterIndices<bayesmesh::PointWeighted>;

template class bayesmesh::DensityOutlierFilter<pcl::PointXYZ>;
template class bayesmesh::DensityOutlierFilter<pcl::PointXYZI>;
template class bayesmesh::DensityOutlierFilter<pcl::PointXYZRGB>;
template class bayesmesh::DensityOutlierFilter<pcl::PointXYZRGBA>;
template class bayesmesh::DensityOutlierFilter<pcl::PointNormal>;
template class bayesmesh::DensityOutlierFilter<pcl::PointXYZRGBNormal>;
template class bayesmesh::DensityOutlierFilter<pcl::PointXYZINormal>;
template class bayesmesh::DensityOutlierFilter<bayesmesh::PointWeighted>;
