#pragma once
/// @brief Synthetic channel data for the C++ tests, computed here independently of the
/// library: uniform sample positions, the path-loss trend, the exponential-plus-nugget
/// covariance written out entry by entry, and draws y ~ N(trend, U) through a plain
/// Cholesky factorisation.
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "commfield/types.hpp"

namespace commfield::testing {

inline const Base kBase{10.0, 10.0, 0.5};
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// @brief n points uniform on [lo, hi]^2 (x then y from one stream).
inline Points uniform_points(Eigen::Index n, std::mt19937_64& rng, double lo = 0.0,
                             double hi = 100.0) {
  std::uniform_real_distribution<double> u(lo, hi);
  Points p(n, 2);
  for (Eigen::Index i = 0; i < n; ++i) {
    p(i, 0) = u(rng);
    p(i, 1) = u(rng);
  }
  return p;
}

/// @brief -10 log10 of the distance to the base's antenna.
inline double gamma2(double x, double y, const Base& b = kBase) {
  const double dx = x - b.x, dy = y - b.y;
  return -10.0 * std::log10(std::sqrt(dx * dx + dy * dy + b.height * b.height));
}

/// @brief The path-loss trend K_PL + n_PL gamma2 at (x, y).
inline double trend_at(const ChannelParams& p, double x, double y, const Base& b = kBase) {
  return p.K_PL + p.n_PL * gamma2(x, y, b);
}

/// @brief U = zeta2 exp(-D / beta) + omega2 I.
inline Matrix covariance(const Points& X, double zeta2, double beta, double omega2) {
  const Eigen::Index m = X.rows();
  Matrix u(m, m);
  for (Eigen::Index i = 0; i < m; ++i)
    for (Eigen::Index j = 0; j < m; ++j)
      u(i, j) = zeta2 * std::exp(-(X.row(i) - X.row(j)).norm() / beta) + (i == j ? omega2 : 0.0);
  return u;
}
inline Matrix covariance(const Points& X, const ChannelParams& p) {
  return covariance(X, p.zeta2, p.beta, p.omega2);
}

/// @brief A draw of y ~ N(trend, U).
inline Vector draw_samples(const Points& X, const ChannelParams& p, std::mt19937_64& rng) {
  const Eigen::Index m = X.rows();
  Matrix l = covariance(X, p);
  for (Eigen::Index j = 0; j < m; ++j) {
    double d = l(j, j);
    for (Eigen::Index k = 0; k < j; ++k) d -= l(j, k) * l(j, k);
    if (!(d > 0.0)) throw std::runtime_error("test covariance is not positive definite");
    l(j, j) = std::sqrt(d);
    for (Eigen::Index i = j + 1; i < m; ++i) {
      double s = l(i, j);
      for (Eigen::Index k = 0; k < j; ++k) s -= l(i, k) * l(j, k);
      l(i, j) = s / l(j, j);
    }
  }
  std::normal_distribution<double> n01;
  Vector z(m), y(m);
  for (Eigen::Index i = 0; i < m; ++i) z(i) = n01(rng);
  for (Eigen::Index i = 0; i < m; ++i) {
    double s = 0.0;
    for (Eigen::Index k = 0; k <= i; ++k) s += l(i, k) * z(k);
    y(i) = trend_at(p, X(i, 0), X(i, 1)) + s;
  }
  return y;
}

}  // namespace commfield::testing
