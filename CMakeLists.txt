cmake_minimum_required(VERSION 3.16)
project(bayesmesh VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(BAYESMESH_BUILD_APPS "Build the command-line apps" ON)
option(BAYESMESH_BUILD_TESTS "Build the test suite" ON)
option(BAYESMESH_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BAYESMESH_FUZZ "Build the libFuzzer targets of the readers (test/fuzz); needs clang" OFF)

if(BAYESMESH_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "BAYESMESH_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ "
                      "-DCMAKE_C_COMPILER=clang (bash cmake/install_debian_deps.sh --fuzz installs it)")
endif()
# A report stops the process (an error, never a warning that scrolls by); the frame pointers give the stacks.
set(BAYESMESH_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
if(BAYESMESH_SANITIZE)
  add_compile_options(${BAYESMESH_SANITIZER_FLAGS})
  add_link_options(${BAYESMESH_SANITIZER_FLAGS})
endif()

# Debian 12's VTK 9.1 (pulled in by PCL's io) names MPI::MPI_C in its link interface without finding it.
find_package(MPI COMPONENTS C)  # needs language C enabled
# Only the PCL components we use: each one pulls in headers and link time.
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search features filters surface io)
find_package(OpenMP REQUIRED COMPONENTS CXX)

include(GNUInstallDirs)

add_library(bayesmesh
  src/point_io.cpp
  src/unit_frame.cpp
  src/point_types.cpp
  src/neighbours.cpp
  src/kernel_density.cpp
  src/density_outlier_filter.cpp
  src/curvature_weight_estimation.cpp
  src/bayesian_shrink_core.cpp
  src/bayesian_shrink.cpp
  src/delaunay.cpp
  src/sphere_cover.cpp
  src/sphere_cover_mesh.cpp
  src/mesh_sharpening.cpp
  src/mesh_checks.cpp
  src/sphere_cover_mesher.cpp
  src/pipeline.cpp
)
add_library(bayesmesh::bayesmesh ALIAS bayesmesh)
target_include_directories(bayesmesh PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# PCL 1.13 imported targets carry PCL's own compile definitions (its SSE/AVX choice), which keeps
# Eigen's alignment identical to libpcl's: mixing them is a classic segfault.
target_link_libraries(bayesmesh PUBLIC pcl_common pcl_kdtree pcl_search pcl_features pcl_filters pcl_surface pcl_io
                                       OpenMP::OpenMP_CXX)
# FLANN's headers reference LZ4 (index serialisation) even when only searching.
find_library(LZ4_LIBRARY NAMES lz4 REQUIRED)
target_link_libraries(bayesmesh PRIVATE ${LZ4_LIBRARY})
target_compile_definitions(bayesmesh PUBLIC ${PCL_DEFINITIONS})
target_compile_options(bayesmesh PRIVATE -Wall -Wextra)
if(BAYESMESH_SANITIZE)
  # Eigen assumes glibc's malloc is 16-byte aligned, except under ASan (__SANITIZE_ADDRESS__), where it switches to
  # its own aligned allocator: instrumented code then frees with it what the prebuilt PCL allocated with malloc
  # (ASan's "bad-free" inside MovingLeastSquares). Kept as in PCL's build, for the library and whatever uses it.
  target_compile_definitions(bayesmesh PUBLIC EIGEN_MALLOC_ALREADY_ALIGNED=1)
  # The installed, instrumented library needs the sanitizer runtimes in whatever links it (downstream_package).
  target_link_options(bayesmesh INTERFACE ${BAYESMESH_SANITIZER_FLAGS})
endif()
set_target_properties(bayesmesh PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Test support: synthetic shapes with a known true surface, mesh accuracy against a ground truth, and PCL's
# peers (SOR, MLS, greedy triangulation, Poisson), shared by the tests and the benchmark/comparison apps.
add_library(bayesmesh_support STATIC
  test/support/synthetic_shapes.cpp
  test/support/mesh_evaluation.cpp
  test/support/matrix_shapes.cpp
  test/support/pcl_peers.cpp)
target_include_directories(bayesmesh_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/test/support)
target_link_libraries(bayesmesh_support PUBLIC bayesmesh pcl_common pcl_kdtree pcl_search pcl_filters pcl_surface)

if(BAYESMESH_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(BAYESMESH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()

if(BAYESMESH_FUZZ)
  add_subdirectory(test/fuzz)
endif()

# --- install + exported package: find_package(bayesmesh) / bayesmesh::bayesmesh ---
include(CMakePackageConfigHelpers)
install(TARGETS bayesmesh EXPORT bayesmeshTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/bayesmesh DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT bayesmeshTargets NAMESPACE bayesmesh::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bayesmesh)
configure_package_config_file(cmake/bayesmeshConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/bayesmeshConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bayesmesh)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/bayesmeshConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/bayesmeshConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/bayesmeshConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/bayesmesh)
