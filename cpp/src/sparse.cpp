#include "commfield/sparse.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <nlopt.hpp>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "commfield/validation.hpp"
#include "box_max.hpp"
#include "cholmod_raii.hpp"
#include "kdtree.hpp"

namespace commfield {

namespace {
constexpr double kLog2Pi = 1.8378770664093453;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using detail::kCovNames;
}  // namespace

double wendland_taper(double h, double theta) {
  const double r = h / theta;
  if (!(r < 1.0)) return 0.0;
  const double a = 1.0 - r, a2 = a * a;
  return a2 * a2 * (1.0 + 4.0 * r);
}

double suggest_taper_range(PointsRef X, int n_neighbours) {
  if (n_neighbours < 1) {
    std::ostringstream s;
    s << "taper neighbours must be at least 1, got " << n_neighbours;
    throw std::invalid_argument(s.str());
  }
  const Eigen::Index m = X.rows();
  if (m < 2) throw std::invalid_argument("a taper range needs at least 2 samples");
  require_points(X, "sample positions X");
  const detail::KdTree tree(X);
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(n_neighbours) + 1,
                                              static_cast<std::size_t>(m));  // + itself
  std::vector<double> kth(static_cast<std::size_t>(m));
#pragma omp parallel
  {
    std::vector<std::size_t> idx(k);
    std::vector<double> d2(k);
#pragma omp for schedule(static)
    for (Eigen::Index i = 0; i < m; ++i) {
      const std::size_t n = tree.knn(X(i, 0), X(i, 1), k, idx.data(), d2.data());
      kth[static_cast<std::size_t>(i)] = std::sqrt(d2[n - 1]);
    }
  }
  auto mid = kth.begin() + static_cast<std::ptrdiff_t>(kth.size() / 2);
  std::nth_element(kth.begin(), mid, kth.end());
  const double r = *mid;
  if (!(r > 0.0)) {
    std::ostringstream s;
    s << "the median distance to the " << k - 1
      << "-th nearest sample is 0 (duplicate positions): give a taper range";
    throw std::invalid_argument(s.str());
  }
  // Pairs at exactly the median distance fall outside an open range: widen it a hair.
  return r * (1.0 + 1e-9);
}

// -- the tapered likelihood ---------------------------------------------------------------

struct SparseLikelihood::State {
  detail::CholmodCommon common;  // first: destroyed last, after every handle below
  detail::SparsePtr a;           // lower triangle of U (stype = -1), values refilled per call
  detail::FactorPtr factor;      // symbolic analysis kept between calls
  std::vector<double> dist;      // per stored entry of a
  std::vector<double> taper;     // W(dist / theta) per stored entry
  Matrix gamma;                  // M x 2: [1, -10 log10 ||q_i - q_b||]
  Vector y;
  double theta = 0.0;
  double extent = 0.0;
  Eigen::Index factor_nnz = 0;
  std::mutex mutex;
};

SparseLikelihood::SparseLikelihood(PointsRef X, VectorRef y, const Base& base,
                                   double taper_range)
    : s_(std::make_unique<State>()) {
  base.validate();
  require_samples(X, y, 3, "channel learning");
  base.check_points(X, "sample positions X");
  const Eigen::Index m = X.rows();
  if (!(std::isfinite(taper_range) && taper_range > 0.0)) {
    std::ostringstream s;
    s << "taper_range must be a finite positive distance in metres, got " << taper_range;
    throw std::invalid_argument(s.str());
  }
  State& st = *s_;
  st.theta = taper_range;
  st.y = y;
  st.gamma.resize(m, 2);
  for (Eigen::Index i = 0; i < m; ++i) {
    st.gamma(i, 0) = 1.0;
    st.gamma(i, 1) = base.gamma2(X(i, 0), X(i, 1));
  }
  const Eigen::RowVector2d span = X.colwise().maxCoeff() - X.colwise().minCoeff();
  st.extent = span.norm();
  if (!(st.extent > 0.0))
    throw std::invalid_argument("all samples are at one position: the channel cannot be learned");
  const double spread = st.gamma.col(1).maxCoeff() - st.gamma.col(1).minCoeff();
  if (!(spread > 1e-9))
    throw std::invalid_argument(
        "all samples are at the same distance from the base: the path loss (K_PL, n_PL) "
        "cannot be learned");

  // Neighbour pairs within theta, column j holding rows i >= j (the lower triangle), sorted.
  const detail::KdTree tree(X);
  std::vector<std::vector<std::pair<SuiteSparse_long, double>>> cols(static_cast<std::size_t>(m));
#pragma omp parallel
  {
    std::vector<std::pair<std::size_t, double>> found;
#pragma omp for schedule(dynamic, 256)
    for (Eigen::Index j = 0; j < m; ++j) {
      tree.within(X(j, 0), X(j, 1), taper_range, found);
      auto& c = cols[static_cast<std::size_t>(j)];
      c.reserve(found.size() / 2 + 1);
      for (const auto& [i, d2] : found)
        if (static_cast<Eigen::Index>(i) > j)
          c.emplace_back(static_cast<SuiteSparse_long>(i), std::sqrt(d2));
      c.emplace_back(static_cast<SuiteSparse_long>(j), 0.0);  // the diagonal, always stored
      std::sort(c.begin(), c.end());
    }
  }
  std::size_t nnz = 0;
  for (const auto& c : cols) nnz += c.size();
  cholmod_common* cc = st.common.get();
  st.a = detail::SparsePtr(
      detail::cholmod_check(cholmod_l_allocate_sparse(static_cast<std::size_t>(m),
                                                      static_cast<std::size_t>(m), nnz, 1, 1, -1,
                                                      CHOLMOD_REAL, cc),
                            st.common, "allocate_sparse"),
      detail::SparseFree{cc});
  auto* p = static_cast<SuiteSparse_long*>(st.a->p);
  auto* ri = static_cast<SuiteSparse_long*>(st.a->i);
  st.dist.resize(nnz);
  st.taper.resize(nnz);
  std::size_t k = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    p[j] = static_cast<SuiteSparse_long>(k);
    for (const auto& [i, d] : cols[static_cast<std::size_t>(j)]) {
      ri[k] = i;
      st.dist[k] = d;
      st.taper[k] = wendland_taper(d, taper_range);
      ++k;
    }
  }
  p[m] = static_cast<SuiteSparse_long>(k);
}

SparseLikelihood::~SparseLikelihood() = default;
SparseLikelihood::SparseLikelihood(SparseLikelihood&&) noexcept = default;
SparseLikelihood& SparseLikelihood::operator=(SparseLikelihood&&) noexcept = default;

Eigen::Index SparseLikelihood::size() const { return s_->y.size(); }
double SparseLikelihood::taper_range() const { return s_->theta; }
Eigen::Index SparseLikelihood::nnz() const { return static_cast<Eigen::Index>(s_->dist.size()); }
Eigen::Index SparseLikelihood::factor_nnz() const {
  std::lock_guard<std::mutex> lock(s_->mutex);
  return s_->factor_nnz;
}
double SparseLikelihood::extent() const { return s_->extent; }

Eigen::Vector2d SparseLikelihood::ols_trend(double* residual_variance) const {
  const Eigen::Vector2d th = s_->gamma.colPivHouseholderQr().solve(s_->y);
  if (residual_variance) {
    const Eigen::Index m = size();
    *residual_variance = (s_->y - s_->gamma * th).squaredNorm() / std::max<Eigen::Index>(1, m - 2);
  }
  return th;
}

double SparseLikelihood::evaluate(double zeta2, double beta, double omega2,
                                  const Eigen::Vector2d* trend_in, Eigen::Vector2d* trend_out,
                                  Eigen::Matrix2d* trend_cov) const {
  State& st = *s_;
  std::lock_guard<std::mutex> lock(st.mutex);
  const Eigen::Index m = size();
  cholmod_common* cc = st.common.get();
  auto* ax = static_cast<double*>(st.a->x);
  const auto* ap = static_cast<const SuiteSparse_long*>(st.a->p);
  const std::ptrdiff_t nnz = static_cast<std::ptrdiff_t>(st.dist.size());
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t k = 0; k < nnz; ++k)
    ax[k] = zeta2 * std::exp(-st.dist[k] / beta) * st.taper[k];
  for (Eigen::Index j = 0; j < m; ++j) ax[ap[j]] += omega2;  // diagonal: first in its column

  if (!st.factor) {
    st.factor = detail::FactorPtr(
        detail::cholmod_check(cholmod_l_analyze(st.a.get(), cc), st.common, "analyze"),
        detail::FactorFree{cc});
  }
  cholmod_factor* L = st.factor.get();
  const int ok = cholmod_l_factorize(st.a.get(), L, cc);
  if (cc->status == CHOLMOD_OUT_OF_MEMORY) {
    st.factor.reset();
    throw std::bad_alloc();
  }
  // Not positive definite is only a warning in CHOLMOD: check the factor ourselves.
  if (!ok || cc->status == CHOLMOD_NOT_POSDEF || L->minor < L->n) {
    st.factor.reset();  // start again from a fresh analysis next time
    st.factor_nnz = 0;
    return -std::numeric_limits<double>::infinity();
  }
  st.factor_nnz = static_cast<Eigen::Index>(L->is_super ? L->xsize : L->nzmax);
  const double logdet = detail::cholmod_logdet(L);

  // Whitened regressors and data: L^{-1} P [Gamma, y].
  detail::DensePtr rhs(detail::cholmod_check(
                           cholmod_l_allocate_dense(static_cast<std::size_t>(m), 3,
                                                    static_cast<std::size_t>(m), CHOLMOD_REAL, cc),
                           st.common, "allocate_dense"),
                       detail::DenseFree{cc});
  Eigen::Map<Matrix> b(static_cast<double*>(rhs->x), m, 3);
  b.leftCols(2) = st.gamma;
  b.col(2) = st.y;
  detail::DensePtr perm(
      detail::cholmod_check(cholmod_l_solve(CHOLMOD_P, L, rhs.get(), cc), st.common, "solve P"),
      detail::DenseFree{cc});
  detail::DensePtr white(
      detail::cholmod_check(cholmod_l_solve(CHOLMOD_L, L, perm.get(), cc), st.common, "solve L"),
      detail::DenseFree{cc});
  const Eigen::Map<const Matrix> w(static_cast<const double*>(white->x), m, 3);
  const auto a = w.leftCols(2);
  const auto bw = w.col(2);
  const Eigen::Matrix2d ata = a.transpose() * a;
  Eigen::Vector2d th;
  if (trend_in) {
    th = *trend_in;
  } else {
    th = ata.ldlt().solve(a.transpose() * bw);  // GLS
  }
  if (trend_out) *trend_out = th;
  if (trend_cov) *trend_cov = ata.inverse();
  const double quad = (bw - a * th).squaredNorm();
  return -0.5 * (static_cast<double>(m) * kLog2Pi + logdet + quad);
}

double SparseLikelihood::profiled(const Eigen::Vector3d& theta, Eigen::Vector2d* trend,
                                  Eigen::Matrix2d* trend_cov) const {
  if (!theta.allFinite()) {
    std::ostringstream s;
    s << "theta = log(zeta2, beta, omega2) must be finite, got (" << theta.transpose() << ")";
    throw std::invalid_argument(s.str());
  }
  const Eigen::Vector3d p = theta.array().exp();
  return evaluate(p(0), p(1), p(2), nullptr, trend, trend_cov);
}

double SparseLikelihood::full(const ChannelParams& p) const {
  p.validate();
  const Eigen::Vector2d th(p.K_PL, p.n_PL);
  return evaluate(p.zeta2, p.beta, p.omega2, &th, nullptr, nullptr);
}

// -- the fit ------------------------------------------------------------------------------

namespace {


}  // namespace

SparseFitResult fit_mle_sparse(PointsRef X, VectorRef y, const Base& base,
                               const SparseMleOptions& opt) {
  if (opt.max_evaluations < 10) throw std::invalid_argument("max_evaluations must be at least 10");
  if (opt.explore_size < 3) throw std::invalid_argument("explore_size must be at least 3");
  if (opt.n_starts < 1) throw std::invalid_argument("n_starts must be at least 1");
  if (!(opt.xtol_rel > 0.0)) throw std::invalid_argument("xtol_rel must be positive");
  if (std::isnan(opt.taper_range) || std::isinf(opt.taper_range)) {
    std::ostringstream s;
    s << "taper_range must be a finite distance in metres (<= 0: from the data), got "
      << opt.taper_range;
    throw std::invalid_argument(s.str());
  }
  if (opt.taper_range <= 0.0 && opt.taper_neighbours < 1) {
    std::ostringstream s;
    s << "taper neighbours must be at least 1, got " << opt.taper_neighbours;
    throw std::invalid_argument(s.str());
  }
  double s2 = 0.0, extent = 0.0;
  {
    // A zero-range taper (U diagonal: cheap) checks the input and gives the OLS trend.
    const SparseLikelihood probe(X, y, base, 1e-300);
    probe.ols_trend(&s2);
    extent = probe.extent();
  }
  if (!(s2 > 0.0))
    throw std::invalid_argument(
        "the samples have no variation about the path-loss trend: nothing to learn about "
        "shadowing");
  Eigen::Vector3d lo, hi;
  detail::resolve_bounds(opt.bounds, s2, extent, lo, hi);
  const Eigen::Vector3d llo = lo.array().log(), lhi = hi.array().log();

  // Start: the dense MLE on an evenly strided subsample, in the same box.
  const Eigen::Index m = X.rows();
  const detail::Subsample sub = detail::strided(X, y, opt.explore_size);
  const Eigen::Index ms = sub.X.rows();
  std::ostringstream msg;
  Eigen::Vector3d start(std::log(s2), std::log(0.2 * extent), std::log(0.1 * s2));
  int explore_evaluations = 0;
  try {
    MleOptions mo;
    mo.n_starts = opt.n_starts;
    mo.bounds.lower = lo;
    mo.bounds.upper = hi;
    const FitResult d = fit_mle(sub.X, sub.y, base, mo);
    start << std::log(d.params.zeta2), std::log(d.params.beta), std::log(d.params.omega2);
    explore_evaluations = d.report.n_evaluations;
    msg << "started from the dense MLE on " << ms << " of " << m << " samples;";
  } catch (const std::exception& e) {
    msg << "dense MLE on the " << ms << "-sample subsample failed (" << e.what()
        << "), started from the box;";
  }
  start = start.cwiseMax(llo).cwiseMin(lhi);
  const double beta0 = std::exp(start(1));
  const double theta = opt.taper_range > 0.0
                           ? opt.taper_range
                           : std::min(10.0 * beta0, suggest_taper_range(X, opt.taper_neighbours));
  const SparseLikelihood lik(X, y, base, theta);

  detail::BoxSettings settings;
  settings.max_evaluations = opt.max_evaluations;
  settings.xtol_rel = opt.xtol_rel;
  settings.xtol_abs = opt.xtol_rel;  // log-parameters near 0 need an absolute tolerance too
  // A first step of 0.3 in each log-parameter, inside the box.
  settings.initial_step.resize(3);
  for (int k = 0; k < 3; ++k) settings.initial_step[static_cast<std::size_t>(k)] = std::min(0.3, 0.49 * (lhi(k) - llo(k)));
  const detail::LogLikelihood f = [&lik](const Eigen::Vector3d& th, Eigen::Vector3d*) {
    return lik.profiled(th);
  };
  const detail::BoxMaximum r = detail::maximise<3>(f, nlopt::LN_BOBYQA, start, llo, lhi, settings);
  if (!(r.ll > -1e300))
    throw std::domain_error(
        "tapered maximum likelihood failed: the covariance was never positive definite; "
        "check for duplicate positions");
  const Eigen::Vector3d best = r.theta;
  const nlopt::result code = r.code;

  Eigen::Vector2d trend;
  Eigen::Matrix2d tcov;
  const double ll = lik.profiled(best, &trend, &tcov);
  const Eigen::Vector3d c = best.array().exp();
  SparseFitResult out;
  out.params = ChannelParams{trend(0), trend(1), c(0), c(1), c(2)};
  out.taper_range = theta;
  out.start_beta = beta0;
  out.nnz = lik.nnz();
  out.factor_nnz = lik.factor_nnz();
  FitReport& rep = out.report;
  rep.method = "mle";
  rep.log_likelihood = ll;
  rep.n_evaluations = r.evaluations + explore_evaluations;
  rep.converged = !r.threw && (code == nlopt::XTOL_REACHED || code == nlopt::FTOL_REACHED ||
                              code == nlopt::SUCCESS || code == nlopt::ROUNDOFF_LIMITED);
  for (int k = 0; k < 3; ++k) {
    const double tol = 1e-6 * std::max(1.0, std::abs(llo(k)));
    if (best(k) <= llo(k) + tol || best(k) >= lhi(k) - tol)
      rep.bounds_binding.emplace_back(kCovNames[k]);
  }
  rep.stderr_ << std::sqrt(tcov(0, 0)), std::sqrt(tcov(1, 1)), kNaN, kNaN, kNaN;
  std::ostringstream head;
  head << "tapered likelihood (Wendland taper, range " << theta << " m, " << lik.nnz()
       << " stored covariance entries, factor " << lik.factor_nnz() << " entries); LN_BOBYQA, "
       << r.evaluations << " tapered evaluations, NLopt code " << static_cast<int>(code)
       << "; " << msg.str()
       << " standard errors: the trend's from the GLS information, none for zeta2, beta, omega2";
  rep.message = head.str();
  return out;
}

}  // namespace commfield
