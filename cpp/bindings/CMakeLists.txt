pybind11_add_module(_core MODULE module.cpp perception_bindings.cpp stereo_bindings.cpp
                     ekf_bindings.cpp control_bindings.cpp fusion_bindings.cpp
                     drivers_bindings.cpp)
fsai_set_options(_core)
target_link_libraries(_core PRIVATE fsai_perception fsai_ekf fsai_control fsai_fusion
                                    fsai_drivers)
install(TARGETS _core DESTINATION .)
