#pragma once
// Private: maximising a profiled log-likelihood over the three log covariance parameters
// (log zeta2, log beta, log omega2) inside a box with NLopt, shared by the dense fit
// (learning.cpp) and the tapered one (sparse.cpp).
#include <functional>
#include <vector>

#include <nlopt.hpp>

#include "commfield/learning.hpp"

namespace commfield::detail {

/// Every stride-th sample, stride = ceil(M / size): at most `size` of them, evenly spread
/// over the sample order.
struct Subsample {
  Points X;
  Vector y;
};
Subsample strided(const PointsRef& X, const VectorRef& y, Eigen::Index size);

/// Names of the covariance parameters, in order.
inline constexpr const char* kCovNames[3] = {"zeta2", "beta", "omega2"};

/// The search box (natural units): the given bounds where finite and positive, else the
/// data-scaled defaults of CovarianceBounds (s2: the OLS residual variance, diameter: the
/// largest distance between samples). Throws std::invalid_argument unless lower < upper.
void resolve_bounds(const CovarianceBounds& b, double s2, double diameter, Eigen::Vector3d& lo,
                    Eigen::Vector3d& hi);

struct BoxSettings {
  int max_evaluations = 500;
  double xtol_rel = 1e-8;
  double xtol_abs = 0.0;              ///< 0: not used
  double ftol_abs = 0.0;              ///< 0: not used
  std::vector<double> initial_step;   ///< empty: NLopt's own
  int vector_storage = 0;             ///< L-BFGS memory; 0: NLopt's own
};

struct BoxMaximum {
  Eigen::Vector3d theta;  ///< the best point evaluated (log parameters)
  double ll;              ///< its value
  nlopt::result code;     ///< NLopt's stop reason (FAILURE when it threw)
  bool threw;             ///< NLopt stopped with an exception (other than roundoff)
  bool failed;            ///< it threw, or no evaluated point was finite
  int evaluations;
};

/// f(theta, grad) -> the log-likelihood at theta, filling grad when it is not null (only
/// gradient-based algorithms ask). A non-finite value counts as a wall (-1e300). Returns
/// the best point evaluated, which after a failure can differ from where NLopt stopped.
/// std::bad_alloc propagates; other exceptions inside NLopt mark the result failed.
using LogLikelihood = std::function<double(const Eigen::Vector3d&, Eigen::Vector3d*)>;
BoxMaximum maximise(const LogLikelihood& f, nlopt::algorithm algorithm,
                    const Eigen::Vector3d& start, const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi, const BoxSettings& settings);

}  // namespace commfield::detail
