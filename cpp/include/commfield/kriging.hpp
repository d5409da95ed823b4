#pragma once
/// @brief Channel prediction from SNR samples (Eq. 4) and the probability of
/// connectivity (Eq. 7), with analytic gradients. Dense Cholesky of U = V + omega2 I.
#include "commfield/channel.hpp"

namespace commfield {

/// Mean and variance of the SNR (dB, dB^2) at query points.
struct Prediction {
  Vector mean;
  Vector var;
};

/// Mean, standard deviation and their gradients (per metre) at query points.
/// `singular` marks queries at a sample position or the base, where the gradients of
/// the kriging mean and deviation do not exist (the paper sets d lambda/dq = 0 there).
struct PredictionGrad {
  Vector mean;
  Vector std;
  Points grad_mean;
  Points grad_std;
  BoolArray singular;
};

/// lambda-bar = Q((threshold - mean) / std) (Eq. 7) and its gradient.
struct Connectivity {
  Vector lambda;
  Points grad;
};

/// @brief Distances below this (m) count as "at" a sample or the base.
inline constexpr double kCoincident = 1e-9;

class Kriging {
 public:
  /// @brief Conditions on samples y (dB) at X with the given parameters; the trend uses
  /// params.K_PL and params.n_PL. Throws std::invalid_argument on bad input and
  /// std::domain_error if U is not numerically positive definite.
  Kriging(PointsRef X, VectorRef y, const ChannelParams& params, const Base& base);

  Eigen::Index size() const { return x_.size(); }
  const ChannelParams& params() const { return params_; }
  const Base& base() const { return base_; }

  /// @brief Eq. (4) at each row of Q; the variance is clipped at zero.
  Prediction predict(PointsRef Q) const;
  /// @brief Eq. (4) with the gradients of the mean and the standard deviation.
  PredictionGrad predict_grad(PointsRef Q) const;
  /// @brief Eq. (7) and its gradient (zero at samples, at the base and where std = 0).
  Connectivity connectivity(PointsRef Q, double threshold, bool with_grad) const;

 private:
  template <bool kGrad>
  void eval_block(PointsRef Q, Eigen::Index k0, Eigen::Index nb, double* mean, double* var,
                  Points* gmean, Points* gvar, BoolArray* singular) const;
  Eigen::Index block_size() const;

  ChannelParams params_;
  Base base_;
  Eigen::ArrayXd x_, y_;  // sample coordinates
  Vector alpha_;          // U^{-1} (Y - Gamma theta)
  Matrix linv_;           // inverse of the lower Cholesky factor of U: U^{-1} = linv^T linv
};

/// @brief lambda-bar and its gradient from a mean, deviation and their gradients.
Connectivity connectivity_from(const PredictionGrad& p, double threshold);
/// @brief lambda-bar alone (gradient zero) from a mean and a variance.
Connectivity connectivity_from(const Prediction& p, double threshold);
/// @brief Throws std::invalid_argument unless the threshold is a finite SNR.
void require_threshold(double threshold);
/// @brief A predictor's last step: out.std holds the variance and gvar its gradient;
/// turns them into the deviation and its gradient (none where the deviation vanishes).
void variance_to_std(PredictionGrad& out, const Points& gvar);

}  // namespace commfield
