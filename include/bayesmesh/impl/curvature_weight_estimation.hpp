#pragma once

#include <bayesmesh/curvature_weight_estimation.h>
#include <bayesmesh/density_outlier_filter.h>
#include <bayesmesh/unit_frame.h>

#include <Eigen/Eigenvalues>
#include <omp.h>

#include <cmath>
#include <limits>

template <typename PointInT, typename PointOutT>
bool bayesmesh::CurvatureWeightEstimation<PointInT, PointOutT>::initCompute ()
{
  if (!pcl::PCLBase<PointInT>::initCompute ())
    return false;
  if (this->input_->empty ())
  {
    PCL_ERROR ("[bayesmesh::%s::compute] the input cloud is empty\n", this->getClassName ().c_str ());
    return false;
  }
  if (densities_.empty ())
  {
    DensityOutlierFilter<PointInT> filter;
    filter.setInputCloud (this->input_);
    filter.setIndices (this->indices_);
    filter.setNumberOfThreads (threads_);
    pcl::Indices kept;
    filter.filter (kept);
    densities_ = filter.getDensities ();
    sigma_ = filter.getSigma ();
  }
  if (densities_.size () != this->input_->size ())
  {
    PCL_ERROR ("[bayesmesh::%s::compute] %zu densities given for %zu input points\n",
               this->getClassName ().c_str (), densities_.size (), this->input_->size ());
    return false;
  }
  if (this->k_ == 0 && this->search_radius_ == 0.0)
  {
    if (!(sigma_ > 0.0))
    {
      PCL_ERROR ("[bayesmesh::%s::compute] no neighbourhood size: fewer than two distinct points, or "
                 "densities given without their sigma; set k or a radius\n", this->getClassName ().c_str ());
      return false;
    }
    this->search_radius_ = radius_factor_ * sigma_;
    radius_derived_ = true;
  }

  // The neighbour search and the PCA run on a copy in the unit frame (unit_frame.h) when the cloud is far from
  // it (at 1e-30 the squared distances underflow float, at 1e30 they overflow); the output keeps the input's
  // coordinates. Normals and the ratios (4) do not change with the frame.
  Bounds bounds;
  for (const auto *cloud : {this->input_.get (), this->surface_.get ()})
    if (cloud)
      for (const auto &p : *cloud)
        bounds.add (p.x, p.y, p.z);
  const UnitFrame frame = bounds.workingFrame ();
  if (!frame.isIdentity ())
  {
    const auto toUnit = [&] (const typename pcl::PointCloud<PointInT>::ConstPtr &cloud) {
      auto unit = std::make_shared<pcl::PointCloud<PointInT>> (*cloud);
      for (auto &p : *unit)
        p.getVector3fMap () = frame.toUnitFloat (p.getVector3fMap ().template cast<double> ());
      return unit;
    };
    given_input_ = this->input_;
    given_surface_ = this->surface_;
    given_radius_ = this->search_radius_;
    this->input_ = toUnit (given_input_);
    if (given_surface_)
      this->surface_ = given_surface_ == given_input_ ? this->input_ : toUnit (given_surface_);
    this->search_radius_ /= frame.scale;
    in_unit_frame_ = true;
  }
  if (!pcl::Feature<PointInT, PointOutT>::initCompute ())
  {
    deinitCompute ();  // the base has not always called it
    return false;
  }
  return true;
}

template <typename PointInT, typename PointOutT>
bool bayesmesh::CurvatureWeightEstimation<PointInT, PointOutT>::deinitCompute ()
{
  const bool ok = pcl::Feature<PointInT, PointOutT>::deinitCompute ();
  if (in_unit_frame_)
  {
    this->input_ = given_input_;
    if (given_surface_)  // else the base has dropped its stand-in surface
      this->surface_ = given_surface_;
    this->search_radius_ = given_radius_;
    given_input_.reset ();
    given_surface_.reset ();
    in_unit_frame_ = false;
  }
  // A derived radius belongs to this run's sigma, not to the next input.
  if (radius_derived_)
  {
    this->search_radius_ = 0.0;
    radius_derived_ = false;
  }
  return ok;
}

template <typename PointInT, typename PointOutT>
void bayesmesh::CurvatureWeightEstimation<PointInT, PointOutT>::computeFeature (PointCloudOut &output)
{
  const auto &input = *this->input_;  // in the unit frame if initCompute moved it there
  const auto &given = in_unit_frame_ ? *given_input_ : input;
  const auto &surface = *this->surface_;
  const pcl::Indices &indices = *this->indices_;
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  bool all_valid = true;

#pragma omp parallel num_threads(threads_ > 0 ? threads_ : omp_get_max_threads ()) reduction(&& : all_valid)
  {
    pcl::Indices nn;
    std::vector<float> nn_d2;
#pragma omp for schedule(dynamic, 256)
    for (std::ptrdiff_t j = 0; j < static_cast<std::ptrdiff_t> (indices.size ()); ++j)
    {
      const PointInT &p = input[indices[j]];
      PointOutT &out = output[j];
      out.x = given[indices[j]].x; out.y = given[indices[j]].y; out.z = given[indices[j]].z;
      out.normal_x = out.normal_y = out.normal_z = nan;
      out.curvature = nan;
      out.penalty = out.weight = 0.0f;
      out.density = densities_[indices[j]];
      const bool finite = std::isfinite (p.x) && std::isfinite (p.y) && std::isfinite (p.z);
      if (!finite || this->searchForNeighbors (indices[j], this->search_parameter_, nn, nn_d2) < 3)
      {
        all_valid = false;
        continue;
      }
      // (3) about the neighbourhood centre q_k; two passes in double so that clouds far from the origin
      // (scanner coordinates, millimetres) keep their small eigenvalues.
      Eigen::Vector3d q = Eigen::Vector3d::Zero ();
      for (const auto i : nn)
        q += surface[i].getVector3fMap ().template cast<double> ();
      q /= static_cast<double> (nn.size ());
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero ();
      for (const auto i : nn)
      {
        const Eigen::Vector3d d = surface[i].getVector3fMap ().template cast<double> () - q;
        m.noalias () += d * d.transpose ();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (m);
      const Eigen::Vector3d l = eig.eigenvalues ().cwiseMax (0.0);  // ascending
      const Eigen::Vector3d n = eig.eigenvectors ().col (0);
      out.normal_x = static_cast<float> (n.x ());
      out.normal_y = static_cast<float> (n.y ());
      out.normal_z = static_cast<float> (n.z ());
      const double total = l.sum ();
      out.curvature = total > 0.0 ? static_cast<float> (l[0] / total) : 0.0f;
      out.penalty = l[2] > 0.0 ? static_cast<float> ((l[1] - l[0]) / l[2]) : 0.0f;  // (4)
      out.weight = std::isfinite (out.density) ? out.density * out.penalty : 0.0f;    // (5)
    }
  }
  output.is_dense = all_valid;
}
