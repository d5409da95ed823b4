// commfield._core.ChannelParams and Base: the channel model's parameters and the fusion
// center. Conversion only; the checks are the core's validate().
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <vector>

#include "commfield/channel.hpp"

namespace py = pybind11;
using namespace commfield;

void register_channel(py::module_& m) {
  py::class_<ChannelParams>(m, "ChannelParams", "Channel parameters (dB, dB^2, m)")
      .def(py::init([](double K, double n, double z2, double beta, double w2,
                       const std::vector<double>& extra) {
             ChannelParams p{K, n, z2, beta, w2,
                             Eigen::Map<const Vector>(extra.data(),
                                                      static_cast<Eigen::Index>(extra.size()))};
             p.validate();
             return p;
           }),
           py::arg("K_PL"), py::arg("n_PL"), py::arg("zeta2"), py::arg("beta"), py::arg("omega2"),
           py::arg_v("trend_extra", std::vector<double>{}, "[]"))
      .def_readonly("K_PL", &ChannelParams::K_PL)
      .def_readonly("n_PL", &ChannelParams::n_PL)
      .def_readonly("zeta2", &ChannelParams::zeta2)
      .def_readonly("beta", &ChannelParams::beta)
      .def_readonly("omega2", &ChannelParams::omega2)
      .def_readonly("trend_extra", &ChannelParams::trend_extra,
                    "coefficients of the extra trend covariates (empty: the paper's trend)");

  py::class_<Base>(m, "Base", "The fusion center: horizontal position and antenna height (m)")
      .def(py::init([](double x, double y, double height) {
             Base b{x, y, height};
             b.validate();
             return b;
           }),
           py::arg("x"), py::arg("y"), py::arg("height"))
      .def_readonly("x", &Base::x)
      .def_readonly("y", &Base::y)
      .def_readonly("height", &Base::height);
}
