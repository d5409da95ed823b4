#pragma once
/// @brief The controller of the paper's Sec. III: the disk sums of Eq. (9), the planner's
/// probability of connectivity lambda_bar between cell centres, the destination search of
/// Eq. (12) and the exact motion of Eq. (13).
#include <Eigen/Core>

#include "commfield/grid.hpp"
#include "commfield/sensing.hpp"

namespace commfield {

/// @brief The two sums of Eq. (9) over the sensing disk S at xi, with Phi(P_l) and cell area
/// h^2: A = sum Psi(|q - xi|) Phi h^2 and B = sum Psi'(|q - xi|) (xi - q)/|xi - q| Phi h^2
/// (the cell at q = xi adds nothing to B). B is the exact gradient of A in xi.
struct ControlTerms {
  double A = 0.0;
  Eigen::Vector2d B = Eigen::Vector2d::Zero();
};

/// @brief The sums of Eq. (9) over the cells of `disk` (placed at xi) for the assessment
/// with information map info = 1 / P_l.
ControlTerms controller_terms(const Grid& g, const Disk& disk, const GridMap& info, double Pbar);

/// @brief lambda_bar(q) and its gradient, given at cell centres and interpolated bilinearly
/// between them (clamped to the outermost centres at the border). Default: lambda_bar = 1,
/// gradient 0 (the communication-oblivious planner).
class ConnectivityMap {
 public:
  explicit ConnectivityMap(const Grid& g);

  /// @brief Throws std::invalid_argument unless all three maps have the grid's shape,
  /// lambda_bar lies in [0, 1] and the gradients are finite.
  void set(const GridMapRef& lambda_bar, const GridMapRef& grad_x, const GridMapRef& grad_y);

  struct Value {
    double lam = 1.0;
    Eigen::Vector2d grad = Eigen::Vector2d::Zero();
  };
  /// @brief Bilinear interpolation of lambda_bar and of its gradient maps at (x, y).
  Value at(double x, double y) const;

  const GridMap& lambda_bar() const { return lam_; }
  const GridMap& grad_x() const { return gx_; }
  const GridMap& grad_y() const { return gy_; }

 private:
  Grid grid_;
  GridMap lam_, gx_, gy_;
};

/// @brief f of Eq. (9): rho grad(lambda_bar)(xi) A + lambda_bar(xi) B.
inline Eigen::Vector2d control_input(const ControlTerms& t, const ConnectivityMap::Value& v,
                                     double rho) {
  return rho * v.grad * t.A + v.lam * t.B;
}

/// @brief A destination of Eq. (12).
struct Destination {
  Eigen::Vector2d q = Eigen::Vector2d::Zero();  // cell centre (the robot's position if none)
  bool found = false;                           // false when U_l is empty
  long cell = -1;                               // flat index of the cell
};

/// @brief Eq. (12): q* = argmax over the cells with P_l(q) = 1/info(q) > Pbar (the set U_l of
/// Eq. 11) of lambda_bar(q) exp(-varsigma |q - xi|), over cell centres; ties go to the lowest
/// flat index.
Destination find_destination(const Grid& g, const GridMap& info, double Pbar,
                             const GridMap& lambda_bar, double varsigma,
                             const Eigen::Vector2d& xi);

/// @brief One step of Eq. (13), xi' = kappa2 (q* - xi), integrated exactly:
/// xi <- q* + (xi - q*) exp(-kappa2 dt). With a speed limit v > 0, while kappa2 |q* - xi| > v
/// the robot moves straight towards q* at speed v for the step, without passing it.
Eigen::Vector2d goto_step(const Eigen::Vector2d& xi, const Eigen::Vector2d& target,
                          double kappa2, double dt, double speed_limit);

}  // namespace commfield
