#pragma once

#include <pybind11/pybind11.h>

// A read-write field of a bound config struct, named as in C++: `.def_readwrite("x", &T::x)`.
#define FSAI_FIELD(cls, name) .def_readwrite(#name, &cls::name)

namespace fsai::bindings {

// One function per area, each filling its submodule of fsai._core.
void define_perception(pybind11::module_& m);
void define_stereo(pybind11::module_& m);  // into the perception submodule
void define_ekf(pybind11::module_& m);
void define_control(pybind11::module_& m);
void define_fusion(pybind11::module_& m);
void define_drivers(pybind11::module_& m);

}  // namespace fsai::bindings
