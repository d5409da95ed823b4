// commfield._core.TrendCovariates and ObstacleCovariates: the extra columns of the trend
// G(q) theta. Conversion only; the numerics are in cpp/.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "commfield/trend.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;
using commfield::bindings::released;

void register_trend(py::module_& m) {
  py::class_<TrendCovariates, std::shared_ptr<TrendCovariates>>(
      m, "TrendCovariates", "Extra columns g_1(q) .. g_k(q) of the trend G(q) theta")
      .def_property_readonly("size", &TrendCovariates::size)
      .def_property_readonly("names", &TrendCovariates::names)
      .def(
          "values", [](const TrendCovariates& c, PointsRef Q) {
            return released([&] { return c.values(Q); });
          },
          py::arg("Q"), "(n, k): each covariate at each row of Q")
      .def(
          "gradients",
          [](const TrendCovariates& c, PointsRef Q) {
            Matrix gx, gy;
            released([&] {
              c.gradients(Q, gx, gy);
              return 0;
            });
            return py::make_tuple(gx, gy);
          },
          py::arg("Q"), "(d/dx, d/dy), each (n, k), per metre");

  py::class_<ObstacleCovariates, TrendCovariates, std::shared_ptr<ObstacleCovariates>>(
      m, "ObstacleCovariates", "Trend covariates from the path geometry over obstacles")
      .def(py::init([](const Obstacles& o, const Base& b, double frequency, EdgeMethod method,
                       const std::vector<std::string>& kinds) {
             Radio r;
             r.frequency = frequency;
             r.method = method;
             return std::make_shared<ObstacleCovariates>(o, b, r, kinds);
           }),
           py::arg("obstacles"), py::arg("base"), py::arg("frequency"), py::arg("method"),
           py::arg("kinds"));

  m.def("covariate_names", &covariate_names, "Every trend covariate ObstacleCovariates knows");
}
