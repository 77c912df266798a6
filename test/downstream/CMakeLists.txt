# A downstream project that knows bayesmesh only through its installed CMake package.
cmake_minimum_required(VERSION 3.16)
project(bayesmesh_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(bayesmesh REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE bayesmesh::bayesmesh)
