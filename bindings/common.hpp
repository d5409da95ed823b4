#pragma once
// Private helpers shared by the binding files: conversion only, no numerics here.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>

#include "commfield/connectivity.hpp"
#include "commfield/prediction.hpp"
#include "commfield/trend.hpp"

namespace commfield::bindings {

namespace py = pybind11;

// -------------------------------------------------------------- classes of plain fields

// A class's fields: its properties, in the order they were bound.
inline py::tuple field_names(const py::handle& cls) {
  const py::object property = py::module_::import("builtins").attr("property");
  py::list out;
  for (const py::handle item : cls.attr("__dict__").attr("items")()) {
    const py::tuple kv = py::reinterpret_borrow<py::tuple>(item);
    if (py::isinstance(kv[1], property)) out.append(kv[0]);
  }
  return py::tuple(out);
}

inline std::string joined(const py::tuple& names) {
  std::string s;
  for (const py::handle n : names) s += (s.empty() ? "" : ", ") + py::str(n).cast<std::string>();
  return s;
}

// Name(field=value, ...), recursing into the sections through their own repr.
inline std::string fields_repr(const py::object& self) {
  const py::object cls = py::type::of(self);
  std::string s = cls.attr("__name__").cast<std::string>() + "(";
  bool first = true;
  for (const py::handle f : cls.attr("fields").cast<py::tuple>()) {
    const std::string name = py::str(f);
    s += (first ? "" : ", ") + name + "=" + py::repr(self.attr(name.c_str())).cast<std::string>();
    first = false;
  }
  return s + ")";
}

// T(**fields): the defaults, then each keyword set as an attribute (so that MissionConfig
// takes the flat names too); an unknown keyword is a TypeError that lists the fields.
template <class T>
T from_kwargs(const py::kwargs& kw) {
  py::object o = py::cast(T{});
  for (auto item : kw) {
    const std::string key = py::str(item.first);
    try {
      o.attr(key.c_str()) = item.second;
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_AttributeError)) throw;
      const py::object cls = py::type::of(o);
      throw py::type_error(cls.attr("__name__").cast<std::string>() + " has no field '" + key +
                           "'; fields: " + joined(cls.attr("fields").cast<py::tuple>()));
    }
  }
  return o.cast<T>();
}

// The keyword constructor, repr, validate() and the `fields` tuple of a class of plain fields
// (configs, options) once all its fields are bound.
template <class T, class = void>
struct has_validate : std::false_type {};
template <class T>
struct has_validate<T, std::void_t<decltype(std::declval<const T&>().validate())>>
    : std::true_type {};

template <class T, class... Options>
void def_fields(py::class_<T, Options...>& cls) {
  cls.attr("fields") = field_names(cls);
  cls.def(py::init(&from_kwargs<T>), "Defaults, then the given fields (keywords)")
      .def("__repr__", &fields_repr);
  if constexpr (has_validate<T>::value)
    cls.def("validate", &T::validate, "Raise ValueError naming the first bad field");
}

// ------------------------------------------------------------------------------- trend

/// An optional covariates argument (`TrendCovariates | None` in the stub, default None).
using OptionalCovariates = std::optional<std::shared_ptr<TrendCovariates>>;
inline std::shared_ptr<const TrendCovariates> covariates_of(const OptionalCovariates& c) {
  return c ? std::shared_ptr<const TrendCovariates>(*c) : nullptr;
}

// ------------------------------------------------------------------------------- calls

/// f() with the GIL released (for kernels called from a lambda that converts their outputs).
template <class F>
auto released(F&& f) {
  py::gil_scoped_release nogil;
  return f();
}

// ------------------------------------------------------------------------------- predictors

/// predict / predict_grad / connectivity for any predictor with the Kriging interface,
/// each releasing the GIL while it computes.
template <class T, class... Options>
void def_predictor_methods(py::class_<T, Options...>& cls) {
  cls.def(
         "predict",
         [](const T& k, PointsRef Q) {
           const Prediction p = released([&] { return k.predict(Q); });
           return py::make_tuple(p.mean, p.var);
         },
         py::arg("Q"), "(mean, variance) at each row of Q")
      .def(
          "predict_grad",
          [](const T& k, PointsRef Q) {
            const PredictionGrad p = released([&] { return k.predict_grad(Q); });
            return py::make_tuple(p.mean, p.std, p.grad_mean, p.grad_std, p.singular);
          },
          py::arg("Q"), "(mean, std, grad_mean, grad_std, singular) at each row of Q")
      .def(
          "connectivity",
          [](const T& k, PointsRef Q, double threshold, bool with_grad, double spread) {
            const Connectivity c =
                released([&] { return k.connectivity(Q, threshold, with_grad, spread); });
            return py::make_tuple(c.lambda, c.grad);
          },
          py::arg("Q"), py::arg("threshold"), py::arg("with_grad"), py::arg("spread") = 0.0,
          "(lambda_bar, grad) of Eq. (7); grad is zero when with_grad is false; spread > 0 "
          "(dB): Phi((mean - threshold) / spread) instead of the prediction's std");
}

}  // namespace commfield::bindings
