add_library(fsai_perception STATIC
  beam_model.cpp
  clustering.cpp
  cone_tracker.cpp
  cone_validation.cpp
  crop.cpp
  grid_index.cpp
  ground.cpp
  lidar_cone_detector.cpp
  pcl_adapters.cpp)
fsai_set_options(fsai_perception)
target_link_libraries(fsai_perception PUBLIC Eigen3::Eigen PRIVATE ${FSAI_PCL_TARGETS})
