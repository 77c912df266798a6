<?xml version="1.0"?>
<package format="3">
  <name>bayesmesh</name>
  <version>0.1.0</version>
  <description>
    Bayesian mesh reconstruction from noisy, unoriented point data as PCL stages: density outlier filter,
    curvature weights, Bayesian shrinking and sphere-cover meshing.
  </description>
  <maintainer email="dev@bayesmesh.invalid">bayesmesh developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>

  <depend>libpcl-all-dev</depend>
  <depend>eigen</depend>
  <depend>boost</depend>
  <depend>vtk</depend>
  <depend>flann</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
