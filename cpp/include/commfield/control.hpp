#pragma once
/// @brief The controller of the paper's Sec. III: the disk sums of Eq. (9) and the control
/// input they make with the planner's lambda_bar (connectivity.hpp), the destination search
/// of Eq. (12) and the exact motion of Eq. (13).
#include <Eigen/Core>

#include "commfield/connectivity.hpp"
#include "commfield/grid.hpp"
#include "commfield/sensing.hpp"
#include "commfield/validation.hpp"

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

/// @brief f of Eq. (9): rho grad(lambda_bar)(xi) A + lambda_bar(xi) B.
inline Eigen::Vector2d control_input(const ControlTerms& t, const ConnectivityValue& v,
                                     double rho) {
  return rho * v.grad * t.A + v.lam * t.B;
}

/// @brief A destination of Eq. (12).
struct Destination {
  Eigen::Vector2d q = Eigen::Vector2d::Zero();  // cell centre (the robot's position if none)
  bool found = false;                           // false when U_l is empty
  long cell = -1;                               // flat index of the cell
};

/// @brief What the destination search may not pick beyond the cells outside U_l (the
/// strategy's restrictions).
struct DestinationLimits {
  const BoolMap* exclude = nullptr;  ///< grid-shaped; true: not a candidate (null: none)
  double min_distance = 0.0;         ///< cells whose centre is nearer to xi (m) are not candidates
};

/// @brief Eq. (12): q* = argmax over the cells with P_l(q) = 1/info(q) > Pbar (the set U_l of
/// Eq. 11), outside `limits.exclude` and at least `limits.min_distance` from xi, of
/// lambda_bar(q) exp(-varsigma |q - xi|), over cell centres; ties go to the lowest flat index.
/// Throws std::invalid_argument for maps or a mask of another shape than the grid's, or a
/// negative or non-finite minimum distance.
Destination find_destination(const Grid& g, const GridMap& info, double Pbar,
                             const GridMap& lambda_bar, double varsigma,
                             const Eigen::Vector2d& xi, const DestinationLimits& limits = {});

/// @brief Eq. (12) among obstacles (`blocked`, true: blocked): the same argmax with d the
/// shortest free path length from xi instead of |q - xi| (from xi to its cell's centre,
/// then over the free cells as paths.hpp's distance_field), over the cells reachable from
/// xi's cell, which must be free. A Dijkstra from that cell that stops once exp(-varsigma d)
/// falls below the best score (lambda_bar <= 1, so no farther cell can win). min_distance
/// still compares the straight distance |q - xi|.
Destination find_destination_on_paths(const Grid& g, const GridMap& info, double Pbar,
                                      const GridMap& lambda_bar, double varsigma,
                                      const Eigen::Vector2d& xi, const BoolMapRef& blocked,
                                      const DestinationLimits& limits = {});

/// @brief The cell (i, j) of a point inside the workspace (the upper edges belong to the last
/// cells) and the point's distance to that cell's centre.
struct CellOf {
  int i, j;
  double offset;
};
CellOf cell_of_point(const Grid& g, const Eigen::Vector2d& xi);

/// @brief One step of Eq. (13), xi' = kappa2 (q* - xi), integrated exactly:
/// xi <- q* + (xi - q*) exp(-kappa2 dt). With a speed limit v > 0, while kappa2 |q* - xi| > v
/// the robot moves straight towards q* at speed v for the step, without passing it.
Eigen::Vector2d goto_step(const Eigen::Vector2d& xi, const Eigen::Vector2d& target,
                          double kappa2, double dt, double speed_limit);

}  // namespace commfield
