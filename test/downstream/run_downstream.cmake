# Installs the built bayesmesh into a scratch prefix, then configures, builds and runs test/downstream
# against that prefix alone.
set(prefix "${BUILD_DIR}/downstream/install")
set(build "${BUILD_DIR}/downstream/build")
file(REMOVE_RECURSE "${BUILD_DIR}/downstream")
foreach(step
    "${CMAKE_COMMAND};--install;${BUILD_DIR};--prefix;${prefix}"
    "${CMAKE_COMMAND};-S;${SOURCE_DIR}/test/downstream;-B;${build};-DCMAKE_BUILD_TYPE=Release;-DCMAKE_PREFIX_PATH=${prefix}"
    "${CMAKE_COMMAND};--build;${build}"
    "${build}/downstream")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "downstream step failed (${rc}): ${step}")
  endif()
endforeach()
