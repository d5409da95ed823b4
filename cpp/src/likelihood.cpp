#include "commfield/likelihood.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>
#include <sstream>
#include <stdexcept>

#include <Eigen/Dense>

#include "commfield/validation.hpp"
#include "lapack.hpp"

namespace commfield {

namespace {
constexpr double kLog2Pi = 1.8378770664093453;

// The sums in the gradient of the log-likelihood: with S the lower triangle of an inverse
// covariance (dpotri) and alpha = S e, tr(S R), tr(S R o D), tr(S), alpha^T R alpha and
// alpha^T (R o D) alpha.
struct Traces {
  double tr_r = 0, tr_rd = 0, tr_i = 0, q_r = 0, q_rd = 0;
};
Traces gradient_traces(const Matrix& s, const Matrix& r, const Matrix& d, const Vector& alpha) {
  const Eigen::Index m = s.rows();
  double tr_r = 0, tr_rd = 0, tr_i = 0, q_r = 0, q_rd = 0;
  // Parallel only when the M^2/2 loop outweighs the cost of starting threads.
#pragma omp parallel for reduction(+ : tr_r, tr_rd, tr_i, q_r, q_rd) schedule(static) if (m >= 1000)
  for (Eigen::Index j = 0; j < m; ++j) {
    tr_i += s(j, j);
    tr_r += s(j, j);  // r(j, j) = 1, dist = 0
    q_r += alpha(j) * alpha(j);
    for (Eigen::Index i = j + 1; i < m; ++i) {
      const double rij = r(i, j), rdij = rij * d(i, j);
      tr_r += 2.0 * s(i, j) * rij;
      tr_rd += 2.0 * s(i, j) * rdij;
      const double aa = 2.0 * alpha(i) * alpha(j);
      q_r += aa * rij;
      q_rd += aa * rdij;
    }
  }
  return {tr_r, tr_rd, tr_i, q_r, q_rd};
}
// The correlation exp(-D / beta), only its lower triangle (the diagonal included; the
// strict upper triangle zero) when `lower_only`: all that the Cholesky factorisation and the
// gradient's sums read, at half the exponentials.
Matrix correlation(const Matrix& d, double beta, bool lower_only) {
  const Eigen::Index m = d.rows();
  if (!lower_only && m < lapack::kSerialSize) return (-d.array() / beta).exp().matrix();
  Matrix r(m, m);
#pragma omp parallel for schedule(static) if (m >= lapack::kSerialSize)
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Index top = lower_only ? j : 0;
    r.col(j).head(top).setZero();
    r.col(j).tail(m - top) = (-d.col(j).tail(m - top).array() / beta).exp();
  }
  return r;
}

// The lower triangle copied onto the strict upper one, in tiles (a transposed copy is
// cache-bound), in parallel for large matrices.
void mirror_lower(Matrix& a) {
  const Eigen::Index m = a.rows(), t = 64;
#pragma omp parallel for schedule(dynamic) if (m >= lapack::kSerialSize)
  for (Eigen::Index j0 = 0; j0 < m; j0 += t) {
    const Eigen::Index nj = std::min(t, m - j0);
    for (Eigen::Index i0 = j0; i0 < m; i0 += t) {  // the tile (i0, j0) below the diagonal
      const Eigen::Index ni = std::min(t, m - i0);
      for (Eigen::Index jj = 0; jj < nj; ++jj)
        for (Eigen::Index ii = 0; ii < ni; ++ii)
          if (i0 + ii > j0 + jj) a(j0 + jj, i0 + ii) = a(i0 + ii, j0 + jj);
    }
  }
}
}  // namespace

Likelihood::Likelihood(PointsRef X, VectorRef y, const Base& base,
                       std::shared_ptr<const TrendCovariates> covariates)
    : X_(X), base_(base), covariates_(std::move(covariates)) {
  base.validate();
  require_samples(X, y, 3, "channel learning");
  base.check_points(X, "sample positions X");
  const Eigen::Index m = X.rows();
  const int k = covariates_ ? covariates_->size() : 0;
  y_ = y;
  gamma_.resize(m, 2 + k);
  dist_.resize(m, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    gamma_(i, 0) = 1.0;
    gamma_(i, 1) = base.gamma2(X(i, 0), X(i, 1));
  }
  for (Eigen::Index j = 0; j < m; ++j) {  // symmetric: hypot(-a, -b) = hypot(a, b) exactly
    dist_(j, j) = 0.0;
    for (Eigen::Index i = j + 1; i < m; ++i)
      dist_(j, i) = dist_(i, j) = std::hypot(X(i, 0) - X(j, 0), X(i, 1) - X(j, 1));
  }
  if (!(dist_.maxCoeff() > 0.0))
    throw std::invalid_argument("all samples are at one position: the channel cannot be learned");
  // The path-loss trend needs samples at two or more distances from the base.
  const Eigen::Matrix2d g = gamma_.leftCols(2).transpose() * gamma_.leftCols(2);
  const double spread = gamma_.col(1).maxCoeff() - gamma_.col(1).minCoeff();
  if (!(spread > 1e-9) || !(std::abs(g.determinant()) > 0.0))
    throw std::invalid_argument(
        "all samples are at the same distance from the base: the path loss (K_PL, n_PL) "
        "cannot be learned");
  if (k > 0) {
    gamma_.rightCols(k) = covariates_->values(X);
    // Each covariate must add a direction the columns before it do not span (relative to
    // the column's own size), or the GLS trend is not identified.
    const auto names = covariates_->names();
    for (int c = 2; c < 2 + k; ++c) {
      const Matrix head = gamma_.leftCols(c);
      const Vector col = gamma_.col(c);
      const Vector res = col - head * head.colPivHouseholderQr().solve(col);
      const double scale = std::max(col.norm(), std::sqrt(static_cast<double>(m)));
      if (!(res.norm() > 1e-8 * scale)) {
        std::ostringstream s;
        s << "trend covariate '" << names[static_cast<std::size_t>(c - 2)]
          << "' is a combination of the columns before it over the " << m
          << " samples (constant, all zero, or as K_PL and n_PL): its coefficient cannot be "
             "learned; leave it out (e.g. nlos needs samples both in and out of line of "
             "sight)";
        throw std::invalid_argument(s.str());
      }
    }
  }
}

Eigen::Vector2d Likelihood::ols_trend(Vector* residuals) const {
  if (trend_size() == 2) {  // exactly as before covariates
    const Eigen::Vector2d th = gamma_.colPivHouseholderQr().solve(y_);
    if (residuals) *residuals = y_ - gamma_ * th;
    return th;
  }
  const Matrix pl = gamma_.leftCols(2);
  const Eigen::Vector2d th = pl.colPivHouseholderQr().solve(y_);
  if (residuals) *residuals = y_ - pl * th;
  return th;
}

Vector Likelihood::ols_coefficients(Vector* residuals) const {
  if (trend_size() == 2) {
    const Eigen::Vector2d th = ols_trend(residuals);
    return th;
  }
  const Vector th = gamma_.colPivHouseholderQr().solve(y_);
  if (residuals) *residuals = y_ - gamma_ * th;
  return th;
}

template <int P>
double Likelihood::evaluate(double zeta2, double beta, double omega2,
                            const Eigen::Matrix<double, P, 1>* trend_in,
                            Eigen::Matrix<double, P, 1>* trend_out, Eigen::Vector3d* grad_cov,
                            Eigen::Matrix<double, P, 1>* grad_trend) const {
  const Eigen::Index m = size();
  const lapack::ScopedThreads threads(m < lapack::kSerialSize);
  const Matrix r = correlation(dist_, beta, true);  // lower triangle
  Matrix l = zeta2 * r;
  l.diagonal().array() += omega2;
  if (lapack::cholesky_lower(l) != 0) return -std::numeric_limits<double>::infinity();
  const auto tri = l.triangularView<Eigen::Lower>();
  const Matrix a = tri.solve(gamma_);  // whitened trend regressors
  const Vector b = tri.solve(y_);
  Eigen::Matrix<double, P, 1> th;
  if (trend_in) {
    th = *trend_in;
  } else {
    th = (a.transpose() * a).ldlt().solve(a.transpose() * b);  // GLS
  }
  if (trend_out) *trend_out = th;
  const Vector e = b - a * th;
  const double logdet = 2.0 * l.diagonal().array().log().sum();
  const double ll = -0.5 * (m * kLog2Pi + logdet + e.squaredNorm());
  if (!grad_cov && !grad_trend) return ll;

  const Vector alpha = l.triangularView<Eigen::Lower>().transpose().solve(e);  // U^{-1} r
  if (grad_trend) *grad_trend = gamma_.transpose() * alpha;
  if (grad_cov) {
    // d ll / d theta_k = (alpha^T U_k alpha - tr(U^{-1} U_k)) / 2, U_k = dU / d theta_k.
    lapack::inverse_from_cholesky_lower(l);  // lower triangle of U^{-1}
    const Traces tr = gradient_traces(l, r, dist_, alpha);
    // natural parameters: dU/dzeta2 = R, dU/dbeta = zeta2 R o D / beta^2, dU/domega2 = I
    (*grad_cov)(0) = 0.5 * (tr.q_r - tr.tr_r);
    (*grad_cov)(1) = 0.5 * zeta2 / (beta * beta) * (tr.q_rd - tr.tr_rd);
    (*grad_cov)(2) = 0.5 * (alpha.squaredNorm() - tr.tr_i);
  }
  return ll;
}

double Likelihood::profiled(const Eigen::Vector3d& theta, Eigen::Vector3d* grad,
                            Vector* trend) const {
  const Eigen::Vector3d p = theta.array().exp();
  double ll;
  if (trend_size() == 2) {  // the paper's trend: fixed-size algebra, as before covariates
    Eigen::Vector2d t;
    ll = evaluate<2>(p(0), p(1), p(2), nullptr, trend ? &t : nullptr, grad, nullptr);
    if (trend) *trend = t;
  } else {
    ll = evaluate<Eigen::Dynamic>(p(0), p(1), p(2), nullptr, trend, grad, nullptr);
  }
  if (grad) *grad = grad->cwiseProduct(p);  // d/d ln x = x d/dx
  return ll;
}

template <int P>
ConcentratedPoint Likelihood::concentrate(const Eigen::Vector2d& eta, int order) const {
  using TrendVector = Eigen::Matrix<double, P, 1>;
  ConcentratedPoint out;
  out.gradient.setConstant(std::numeric_limits<double>::quiet_NaN());
  out.hessian.setConstant(std::numeric_limits<double>::quiet_NaN());
  const Eigen::Index m = size();
  const int t = trend_size();
  const lapack::ScopedThreads threads(m < lapack::kSerialSize);
  const double b = std::exp(eta(0)), ratio = std::exp(eta(1));
  const Matrix r = correlation(dist_, b, order < 2);  // R (order < 2: lower triangle)
  Matrix l = r;                                       // C = R + r I = U / zeta2
  l.diagonal().array() += ratio;
  if (lapack::cholesky_lower(l) != 0) return out;
  const auto tri = l.triangularView<Eigen::Lower>();
  const Matrix a = tri.solve(gamma_);  // whitened trend regressors
  const Vector bw = tri.solve(y_);
  const TrendVector th = (a.transpose() * a).ldlt().solve(a.transpose() * bw);  // GLS
  const Vector e = bw - a * th;
  const double z = e.squaredNorm() / static_cast<double>(m);  // the maximising zeta2
  if (!(z > 0.0) || !std::isfinite(z)) return out;
  const double md = static_cast<double>(m);
  out.log_likelihood =
      -0.5 * (md * (kLog2Pi + 1.0 + std::log(z)) + 2.0 * l.diagonal().array().log().sum());
  out.zeta2 = z;
  out.trend = th;
  if (order <= 0) return out;
  const double w = ratio * z;
  if (order == 1) {
    // The 3-parameter gradient at (z, b, w) in (ln beta, ln omega2): with U = z C,
    // U^{-1} = C^{-1} / z and U^{-1} e = alpha / z for alpha = C^{-1} e.
    const Vector alpha = l.triangularView<Eigen::Lower>().transpose().solve(e);
    lapack::inverse_from_cholesky_lower(l);  // lower triangle of C^{-1}
    const Traces tr = gradient_traces(l, r, dist_, alpha);
    out.gradient(0) = 0.5 / b * (tr.q_rd / z - tr.tr_rd);
    out.gradient(1) = 0.5 * ratio * (alpha.squaredNorm() / z - tr.tr_i);
    return out;
  }
  l *= std::sqrt(z);  // the Cholesky factor of U
  out.information.resize(t + 3, t + 3);
  Eigen::Vector3d g;  // natural gradient in (zeta2, beta, omega2)
  information_from<P>(r, l, th, z, b, w, out.information, &g);
  out.gradient << b * g(1), w * g(2);
  // Hessian of ll in q = (trend, zeta2, eta): beta = e^eta0, omega2 = zeta2 e^eta1.
  const int n = t + 3, iz = t, ib = t + 1, iw = t + 2;
  Matrix jac = Matrix::Identity(n, n);  // d p / d q, p = (trend, zeta2, beta, omega2)
  jac(ib, ib) = b;
  jac(iw, iz) = ratio;
  jac(iw, iw) = w;
  Matrix hq = -(jac.transpose() * out.information * jac);
  hq(ib, ib) += g(1) * b;  // the second derivatives of the map, times the gradient
  hq(iw, iw) += g(2) * w;
  hq(iz, iw) += g(2) * ratio;
  hq(iw, iz) += g(2) * ratio;
  // Profile over phi = (trend, zeta2), where d ll / d phi = 0: H_ee - H_ep H_pp^{-1} H_pe.
  const Matrix hpp = hq.topLeftCorner(t + 1, t + 1);
  const Matrix hpe = hq.topRightCorner(t + 1, 2);
  out.hessian = hq.bottomRightCorner(2, 2) - hpe.transpose() * hpp.ldlt().solve(hpe);
  return out;
}

ConcentratedPoint Likelihood::concentrated(const Eigen::Vector2d& eta, int order) const {
  if (order < 0 || order > 2) {
    std::ostringstream s;
    s << "concentrated: order must be 0, 1 or 2, got " << order;
    throw std::invalid_argument(s.str());
  }
  if (trend_size() == 2) return concentrate<2>(eta, order);
  return concentrate<Eigen::Dynamic>(eta, order);
}

double Likelihood::full(const ChannelParams& p, Vector5* grad) const {
  p.validate();
  require_trend_size(p, covariates_.get());
  if (trend_size() != 2)
    throw std::invalid_argument("Likelihood::full with a Vector5 gradient has no covariates");
  const Eigen::Vector2d th(p.K_PL, p.n_PL);
  if (!grad) return evaluate<2>(p.zeta2, p.beta, p.omega2, &th, nullptr, nullptr, nullptr);
  Eigen::Vector3d gc;
  Eigen::Vector2d gt;
  const double ll = evaluate<2>(p.zeta2, p.beta, p.omega2, &th, nullptr, &gc, &gt);
  *grad << gt(0), gt(1), gc(0), gc(1), gc(2);
  return ll;
}

double Likelihood::full(const ChannelParams& p, Vector* grad) const {
  p.validate();
  require_trend_size(p, covariates_.get());
  if (trend_size() == 2) {
    if (!grad) return full(p, static_cast<Vector5*>(nullptr));
    Vector5 g;
    const double ll = full(p, &g);
    *grad = g;
    return ll;
  }
  const Vector th = trend_coefficients(p);
  const int t = trend_size();
  if (!grad) return evaluate<Eigen::Dynamic>(p.zeta2, p.beta, p.omega2, &th, nullptr, nullptr,
                                             nullptr);
  Eigen::Vector3d gc;
  Vector gt;
  const double ll = evaluate<Eigen::Dynamic>(p.zeta2, p.beta, p.omega2, &th, nullptr, &gc, &gt);
  grad->resize(t + 3);
  grad->head(t) = gt;
  grad->tail(3) = gc;
  return ll;
}

Matrix Likelihood::observed_information(const ChannelParams& p) const {
  p.validate();
  require_trend_size(p, covariates_.get());
  if (trend_size() == 2) {
    Matrix5 h;
    information<2>(p, h);
    return h;
  }
  Matrix h(n_params(), n_params());
  information<Eigen::Dynamic>(p, h);
  return h;
}

template <int P>
void Likelihood::information(const ChannelParams& p, Eigen::Ref<Matrix> out) const {
  using TrendVector = Eigen::Matrix<double, P, 1>;
  const Eigen::Index m = size();
  const lapack::ScopedThreads threads(m < lapack::kSerialSize);
  const double z = p.zeta2, b = p.beta, w = p.omega2;
  const Matrix r = (-dist_.array() / b).exp().matrix();  // correlation R
  Matrix s = z * r;
  s.diagonal().array() += w;
  if (lapack::cholesky_lower(s) != 0) {
    out.setConstant(std::numeric_limits<double>::quiet_NaN());
    return;
  }
  TrendVector th;
  if constexpr (P == 2) {
    th = Eigen::Vector2d(p.K_PL, p.n_PL);
  } else {
    th = trend_coefficients(p);
  }
  information_from<P>(r, s, th, z, b, w, out, nullptr);
}

template <int P>
void Likelihood::information_from(const Matrix& r, Matrix& s,
                                  const Eigen::Matrix<double, P, 1>& th, double z, double b,
                                  double w, Eigen::Ref<Matrix> out,
                                  Eigen::Vector3d* grad_cov) const {
  constexpr int kAll = P == Eigen::Dynamic ? Eigen::Dynamic : P + 3;
  using Hessian = Eigen::Matrix<double, kAll, kAll>;
  const Eigen::Index m = size();
  const int t = trend_size();
  const Vector res = y_ - gamma_ * th;
  const Vector alpha = s.triangularView<Eigen::Lower>().transpose().solve(
      Vector(s.triangularView<Eigen::Lower>().solve(res)));  // U^{-1} r
  const Matrix g = s.triangularView<Eigen::Lower>().transpose().solve(
      Matrix(s.triangularView<Eigen::Lower>().solve(gamma_)));  // U^{-1} Gamma
  lapack::inverse_from_cholesky_lower(s);
  mirror_lower(s);  // S = U^{-1}, full
  // U_k = dU/d(zeta2, beta, omega2) = R, zeta2 R o D / beta^2, I. U^{-1} R = (I - w S) / z
  // needs no product; only W_b = S U_b does.
  const double ubs = z / (b * b);  // U_b = ubs R o D
  Matrix rd(m, m);                  // R o D
#pragma omp parallel for schedule(static) if (m >= lapack::kSerialSize)
  for (Eigen::Index j = 0; j < m; ++j) rd.col(j) = r.col(j).cwiseProduct(dist_.col(j));
  Matrix wb(m, m);
  wb.noalias() = ubs * (s * rd);
  Eigen::Matrix<double, Eigen::Dynamic, 3> v(m, 3);  // U_k alpha
  v.col(0).noalias() = r * alpha;
  v.col(1).noalias() = ubs * (rd * alpha);
  v.col(2) = alpha;
  const Eigen::Matrix3d q = v.transpose() * s * v;  // alpha^T U_k U^{-1} U_l alpha
  // The sums over all entries, one pass over the columns: ||S||^2, tr(W_b S), tr(S R o D),
  // tr(S R o D o D), alpha^T (R o D) alpha, alpha^T (R o D o D) alpha and tr(W_b W_b) (its
  // transposed factor read in tiles).
  double ss = 0, t_bw = 0, c_rd = 0, c_rdd = 0, a_rd = 0, a_rdd = 0, t_bb = 0;
  const Eigen::Index tile = 64;
#pragma omp parallel for reduction(+ : ss, t_bw, c_rd, c_rdd, a_rd, a_rdd, t_bb) \
    schedule(dynamic) if (m >= lapack::kSerialSize)
  for (Eigen::Index j0 = 0; j0 < m; j0 += tile) {
    const Eigen::Index nj = std::min(tile, m - j0);
    for (Eigen::Index j = j0; j < j0 + nj; ++j) {
      const auto sj = s.col(j);
      const auto rdj = rd.col(j);
      const auto dj = dist_.col(j);
      ss += sj.squaredNorm();
      t_bw += wb.col(j).dot(sj);
      c_rd += sj.dot(rdj);
      const double rdd_s = (sj.array() * rdj.array() * dj.array()).sum();
      c_rdd += rdd_s;
      a_rd += alpha(j) * alpha.dot(rdj);
      a_rdd += alpha(j) * (alpha.array() * rdj.array() * dj.array()).sum();
    }
    for (Eigen::Index i0 = 0; i0 < m; i0 += tile) {
      const Eigen::Index ni = std::min(tile, m - i0);
      t_bb += wb.block(i0, j0, ni, nj)
                  .cwiseProduct(wb.block(j0, i0, nj, ni).transpose())
                  .sum();
    }
  }
  const double tr_s = s.trace(), tr_wb = wb.trace();
  Eigen::Matrix3d tt;  // tr(U^{-1} U_k U^{-1} U_l)
  tt(0, 0) = (static_cast<double>(m) - 2.0 * w * tr_s + w * w * ss) / (z * z);
  tt(0, 1) = (tr_wb - w * t_bw) / z;
  tt(0, 2) = (tr_s - w * ss) / z;
  tt(1, 1) = t_bb;
  tt(1, 2) = t_bw;
  tt(2, 2) = ss;
  // Second derivatives of U: U_zb = R o D / beta^2, U_bb = zeta2 (R o D o D / beta^4 -
  // 2 R o D / beta^3); the others vanish. a: alpha^T U_kl alpha, c: tr(U^{-1} U_kl).
  Eigen::Matrix3d u2 = Eigen::Matrix3d::Zero();  // 0.5 (a - c)
  u2(0, 1) = u2(1, 0) = 0.5 * (a_rd - c_rd) / (b * b);
  u2(1, 1) = 0.5 * z * ((a_rdd - c_rdd) / (b * b * b * b) - 2.0 * (a_rd - c_rd) / (b * b * b));
  const Eigen::Matrix3d tsym = tt.selfadjointView<Eigen::Upper>();
  Hessian h(t + 3, t + 3);  // Hessian of the log-likelihood
  if constexpr (P == 2) {
    h.template topLeftCorner<2, 2>() = -gamma_.transpose() * g;
    h.template topRightCorner<2, 3>() = -g.transpose() * v;
    h.template bottomLeftCorner<3, 2>() = h.template topRightCorner<2, 3>().transpose();
    h.template bottomRightCorner<3, 3>() = u2 - q + 0.5 * tsym;
  } else {
    h.topLeftCorner(t, t) = -gamma_.transpose() * g;
    h.topRightCorner(t, 3) = -g.transpose() * v;
    h.bottomLeftCorner(3, t) = h.topRightCorner(t, 3).transpose();
    h.bottomRightCorner(3, 3) = u2 - q + 0.5 * tsym;
  }
  out = -h;
  if (grad_cov) {  // as in evaluate: (alpha^T U_k alpha - tr(U^{-1} U_k)) / 2
    const double tr_sr = (static_cast<double>(m) - w * tr_s) / z;  // tr(U^{-1} R)
    (*grad_cov)(0) = 0.5 * (alpha.dot(v.col(0)) - tr_sr);
    (*grad_cov)(1) = 0.5 * z / (b * b) * (a_rd - c_rd);
    (*grad_cov)(2) = 0.5 * (alpha.squaredNorm() - tr_s);
  }
}

}  // namespace commfield
