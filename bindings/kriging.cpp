// commfield._core.Kriging and LocalKriging: the dense and the local predictors of Eq. (4) and
// Eq. (7). Conversion only; the numerics are in cpp/.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <memory>

#include "commfield/kriging.hpp"
#include "commfield/local_kriging.hpp"
#include "commfield/trend.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;
using commfield::bindings::def_predictor_methods;

void register_kriging(py::module_& m) {
  // shared_ptr holders: a mission's controller can hold a robot's predictor (exact lambda_bar).
  py::class_<Kriging, std::shared_ptr<Kriging>> kriging(
      m, "Kriging", "Eq. (4) prediction conditioned on SNR samples");
  kriging
      .def(py::init([](PointsRef X, VectorRef y, const ChannelParams& p, const Base& b,
                       const bindings::OptionalCovariates& c) { return Kriging(X, y, p, b, bindings::covariates_of(c)); }),
           py::arg("X"), py::arg("y"), py::arg("params"), py::arg("base"),
           py::arg("covariates") = py::none(), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("size", &Kriging::size);
  def_predictor_methods(kriging);

  py::class_<LocalKriging, std::shared_ptr<LocalKriging>> local(
      m, "LocalKriging", "Eq. (4) prediction from the k nearest samples of each query");
  local
      .def(py::init([](PointsRef X, VectorRef y, const ChannelParams& p, const Base& b, int k,
                       const bindings::OptionalCovariates& c) {
             return LocalKriging(X, y, p, b, k, bindings::covariates_of(c));
           }),
           py::arg("X"), py::arg("y"), py::arg("params"), py::arg("base"), py::arg("k"),
           py::arg("covariates") = py::none(), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("size", &LocalKriging::size)
      .def_property_readonly("neighbours", &LocalKriging::neighbours)
      .def_property_readonly("last_factorizations", &LocalKriging::last_factorizations);
  def_predictor_methods(local);
}
