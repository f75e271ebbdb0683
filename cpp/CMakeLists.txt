# The fsai C++ core as a CMake project of its own: libraries and GoogleTest suites, no Python.
#   cmake -S cpp -B build/cpp && cmake --build build/cpp && ctest --test-dir build/cpp
cmake_minimum_required(VERSION 3.18)
project(fsai_core LANGUAGES C CXX)  # C as well: Debian's PCL config loads VTK, which needs MPI::MPI_C

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(fsai_top_level ON)
else()
  set(fsai_top_level OFF)
endif()
option(FSAI_BUILD_TESTS "Build the GoogleTest suites" ${fsai_top_level})
option(FSAI_BUILD_TOOLS "Build the C++ command-line tools (scan replay for profiling)" ${fsai_top_level})
option(FSAI_WERROR "Treat warnings as errors in fsai's own code (on for development and CI)" ON)

set(CMAKE_POSITION_INDEPENDENT_CODE ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(CompilerOptions)
include(Dependencies)

add_subdirectory(common)
add_subdirectory(perception)
add_subdirectory(ekf)
add_subdirectory(control)
add_subdirectory(fusion)
add_subdirectory(drivers)

if(FSAI_BUILD_TOOLS)
  add_subdirectory(tools)
endif()

if(FSAI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
