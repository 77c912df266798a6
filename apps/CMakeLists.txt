# Apps are thin: parse, call the library, print. Shared app plumbing lives in app_common.
add_library(bayesmesh_app_common STATIC app_common.cpp)
target_link_libraries(bayesmesh_app_common PUBLIC bayesmesh)

function(bayesmesh_add_app name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE bayesmesh_app_common ${ARGN})
  if(BAYESMESH_SANITIZE)  # the apps run as the tests' child processes: the same report rules
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/test/support/sanitizer_options.cpp)
  endif()
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

bayesmesh_add_app(bayesmesh_density_filter density_filter.cpp)
bayesmesh_add_app(bayesmesh_weights weights.cpp)
bayesmesh_add_app(bayesmesh_shrink shrink.cpp)
bayesmesh_add_app(bayesmesh_mesh mesh.cpp)
bayesmesh_add_app(bayesmesh_reconstruct reconstruct.cpp)
bayesmesh_add_app(bayesmesh_benchmark benchmark.cpp bayesmesh_support)
bayesmesh_add_app(bayesmesh_compare compare.cpp bayesmesh_support)
bayesmesh_add_app(bayesmesh_matrix matrix.cpp bayesmesh_support)

# A software renderer (render_image.h says why not VTK's): only the PNG writer comes from VTK.
if(NOT TARGET VTK::IOImage)
  find_package(VTK REQUIRED COMPONENTS IOImage)
endif()
bayesmesh_add_app(bayesmesh_render render.cpp VTK::IOImage)
target_sources(bayesmesh_render PRIVATE render_image.cpp)
