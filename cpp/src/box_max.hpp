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

/// A maximum found in N dimensions (N = 3: the log covariance parameters; N = 2: the
/// concentrated likelihood's (ln beta, ln r) with zeta2 profiled out).
template <int N>
struct BoxMaximumN {
  Eigen::Matrix<double, N, 1> theta;  ///< the best point evaluated (log parameters)
  double ll;                          ///< its value
  nlopt::result code;                 ///< NLopt's stop reason (FAILURE when it threw)
  bool threw;                         ///< NLopt stopped with an exception (other than roundoff)
  bool failed;                        ///< it threw, or no evaluated point was finite
  int evaluations;
};
using BoxMaximum = BoxMaximumN<3>;

/// f(theta, grad) -> the log-likelihood at theta, filling grad when it is not null (only
/// gradient-based algorithms ask). A non-finite value counts as a wall (-1e300). Returns
/// the best point evaluated, which after a failure can differ from where NLopt stopped.
/// std::bad_alloc propagates; other exceptions inside NLopt mark the result failed.
template <int N>
using LogLikelihoodN =
    std::function<double(const Eigen::Matrix<double, N, 1>&, Eigen::Matrix<double, N, 1>*)>;
using LogLikelihood = LogLikelihoodN<3>;
template <int N>
BoxMaximumN<N> maximise(const LogLikelihoodN<N>& f, nlopt::algorithm algorithm,
                        const Eigen::Matrix<double, N, 1>& start,
                        const Eigen::Matrix<double, N, 1>& lo,
                        const Eigen::Matrix<double, N, 1>& hi, const BoxSettings& settings);
extern template BoxMaximumN<2> maximise<2>(const LogLikelihoodN<2>&, nlopt::algorithm,
                                           const Eigen::Vector2d&, const Eigen::Vector2d&,
                                           const Eigen::Vector2d&, const BoxSettings&);
extern template BoxMaximumN<3> maximise<3>(const LogLikelihoodN<3>&, nlopt::algorithm,
                                           const Eigen::Vector3d&, const Eigen::Vector3d&,
                                           const Eigen::Vector3d&, const BoxSettings&);

}  // namespace commfield::detail
