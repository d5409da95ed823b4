#pragma once
/// @brief The probability of connectivity lambda-bar (Eq. 7): from a predictor's mean and
/// deviation, with its analytic gradient, and the planner's lambda-bar map over the grid
/// (given at cell centres, interpolated between them) that the controller (Eq. 9) and the
/// destination search (Eq. 12) read; and the sources the controller reads lambda-bar from at
/// the robot's continuous position: that map (interpolated) or a channel predictor (exact).
#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "commfield/grid.hpp"
#include "commfield/prediction.hpp"

namespace commfield {

/// lambda-bar = Q((threshold - mean) / std) (Eq. 7) and its gradient.
///
/// spread: 0 (default) takes std from the prediction (the paper's Eq. 7: the kriging and
/// multipath uncertainty); s > 0 (dB) takes std = s everywhere, lambda-bar = Phi((mean -
/// threshold) / s) with gradient phi(z) grad_mean / s: the connectivity of the predicted
/// mean with a fixed margin, for planning on the mean (certainty equivalence).
struct Connectivity {
  Vector lambda;
  Points grad;
};

/// @brief lambda-bar and its gradient from a mean, deviation and their gradients.
Connectivity connectivity_from(const PredictionGrad& p, double threshold, double spread = 0.0);
/// @brief lambda-bar alone (gradient zero) from a mean and a variance.
Connectivity connectivity_from(const Prediction& p, double threshold, double spread = 0.0);
/// @brief Throws std::invalid_argument unless the threshold is a finite SNR.
void require_threshold(double threshold);
/// @brief Throws std::invalid_argument unless spread is finite and >= 0 (dB; 0: the
/// prediction's std).
void require_spread(double spread);

/// @brief Eq. (7) and its gradient (zero at samples, at the base and where std = 0) at each
/// row of Q for any predictor with predict(Q) and predict_grad(Q) (Kriging, LocalKriging).
template <class Predictor>
Connectivity connectivity_of(const Predictor& predictor, PointsRef Q, double threshold,
                             bool with_grad, double spread = 0.0) {
  require_threshold(threshold);
  require_spread(spread);
  return with_grad ? connectivity_from(predictor.predict_grad(Q), threshold, spread)
                   : connectivity_from(predictor.predict(Q), threshold, spread);
}

/// @brief lambda_bar and its gradient (1/m) at one point.
struct ConnectivityValue {
  double lam = 1.0;
  Eigen::Vector2d grad = Eigen::Vector2d::Zero();
};

/// @brief How a source evaluates lambda_bar between cell centres.
enum class LambdaEval : int { Interpolated = 0, Exact = 1 };
/// @brief "interpolated" or "exact".
const char* lambda_eval_name(LambdaEval e);

/// @brief Where the controller (Eq. 9) reads lambda_bar and its gradient at a robot's
/// continuous position. Implementations are immutable once built, so robots and threads may
/// share one.
class ConnectivitySource {
 public:
  virtual ~ConnectivitySource() = default;
  /// @brief lambda_bar(x, y) and its gradient.
  virtual ConnectivityValue connectivity_at(double x, double y) const = 0;
  /// @brief Interpolated from cell values, or evaluated exactly at the point.
  virtual LambdaEval evaluation() const = 0;
};

/// @brief lambda_bar(q) and its gradient, given at cell centres and interpolated bilinearly
/// between them (clamped to the outermost centres at the border). Default: lambda_bar = 1,
/// gradient 0 (the communication-oblivious planner).
class ConnectivityMap final : public ConnectivitySource {
 public:
  using Value = ConnectivityValue;

  explicit ConnectivityMap(const Grid& g);

  /// @brief Throws std::invalid_argument unless all three maps have the grid's shape,
  /// lambda_bar lies in [0, 1] and the gradients are finite.
  void set(const GridMapRef& lambda_bar, const GridMapRef& grad_x, const GridMapRef& grad_y);

  /// @brief Bilinear interpolation of lambda_bar and of its gradient maps at (x, y).
  Value at(double x, double y) const;
  Value connectivity_at(double x, double y) const override { return at(x, y); }
  LambdaEval evaluation() const override { return LambdaEval::Interpolated; }

  const GridMap& lambda_bar() const { return lam_; }
  const GridMap& grad_x() const { return gx_; }
  const GridMap& grad_y() const { return gy_; }

 private:
  Grid grid_;
  GridMap lam_, gx_, gy_;
};

/// @brief Eq. (7) and its analytic gradient evaluated by a channel predictor (Kriging,
/// LocalKriging: anything with connectivity(Q, threshold, with_grad)) at the exact point,
/// as Eq. (9) asks for; the gradient is zero at samples and at the base. The predictor is
/// shared (a robot's latest channel model) and only read. spread as in Connectivity (0: the
/// prediction's std). Throws std::invalid_argument for a null predictor, a non-finite
/// threshold or a bad spread, and std::domain_error from connectivity_at
/// where the predictor gives no finite lambda_bar (e.g. at the base with a zero antenna
/// height).
template <class Predictor>
class PredictorConnectivity final : public ConnectivitySource {
 public:
  PredictorConnectivity(std::shared_ptr<const Predictor> predictor, double threshold,
                        double spread = 0.0)
      : predictor_(std::move(predictor)), threshold_(threshold), spread_(spread) {
    if (!predictor_) throw std::invalid_argument("PredictorConnectivity: predictor must not be null");
    require_threshold(threshold_);
    require_spread(spread_);
  }

  ConnectivityValue connectivity_at(double x, double y) const override {
    Eigen::Matrix<double, 1, 2, Eigen::RowMajor> q(x, y);
    const Connectivity c = predictor_->connectivity(q, threshold_, true, spread_);
    ConnectivityValue v;
    v.lam = c.lambda(0);
    v.grad = c.grad.row(0).transpose();
    if (!(v.lam >= 0.0 && v.lam <= 1.0)) {
      std::ostringstream s;
      s << "the channel predictor gives lambda_bar = " << v.lam << " at (" << x << ", " << y
        << "); a probability in [0, 1] is needed";
      throw std::domain_error(s.str());
    }
    // Q(z) where phi(z) underflows: the exact gradient is 0 (0 * inf would give NaN).
    if (!v.grad.allFinite()) {
      if (v.lam != 0.0 && v.lam != 1.0) {
        std::ostringstream s;
        s << "the channel predictor gives a non-finite gradient of lambda_bar at (" << x << ", "
          << y << ")";
        throw std::domain_error(s.str());
      }
      v.grad.setZero();
    }
    return v;
  }
  LambdaEval evaluation() const override { return LambdaEval::Exact; }

  const Predictor& predictor() const { return *predictor_; }
  double threshold() const { return threshold_; }

 private:
  std::shared_ptr<const Predictor> predictor_;
  double threshold_;
  double spread_;
};

}  // namespace commfield
