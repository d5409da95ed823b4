// commfield._core's channel learning: the dense and tapered likelihoods, the fits (MLE, WLS,
// tapered MLE) with their options and reports, and the taper helpers. Conversion only; the
// numerics and the checks are in cpp/.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>

#include "commfield/learning.hpp"
#include "commfield/likelihood.hpp"
#include "commfield/sparse.hpp"
#include "commfield/trend.hpp"
#include "commfield/validation.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;
using commfield::bindings::def_fields;
using commfield::bindings::released;

namespace {

void register_likelihoods(py::module_& m) {
  py::class_<Likelihood>(m, "Likelihood", "Gaussian log-likelihood of SNR samples")
      .def(py::init([](PointsRef X, VectorRef y, const Base& b,
                       const bindings::OptionalCovariates& c) {
             return std::make_unique<Likelihood>(X, y, b, bindings::covariates_of(c));
           }),
           py::arg("X"), py::arg("y"), py::arg("base"), py::arg("covariates") = py::none(),
           py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("trend_size", &Likelihood::trend_size, "2 + k")
      .def_property_readonly("gamma", &Likelihood::gamma, "the trend's columns at the samples")
      .def(
          "profiled",
          [](const Likelihood& l, const Eigen::Vector3d& theta) {
            bindings::require_log_parameters(theta, "theta", "log(zeta2, beta, omega2)", 1);
            Eigen::Vector3d g;
            Vector t;
            const double v = released([&] { return l.profiled(theta, &g, &t); });
            return py::make_tuple(
                bindings::log_likelihood(v, "theta = " + bindings::tuple_text(theta)), g, t);
          },
          py::arg("theta"),
          "(loglik, grad, trend (K_PL, n_PL, c...)) at theta = log(zeta2, beta, omega2)")
      .def(
          "concentrated",
          [](const Likelihood& l, const Eigen::Vector2d& eta, int order) {
            bindings::require_log_parameters(eta, "eta", "log(beta, omega2 / zeta2)", 0);
            const ConcentratedPoint c = released([&] { return l.concentrated(eta, order); });
            py::dict d;
            d["log_likelihood"] =
                bindings::log_likelihood(c.log_likelihood, "eta = " + bindings::tuple_text(eta));
            d["zeta2"] = c.zeta2;
            d["trend"] = c.trend;
            d["gradient"] = c.gradient;
            d["hessian"] = c.hessian;
            d["information"] = c.information;
            return d;
          },
          py::arg("eta"), py::arg("order") = 2,
          "zeta2 and the trend profiled out at eta = log(beta, omega2 / zeta2): dict of "
          "log_likelihood, zeta2, trend, gradient and hessian in eta (order >= 1, 2), "
          "information of full at the profiled point (order 2)")
      .def(
          "full",
          [](const Likelihood& l, const ChannelParams& p) {
            Vector g;
            const double v = released([&] { return l.full(p, &g); });
            return py::make_tuple(bindings::log_likelihood(v, bindings::params_text(p)), g);
          },
          py::arg("params"), "(loglik, grad in K_PL, n_PL, c..., zeta2, beta, omega2)")
      .def(
          "observed_information",
          [](const Likelihood& l, const ChannelParams& p) {
            return released([&] { return l.observed_information(p); });
          },
          py::arg("params"), "minus the Hessian of full in (K_PL, n_PL, c..., zeta2, beta, omega2)");

  py::class_<SparseLikelihood>(m, "SparseLikelihood",
                               "Gaussian log-likelihood with a tapered sparse covariance (CHOLMOD)")
      .def(py::init<PointsRef, VectorRef, const Base&, double>(), py::arg("X"), py::arg("y"),
           py::arg("base"), py::arg("taper_range"), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("size", &SparseLikelihood::size)
      .def_property_readonly("taper_range", &SparseLikelihood::taper_range)
      .def_property_readonly("nnz", &SparseLikelihood::nnz)
      .def_property_readonly("factor_nnz", &SparseLikelihood::factor_nnz)
      .def(
          "profiled",
          [](const SparseLikelihood& l, const Eigen::Vector3d& theta) {
            bindings::require_log_parameters(theta, "theta", "log(zeta2, beta, omega2)", 1);
            Eigen::Vector2d t;
            Eigen::Matrix2d c;
            const double v = released([&] { return l.profiled(theta, &t, &c); });
            return py::make_tuple(
                bindings::log_likelihood(v, "theta = " + bindings::tuple_text(theta)), t, c);
          },
          py::arg("theta"),
          "(loglik, trend, trend covariance) at theta = log(zeta2, beta, omega2)")
      .def(
          "full",
          [](const SparseLikelihood& l, const ChannelParams& p) {
            const double v = released([&] { return l.full(p); });
            return bindings::log_likelihood(v, bindings::params_text(p));
          },
          py::arg("params"), "log-likelihood at all five parameters");

  m.def(
      "wendland_taper",
      [](double h, double theta) {
        require_nonnegative("h", h);
        require_positive("theta", theta);
        return wendland_taper(h, theta);
      },
      py::arg("h"), py::arg("theta"),
        "Wendland's taper (1 - h/theta)_+^4 (1 + 4 h/theta)");
  m.def("suggest_taper_range", &suggest_taper_range, py::arg("X"), py::arg("n_neighbours"),
        py::call_guard<py::gil_scoped_release>(),
        "Median distance from a sample to its n-th nearest other sample (m)");
}

void register_options(py::module_& m) {
  py::class_<CovarianceBounds> bounds(
      m, "CovarianceBounds",
      "Search box of (zeta2, beta, omega2); a NaN or non-positive entry: from the data");
  bounds.def_readwrite("lower", &CovarianceBounds::lower)
      .def_readwrite("upper", &CovarianceBounds::upper);
  def_fields(bounds);

  py::class_<MleOptions> mle(m, "MleOptions", "Options of fit_mle");
  mle.def_readwrite("n_starts", &MleOptions::n_starts, "starting points (the WLS estimate is one)")
      .def_readwrite("screen_starts", &MleOptions::screen_starts,
                     "run the starts beyond the first only where they pay (see fit_mle)")
      .def_readwrite("max_evaluations", &MleOptions::max_evaluations, "per local optimisation")
      .def_readwrite("xtol_rel", &MleOptions::xtol_rel)
      .def_readwrite("bounds", &MleOptions::bounds)
      .def_readwrite("start", &MleOptions::start,
                     "a warm start (zeta2, beta, omega2) tried first; NaN: none");
  def_fields(mle);

  py::class_<WlsOptions> wls(m, "WlsOptions", "Options of fit_wls");
  wls.def_readwrite("n_bins", &WlsOptions::n_bins, "distance bins")
      .def_readwrite("max_distance", &WlsOptions::max_distance,
                     "largest lag (m); <= 0: half the largest sample distance")
      .def_readwrite("min_pairs", &WlsOptions::min_pairs, "bins with fewer pairs are skipped");
  def_fields(wls);

  py::class_<SparseMleOptions> sparse(m, "SparseMleOptions", "Options of fit_mle_sparse");
  sparse
      .def_readwrite("taper_range", &SparseMleOptions::taper_range,
                     "taper range (m); <= 0: from the data")
      .def_readwrite("taper_neighbours", &SparseMleOptions::taper_neighbours)
      .def_readwrite("explore_size", &SparseMleOptions::explore_size,
                     "samples of the dense start's strided subsample")
      .def_readwrite("n_starts", &SparseMleOptions::n_starts)
      .def_readwrite("max_evaluations", &SparseMleOptions::max_evaluations)
      .def_readwrite("xtol_rel", &SparseMleOptions::xtol_rel)
      .def_readwrite("bounds", &SparseMleOptions::bounds);
  def_fields(sparse);
}

void register_reports(py::module_& m) {
  py::class_<FitReport>(m, "FitReport", "What a fit did")
      .def_readonly("method", &FitReport::method)
      .def_readonly("log_likelihood", &FitReport::log_likelihood)
      .def_readonly("n_evaluations", &FitReport::n_evaluations)
      .def_readonly("converged", &FitReport::converged)
      .def_readonly("bounds_binding", &FitReport::bounds_binding,
                    "names of the parameters at a bound")
      .def_readonly("message", &FitReport::message)
      .def_readonly("stderr", &FitReport::stderr_,
                    "standard errors of (K_PL, n_PL, c..., zeta2, beta, omega2); NaN: not "
                    "available");

  py::class_<FitResult>(m, "FitResult", "A fit's parameters and report")
      .def_readonly("params", &FitResult::params)
      .def_readonly("report", &FitResult::report);

  py::class_<SparseFitResult, FitResult>(m, "SparseFitResult", "A tapered fit and its taper")
      .def_readonly("taper_range", &SparseFitResult::taper_range, "theta (m)")
      .def_readonly("start_beta", &SparseFitResult::start_beta,
                    "beta of the dense subsample MLE the search started from")
      .def_readonly("nnz", &SparseFitResult::nnz, "stored entries of the lower triangle of U")
      .def_readonly("factor_nnz", &SparseFitResult::factor_nnz,
                    "entries of its Cholesky factor");
}

}  // namespace

void register_learning(py::module_& m) {
  register_likelihoods(m);
  register_options(m);
  register_reports(m);
  m.def(
      "fit_mle",
      [](PointsRef X, VectorRef y, const Base& b, const MleOptions& o,
         const bindings::OptionalCovariates& c) { return fit_mle(X, y, b, o, bindings::covariates_of(c)); },
      py::arg("X"), py::arg("y"), py::arg("base"),
      py::arg_v("options", MleOptions{}, "MleOptions()"), py::arg("covariates") = py::none(),
      py::call_guard<py::gil_scoped_release>(),
      "Maximum-likelihood channel fit (Eq. 4's parameters, trend by GLS)");
  m.def(
      "fit_wls",
      [](PointsRef X, VectorRef y, const Base& b, const WlsOptions& o,
         const bindings::OptionalCovariates& c) { return fit_wls(X, y, b, o, bindings::covariates_of(c)); },
      py::arg("X"), py::arg("y"), py::arg("base"),
      py::arg_v("options", WlsOptions{}, "WlsOptions()"), py::arg("covariates") = py::none(),
      py::call_guard<py::gil_scoped_release>(), "The authors' weighted least-squares channel fit");
  m.def("fit_mle_sparse", &fit_mle_sparse, py::arg("X"), py::arg("y"), py::arg("base"),
        py::arg_v("options", SparseMleOptions{}, "SparseMleOptions()"),
        py::call_guard<py::gil_scoped_release>(),
        "Maximum tapered-likelihood channel fit");
}
