#pragma once
/// @brief Gaussian log-likelihood of SNR samples under the channel model:
/// y ~ N(G theta, U), U = zeta2 exp(-D / beta) + omega2 I (Eq. 4 and refs [15], [18]), with
/// the trend G = [1, gamma2, covariates...] of trend.hpp (the paper's Gamma = [1, gamma2]
/// without covariates).
#include <memory>

#include "commfield/channel.hpp"
#include "commfield/trend.hpp"

namespace commfield {

using Vector5 = Eigen::Matrix<double, 5, 1>;
using Matrix5 = Eigen::Matrix<double, 5, 5>;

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

  Points X_;
  Base base_;
  std::shared_ptr<const TrendCovariates> covariates_;
  Matrix dist_;   // pairwise sample distances
  Matrix gamma_;  // M x (2 + k): [1, -10 log10 ||q_i - q_b||, covariates]
  Vector y_;
};

}  // namespace commfield
