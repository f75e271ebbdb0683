# Top level: the C++ core plus the pybind11 module fsai._core, built by scikit-build-core.
cmake_minimum_required(VERSION 3.18)
project(fsai LANGUAGES C CXX)  # C as well: Debian's PCL config loads VTK, which needs MPI::MPI_C

set(FSAI_BUILD_TESTS OFF CACHE BOOL "GoogleTest suites are built by the standalone cpp project")
add_subdirectory(cpp)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
add_subdirectory(cpp/bindings)
