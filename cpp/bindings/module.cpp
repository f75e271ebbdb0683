#include <pybind11/pybind11.h>

#include "bindings/bindings.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "fsai's C++ core: one submodule per area of the stack";
  auto perception =
      m.def_submodule("perception", "LiDAR cone detection and tracking, stereo depth");
  fsai::bindings::define_perception(perception);
  fsai::bindings::define_stereo(perception);
  auto ekf = m.def_submodule("ekf", "State estimation: the planar EKF");
  fsai::bindings::define_ekf(ekf);
  auto control = m.def_submodule("control", "Control: pure pursuit and the speed PID");
  fsai::bindings::define_control(control);
  auto fusion = m.def_submodule("fusion", "LiDAR-camera fusion: projection, association, fusion");
  fsai::bindings::define_fusion(fusion);
  auto drivers = m.def_submodule("drivers", "The car's sensor drivers: the Helios 16P LiDAR");
  fsai::bindings::define_drivers(drivers);
}
