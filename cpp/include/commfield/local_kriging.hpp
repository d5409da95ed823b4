#pragma once
/// @brief Channel prediction (Eq. 4) and connectivity (Eq. 7) from local neighbourhoods:
/// each query conditions on its k nearest samples only (a k-d tree), with a dense k x k
/// Cholesky factor shared by consecutive queries that have the same neighbour set.
///
/// The local predictor is the dense one (Kriging) restricted to the neighbour set: with
/// k >= M it is the dense predictor, to rounding. With k < M the mean and variance jump
/// where the neighbour set changes (by little when k is large enough: see the docs for the
/// measured size); the gradients are those of the active local predictor.
#include <memory>

#include "commfield/channel.hpp"
#include "commfield/connectivity.hpp"
#include "commfield/prediction.hpp"
#include "commfield/trend.hpp"

namespace commfield {

class LocalKriging {
 public:
  /// @brief Conditions on samples y (dB) at X; the trend uses params.K_PL and params.n_PL
  /// and, with covariates (trend.hpp), params.trend_extra. Throws std::invalid_argument on
  /// bad input (k < 1, mismatched or non-finite samples, a trend of the wrong size).
  /// A neighbourhood covariance that is not positive definite (duplicate positions without
  /// a nugget) raises std::domain_error when it is met in a prediction.
  LocalKriging(PointsRef X, VectorRef y, const ChannelParams& params, const Base& base, int k,
               std::shared_ptr<const TrendCovariates> covariates = nullptr);
  ~LocalKriging();
  LocalKriging(LocalKriging&&) noexcept;
  LocalKriging& operator=(LocalKriging&&) noexcept;
  LocalKriging(const LocalKriging&) = delete;
  LocalKriging& operator=(const LocalKriging&) = delete;

  Eigen::Index size() const;
  /// @brief Neighbours per query: min(k, M).
  int neighbours() const;
  const ChannelParams& params() const;
  const Base& base() const;

  /// @brief Eq. (4) at each row of Q from the k nearest samples; the variance is clipped at 0.
  Prediction predict(PointsRef Q) const;
  /// @brief Eq. (4) with the gradients of the mean and the standard deviation.
  PredictionGrad predict_grad(PointsRef Q) const;
  /// @brief Eq. (7) and its gradient (zero at samples, at the base and where std = 0);
  /// spread as in Connectivity (0: the prediction's std).
  Connectivity connectivity(PointsRef Q, double threshold, bool with_grad,
                            double spread = 0.0) const;
  /// @brief Neighbourhood factorisations done by the last prediction call (the rest of the
  /// queries reused the factor of the query before them).
  Eigen::Index last_factorizations() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> p_;
};

}  // namespace commfield
