#pragma once
/// @brief Channel prediction from SNR samples (Eq. 4) and the probability of
/// connectivity (Eq. 7), with analytic gradients. Dense Cholesky of U = V + omega2 I.
#include <memory>

#include "commfield/channel.hpp"
#include "commfield/connectivity.hpp"
#include "commfield/prediction.hpp"
#include "commfield/trend.hpp"

namespace commfield {

class Kriging {
 public:
  /// @brief Conditions on samples y (dB) at X with the given parameters; the trend uses
  /// params.K_PL and params.n_PL, and with covariates (trend.hpp) params.trend_extra (one
  /// coefficient per covariate). Throws std::invalid_argument on bad input and
  /// std::domain_error if U is not numerically positive definite.
  Kriging(PointsRef X, VectorRef y, const ChannelParams& params, const Base& base,
          std::shared_ptr<const TrendCovariates> covariates = nullptr);

  Eigen::Index size() const { return x_.size(); }
  const ChannelParams& params() const { return params_; }
  const Base& base() const { return base_; }

  /// @brief Eq. (4) at each row of Q; the variance is clipped at zero.
  Prediction predict(PointsRef Q) const;
  /// @brief Eq. (4) with the gradients of the mean and the standard deviation.
  PredictionGrad predict_grad(PointsRef Q) const;
  /// @brief Eq. (7) and its gradient (zero at samples, at the base and where std = 0);
  /// spread as in Connectivity (0: the prediction's std).
  Connectivity connectivity(PointsRef Q, double threshold, bool with_grad,
                            double spread = 0.0) const;

 private:
  template <bool kGrad>
  void eval(PointsRef Q, double* mean, double* var, Points* gmean, Points* gvar,
            BoolArray* singular) const;
  struct Workspace;
  template <bool kGrad>
  void eval_block(PointsRef Q, Eigen::Index k0, Eigen::Index nb, Workspace& ws, double* mean,
                  double* var, Points* gmean, Points* gvar, BoolArray* singular) const;
  Eigen::Index block_width(Eigen::Index n, int threads) const;

  ChannelParams params_;
  Base base_;
  std::shared_ptr<const TrendCovariates> covariates_;
  Eigen::ArrayXd x_, y_;  // sample coordinates
  Vector alpha_;          // U^{-1} (Y - Gamma theta)
  Matrix linv_;           // inverse of the lower Cholesky factor of U: U^{-1} = linv^T linv
};

}  // namespace commfield
