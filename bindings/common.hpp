#pragma once
// Private helpers shared by the binding files: conversion only, no numerics here.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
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

// ------------------------------------------------------------------------------- arguments

/// Unless log-parameters (theta = log(zeta2, beta, omega2), eta = log(beta, omega2 / zeta2))
/// are numbers whose exp is finite (entries <= 709), with beta's (entry `beta`) positive
/// (entry >= -745): "name = what must be ..., got (...)". An entry of -inf is a variance of
/// 0 (no nugget), allowed.
template <class V>
std::string tuple_text(const V& v) {
  std::string s;
  for (Eigen::Index k = 0; k < v.size(); ++k)
    s += (k ? ", " : "") + py::str(py::float_(v(k))).cast<std::string>();
  return "(" + s + ")";
}

template <class V>
void require_log_parameters(const V& v, const char* name, const char* what, Eigen::Index beta) {
  bool good = true;
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    const double e = std::exp(v(k));
    good = good && !std::isnan(v(k)) && std::isfinite(e) && (k != beta || e > 0.0);
  }
  if (good) return;
  throw py::value_error(std::string(name) + " = " + what +
                        " must be numbers of at most 709 (exp(entry) finite), beta's at least "
                        "-745 (beta > 0), got " + tuple_text(v));
}

/// A log-likelihood, unless it is NaN (a covariance beyond double range for the samples):
/// "the log-likelihood at `at` is NaN: ...", never a NaN returned.
inline double log_likelihood(double v, const std::string& at) {
  if (!std::isnan(v)) return v;
  throw py::value_error("the log-likelihood at " + at + " is NaN: the covariance is beyond "
                        "the range a double holds for these samples (variances far too small "
                        "or too large for the values y)");
}
inline std::string params_text(const ChannelParams& p) {
  return "zeta2 = " + py::str(py::float_(p.zeta2)).cast<std::string>() +
         ", beta = " + py::str(py::float_(p.beta)).cast<std::string>() +
         ", omega2 = " + py::str(py::float_(p.omega2)).cast<std::string>();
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
