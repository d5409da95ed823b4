#include "commfield/local_kriging.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "commfield/validation.hpp"
#include "kdtree.hpp"
#include "trend_mean.hpp"

namespace commfield {

namespace {
constexpr double kLn10 = 2.302585092994046;

// Dense kernels on a column-major n x n buffer holding a lower triangle (leading dimension
// n). Written as contiguous axpy and dot loops that the compiler vectorises.

// Lower Cholesky factor in place (right-looking); false if a pivot is not positive.
bool cholesky_lower(double* a, std::size_t n) {
  for (std::size_t j = 0; j < n; ++j) {
    double* cj = a + j * n;
    const double d = cj[j];
    if (!(d > 0.0)) return false;
    const double ljj = std::sqrt(d), inv = 1.0 / ljj;
    cj[j] = ljj;
    for (std::size_t i = j + 1; i < n; ++i) cj[i] *= inv;
    for (std::size_t l = j + 1; l < n; ++l) {
      double* cl = a + l * n;
      const double f = cj[l];
#pragma omp simd
      for (std::size_t i = l; i < n; ++i) cl[i] -= f * cj[i];
    }
  }
  return true;
}

// v <- L^{-1} v.
void forward_solve(const double* l, std::size_t n, double* v) {
  for (std::size_t j = 0; j < n; ++j) {
    const double* cj = l + j * n;
    const double vj = v[j] / cj[j];
    v[j] = vj;
#pragma omp simd
    for (std::size_t i = j + 1; i < n; ++i) v[i] -= vj * cj[i];
  }
}

// v <- L^{-T} v.
void backward_solve(const double* l, std::size_t n, double* v) {
  for (std::size_t i = n; i-- > 0;) {
    const double* ci = l + i * n;
    double s = v[i];
#pragma omp simd reduction(- : s)
    for (std::size_t p = i + 1; p < n; ++p) s -= ci[p] * v[p];
    v[i] = s / ci[i];
  }
}

}  // namespace

struct LocalKriging::Impl {
  Impl(PointsRef X, const ChannelParams& p, const Base& b, int k_,
       std::shared_ptr<const TrendCovariates> c)
      : tree(X), params(p), base(b), k(k_), covariates(std::move(c)) {}
  detail::KdTree tree;
  ChannelParams params;
  Base base;
  int k;
  std::shared_ptr<const TrendCovariates> covariates;
  Eigen::ArrayXd x, y, r;  // sample coordinates and residuals y - trend
  mutable std::atomic<Eigen::Index> factorizations{0};

  // What one thread keeps between queries: the neighbour set of the last factorisation,
  // its factor and U_N^{-1} r_N.
  struct Work {
    explicit Work(std::size_t n)
        : idx(n), key(n), d2(n), chol(static_cast<Eigen::Index>(n * n)),
          alpha(static_cast<Eigen::Index>(n)), v(static_cast<Eigen::Index>(n)),
          packed(static_cast<Eigen::Index>(n * n / 2 + 1)), phi(static_cast<Eigen::Index>(n)),
          dist(static_cast<Eigen::Index>(n)), px(static_cast<Eigen::Index>(n)),
          py(static_cast<Eigen::Index>(n)) {}
    std::vector<std::size_t> idx, key, cached;
    std::vector<double> d2;
    // Eigen's own (aligned) storage: vectorised loops and reductions then split every array
    // into packets at the same places, so results do not depend on the thread's buffers.
    Eigen::ArrayXd chol, alpha, v;
    Eigen::ArrayXd packed, phi, dist;
    Eigen::ArrayXd px, py;  // neighbour coordinates, in factor order
  };

  template <bool kGrad>
  void run(PointsRef Q, double* mean, double* var, Points* gmean, Points* gvar,
           BoolArray* singular) const;
};

LocalKriging::LocalKriging(PointsRef X, VectorRef y, const ChannelParams& params,
                           const Base& base, int k,
                           std::shared_ptr<const TrendCovariates> covariates) {
  params.validate();
  base.validate();
  require_trend_size(params, covariates.get());
  if (k < 1) {
    std::ostringstream s;
    s << "k_neighbors must be at least 1, got " << k;
    throw std::invalid_argument(s.str());
  }
  require_samples(X, y, 1, "kriging");
  base.check_points(X, "sample positions X");
  const Eigen::Index m = X.rows();
  p_ = std::make_unique<Impl>(X, params, base, k, std::move(covariates));
  p_->x = X.col(0).array();
  p_->y = X.col(1).array();
  p_->r.resize(m);
  for (Eigen::Index i = 0; i < m; ++i)
    p_->r(i) = y(i) - params.K_PL - params.n_PL * base.gamma2(p_->x(i), p_->y(i));
  if (p_->covariates)
    p_->r -= (p_->covariates->values(X) * params.trend_extra).array();
}

LocalKriging::~LocalKriging() = default;
LocalKriging::LocalKriging(LocalKriging&&) noexcept = default;
LocalKriging& LocalKriging::operator=(LocalKriging&&) noexcept = default;

Eigen::Index LocalKriging::size() const { return p_->x.size(); }
int LocalKriging::neighbours() const {
  return static_cast<int>(std::min<Eigen::Index>(p_->k, size()));
}
const ChannelParams& LocalKriging::params() const { return p_->params; }
const Base& LocalKriging::base() const { return p_->base; }
Eigen::Index LocalKriging::last_factorizations() const { return p_->factorizations.load(); }

template <bool kGrad>
void LocalKriging::Impl::run(PointsRef Q, double* mean, double* var, Points* gmean, Points* gvar,
                             BoolArray* singular) const {
  const Eigen::Index nq = Q.rows();
  const std::size_t n = static_cast<std::size_t>(std::min<Eigen::Index>(k, x.size()));
  const double z2 = params.zeta2, beta = params.beta, sill = z2 + params.omega2;
  Eigen::Index factorised = 0;
  bool failed = false;
  Eigen::Index failed_at = -1;
#pragma omp parallel reduction(+ : factorised)
  {
    Work w(n);
    // Queries in contiguous chunks: neighbouring cells often share their neighbour set.
#pragma omp for schedule(dynamic, 256)
    for (Eigen::Index q = 0; q < nq; ++q) {
      bool stop;
#pragma omp atomic read
      stop = failed;
      if (stop) continue;
      const double qx = Q(q, 0), qy = Q(q, 1);
      tree.knn(qx, qy, n, w.idx.data(), w.d2.data());
      std::copy(w.idx.begin(), w.idx.end(), w.key.begin());
      std::sort(w.key.begin(), w.key.end());  // sample order, as in the dense path
      if (w.key != w.cached) {
        // U_N = zeta2 exp(-D_N / beta) + omega2 I (lower triangle, by columns), factorised;
        // alpha = U_N^{-1} r_N.
        const Eigen::Index ne = static_cast<Eigen::Index>(n);
        for (Eigen::Index a = 0; a < ne; ++a) {
          const Eigen::Index ia = static_cast<Eigen::Index>(w.key[static_cast<std::size_t>(a)]);
          w.px(a) = x(ia);
          w.py(a) = y(ia);
          w.alpha(a) = r(ia);
        }
        // Squared distances of the strictly lower triangle, packed by columns, then one
        // vectorised pass of sqrt and exp over all of them.
        std::size_t t = 0;
        for (Eigen::Index a = 0; a < ne; ++a)
          for (Eigen::Index b = a + 1; b < ne; ++b) {
            const double dx = w.px(b) - w.px(a), dy = w.py(b) - w.py(a);
            w.packed(static_cast<Eigen::Index>(t++)) = dx * dx + dy * dy;
          }
        auto packed = w.packed.head(static_cast<Eigen::Index>(t));
        packed = z2 * (-packed.sqrt() / beta).exp();
        t = 0;
        for (Eigen::Index a = 0; a < ne; ++a) {
          double* col = w.chol.data() + a * ne;
          col[a] = sill;
          std::copy(w.packed.data() + t, w.packed.data() + t + (ne - a - 1), col + a + 1);
          t += static_cast<std::size_t>(ne - a - 1);
        }
        ++factorised;
        if (!cholesky_lower(w.chol.data(), n)) {
#pragma omp critical(commfield_local_failure)
          {
            if (failed_at < 0) failed_at = q;
          }
#pragma omp atomic write
          failed = true;
          w.cached.clear();
          continue;
        }
        forward_solve(w.chol.data(), n, w.alpha.data());
        backward_solve(w.chol.data(), n, w.alpha.data());
        w.cached = w.key;
      }
      Eigen::ArrayXd& dist = w.dist;
      dist = ((w.px - qx).square() + (w.py - qy).square()).sqrt();
      [[maybe_unused]] bool sing = dist.minCoeff() < kCoincident;
      Eigen::ArrayXd& phi = w.phi;
      phi = z2 * (-dist / beta).exp();
      w.v = phi;
      // Eq. (4): mean = gamma^T theta + phi^T alpha
      const double kr = (phi * w.alpha).sum();
      forward_solve(w.chol.data(), n, w.v.data());  // v = L^{-1} phi
      const double quad = w.v.square().sum();
      mean[q] = params.K_PL + params.n_PL * base.gamma2(qx, qy) + kr;
      var[q] = std::max(0.0, sill - quad);
      if constexpr (kGrad) {
        backward_solve(w.chol.data(), n, w.v.data());  // v = U_N^{-1} phi
        // d phi_i / dq = -(phi_i / beta) (q - q_i) / d_i, undefined at d_i = 0.
        double gmx = 0, gmy = 0, gvx = 0, gvy = 0;
        for (std::size_t a = 0; a < n; ++a) {
          const double d = w.dist(static_cast<Eigen::Index>(a));
          if (d < kCoincident) continue;
          const Eigen::Index ai = static_cast<Eigen::Index>(a);
          const double s = -w.phi(static_cast<Eigen::Index>(a)) / (beta * d);
          const double ddx = s * (qx - w.px(ai)), ddy = s * (qy - w.py(ai));
          gmx += ddx * w.alpha(ai);
          gmy += ddy * w.alpha(ai);
          gvx += ddx * w.v(ai);
          gvy += ddy * w.v(ai);
        }
        const double r2 = base.dist2(qx, qy);
        const double hx = qx - base.x, hy = qy - base.y;
        if (hx * hx + hy * hy < kCoincident * kCoincident) sing = true;
        const double tg = -10.0 / kLn10 / r2 * params.n_PL;
        (*gmean)(q, 0) = tg * hx + gmx;
        (*gmean)(q, 1) = tg * hy + gmy;
        (*gvar)(q, 0) = -2.0 * gvx;  // d sigma^2/dq = -2 (d phi/dq)^T U_N^{-1} phi
        (*gvar)(q, 1) = -2.0 * gvy;
        (*singular)(q) = sing;
      }
    }
  }
  factorizations.store(factorised);
  if (failed) {
    std::ostringstream s;
    s << "the covariance of the " << n << " samples nearest to query " << failed_at << " ("
      << Q(failed_at, 0) << ", " << Q(failed_at, 1)
      << ") is not positive definite; samples at (nearly) the same position need a nugget "
         "omega2 > 0";
    throw std::domain_error(s.str());
  }
  if (covariates) detail::add_covariate_trend<kGrad>(*covariates, params.trend_extra, Q, mean, gmean);
}

Prediction LocalKriging::predict(PointsRef Q) const {
  return predict_with<false>(Q, [&](auto... out) {
    p_->base.check_points(Q, "query positions");
    p_->run<false>(Q, out...);
  });
}

PredictionGrad LocalKriging::predict_grad(PointsRef Q) const {
  return predict_with<true>(Q, [&](auto... out) {
    p_->base.check_points(Q, "query positions");
    p_->run<true>(Q, out...);
  });
}

Connectivity LocalKriging::connectivity(PointsRef Q, double threshold, bool with_grad,
                                 double spread) const {
  return connectivity_of(*this, Q, threshold, with_grad, spread);
}

}  // namespace commfield
