#pragma once
/// @brief Gaussian log-likelihood of SNR samples under the channel model:
/// y ~ N(G theta, U), U = zeta2 exp(-D / beta) + omega2 I (Eq. 4 and refs [15], [18]), with
/// the trend G = [1, gamma2, covariates...] of trend.hpp (the paper's Gamma = [1, gamma2]
/// without covariates).
#include <limits>
#include <memory>

#include "commfield/channel.hpp"
#include "commfield/trend.hpp"

namespace commfield {

using Vector5 = Eigen::Matrix<double, 5, 1>;
using Matrix5 = Eigen::Matrix<double, 5, 5>;

/// @brief The log-likelihood with the trend and zeta2 profiled out, at one point
/// eta = (ln beta, ln r), r = omega2 / zeta2 (Likelihood::concentrated).
struct ConcentratedPoint {
  double log_likelihood = -std::numeric_limits<double>::infinity();  ///< -inf: not PD
  double zeta2 = std::numeric_limits<double>::quiet_NaN();  ///< e^T (R + r I)^{-1} e / M
  Vector trend;               ///< GLS (K_PL, n_PL, c...)
  Eigen::Vector2d gradient;   ///< d ll / d eta (order >= 1)
  Eigen::Matrix2d hessian;    ///< d2 ll / d eta2 (order 2)
  /// Observed information of `full` at (trend, zeta2, beta, r zeta2) (order 2), as
  /// observed_information would give it there.
  Matrix information;
};

class Likelihood {
 public:
  /// @brief Throws std::invalid_argument on mismatched, non-finite or too few samples, and
  /// when the trend's columns are not linearly independent over the samples (e.g. the
  /// nlos covariate with every sample in line of sight).
  Likelihood(PointsRef X, VectorRef y, const Base& base,
             std::shared_ptr<const TrendCovariates> covariates = nullptr);

  Eigen::Index size() const { return y_.size(); }
  /// @brief Entries of the trend theta: 2 + k.
  int trend_size() const { return static_cast<int>(gamma_.cols()); }
  /// @brief Parameters of the full likelihood: the trend's and (zeta2, beta, omega2).
  int n_params() const { return trend_size() + 3; }
  const Matrix& gamma() const { return gamma_; }
  const Vector& y() const { return y_; }
  const Points& X() const { return X_; }
  const Base& base() const { return base_; }
  const std::shared_ptr<const TrendCovariates>& covariates() const { return covariates_; }
  /// @brief Largest distance between two samples (m).
  double diameter() const { return dist_.maxCoeff(); }
  const Matrix& distances() const { return dist_; }

  /// @brief Ordinary least-squares path loss (K_PL, n_PL) and its residuals (no covariates).
  Eigen::Vector2d ols_trend(Vector* residuals = nullptr) const;
  /// @brief Ordinary least-squares trend over all 2 + k columns and its residuals.
  Vector ols_coefficients(Vector* residuals = nullptr) const;

  /// @brief Log-likelihood with the trend profiled out by GLS, at
  /// theta = (ln zeta2, ln beta, ln omega2). Returns -infinity if U is not positive
  /// definite. Optionally the gradient in theta and the GLS trend (K_PL, n_PL, c...).
  double profiled(const Eigen::Vector3d& theta, Eigen::Vector3d* grad = nullptr,
                  Vector* trend = nullptr) const;

  /// @brief Log-likelihood with the trend (GLS) and zeta2 profiled out, at
  /// eta = (ln beta, ln r): with U = zeta2 (R + r I) the maximum over zeta2 is in closed
  /// form, zeta2 = e^T (R + r I)^{-1} e / M for the GLS residuals e, so that
  /// ll = -M/2 (ln 2 pi + 1 + ln zeta2) - ln|R + r I| / 2. It equals `profiled` at
  /// (ln zeta2, eta(0), ln(r zeta2)). order 0: the value, zeta2 and the trend; 1: also the
  /// gradient (one Cholesky and its inverse); 2: also the Hessian, exactly, from the
  /// observed information (one more matrix product) by the chain rule and the Schur
  /// complement over (trend, zeta2). log_likelihood = -inf if R + r I is not positive
  /// definite.
  ConcentratedPoint concentrated(const Eigen::Vector2d& eta, int order) const;

  /// @brief Log-likelihood at all parameters; optionally its gradient with respect to
  /// (K_PL, n_PL, zeta2, beta, omega2). Without covariates only.
  double full(const ChannelParams& p, Vector5* grad) const;
  /// @brief Log-likelihood at all parameters; optionally its gradient with respect to
  /// (K_PL, n_PL, c_1 .. c_k, zeta2, beta, omega2) (n_params() entries).
  double full(const ChannelParams& p, Vector* grad = nullptr) const;

  /// @brief Observed information (minus the analytic Hessian of `full`) in
  /// (K_PL, n_PL, c_1 .. c_k, zeta2, beta, omega2): one Cholesky, its inverse and one matrix
  /// product. NaN everywhere if U is not positive definite.
  Matrix observed_information(const ChannelParams& p) const;

 private:
  template <int P>
  double evaluate(double zeta2, double beta, double omega2,
                  const Eigen::Matrix<double, P, 1>* trend_in,
                  Eigen::Matrix<double, P, 1>* trend_out, Eigen::Vector3d* grad_cov /* natural */,
                  Eigen::Matrix<double, P, 1>* grad_trend) const;
  template <int P>
  void information(const ChannelParams& p, Eigen::Ref<Matrix> out) const;
  // The information at (th, z, b, w) from the correlation r = exp(-D / b) and the lower
  // Cholesky factor `chol` of U (overwritten); optionally the natural gradient of `full`.
  template <int P>
  void information_from(const Matrix& r, Matrix& chol, const Eigen::Matrix<double, P, 1>& th,
                        double z, double b, double w, Eigen::Ref<Matrix> out,
                        Eigen::Vector3d* grad_cov) const;
  template <int P>
  ConcentratedPoint concentrate(const Eigen::Vector2d& eta, int order) const;

  Points X_;
  Base base_;
  std::shared_ptr<const TrendCovariates> covariates_;
  Matrix dist_;   // pairwise sample distances
  Matrix gamma_;  // M x (2 + k): [1, -10 log10 ||q_i - q_b||, covariates]
  Vector y_;
};

}  // namespace commfield
