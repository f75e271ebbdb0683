# System packages only (Debian: libeigen3-dev, libpcl-dev, libgtest-dev); nothing is fetched.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# Only the PCL components the core uses. PCL >= 1.11 exports one imported target per component;
# older configs only give variables, handled by the fallback below.
# pcl_segmentation is used header-only (its library would bring VTK in through pcl_features).
find_package(PCL 1.10 REQUIRED COMPONENTS common octree search kdtree sample_consensus)
if(TARGET pcl_sample_consensus)
  set(FSAI_PCL_TARGETS pcl_common pcl_octree pcl_search pcl_kdtree pcl_sample_consensus)
else()
  add_library(fsai_pcl INTERFACE)
  target_include_directories(fsai_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
  target_link_libraries(fsai_pcl INTERFACE ${PCL_COMMON_LIBRARIES} ${PCL_OCTREE_LIBRARIES}
                                           ${PCL_SEARCH_LIBRARIES} ${PCL_KDTREE_LIBRARIES}
                                           ${PCL_SAMPLE_CONSENSUS_LIBRARIES})
  set(FSAI_PCL_TARGETS fsai_pcl)
endif()

if(FSAI_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
