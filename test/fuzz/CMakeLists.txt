# libFuzzer targets, one per reader format (fuzz_pcd, fuzz_ply, ...), with ASan and UBSan. Only the readers'
# sources are instrumented for coverage: they are compiled here again (clang, -fsanitize=fuzzer-no-link) rather
# than linking the whole library, and the harness once for all formats. `cmake --build B --target
# bayesmesh_fuzzers` builds them all; README ("Sanitizers and fuzzers") says how to run them.
set(fuzz_flags -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
add_library(bayesmesh_fuzz_io OBJECT ${PROJECT_SOURCE_DIR}/src/point_io.cpp ${PROJECT_SOURCE_DIR}/src/unit_frame.cpp
                                     fuzz_reader.cpp)
target_include_directories(bayesmesh_fuzz_io PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(bayesmesh_fuzz_io PUBLIC pcl_common pcl_io)
target_compile_definitions(bayesmesh_fuzz_io PUBLIC ${PCL_DEFINITIONS} EIGEN_MALLOC_ALREADY_ALIGNED=1)
target_compile_options(bayesmesh_fuzz_io PRIVATE ${fuzz_flags} -fsanitize=fuzzer-no-link)

add_custom_target(bayesmesh_fuzzers)
foreach(format pcd ply xyz off conf obj stl vtk)
  set(source ${CMAKE_CURRENT_BINARY_DIR}/format_${format}.cpp)
  file(GENERATE OUTPUT ${source}
       CONTENT "extern const char *const kFuzzFormat;\nconst char *const kFuzzFormat = \"${format}\";\n")
  add_executable(fuzz_${format} ${source} $<TARGET_OBJECTS:bayesmesh_fuzz_io>)
  target_link_libraries(fuzz_${format} PRIVATE pcl_common pcl_io)
  target_link_options(fuzz_${format} PRIVATE ${fuzz_flags} -fsanitize=fuzzer)
  add_dependencies(bayesmesh_fuzzers fuzz_${format})
endforeach()
