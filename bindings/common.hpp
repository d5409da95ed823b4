#pragma once
// Private helpers shared by the binding files: no numerics here.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "commfield/kriging.hpp"
#include "commfield/learning.hpp"

namespace commfield::bindings {

namespace py = pybind11;

inline py::dict report_dict(const FitReport& r) {
  py::dict d;
  d["method"] = r.method;
  d["log_likelihood"] = r.log_likelihood;
  d["n_evaluations"] = r.n_evaluations;
  d["converged"] = r.converged;
  d["bounds_binding"] = r.bounds_binding;
  d["message"] = r.message;
  d["stderr"] = Vector5(r.stderr_);
  return d;
}

inline Base make_base(double x, double y, double h) {
  Base b{x, y, h};
  b.validate();
  return b;
}

/// predict / predict_grad / connectivity for any predictor with the Kriging interface,
/// each releasing the GIL while it computes.
template <class T>
void def_predictor_methods(py::class_<T>& cls) {
  cls.def(
         "predict",
         [](const T& k, PointsRef Q) {
           Prediction p;
           {
             py::gil_scoped_release nogil;
             p = k.predict(Q);
           }
           return py::make_tuple(p.mean, p.var);
         },
         py::arg("Q"), "(mean, variance) at each row of Q")
      .def(
          "predict_grad",
          [](const T& k, PointsRef Q) {
            PredictionGrad p;
            {
              py::gil_scoped_release nogil;
              p = k.predict_grad(Q);
            }
            return py::make_tuple(p.mean, p.std, p.grad_mean, p.grad_std, p.singular);
          },
          py::arg("Q"), "(mean, std, grad_mean, grad_std, singular) at each row of Q")
      .def(
          "connectivity",
          [](const T& k, PointsRef Q, double threshold, bool with_grad) {
            Connectivity c;
            {
              py::gil_scoped_release nogil;
              c = k.connectivity(Q, threshold, with_grad);
            }
            return py::make_tuple(c.lambda, c.grad);
          },
          py::arg("Q"), py::arg("threshold"), py::arg("with_grad"),
          "(lambda_bar, grad) of Eq. (7); grad is zero when with_grad is false");
}

}  // namespace commfield::bindings
