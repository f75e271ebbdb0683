# Debian's libopencv-dev: only the modules the stereo matcher uses (no highgui, no videoio).
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d)

add_library(fsai_perception STATIC
  beam_model.cpp
  clustering.cpp
  cone_tracker.cpp
  cone_validation.cpp
  crop.cpp
  deskew.cpp
  grid_index.cpp
  ground.cpp
  lidar_cone_detector.cpp
  lidar_config.cpp
  pcl_adapters.cpp
  stereo_depth.cpp)
fsai_set_options(fsai_perception)
target_link_libraries(fsai_perception PUBLIC Eigen3::Eigen
                                      PRIVATE fsai_common ${FSAI_PCL_TARGETS} opencv_core
                                              opencv_imgproc opencv_calib3d)
