#pragma once
/// @brief The channel model of the paper's Sec. II-A: path loss, shadowing, multipath (dB).
#include "commfield/types.hpp"

namespace commfield {

/// @brief Parameters of Upsilon(q) = K_PL - 10 n_PL log10 ||q - q_b|| + shadowing + multipath.
/// zeta2: shadowing variance (dB^2); beta: its decorrelation distance (m);
/// omega2: multipath variance (dB^2). trend_extra: the coefficients c_1 .. c_k of the extra
/// trend covariates (trend.hpp), empty for the paper's trend.
struct ChannelParams {
  double K_PL = 0.0;
  double n_PL = 0.0;
  double zeta2 = 1.0;
  double beta = 1.0;
  double omega2 = 0.0;
  Vector trend_extra = Vector();

  /// @brief Throws std::invalid_argument naming the first non-finite or out-of-range value.
  void validate() const;
};

/// @brief The fusion center: horizontal position and antenna height (m).
struct Base {
  double x = 0.0;
  double y = 0.0;
  double height = 0.0;

  /// @brief Throws std::invalid_argument unless the position is finite and within
  /// +-kMaxCoordinate and the height in [0, kMaxHeight] (validation.hpp), naming the value.
  void validate() const;
  /// @brief Squared 3-D distance from a point on the ground to the antenna.
  double dist2(double px, double py) const {
    const double dx = px - x, dy = py - y;
    return dx * dx + dy * dy + height * height;
  }
  /// @brief Second entry of gamma(q) = [1, -10 log10 ||q - q_b||] (Eq. 4).
  double gamma2(double px, double py) const;
  /// @brief Throws std::invalid_argument unless every row of p (finite points) has a positive
  /// distance to the antenna: with height 0 the path loss is log(0) at the base ("name row i
  /// = (x, y) is at the base antenna ...").
  void check_points(const PointsRef& p, const char* name) const;
};

}  // namespace commfield
