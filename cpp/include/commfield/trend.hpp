#pragma once
/// @brief The linear trend of the channel's mean, G(q) theta (Eq. 4 generalised): the
/// paper's gamma(q) = [1, gamma2(q)], gamma2(q) = -10 log10 ||q - q_b||, followed by k
/// extra covariates g_1(q) .. g_k(q), so theta = (K_PL, n_PL, c_1, .., c_k) has 2 + k
/// entries. Without covariates (k = 0) the trend is exactly the paper's.
///
/// ObstacleCovariates takes its columns from the geometry of the path from the base antenna
/// to the robot's antenna over an obstacle map (obstacles.hpp):
///   nlos               1 - LOS indicator: a separate NLOS intercept (dB);
///   nlos_log_distance  nlos * gamma2(q): a separate NLOS path-loss exponent, as the
///                      LOS/NLOS path loss of 3GPP TR 38.901 Table 7.4.1-1;
///   diffraction_db     the knife-edge loss of ITU-R P.526 itself (dB, >= 0), so its
///                      coefficient is near -1 when the loss is what the samples see;
///   obstructed_length  horizontal metres of the path below obstacle tops;
///   crossings          number of obstacles the path crosses.
///
/// Gradients (per metre): nlos and crossings are piecewise constant, their gradient is 0
/// (it does not exist on the LOS boundary); nlos_log_distance's is nlos * grad gamma2
/// (analytic). diffraction_db and obstructed_length come from a profile walk over the cell
/// lattice: piecewise smooth, with kinks where the walk gains or loses a lattice crossing or
/// the principal edge changes. Their gradients are analytic: each path is walked once on
/// dual numbers carrying d/dx and d/dy (Obstacles::at with GeometryGradients), which
/// differentiates the lattice crossings, the bilinear profile heights, the ray height, each
/// edge's nu, J(nu) and the Deygout construction; at a kink the gradient is that of the
/// piece the point lies in. Against Richardson-extrapolated central differences they agree
/// to 1e-8 relative away from the kinks (tests/python/test_geometry_gradients.py), also where
/// a path grazes an edge near the robot and the loss rises by several dB within a
/// centimetre (|grad| ~ 600 dB/m beside a wall's corner on 0.5 m cells,
/// tests/python/test_exact_lambda.py), where the central differences of 1e-5 cells used
/// before left 1.4e-8 of the gradient, and up to 4e-6 with Deygout's loss on the city map.
#include <memory>
#include <string>
#include <vector>

#include "commfield/channel.hpp"
#include "commfield/obstacles.hpp"
#include "commfield/types.hpp"

namespace commfield {

/// @brief Extra trend columns g_1(q) .. g_k(q) and their gradients.
class TrendCovariates {
 public:
  virtual ~TrendCovariates() = default;
  /// @brief k, the number of columns.
  virtual int size() const = 0;
  /// @brief One name per column.
  virtual std::vector<std::string> names() const = 0;
  /// @brief n x k: column c holds g_c at each row of Q.
  virtual Matrix values(PointsRef Q) const = 0;
  /// @brief d/dx (gx) and d/dy (gy) of the columns, n x k each.
  virtual void gradients(PointsRef Q, Matrix& gx, Matrix& gy) const = 0;
};

/// @brief The covariates ObstacleCovariates knows (see the file comment).
enum class CovariateKind { nlos, nlos_log_distance, diffraction_db, obstructed_length, crossings };

/// @brief The kind of a name; throws std::invalid_argument naming it and the allowed ones.
CovariateKind covariate_kind(const std::string& name);
/// @brief The name of a kind.
const char* covariate_name(CovariateKind kind);
/// @brief Every covariate name, in the enum's order.
std::vector<std::string> covariate_names();

class ObstacleCovariates : public TrendCovariates {
 public:
  /// @brief Throws std::invalid_argument for an unknown, repeated or missing kind, a base
  /// over an obstacle cell (Obstacles::check_base) or a bad radio.
  ObstacleCovariates(Obstacles obstacles, const Base& base, const Radio& radio,
                     const std::vector<std::string>& kinds);

  int size() const override { return static_cast<int>(kinds_.size()); }
  std::vector<std::string> names() const override;
  /// @brief Throws std::invalid_argument for a point outside the workspace.
  Matrix values(PointsRef Q) const override;
  void gradients(PointsRef Q, Matrix& gx, Matrix& gy) const override;

  const Obstacles& obstacles() const { return obstacles_; }
  const Base& base() const { return base_; }
  const Radio& radio() const { return radio_; }
  const std::vector<CovariateKind>& kinds() const { return kinds_; }

 private:
  void fill(const GeometryArrays& g, PointsRef Q, Matrix& out) const;

  Obstacles obstacles_;
  Base base_;
  Radio radio_;
  std::vector<CovariateKind> kinds_;
};

/// @brief The trend's parameters (K_PL, n_PL, trend_extra...) as one vector.
Vector trend_coefficients(const ChannelParams& p);

/// @brief Throws std::invalid_argument unless p.trend_extra has one entry per covariate (none
/// without them).
void require_trend_size(const ChannelParams& p, const TrendCovariates* covariates);

}  // namespace commfield
