find_package(GTest REQUIRED)
include(GoogleTest)

# Instrumented code runs several times slower: the sanitized suite gets the time for it.
if(BAYESMESH_SANITIZE)
  set(bayesmesh_test_timeout 3600)
  set(bayesmesh_downstream_timeout 3600)
else()
  set(bayesmesh_test_timeout 600)
  set(bayesmesh_downstream_timeout 900)
endif()

function(bayesmesh_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE bayesmesh bayesmesh_support GTest::gtest_main)
  if(BAYESMESH_SANITIZE)
    target_sources(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/sanitizer_options.cpp)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT ${bayesmesh_test_timeout})
endfunction()

bayesmesh_add_test(test_point_io)
bayesmesh_add_test(test_neighbours)
bayesmesh_add_test(test_synthetic_shapes)
bayesmesh_add_test(test_density_outlier_filter)
bayesmesh_add_test(test_curvature_weight_estimation)
bayesmesh_add_test(test_bayesian_shrink)
target_compile_definitions(test_bayesian_shrink PRIVATE BAYESMESH_DATA_DIR="${CMAKE_SOURCE_DIR}/test/data")
bayesmesh_add_test(test_delaunay)
bayesmesh_add_test(test_sphere_cover)
bayesmesh_add_test(test_sphere_cover_mesher)
target_compile_definitions(test_sphere_cover_mesher PRIVATE BAYESMESH_DATA_DIR="${CMAKE_SOURCE_DIR}/test/data")
bayesmesh_add_test(test_pipeline)
bayesmesh_add_test(test_mesh_evaluation)

# find_package(bayesmesh) from an install tree, as a downstream app does.
add_test(NAME downstream_package
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/run_downstream.cmake)
set_tests_properties(downstream_package PROPERTIES TIMEOUT ${bayesmesh_downstream_timeout})

# The apps, run as processes.
if(BAYESMESH_BUILD_APPS)
  bayesmesh_add_test(test_apps)
  target_compile_definitions(test_apps PRIVATE BAYESMESH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_apps bayesmesh_density_filter bayesmesh_weights bayesmesh_shrink bayesmesh_mesh
                   bayesmesh_reconstruct bayesmesh_render bayesmesh_compare bayesmesh_matrix)
  # bayesmesh_render's pictures are read back with VTK's PNG reader.
  target_compile_definitions(test_apps PRIVATE BAYESMESH_DATA_DIR="${CMAKE_SOURCE_DIR}/test/data")
  target_link_libraries(test_apps PRIVATE VTK::IOImage)
endif()
