#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/impl/curvature_weight_estimation.hpp>

// PCL precompiles Feature only for its own output types (search classes: src/point_types.cpp).
#include <pcl/features/impl/feature.hpp>


template class pcl::Feature<pcl::PointXYZ, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointXYZI, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointXYZRGB, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointXYZRGBA, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointNormal, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointXYZRGBNormal, bayesmesh::PointWeighted>;
template class pcl::Feature<pcl::PointXYZINormal, bayesmesh::PointWeighted>;
template class pcl::Feature<bayesmesh::PointWeighted, bayesmesh::PointWeighted>;

template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZ>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZI>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZRGB>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZRGBA>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointNormal>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZRGBNormal>;
template class bayesmesh::CurvatureWeightEstimation<pcl::PointXYZINormal>;
template class bayesmesh::CurvatureWeightEstimation<bayesmesh::PointWeighted>;
