#pragma once

#include <pybind11/pybind11.h>

namespace fsai::bindings {

// One function per area, each filling its submodule of fsai._core.
void define_perception(pybind11::module_& m);
void define_ekf(pybind11::module_& m);
void define_control(pybind11::module_& m);

}  // namespace fsai::bindings
