#include "commfield/kriging.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "commfield/validation.hpp"
#include "trend_mean.hpp"
#include "lapack.hpp"

namespace commfield {

namespace {
constexpr double kLn10 = 2.302585092994046;
// Below this many sample-query pairs a parallel region costs more than it saves.
constexpr Eigen::Index kParallelWork = Eigen::Index{1} << 18;
// Doubles in one block's M x nb panel of cross-covariances (16 MB): it caps the block width.
constexpr Eigen::Index kPanel = Eigen::Index{1} << 21;
// Block widths are multiples of this, so that a query keeps its column position modulo the
// BLAS kernels' unroll width (2, 4 or 8) however the queries are blocked: given the set-up,
// a prediction has the same bits on any number of threads.
constexpr Eigen::Index kAlign = 8;
}  // namespace

// One thread's buffers, reused from block to block.
struct Kriging::Workspace {
  Matrix phi, dist, w;
  Vector kr;
};

// Queries per block: at most 4096 and at most kPanel / M, with the blocks as even as the
// alignment allows and their count a multiple of the thread count, so that the threads,
// one block at a time each, finish together.
Eigen::Index Kriging::block_width(Eigen::Index n, int threads) const {
  const Eigen::Index cap =
      std::clamp<Eigen::Index>(kPanel / std::max<Eigen::Index>(1, size()), 64, 4096);
  const Eigen::Index t = std::max(1, threads);
  const Eigen::Index count = (std::max<Eigen::Index>(1, (n + cap - 1) / cap) + t - 1) / t * t;
  const Eigen::Index width = (n + count - 1) / count;
  return std::max(kAlign, (width + kAlign - 1) / kAlign * kAlign);
}

Kriging::Kriging(PointsRef X, VectorRef y, const ChannelParams& params, const Base& base,
                 std::shared_ptr<const TrendCovariates> covariates)
    : params_(params), base_(base), covariates_(std::move(covariates)) {
  params.validate();
  base.validate();
  require_trend_size(params, covariates_.get());
  require_samples(X, y, 1, "kriging");
  base.check_points(X, "sample positions X");
  const Eigen::Index m = X.rows();
  x_ = X.col(0).array();
  y_ = X.col(1).array();

  const lapack::ScopedThreads threads(m < lapack::kSerialSize);
  Matrix& chol = linv_;
  chol.resize(m, m);
#pragma omp parallel for schedule(static) if (m * m >= kParallelWork)
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::ArrayXd d = ((x_ - x_(j)).square() + (y_ - y_(j)).square()).sqrt();
    chol.col(j) = (params.zeta2 * (-d / params.beta).exp()).matrix();
    chol(j, j) += params.omega2;
  }
  const int info = lapack::cholesky_lower(chol);
  if (info != 0) {
    std::ostringstream s;
    s << "the sample covariance U is not positive definite (leading minor " << info
      << " of " << m << "); samples at (nearly) the same position need a nugget omega2 > 0";
    throw std::domain_error(s.str());
  }
  // Rounding can let an exactly singular U (duplicate positions, no nugget) through the
  // factorisation with a pivot at rounding level; refuse it rather than predict garbage.
  const double sill = params.zeta2 + params.omega2;
  const Eigen::Index worst = [&] {
    Eigen::Index k;
    chol.diagonal().cwiseAbs2().minCoeff(&k);
    return k;
  }();
  if (chol(worst, worst) * chol(worst, worst) < 1e-12 * sill) {
    std::ostringstream s;
    s << "the sample covariance U is numerically singular at sample " << worst
      << ": samples at (nearly) the same position need a nugget omega2 > 0";
    throw std::domain_error(s.str());
  }
  chol.triangularView<Eigen::StrictlyUpper>().setZero();
  Vector r(m);
  for (Eigen::Index i = 0; i < m; ++i)
    r(i) = y(i) - params.K_PL - params.n_PL * base.gamma2(x_(i), y_(i));
  if (covariates_) r -= covariates_->values(X) * params.trend_extra;
  alpha_ = chol.triangularView<Eigen::Lower>().solve(r);
  chol.triangularView<Eigen::Lower>().transpose().solveInPlace(alpha_);
  // Prediction multiplies by L^{-1} (a triangular product, faster than a solve).
  if (lapack::triangular_inverse_lower(chol) != 0)
    throw std::domain_error("the Cholesky factor of U is singular");
}

// One block of nb queries from k0, all on the calling thread (and a single-threaded BLAS
// when called inside a parallel region): the cross-covariances phi (M x nb), the mean's dot
// products while each column is fresh, V = L^{-1} phi by one triangular product and the
// variance from V's squared column norms.
template <bool kGrad>
void Kriging::eval_block(PointsRef Q, Eigen::Index k0, Eigen::Index nb, Workspace& ws,
                         double* mean, double* var, Points* gmean, Points* gvar,
                         BoolArray* singular) const {
  const Eigen::Index m = size();
  const double z2 = params_.zeta2, beta = params_.beta;
  Matrix& phi = ws.phi;
  Matrix& dist = ws.dist;
  if (phi.cols() != nb) {
    phi.resize(m, nb);
    ws.kr.resize(nb);
    if (kGrad) dist.resize(m, nb);
  }
  Vector& kr = ws.kr;
  for (Eigen::Index c = 0; c < nb; ++c) {
    const double qx = Q(k0 + c, 0), qy = Q(k0 + c, 1);
    if constexpr (kGrad) {
      dist.col(c) = ((x_ - qx).square() + (y_ - qy).square()).sqrt().matrix();
      phi.col(c) = (z2 * (-dist.col(c).array() / beta).exp()).matrix();
    } else {
      phi.col(c) = (z2 * (-((x_ - qx).square() + (y_ - qy).square()).sqrt() / beta).exp()).matrix();
    }
    kr(c) = phi.col(c).dot(alpha_);  // Eq. (4): mean = gamma^T theta + phi^T alpha
  }
  // V = L^{-1} phi gives the variance; the gradient also needs U^{-1} phi = L^{-T} V.
  Matrix& w = ws.w;
  Eigen::VectorXd quad;
  if (kGrad) {
    w = phi;
    lapack::triangular_multiply_lower(linv_, w, false);
    quad = w.colwise().squaredNorm().transpose();
    lapack::triangular_multiply_lower(linv_, w, true);
  } else {
    lapack::triangular_multiply_lower(linv_, phi, false);
    quad = phi.colwise().squaredNorm().transpose();
  }
  const double sill = z2 + params_.omega2;
  for (Eigen::Index c = 0; c < nb; ++c) {
    const Eigen::Index k = k0 + c;
    const double qx = Q(k, 0), qy = Q(k, 1);
    mean[k] = params_.K_PL + params_.n_PL * base_.gamma2(qx, qy) + kr(c);
    var[k] = std::max(0.0, sill - quad(c));
    if constexpr (kGrad) {
      // d phi_i / dq = -(phi_i / beta) (q - q_i) / d_i, undefined at d_i = 0.
      double gmx = 0, gmy = 0, gvx = 0, gvy = 0;
      bool sing = false;
      for (Eigen::Index i = 0; i < m; ++i) {
        const double d = dist(i, c);
        if (d < kCoincident) {
          sing = true;
          continue;
        }
        const double s = -phi(i, c) / (beta * d);
        const double dx = s * (qx - x_(i)), dy = s * (qy - y_(i));
        gmx += dx * alpha_(i);
        gmy += dy * alpha_(i);
        gvx += dx * w(i, c);
        gvy += dy * w(i, c);
      }
      const double r2 = base_.dist2(qx, qy);
      const double hx = qx - base_.x, hy = qy - base_.y;
      if (hx * hx + hy * hy < kCoincident * kCoincident) sing = true;
      const double tg = -10.0 / kLn10 / r2 * params_.n_PL;  // d gamma2/dq * n_PL, per unit (q - q_b)
      (*gmean)(k, 0) = tg * hx + gmx;
      (*gmean)(k, 1) = tg * hy + gmy;
      (*gvar)(k, 0) = -2.0 * gvx;  // d sigma^2/dq = -2 (d phi/dq)^T U^{-1} phi
      (*gvar)(k, 1) = -2.0 * gvy;
      (*singular)(k) = sing;
    }
  }
}

// Blocks of queries in parallel, one block per thread at a time with a single-threaded BLAS
// inside: no fork-join per block, each block's kernel evaluation, product and column norms
// run while its panel is hot and overlap the other threads' products, and a dynamic
// schedule absorbs a thread slowed by other load. Small work stays on the calling thread
// (with the BLAS threaded for the larger M, as before).
template <bool kGrad>
void Kriging::eval(PointsRef Q, double* mean, double* var, Points* gmean, Points* gvar,
                   BoolArray* singular) const {
  const Eigen::Index n = Q.rows(), m = size();
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (threads > 1 && m * n >= kParallelWork) {
    const Eigen::Index bs = block_width(n, threads), count = (n + bs - 1) / bs;
#pragma omp parallel num_threads(threads)
    {
      Workspace ws;
#pragma omp for schedule(dynamic, 1)
      for (Eigen::Index b = 0; b < count; ++b) {
        const Eigen::Index k0 = b * bs;
        eval_block<kGrad>(Q, k0, std::min(bs, n - k0), ws, mean, var, gmean, gvar, singular);
      }
    }
  } else {
    const lapack::ScopedThreads serial(m < lapack::kSerialSize / 4);
    const Eigen::Index bs = block_width(n, 1);
    Workspace ws;
    for (Eigen::Index k0 = 0; k0 < n; k0 += bs)
      eval_block<kGrad>(Q, k0, std::min(bs, n - k0), ws, mean, var, gmean, gvar, singular);
  }
  if (covariates_) detail::add_covariate_trend<kGrad>(*covariates_, params_.trend_extra, Q, mean, gmean);
}

Prediction Kriging::predict(PointsRef Q) const {
  return predict_with<false>(Q, [&](auto... out) {
    base_.check_points(Q, "query positions");
    eval<false>(Q, out...);
  });
}

PredictionGrad Kriging::predict_grad(PointsRef Q) const {
  return predict_with<true>(Q, [&](auto... out) {
    base_.check_points(Q, "query positions");
    eval<true>(Q, out...);
  });
}

Connectivity Kriging::connectivity(PointsRef Q, double threshold, bool with_grad,
                                 double spread) const {
  return connectivity_of(*this, Q, threshold, with_grad, spread);
}

}  // namespace commfield
