#include "commfield/learning.hpp"
#include "commfield/sparse.hpp"  // suggest_taper_range: the nearest-neighbour distance

#include "box_max.hpp"
#include "lapack.hpp"

#include <algorithm>
#include <exception>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>
#include <nlopt.hpp>
#include <sstream>
#include <stdexcept>
#include <functional>
#include <utility>

#include <Eigen/Dense>

namespace commfield {

namespace {

using detail::kCovNames;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr Eigen::Index kExploreSize = 400;  // samples used to explore the starting points

double residual_variance(const Likelihood& lik) {
  Vector res;
  lik.ols_coefficients(&res);
  const double s2 = res.squaredNorm() / std::max<Eigen::Index>(1, res.size() - lik.trend_size());
  if (!(s2 > 0.0))
    throw std::invalid_argument(
        "the samples have no variation about the path-loss trend: nothing to learn about "
        "shadowing");
  return s2;
}

// Projected gradient: components that push out through an active bound do not count.
double projected_gradient_norm(const Eigen::Vector3d& g, const Eigen::Vector3d& th,
                               const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  double n = 0;
  for (int k = 0; k < 3; ++k) {
    const bool at_lo = th(k) <= lo(k) + 1e-7, at_hi = th(k) >= hi(k) - 1e-7;
    if ((at_lo && g(k) < 0) || (at_hi && g(k) > 0)) continue;
    n = std::max(n, std::abs(g(k)));
  }
  return n;
}

// One local run of L-BFGS (with the analytic gradient) or BOBYQA on lik's profiled
// log-likelihood.
detail::BoxMaximum local_opt(const Likelihood& lik, nlopt::algorithm alg,
                             const Eigen::Vector3d& start, const Eigen::Vector3d& lo,
                             const Eigen::Vector3d& hi, int maxeval, double xtol) {
  detail::BoxSettings s;
  s.max_evaluations = maxeval;
  s.xtol_rel = xtol;
  s.ftol_abs = 1e-10;
  if (alg == nlopt::LD_LBFGS) s.vector_storage = 10;
  if (alg == nlopt::LN_BOBYQA) s.initial_step.assign(3, 0.5);
  const detail::LogLikelihood f = [&lik](const Eigen::Vector3d& th, Eigen::Vector3d* g) {
    return lik.profiled(th, g);
  };
  return detail::maximise<3>(f, alg, start, lo, hi, s);
}

// A short L-BFGS run on lik's concentrated log-likelihood (zeta2 profiled out) in
// eta = (ln beta, ln r).
detail::BoxMaximumN<2> local_opt_concentrated(const Likelihood& lik, const Eigen::Vector2d& start,
                                              const Eigen::Vector2d& lo,
                                              const Eigen::Vector2d& hi, int maxeval,
                                              double xtol, double ftol) {
  detail::BoxSettings s;
  s.max_evaluations = maxeval;
  s.xtol_rel = xtol;
  s.ftol_abs = ftol;
  s.vector_storage = 10;
  const detail::LogLikelihoodN<2> f = [&lik](const Eigen::Vector2d& eta, Eigen::Vector2d* g) {
    const ConcentratedPoint c = lik.concentrated(eta, g ? 1 : 0);
    if (g) *g = c.gradient;
    return c.log_likelihood;
  };
  return detail::maximise<2>(f, nlopt::LD_LBFGS, start.cwiseMax(lo).cwiseMin(hi), lo, hi, s);
}

struct NewtonResult {
  ConcentratedPoint point;  // the last accepted point, with its Hessian and information
  Eigen::Vector2d eta;
  bool converged = false;
  int evaluations = 0;
};

// Whether eta with its profiled zeta2 lies strictly inside the box of ln(zeta2, beta, omega2).
using InBox = std::function<bool(const Eigen::Vector2d& eta, double zeta2)>;

// Newton's method with the exact Hessian on the concentrated log-likelihood, inside the box
// [lo, hi] in eta, from `start`. Each step is -H^{-1} g with H's eigenvalues made negative
// (an ascent direction where the surface is not concave), at most 2 in ln units, cut by 4
// until the log-likelihood does not fall; components pushing out through an active bound
// are dropped; it stops (not converged) at a point outside `inside`. Converged when the step's first-order gain g^T d (twice the quadratic
// model's) is below 1e-8: the log-likelihood is then within about 5e-9 of the maximum
// (the convergence is quadratic, the step would gain about g^T d / 2).
NewtonResult newton_concentrated(const Likelihood& lik, const Eigen::Vector2d& start,
                                 const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                                 int max_evaluations, const InBox& inside) {
  NewtonResult r;
  r.eta = start.cwiseMax(lo).cwiseMin(hi);
  r.point = lik.concentrated(r.eta, 2);
  r.evaluations = 1;
  while (r.evaluations < max_evaluations) {
    const ConcentratedPoint& p = r.point;
    if (!std::isfinite(p.log_likelihood) || !p.gradient.allFinite() || !p.hessian.allFinite())
      return r;
    if (!inside(r.eta, p.zeta2)) return r;  // heading for a bound of zeta2 or omega2
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(p.hessian);
    Eigen::Vector2d ev = es.eigenvalues();
    const double floor = 1e-10 * std::max(1.0, ev.cwiseAbs().maxCoeff());
    for (int k = 0; k < 2; ++k) ev(k) = -std::max(std::abs(ev(k)), floor);
    Eigen::Vector2d d =
        -es.eigenvectors() * (es.eigenvectors().transpose() * p.gradient).cwiseQuotient(ev);
    for (int k = 0; k < 2; ++k)
      if ((r.eta(k) <= lo(k) && d(k) < 0) || (r.eta(k) >= hi(k) && d(k) > 0)) d(k) = 0;
    const double gain = p.gradient.dot(d);
    if (gain <= 1e-8) {
      r.converged = true;
      return r;
    }
    double step = std::min(1.0, 2.0 / d.cwiseAbs().maxCoeff());
    bool moved = false;
    while (!moved && step > 1e-6 && r.evaluations < max_evaluations) {
      const Eigen::Vector2d trial = (r.eta + step * d).cwiseMax(lo).cwiseMin(hi);
      ConcentratedPoint c = lik.concentrated(trial, 2);
      ++r.evaluations;
      if (std::isfinite(c.log_likelihood) && c.log_likelihood >= p.log_likelihood) {
        r.point = std::move(c);
        r.eta = trial;
        moved = true;
      }
      step *= 0.25;
    }
    if (!moved) {
      r.converged = gain < 1e-6;  // no step gains: at the optimum to within rounding
      return r;
    }
  }
  return r;
}

Eigen::Vector3d clip(const Eigen::Vector3d& v, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  return v.cwiseMax(lo).cwiseMin(hi);
}

// f(0), ..., f(n - 1), in parallel over the cores when `parallel` and n > 1, else in this
// thread outside any parallel region (so that the BLAS and the likelihood's own loops
// inside f may use every core). f must not throw.
template <class F>
void for_each_index(int n, bool parallel, const F& f) {
  if (parallel && n > 1) {
#pragma omp parallel for schedule(dynamic, 1)
    for (int k = 0; k < n; ++k) f(k);
  } else {
    for (int k = 0; k < n; ++k) f(k);
  }
}

}  // namespace

namespace {

// Standard errors from an observed information `info` (all parameters), `fixed` left NaN.
Vector errors_from_information(const Matrix& info, const std::vector<bool>& fixed,
                               std::string* message) {
  const int np = static_cast<int>(info.rows());
  Vector se = Vector::Constant(np, kNaN);
  std::vector<int> free;
  for (int k = 0; k < np; ++k)
    if (!fixed[k]) free.push_back(k);
  if (free.empty()) return se;
  const int nf = static_cast<int>(free.size());
  Matrix h(nf, nf);
  for (int a = 0; a < nf; ++a)
    for (int b = 0; b < nf; ++b) h(b, a) = info(free[b], free[a]);
  Eigen::LLT<Matrix> llt(h);
  if (!h.allFinite() || llt.info() != Eigen::Success) {
    if (message) *message += " observed information not positive definite: no standard errors;";
    return se;
  }
  const Matrix cov = llt.solve(Matrix::Identity(nf, nf));
  for (int a = 0; a < nf; ++a) se(free[a]) = std::sqrt(cov(a, a));
  return se;
}

}  // namespace

Vector standard_errors(const Likelihood& lik, const ChannelParams& p,
                       const std::vector<bool>& fixed, std::string* message) {
  const int np = lik.n_params();
  if (static_cast<int>(fixed.size()) != np)
    throw std::invalid_argument("standard_errors: `fixed` needs one flag per parameter");
  if (std::all_of(fixed.begin(), fixed.end(), [](bool f) { return f; }))
    return Vector::Constant(np, kNaN);
  // analytic: no finite differences
  return errors_from_information(lik.observed_information(p), fixed, message);
}

namespace {

// Where a local search of the covariance parameters ended.
struct Optimum {
  Eigen::Vector3d theta;  // ln(zeta2, beta, omega2)
  double ll = -std::numeric_limits<double>::infinity();
  Eigen::Vector3d grad;   // of the profiled log-likelihood in theta
  Vector trend;
  Matrix information;     // of `full` at the optimum; empty: not computed yet
  bool failed = true;
};

// The box of eta = (ln beta, ln r), r = omega2 / zeta2, spanned by that of ln(zeta2, beta,
// omega2).
std::pair<Eigen::Vector2d, Eigen::Vector2d> eta_box(const Eigen::Vector3d& llo,
                                                    const Eigen::Vector3d& lhi) {
  return {Eigen::Vector2d(llo(1), llo(2) - lhi(0)), Eigen::Vector2d(lhi(1), lhi(2) - llo(0))};
}

// Where the starts beyond the first were measured to pay (bench/bench_multistart.py): an
// optimum the nugget dominates, or one whose correlation length is below the samples'
// spacing, can hide a better basin. Elsewhere the first start's fast-path optimum stands.
constexpr double kSettledNuggetShare = 0.25;

// `ratio` = omega2 / zeta2: the nugget share is ratio / (1 + ratio).
bool settled(double beta, double ratio, double spacing) {
  return ratio / (1.0 + ratio) < kSettledNuggetShare && beta >= spacing;
}

using ConcentratedRun = detail::BoxMaximumN<2>;

// Short loose L-BFGS runs in eta = (ln beta, ln r) of the likelihood with zeta2 profiled
// out (Likelihood::concentrated), one per start, on `explore`, in parallel: each only has to
// find its basin (Newton's method polishes the best).
// With `warm_first`, the first start is a warm start (MleOptions::start): the caller's
// estimate of the optimum, taken as its own basin's point without a search (one evaluation),
// for Newton's method to polish.
std::vector<ConcentratedRun> explore_concentrated(const Likelihood& explore,
                                                  const std::vector<Eigen::Vector3d>& starts,
                                                  const Eigen::Vector2d& elo,
                                                  const Eigen::Vector2d& ehi,
                                                  const MleOptions& opt, bool warm_first) {
  const int ns = static_cast<int>(starts.size());
  std::vector<ConcentratedRun> runs(
      ns, {Eigen::Vector2d::Zero(), -std::numeric_limits<double>::infinity(), nlopt::FAILURE,
           false, true, 0});
  std::vector<std::exception_ptr> errors(ns);
#pragma omp parallel for schedule(dynamic, 1) if (ns > 1 && explore.size() < lapack::kSerialSize)
  for (int k = 0; k < ns; ++k) {
    try {
      const Eigen::Vector2d eta =
          Eigen::Vector2d(starts[k](1), starts[k](2) - starts[k](0)).cwiseMax(elo).cwiseMin(ehi);
      if (k == 0 && warm_first) {
        const double ll = explore.concentrated(eta, 0).log_likelihood;
        runs[k] = {eta, ll, nlopt::SUCCESS, false, !std::isfinite(ll), 1};
        continue;
      }
      runs[k] = local_opt_concentrated(explore, eta, elo, ehi, std::min(30, opt.max_evaluations),
                                       1e-3, 1e-6);
    } catch (...) {
      errors[k] = std::current_exception();
    }
  }
  for (int k = 0; k < ns; ++k)
    if (errors[k]) std::rethrow_exception(errors[k]);
  return runs;
}

// ln(zeta2, beta, omega2) of eta = (ln beta, ln r) and zeta2.
Eigen::Vector3d theta_of(const Eigen::Vector2d& eta, double zeta2) {
  const double lz = std::log(zeta2);
  return Eigen::Vector3d(lz, eta(0), eta(1) + lz);
}

// Strictly inside the box of ln(zeta2, beta, omega2) (not at a bound, to 1e-6 relative).
bool in_box(const Eigen::Vector2d& eta, double zeta2, const Eigen::Vector3d& llo,
            const Eigen::Vector3d& lhi) {
  if (!(zeta2 > 0.0) || !std::isfinite(zeta2)) return false;
  const Eigen::Vector3d th = theta_of(eta, zeta2);
  for (int k = 0; k < 3; ++k) {
    const double tol = 1e-6 * std::max(1.0, std::abs(llo(k)));
    if (!(th(k) > llo(k) + tol && th(k) < lhi(k) - tol)) return false;
  }
  return true;
}

// Fast path: Newton's method with the exact Hessian on all the data from one explored
// run. Its optimum is the 3-D one when zeta2 and omega2 end strictly inside their bounds;
// otherwise (or when Newton does not converge) `failed` is set: that basin's optimum is for
// the box search below.
Optimum polish_concentrated(const Likelihood& lik, const Likelihood& explore,
                            const ConcentratedRun& run, const Eigen::Vector3d& llo,
                            const Eigen::Vector3d& lhi, const MleOptions& opt,
                            int& evaluations) {
  Optimum out;
  if (run.failed) return out;
  const auto [elo, ehi] = eta_box(llo, lhi);
  const InBox inside = [&](const Eigen::Vector2d& eta, double zeta2) {
    return in_box(eta, zeta2, llo, lhi);
  };
  // The basin's point is outside the box already: its optimum is at a bound.
  const Eigen::Vector2d eta0 = run.theta;
  ++evaluations;
  if (!inside(eta0, explore.concentrated(eta0, 0).zeta2)) return out;
  const NewtonResult nr =
      newton_concentrated(lik, eta0, elo, ehi, opt.max_evaluations, inside);
  evaluations += nr.evaluations;
  const ConcentratedPoint& c = nr.point;
  if (!nr.converged || !inside(nr.eta, c.zeta2)) return out;
  out.theta = theta_of(nr.eta, c.zeta2);
  out.ll = c.log_likelihood;
  // d/d ln zeta2 at fixed omega2 is -d/d ln omega2 where d/d ln zeta2 at fixed r vanishes.
  out.grad << -c.gradient(1), c.gradient(0), c.gradient(1);
  out.trend = c.trend;
  out.information = c.information;
  out.failed = false;
  return out;
}

// Explored points closer than this in every log-parameter are taken as one basin: the
// later start is not polished again (its polish would end at the same optimum, to the
// polish's stopping tolerance).
constexpr double kSameBasin = 1e-2;
// Two optima whose log-likelihoods differ by less than this, relative, are one: the box
// search's L-BFGS stops within about this of the fast path's Newton optimum.
constexpr double kSameOptimum = 1e-9;

template <int N>
bool same_basin(const Eigen::Matrix<double, N, 1>& a, const Eigen::Matrix<double, N, 1>& b) {
  return ((a - b).cwiseAbs().array() < kSameBasin).all();
}

// The runs to polish among runs[from...]: every run that did not fail, less those in the
// basin of a run that explored at least as high (among `polished`, the runs polished
// before, and the new ones); `polished` is extended by the new ones. A basin's polish thus
// starts from its best explored point.
template <int N>
std::vector<int> distinct_runs(const std::vector<detail::BoxMaximumN<N>>& runs, std::size_t from,
                               std::vector<int>& polished) {
  std::vector<int> order;
  for (std::size_t k = from; k < runs.size(); ++k)
    if (!runs[k].failed) order.push_back(static_cast<int>(k));
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return runs[a].ll > runs[b].ll; });
  std::vector<int> out;
  for (int k : order) {
    const bool covered = std::any_of(polished.begin(), polished.end(), [&](int j) {
      return runs[j].ll >= runs[k].ll && same_basin<N>(runs[j].theta, runs[k].theta);
    });
    if (covered) continue;
    polished.push_back(k);
    out.push_back(k);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The best of `polished` (failed ones skipped), -1 if all failed. Optima within
// kSameOptimum of the highest are one optimum found twice (the polishes stop within about
// that of it): of those, the one whose run explored highest (`explored[k]`), ties to the
// earlier.
template <class Explored>
int best_polished(const std::vector<Optimum>& polished, const Explored& explored) {
  double top = -std::numeric_limits<double>::infinity();
  for (const Optimum& o : polished)
    if (!o.failed) top = std::max(top, o.ll);
  if (!std::isfinite(top)) return -1;
  const double cut = top - kSameOptimum * std::max(1.0, std::abs(top));
  int best = -1;
  for (int k = 0; k < static_cast<int>(polished.size()); ++k)
    if (!polished[k].failed && polished[k].ll >= cut &&
        (best < 0 || explored(k) > explored(best)))
      best = k;
  return best;
}

// One box run polished on all the data: L-BFGS from its explored point, then BOBYQA from
// there when the projected gradient is not small (> 1e-3).
struct BoxPolish {
  Optimum optimum;
  bool derivative_free = false;
  int evaluations = 0;
};

BoxPolish polish_box(const Likelihood& lik, detail::BoxMaximum best, bool subsampled,
                     const Eigen::Vector3d& llo, const Eigen::Vector3d& lhi,
                     const MleOptions& opt) {
  BoxPolish out;
  if (subsampled) best.ll = lik.profiled(best.theta);
  detail::BoxMaximum r = local_opt(lik, nlopt::LD_LBFGS, best.theta, llo, lhi,
                                   opt.max_evaluations, opt.xtol_rel);
  out.evaluations += r.evaluations;
  if (!r.failed && r.ll >= best.ll) best = r;
  Eigen::Vector3d g;
  double ll = lik.profiled(best.theta, &g);
  if (projected_gradient_norm(g, best.theta, llo, lhi) > 1e-3) {
    r = local_opt(lik, nlopt::LN_BOBYQA, best.theta, llo, lhi, opt.max_evaluations,
                  opt.xtol_rel);
    out.evaluations += r.evaluations;
    if (!r.failed && r.ll > best.ll) {
      best = r;
      out.derivative_free = true;
      ll = lik.profiled(best.theta, &g);
    }
  }
  Optimum& o = out.optimum;
  o.theta = best.theta;
  o.ll = ll;
  o.grad = g;
  lik.profiled(best.theta, nullptr, &o.trend);
  o.failed = false;
  return out;
}

// The search in the box of ln(zeta2, beta, omega2): short L-BFGS runs from every start on
// `explore`, then every distinct explored basin polished on all the data (polish_box); the
// best polished optimum wins, ties to the earlier start. For optima at a bound of zeta2 or
// omega2, and when the fast path fails.
Optimum fit_box(const Likelihood& lik, const Likelihood& explore, bool subsampled,
                const std::vector<Eigen::Vector3d>& starts, const Eigen::Vector3d& llo,
                const Eigen::Vector3d& lhi, const MleOptions& opt, int& evaluations,
                std::string& optimizer, std::string& message) {
  // The starts run in parallel, one BLAS thread each (the explored likelihood has at most
  // kExploreSize samples, below lapack::kSerialSize); each is polished on its own, so the
  // result does not depend on the threads.
  const int ns = static_cast<int>(starts.size());
  std::vector<detail::BoxMaximum> runs(
      ns, {Eigen::Vector3d::Zero(), -std::numeric_limits<double>::infinity(), nlopt::FAILURE,
           false, true, 0});
  std::vector<std::exception_ptr> errors(ns);
#pragma omp parallel for schedule(dynamic, 1) if (ns > 1 && explore.size() < lapack::kSerialSize)
  for (int k = 0; k < ns; ++k) {
    try {
      runs[k] = local_opt(explore, nlopt::LD_LBFGS, clip(starts[k], llo, lhi), llo, lhi,
                          std::min(30, opt.max_evaluations), 1e-4);
    } catch (...) {
      errors[k] = std::current_exception();
    }
  }
  for (int k = 0; k < ns; ++k) {
    if (errors[k]) std::rethrow_exception(errors[k]);
    evaluations += runs[k].evaluations;
  }
  std::vector<int> representatives;
  const std::vector<int> basins = distinct_runs<3>(runs, 0, representatives);
  if (basins.empty()) {
    // Every gradient-based start failed: derivative-free from the first start.
    message += " gradient-based starts failed;";
    detail::BoxMaximum r = local_opt(lik, nlopt::LN_BOBYQA, clip(starts[0], llo, lhi), llo, lhi,
                                     opt.max_evaluations, opt.xtol_rel);
    evaluations += r.evaluations;
    Optimum out;
    if (r.failed) return out;
    Eigen::Vector3d g;
    out.ll = lik.profiled(r.theta, &g);
    out.theta = r.theta;
    out.grad = g;
    lik.profiled(r.theta, nullptr, &out.trend);
    out.failed = false;
    optimizer = "LN_BOBYQA";
    message += " derivative-free fallback used;";
    return out;
  }
  const int nb = static_cast<int>(basins.size());
  std::vector<BoxPolish> polished(nb);
  errors.assign(nb, nullptr);
  for_each_index(nb, lik.size() < lapack::kSerialSize, [&](int b) {
    try {
      polished[b] = polish_box(lik, runs[basins[b]], subsampled, llo, lhi, opt);
    } catch (...) {
      errors[b] = std::current_exception();
    }
  });
  std::vector<Optimum> optima;
  for (int b = 0; b < nb; ++b) {
    if (errors[b]) std::rethrow_exception(errors[b]);
    evaluations += polished[b].evaluations;
    optima.push_back(polished[b].optimum);
  }
  const int w = best_polished(optima, [&](int b) { return runs[basins[b]].ll; });
  if (polished[w].derivative_free) {
    optimizer = "LN_BOBYQA";
    message += " derivative-free fallback used;";
  }
  return optima[w];
}

}  // namespace

namespace {
FitResult wls_on(const Likelihood& lik, const WlsOptions& opt, bool log_likelihood);
}  // namespace

FitResult fit_mle(PointsRef X, VectorRef y, const Base& base, const MleOptions& opt,
                  std::shared_ptr<const TrendCovariates> covariates) {
  if (opt.n_starts < 1) throw std::invalid_argument("n_starts must be at least 1");
  if (opt.max_evaluations < 10) throw std::invalid_argument("max_evaluations must be at least 10");
  const Likelihood lik(X, y, base, covariates);
  const double s2 = residual_variance(lik);
  const double diam = lik.diameter();
  Eigen::Vector3d lo, hi;
  detail::resolve_bounds(opt.bounds, s2, diam, lo, hi);
  const Eigen::Vector3d llo = lo.array().log(), lhi = hi.array().log();

  // Starting points: a warm start if given, the WLS estimate, then a spread over the box.
  std::vector<Eigen::Vector3d> starts;
  const bool warm = opt.start.allFinite() && (opt.start.array() > 0.0).all();
  if (warm) starts.emplace_back(opt.start.array().log());
  if (static_cast<int>(starts.size()) < opt.n_starts) {
    try {
      const FitResult w = wls_on(lik, WlsOptions{}, false);
      starts.emplace_back(std::log(w.params.zeta2), std::log(w.params.beta),
                          std::log(std::max(w.params.omega2, 0.05 * s2)));
    } catch (const std::exception&) {
    }
  }
  const double fallback[][3] = {{1.0, 0.2, 0.1}, {0.5, 0.05, 0.3}, {2.0, 1.0, 0.02},
                                {0.2, 0.01, 0.7}, {4.0, 2.0, 0.01}, {1.0, 0.5, 0.5}};
  for (int k = 0; static_cast<int>(starts.size()) < opt.n_starts; ++k) {
    const auto& f = fallback[k % 6];
    const double scale = 1.0 + k / 6;  // further cycles spread wider
    starts.emplace_back(std::log(f[0] * s2 * scale), std::log(f[1] * diam * scale),
                        std::log(f[2] * s2 / scale));
  }
  starts.resize(opt.n_starts);

  // Stage 1: a short local run from every start, on a subsample when M is large (the
  // likelihood surface's shape is set by the sampling density, not by M); stage 2: polish
  // the best point on all the data.
  const Eigen::Index m = lik.size();
  std::unique_ptr<Likelihood> sub;
  if (m > kExploreSize) {
    const detail::Subsample s = detail::strided(X, y, kExploreSize);
    try {
      sub = std::make_unique<Likelihood>(s.X, s.y, base, covariates);
    } catch (const std::invalid_argument&) {
      sub.reset();  // a degenerate subsample: explore on all the data
    }
  }
  const Likelihood& explore = sub ? *sub : lik;
  int evaluations = 0;
  std::string message;
  std::string optimizer = "LD_LBFGS";
  // The fast path. Screened, the first start explores alone and the others join unless its
  // basin is `settled` (judged at the explored point, then again at the polished optimum);
  // a first basin at a bound of zeta2 or omega2 (or a failed polish) goes to the box search,
  // which runs every start.
  const auto [elo, ehi] = eta_box(llo, lhi);
  const bool screen = opt.screen_starts && starts.size() > 1;
  // The samples' spacing for the screen; with most samples on a shared position (repeated
  // measurements) there is none, and every start runs, as unscreened.
  double spacing = 0.0;
  if (screen) {
    try {
      spacing = suggest_taper_range(X, 1);
    } catch (const std::invalid_argument&) {
      spacing = std::numeric_limits<double>::infinity();
    }
  }
  std::vector<ConcentratedRun> runs = explore_concentrated(
      explore, screen ? std::vector<Eigen::Vector3d>{starts[0]} : starts, elo, ehi, opt, warm);
  for (const ConcentratedRun& r : runs) evaluations += r.evaluations;
  const auto explore_the_rest = [&] {
    const std::vector<Eigen::Vector3d> rest(starts.begin() + 1, starts.end());
    for (ConcentratedRun& r : explore_concentrated(explore, rest, elo, ehi, opt, false)) {
      evaluations += r.evaluations;
      runs.push_back(r);
    }
  };
  // Screened: a first basin already at a bound skips the other fast-path runs.
  bool bound_first = false;
  if (screen && !runs[0].failed) {
    ++evaluations;
    bound_first = !in_box(runs[0].theta, explore.concentrated(runs[0].theta, 0).zeta2, llo, lhi);
  }
  if (screen && !bound_first &&
      !(!runs[0].failed &&
        settled(std::exp(runs[0].theta(0)), std::exp(runs[0].theta(1)), spacing)))
    explore_the_rest();
  // Every distinct explored basin is polished (polished[k] for runs[k]; a run whose
  // exploration failed, or in the basin of one that explored at least as high, is skipped).
  std::vector<Optimum> polished;
  std::vector<int> representatives;  // the runs polished
  bool needs_box = bound_first;
  const auto polish_new_runs = [&] {
    const std::size_t from = polished.size();
    polished.resize(runs.size());
    const std::vector<int> todo = distinct_runs<2>(runs, from, representatives);
    const int nt = static_cast<int>(todo.size());
    std::vector<int> evals(nt, 0);
    std::vector<std::exception_ptr> errors(nt);
    for_each_index(nt, lik.size() < lapack::kSerialSize, [&](int t) {
      try {
        polished[todo[t]] =
            polish_concentrated(lik, explore, runs[todo[t]], llo, lhi, opt, evals[t]);
      } catch (...) {
        errors[t] = std::current_exception();
      }
    });
    for (int t = 0; t < nt; ++t) {
      if (errors[t]) std::rethrow_exception(errors[t]);
      evaluations += evals[t];
      if (polished[todo[t]].failed) needs_box = true;  // a basin at a bound, or Newton failed
    }
  };
  if (!bound_first) {
    polish_new_runs();
    if (screen && runs.size() == 1 && !polished[0].failed &&
        !settled(std::exp(polished[0].theta(1)),
                 std::exp(polished[0].theta(2) - polished[0].theta(0)), spacing)) {
      explore_the_rest();
      polish_new_runs();
    }
  }
  const int n_used = static_cast<int>(runs.size());
  const int winner = best_polished(polished, [&](int k) { return runs[k].ll; });
  Optimum best = winner >= 0 ? polished[winner] : Optimum{};
  if (best.failed) needs_box = true;
  bool fast = !best.failed;
  // Basins at a bound: the box search from every start (as before the fast path: its
  // results, which the online learning's missions depend on, stay as they were); it wins
  // over the fast path's best only by more than that optimum's rounding.
  if (needs_box) {
    std::string box_optimizer = optimizer, box_message;
    Optimum box = fit_box(lik, explore, sub != nullptr, starts, llo, lhi, opt, evaluations,
                          box_optimizer, box_message);
    if (!box.failed &&
        (best.failed || box.ll > best.ll + kSameOptimum * std::max(1.0, std::abs(best.ll)))) {
      best = box;
      fast = false;
      optimizer = box_optimizer;
      message += box_message;
    }
  }
  if (best.failed)
    throw std::domain_error("maximum likelihood failed from every start: the covariance was "
                            "never positive definite; check for duplicate positions");

  const Vector& trend = best.trend;
  const Eigen::Vector3d c = best.theta.array().exp();
  const int nt = lik.trend_size();
  FitResult out;
  out.params = ChannelParams{trend(0), trend(1), c(0), c(1), c(2), trend.tail(nt - 2)};
  FitReport& rep = out.report;
  rep.method = "mle";
  rep.log_likelihood = best.ll;
  rep.n_evaluations = evaluations;
  const double pg = projected_gradient_norm(best.grad, best.theta, llo, lhi);
  rep.converged = pg <= 1e-3;
  std::vector<bool> fixed(static_cast<std::size_t>(lik.n_params()), false);
  for (int k = 0; k < 3; ++k) {
    const double tol = 1e-6 * std::max(1.0, std::abs(llo(k)));
    if (best.theta(k) <= llo(k) + tol || best.theta(k) >= lhi(k) - tol) {
      rep.bounds_binding.emplace_back(kCovNames[k]);
      fixed[static_cast<std::size_t>(nt + k)] = true;
    }
  }
  std::ostringstream msg;
  msg << optimizer << " from " << (fast ? n_used : opt.n_starts) << " of " << opt.n_starts
      << " starts";
  if (sub) msg << " (explored on " << sub->size() << " of " << lik.size() << " samples)";
  if (fast) msg << ", zeta2 profiled out, Newton polish";
  msg << "; projected gradient " << pg << ";" << message;
  rep.message = msg.str();
  std::string se_msg;
  // The fast path's last Newton point is the optimum: its information is already there.
  rep.stderr_ = best.information.size() > 0
                    ? errors_from_information(best.information, fixed, &se_msg)
                    : standard_errors(lik, out.params, fixed, &se_msg);
  rep.message += se_msg;
  return out;
}

namespace {

// The binned-variogram fit on `lik`'s samples; with `log_likelihood` false the report's
// log-likelihood is left NaN (the MLE's starting point needs only the parameters).
FitResult wls_on(const Likelihood& lik, const WlsOptions& opt, bool log_likelihood) {
  if (opt.n_bins < 2) throw std::invalid_argument("n_bins must be at least 2");
  if (opt.min_pairs < 1) throw std::invalid_argument("min_pairs must be at least 1");
  Vector e;
  const Vector th = lik.ols_coefficients(&e);
  const int nt = lik.trend_size();
  const Eigen::Index m = e.size();
  const double s2 = residual_variance(lik);
  const Matrix& d = lik.distances();
  const double dmax = opt.max_distance > 0 ? opt.max_distance : 0.5 * lik.diameter();
  const double width = dmax / opt.n_bins;
  Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(opt.n_bins), lag = sum, cnt = sum;
  for (Eigen::Index j = 0; j < m; ++j)
    for (Eigen::Index i = j + 1; i < m; ++i) {
      const double dij = d(i, j);
      if (dij >= dmax) continue;
      const int b = std::min(opt.n_bins - 1, static_cast<int>(dij / width));
      sum(b) += e(i) * e(j);
      lag(b) += dij;
      cnt(b) += 1;
    }
  // Weighted least squares of ln r(d) = ln zeta2 - d / beta over bins with enough pairs
  // and a positive correlation (the log of a non-positive one does not exist).
  std::vector<double> xs, ys, ws;
  for (int b = 0; b < opt.n_bins; ++b) {
    if (cnt(b) < opt.min_pairs) continue;
    const double r = sum(b) / cnt(b);
    if (!(r > 0)) continue;
    xs.push_back(lag(b) / cnt(b));
    ys.push_back(std::log(r));
    ws.push_back(cnt(b));
  }
  if (xs.size() < 2) {
    std::ostringstream s;
    s << "wls: only " << xs.size() << " distance bin(s) with at least " << opt.min_pairs
      << " pairs and a positive residual correlation; use more samples, fewer bins, or "
         "method='mle'";
    throw std::domain_error(s.str());
  }
  const Eigen::Index nb = static_cast<Eigen::Index>(xs.size());
  Matrix a(nb, 2);
  Vector b(nb), w(nb);
  for (Eigen::Index k = 0; k < nb; ++k) {
    a(k, 0) = 1.0;
    a(k, 1) = xs[k];
    b(k) = ys[k];
    w(k) = ws[k];
  }
  const Matrix aw = w.cwiseSqrt().asDiagonal() * a;
  const Vector bw = w.cwiseSqrt().asDiagonal() * b;
  const Eigen::Matrix2d ata = aw.transpose() * aw;
  const Eigen::Vector2d coef = ata.ldlt().solve(aw.transpose() * bw);
  FitResult out;
  FitReport& rep = out.report;
  rep.method = "wls";
  std::ostringstream msg;
  msg << nb << " of " << opt.n_bins << " bins used up to " << dmax << " m;";
  double beta;
  if (coef(1) < 0) {
    beta = -1.0 / coef(1);
  } else {
    beta = 1e2 * lik.diameter();  // no decay within the lags used: correlation length unresolved
    rep.bounds_binding.emplace_back("beta");
    msg << " residual correlation does not decay: beta set to 100 x the sample diameter;";
  }
  const double zeta2 = std::exp(coef(0));
  const double r0 = e.squaredNorm() / m;  // r-hat(0): the residual power
  double omega2 = r0 - zeta2;
  if (omega2 < 0) {
    omega2 = 0;
    rep.bounds_binding.emplace_back("omega2");
    msg << " residual power below zeta2: omega2 clipped to 0;";
  }
  out.params = ChannelParams{th(0), th(1), zeta2, beta, omega2, th.tail(nt - 2)};
  rep.log_likelihood = log_likelihood ? lik.full(out.params) : kNaN;
  rep.n_evaluations = log_likelihood ? 1 : 0;
  rep.converged = true;
  // Naive standard errors: OLS for the trend (ignoring residual correlation) and the
  // weighted regression's for (ln zeta2, -1/beta), by the delta method.
  const Vector res = bw - aw * coef;
  const double sig2 = nb > 2 ? res.squaredNorm() / (nb - 2) : kNaN;
  const Eigen::Matrix2d creg = ata.inverse() * sig2;
  const double se_zeta2 = zeta2 * std::sqrt(creg(0, 0));
  const double se_beta = coef(1) < 0 ? std::sqrt(creg(1, 1)) / (coef(1) * coef(1)) : kNaN;
  if (nt == 2) {  // exactly as before covariates
    const Eigen::Matrix2d ols = (lik.gamma().transpose() * lik.gamma()).inverse() * s2;
    rep.stderr_ << std::sqrt(ols(0, 0)), std::sqrt(ols(1, 1)), se_zeta2, se_beta, kNaN;
  } else {
    const Matrix gg = lik.gamma().transpose() * lik.gamma();
    const Matrix ols = gg.ldlt().solve(Matrix::Identity(nt, nt)) * s2;
    rep.stderr_.resize(nt + 3);
    rep.stderr_.head(nt) = ols.diagonal().cwiseSqrt();
    rep.stderr_.tail(3) << se_zeta2, se_beta, kNaN;
  }
  msg << " standard errors are naive (OLS trend, binned regression), omega2 has none";
  rep.message = msg.str();
  (void)s2;
  return out;
}

}  // namespace

FitResult fit_wls(PointsRef X, VectorRef y, const Base& base, const WlsOptions& opt,
                  std::shared_ptr<const TrendCovariates> covariates) {
  return wls_on(Likelihood(X, y, base, std::move(covariates)), opt, true);
}

}  // namespace commfield
