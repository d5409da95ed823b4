#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <limits>

#include "common.hpp"
#include "commfield/kriging.hpp"
#include "commfield/learning.hpp"
#include "commfield/likelihood.hpp"

namespace py = pybind11;
using namespace commfield;

using namespace commfield::bindings;

void register_channel(py::module_& m) {
  py::class_<ChannelParams>(m, "ChannelParams", "Channel parameters (dB, dB^2, m)")
      .def(py::init([](double K, double n, double z2, double beta, double w2) {
             ChannelParams p{K, n, z2, beta, w2};
             p.validate();
             return p;
           }),
           py::arg("K_PL"), py::arg("n_PL"), py::arg("zeta2"), py::arg("beta"), py::arg("omega2"))
      .def_readonly("K_PL", &ChannelParams::K_PL)
      .def_readonly("n_PL", &ChannelParams::n_PL)
      .def_readonly("zeta2", &ChannelParams::zeta2)
      .def_readonly("beta", &ChannelParams::beta)
      .def_readonly("omega2", &ChannelParams::omega2);

  py::class_<Kriging> kriging(m, "Kriging", "Eq. (4) prediction conditioned on SNR samples");
  kriging
      .def(py::init([](PointsRef X, VectorRef y, const ChannelParams& p, double bx, double by,
                       double bh) { return Kriging(X, y, p, make_base(bx, by, bh)); }),
           py::arg("X"), py::arg("y"), py::arg("params"), py::arg("base_x"), py::arg("base_y"),
           py::arg("base_height"), py::call_guard<py::gil_scoped_release>());
  kriging
      .def_property_readonly("size", &Kriging::size);
  def_predictor_methods(kriging);

  py::class_<Likelihood>(m, "Likelihood", "Gaussian log-likelihood of SNR samples")
      .def(py::init([](PointsRef X, VectorRef y, double bx, double by, double bh) {
             return Likelihood(X, y, make_base(bx, by, bh));
           }),
           py::arg("X"), py::arg("y"), py::arg("base_x"), py::arg("base_y"),
           py::arg("base_height"), py::call_guard<py::gil_scoped_release>())
      .def(
          "profiled",
          [](const Likelihood& l, const Eigen::Vector3d& theta) {
            Eigen::Vector3d g;
            Eigen::Vector2d t;
            double v;
            {
              py::gil_scoped_release nogil;
              v = l.profiled(theta, &g, &t);
            }
            return py::make_tuple(v, g, t);
          },
          py::arg("theta"), "(loglik, grad, trend) at theta = log(zeta2, beta, omega2)")
      .def(
          "full",
          [](const Likelihood& l, const ChannelParams& p) {
            Vector5 g;
            double v;
            {
              py::gil_scoped_release nogil;
              v = l.full(p, &g);
            }
            return py::make_tuple(v, g);
          },
          py::arg("params"), "(loglik, grad in K_PL, n_PL, zeta2, beta, omega2)");

  m.def(
      "fit_mle",
      [](PointsRef X, VectorRef y, double bx, double by, double bh, int n_starts,
         int max_evaluations, double xtol_rel, const Eigen::Vector3d& lower,
         const Eigen::Vector3d& upper, const Eigen::Vector3d& start) {
        MleOptions o;
        o.start = start;
        o.n_starts = n_starts;
        o.max_evaluations = max_evaluations;
        o.xtol_rel = xtol_rel;
        o.bounds.lower = lower;
        o.bounds.upper = upper;
        FitResult r;
        {
          py::gil_scoped_release nogil;
          r = fit_mle(X, y, make_base(bx, by, bh), o);
        }
        return py::make_tuple(r.params, report_dict(r.report));
      },
      py::arg("X"), py::arg("y"), py::arg("base_x"), py::arg("base_y"), py::arg("base_height"),
      py::arg("n_starts"), py::arg("max_evaluations"), py::arg("xtol_rel"), py::arg("lower"),
      py::arg("upper"),
      py::arg("start") = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()),
      "Maximum-likelihood channel fit: (params, report); start: a warm start (zeta2, beta, "
      "omega2) tried first, NaN for none");
  m.def(
      "fit_wls",
      [](PointsRef X, VectorRef y, double bx, double by, double bh, int n_bins,
         double max_distance, int min_pairs) {
        WlsOptions o;
        o.n_bins = n_bins;
        o.max_distance = max_distance;
        o.min_pairs = min_pairs;
        FitResult r;
        {
          py::gil_scoped_release nogil;
          r = fit_wls(X, y, make_base(bx, by, bh), o);
        }
        return py::make_tuple(r.params, report_dict(r.report));
      },
      py::arg("X"), py::arg("y"), py::arg("base_x"), py::arg("base_y"), py::arg("base_height"),
      py::arg("n_bins"), py::arg("max_distance"), py::arg("min_pairs"),
      "The authors' weighted least-squares channel fit: (params, report)");
}
