// pybind11 bindings of the C++ kernels: module thinkhead_native._core.
//
// This file only converts arrays, checks their shapes, releases the GIL around the
// kernels and maps C++ exceptions (std::invalid_argument -> ValueError). The kernels
// themselves live in plain C++ files beside it and know nothing of Python.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "spline_resample.h"

namespace py = pybind11;
using namespace pybind11::literals;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// (frames, channels) view of a 1-D or 2-D trajectory.
struct Traj {
  const float* data;
  std::size_t n, ch;
  bool one_d;
};

Traj as_traj(const FloatArray& a, const char* name) {
  if (a.ndim() == 1) return {a.data(), static_cast<std::size_t>(a.shape(0)), 1, true};
  if (a.ndim() == 2) {
    return {a.data(), static_cast<std::size_t>(a.shape(0)), static_cast<std::size_t>(a.shape(1)),
            false};
  }
  throw py::value_error(std::string(name) + " must be 1-D (frames) or 2-D (frames, channels), got " +
                        std::to_string(a.ndim()) + "-D");
}

FloatArray new_like(const Traj& t, std::size_t m) {
  if (t.one_d) return FloatArray({static_cast<py::ssize_t>(m)});
  return FloatArray({static_cast<py::ssize_t>(m), static_cast<py::ssize_t>(t.ch)});
}

FloatArray spline_resample(const FloatArray& traj, double rate_in, double rate_out) {
  const Traj t = as_traj(traj, "traj");
  const std::size_t m = thinkhead::resampled_length(t.n, rate_in, rate_out);
  FloatArray out = new_like(t, m);
  float* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::quadratic_spline_resample(t.data, t.n, t.ch, rate_in, rate_out, o);
  }
  return out;
}

FloatArray spline_at_times(const FloatArray& traj, double rate_in, const DoubleArray& times) {
  const Traj t = as_traj(traj, "traj");
  if (times.ndim() != 1) throw py::value_error("times must be 1-D");
  const auto m = static_cast<std::size_t>(times.shape(0));
  FloatArray out = new_like(t, m);
  float* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    thinkhead::quadratic_spline_at_times(t.data, t.n, t.ch, rate_in, times.data(), m, o);
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "thinkhead-native C++ kernels (private; use the thinkhead_native package)";
  m.def("spline_resample", &spline_resample, "traj"_a, "rate_in"_a, "rate_out"_a,
        "Quadratic B-spline resampling of a (frames[, channels]) float32 trajectory.");
  m.def("spline_at_times", &spline_at_times, "traj"_a, "rate_in"_a, "times"_a,
        "Evaluate the quadratic B-spline through `traj` at the given times (s).");
  m.def("resampled_length", &thinkhead::resampled_length, "n"_a, "rate_in"_a, "rate_out"_a);
}
