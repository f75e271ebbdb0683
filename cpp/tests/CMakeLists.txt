include(GoogleTest)
add_executable(test_perception
  test_beam_model.cpp
  test_clustering.cpp
  test_crop.cpp
  test_deskew.cpp
  test_detector.cpp
  test_ground.cpp
  test_tracker.cpp
  test_validation.cpp
  synthetic_scan.cpp)
fsai_set_options(test_perception)
target_link_libraries(test_perception PRIVATE fsai_perception GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_perception)

add_executable(test_ekf test_ekf.cpp)
fsai_set_options(test_ekf)
target_link_libraries(test_ekf PRIVATE fsai_ekf GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_ekf TEST_PREFIX Ekf.)

add_executable(test_control test_control.cpp)
fsai_set_options(test_control)
target_link_libraries(test_control PRIVATE fsai_control GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_control TEST_PREFIX Control.)

add_executable(test_stereo test_stereo.cpp)
fsai_set_options(test_stereo)
target_link_libraries(test_stereo PRIVATE fsai_perception GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_stereo)

add_executable(test_fusion test_fusion.cpp)
fsai_set_options(test_fusion)
target_link_libraries(test_fusion PRIVATE fsai_fusion GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_fusion)

add_executable(test_helios test_helios.cpp)
fsai_set_options(test_helios)
target_link_libraries(test_helios PRIVATE fsai_drivers GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_helios)
