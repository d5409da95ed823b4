#pragma once
/// @brief Channel learning from SNR samples: joint maximum likelihood (NLopt) and the
/// authors' weighted least squares of the binned residual correlation (refs [15], [18]).
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "commfield/likelihood.hpp"

namespace commfield {

/// @brief What a fit did. Standard errors are NaN for parameters at a bound or when the
/// information matrix is not positive definite.
struct FitReport {
  std::string method;
  double log_likelihood = 0.0;
  int n_evaluations = 0;
  bool converged = false;
  std::vector<std::string> bounds_binding;  // names of the parameters at a bound
  std::string message;
  /// (K_PL, n_PL, c_1 .. c_k, zeta2, beta, omega2): 5 + k entries.
  Vector stderr_ = Vector::Constant(5, std::numeric_limits<double>::quiet_NaN());
};

struct FitResult {
  ChannelParams params;
  FitReport report;
};

/// Box for (zeta2, beta, omega2). A non-finite or non-positive entry means "from the
/// data": zeta2 in [1e-4, 1e3] s2, beta in [1e-3, 1e2] L, omega2 in [1e-6, 10] s2, with
/// s2 the OLS residual variance and L the largest distance between samples.
struct CovarianceBounds {
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
};

struct MleOptions {
  /// Starting points (the WLS estimate is one of them). Each gets a short L-BFGS run (30
  /// evaluations, on a strided subsample of 400 when M > 400) on the likelihood with zeta2
  /// profiled out (Likelihood::concentrated), in parallel over the cores. The rule: every
  /// start that runs is polished on all the data by Newton's method with the exact Hessian
  /// (a start whose explored point lies within 1e-2 in every log-parameter of one that
  /// explored at least as high is in that one's basin and is not polished again), and the
  /// best polished optimum wins (optima within 1e-9 of it, relative, are one optimum found
  /// twice: of those, the one that explored highest). When any polished basin would end
  /// with zeta2 or omega2 at a bound (its point, or a Newton iterate, outside their box) or
  /// its Newton fails, the box search of ln(zeta2, beta, omega2) runs every start too, each
  /// distinct basin polished by L-BFGS then BOBYQA if its gradient is not small; its best
  /// replaces the fast path's only when higher by more than 1e-9 of |ll|. Each start's polish depends on that start alone,
  /// so more starts never end lower (to the polishes' stopping tolerance): every start >=
  /// screened >= one start. `python bench/bench_multistart.py 200 40` measures how often
  /// the starts beyond the first pay (the README's channel-learning section says what it
  /// found), hence the screen (screen_starts).
  int n_starts = 4;
  /// Run the starts beyond the first only where they pay: when the first start's
  /// fast-path optimum has a nugget share omega2 / (zeta2 + omega2) of at least 0.25 or a
  /// beta below the samples' median nearest-neighbour distance; when its explored point is
  /// not interior (zeta2 or omega2 at a bound) the box search runs every start without the
  /// other fast-path runs. The screen decides which starts run, never which polished one
  /// wins. false: every start always runs, on both paths.
  bool screen_starts = true;
  int max_evaluations = 500;  ///< per local optimisation
  double xtol_rel = 1e-8;
  CovarianceBounds bounds;
  /// A warm start (zeta2, beta, omega2): when all are finite and > 0 it is the first
  /// starting point (clipped into the box), before the WLS estimate.
  Eigen::Vector3d start = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
};

struct WlsOptions {
  int n_bins = 20;              ///< distance bins for r-hat(d)
  double max_distance = 0.0;    ///< largest lag used; <= 0: half the largest sample distance
  int min_pairs = 10;           ///< bins with fewer pairs are skipped
};

/// @brief Maximum likelihood of (K_PL, n_PL, zeta2, beta, omega2), trend by GLS; with
/// covariates (trend.hpp) also their coefficients, params.trend_extra (GLS as well).
FitResult fit_mle(PointsRef X, VectorRef y, const Base& base, const MleOptions& opt = {},
                  std::shared_ptr<const TrendCovariates> covariates = nullptr);
/// @brief The authors' estimator: OLS trend (path loss and covariates), then WLS of
/// ln r(d) = ln zeta2 - d / beta.
FitResult fit_wls(PointsRef X, VectorRef y, const Base& base, const WlsOptions& opt = {},
                  std::shared_ptr<const TrendCovariates> covariates = nullptr);

/// @brief Standard errors from the observed information (the analytic Hessian,
/// Likelihood::observed_information) of the full likelihood, in its parameter order
/// (lik.n_params() entries); entries in `fixed` are left NaN.
Vector standard_errors(const Likelihood& lik, const ChannelParams& p,
                       const std::vector<bool>& fixed, std::string* message = nullptr);

}  // namespace commfield
