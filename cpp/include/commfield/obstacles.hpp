#pragma once
/// @brief Obstacles on the workspace grid: the height of each cell's obstacle top, and the
/// geometry of the radio path from the base antenna to a robot's antenna over them (3-D line
/// of sight, obstructed length, obstacles crossed) with a knife-edge diffraction loss from
/// Recommendation ITU-R P.526 ("Propagation by diffraction").
///
/// Heights. Cell (i, j) holds the height h_ij >= 0 (m) of its obstacle top above the ground,
/// 0 for a free cell. The robots' antennas stand `antenna_height` above the ground; the base
/// antenna stands `Base::height` above the robots' antenna plane (as in the path-loss distance
/// of channel.hpp), i.e. antenna_height + Base::height above the ground. The path is the 3-D
/// segment between the two antennas; s is the horizontal distance along it from the base.
///
/// Line of sight, obstructed length and crossings use the exact blocky geometry: cell (i, j)
/// is the open box of its footprint up to h_ij. The segment's horizontal projection is walked
/// cell by cell (Amanatides & Woo 1987) and, in each cell it crosses, the segment's heights at
/// the cell's entry and exit are compared with the cell's top. A segment that only touches a
/// box (an edge or a corner) is not blocked.
///
/// Diffraction profile. Knife-edge diffraction needs a profile of obstacle tops along the
/// path. A blocky profile would make the loss jump whenever the path starts or stops clipping
/// the corner of a taller cell, so the profile is sampled where the path crosses the cell
/// boundaries and the cell-centre lines (a half-cell lattice), with heights interpolated
/// bilinearly between the cell-centre tops (`profile_height`). Within one cell of either
/// antenna a top is scaled down linearly to zero with the horizontal distance to it (an
/// antenna's own surroundings are not an edge, and the loss stays finite and continuous when
/// a robot crosses a cell boundary beside a wall). Tops below kFadeHeight fade out of the
/// profile. With these choices the loss is a continuous function of the robot's position
/// (see EdgeMethod for Deygout's).
///
/// Knife edge (P.526-15 Sec. 4.1): an edge at height h above the straight line between the
/// antennas, at horizontal distances d1, d2 from them, has
///     nu = h sqrt(2/lambda (1/d1 + 1/d2))                                   (Eq. 26)
///     J(nu) = 6.9 + 20 log10(sqrt((nu - 0.1)^2 + 1) + nu - 0.1) dB, nu > -0.78 (Eq. 31)
/// and J = 0 below. Here the cut is taken at the zero of Eq. (31), nu_0 = -0.78062, so that J
/// is continuous (the two cuts differ by at most 0.004 dB).
#include <vector>

#include "commfield/channel.hpp"
#include "commfield/grid.hpp"
#include "commfield/types.hpp"

namespace commfield {

namespace detail {
template <class T>
struct PathWalk;  // the walk of one path on a scalar type (obstacles.cpp)
}  // namespace detail

/// @brief How the edges of a profile combine into one loss.
///
/// single:  the principal edge only, J(nu_p) with nu_p the largest nu on the profile.
///          Continuous in the robot's position.
/// deygout: the Deygout construction limited to three edges, as in the general method of
///          earlier editions of ITU-R P.526 (Sec. 4.5, "Method for a general terrestrial
///          path", since replaced there by the Bullington construction) and of
///          ITU-R P.452 (P.452-12 Sec. 4.2.1): the
///          principal edge p, then on each side of it the edge with the largest nu relative
///          to the sub-path from the terminal to p (t on the base side, r on the robot side),
///              L = J(nu_p) + T (J(nu_t) + J(nu_r)),  T = 1 - exp(-J(nu_p) / 6).
///          The recommendation's empirical constant C = 10 + 0.04 D (D in km), fitted for
///          terrain paths, is left out: at the tens of metres between buildings it would add
///          ~10 dB to every obstructed path, even to an isolated knife edge, whose loss
///          Sec. 4.1 gives exactly.
///          Two changes keep the loss continuous in the robot's position (each is plain
///          Deygout away from the situations it handles):
///          - Secondary edges are other obstacles. A profile point k counts as a secondary
///            edge with weight e = 1 - m / min(h_p, h_k), m the lowest top between p and k:
///            1 across a gap down to the ground, 0 on the principal's own obstacle (whose
///            adjacent points would otherwise pose as edges a hair above the sub-path). The
///            secondary loss is the largest e J(nu').
///          - Principal ties. Deygout's choice of the principal switches when two edges tie
///            in nu, and the three-edge loss can change by tens of dB there (the edge left
///            out changes). Every point within kPrincipalBlend of the largest nu is taken as
///            principal in turn for the secondary edges, and Lt + Lr averaged with weights
///            (1 - x^2)^2, x the shortfall in nu over kPrincipalBlend; Lp stays J(nu_p), so
///            the loss is never below the single edge's. The loss is continuous, but changes
///            steeply across such a switch.
enum class EdgeMethod { single, deygout };

/// @brief Speed of light (m/s), for lambda = c / f.
inline constexpr double kSpeedOfLight = 299792458.0;
/// @brief Zero of P.526 Eq. (31): J(nu) > 0 exactly for nu > kNuCut.
inline constexpr double kNuCut = -0.7806193826153579;
/// @brief Profile tops lower than this (m) fade out of the diffraction profile, so that a top
/// rising from the ground enters the loss continuously.
inline constexpr double kFadeHeight = 0.1;
/// @brief Deygout: points whose nu is within this of the largest are candidates for the
/// principal edge (see EdgeMethod::deygout).
inline constexpr double kPrincipalBlend = 0.5;

/// @brief J(nu) of P.526 Eq. (31) (dB), 0 for nu <= kNuCut.
double knife_edge_loss_db(double nu);

/// @brief One point of a diffraction profile: horizontal distance from the base (m) and
/// height of the top above the ground (m). A point of height 0 marks bare ground between two
/// obstacles (it is never an edge).
struct ProfilePoint {
  double s;
  double height;
};

/// @brief Diffraction loss (dB) over a profile between antennas at heights z_tx (at s = 0)
/// and z_rx (at s = distance) above the ground, for a wavelength (m). The points are taken in
/// order of s; points outside (0, distance) are never edges. Throws std::invalid_argument for non-finite or out-of-range
/// arguments.
double profile_diffraction_db(const std::vector<ProfilePoint>& profile, double z_tx,
                              double z_rx, double distance, double wavelength,
                              EdgeMethod method);

/// @brief The geometry of one path.
struct PathGeometry {
  bool los = true;                 ///< no obstacle top above the segment
  double obstructed_length = 0.0;  ///< horizontal metres of the path below an obstacle top
  int crossings = 0;               ///< separate obstructed stretches (obstacles crossed)
  double diffraction_db = 0.0;     ///< knife-edge loss (dB), >= 0
};

/// @brief PathGeometry for many paths, entry k for receiver k (or cell flat(i, j)).
struct GeometryArrays {
  Eigen::Array<bool, Eigen::Dynamic, 1> los;
  Vector obstructed_length;
  Eigen::VectorXi crossings;
  Vector diffraction_db;
  explicit GeometryArrays(Eigen::Index n = 0)
      : los(n), obstructed_length(n), crossings(n), diffraction_db(n) {}
};

/// @brief Gradients (per metre) with respect to the robot's position of the geometry's two
/// continuous quantities, row k for receiver k: columns d/dx and d/dy.
struct GeometryGradients {
  Points obstructed_length;
  Points diffraction_db;
};

/// @brief Radio parameters of the diffraction loss.
struct Radio {
  double frequency = 2.4e9;  ///< Hz
  EdgeMethod method = EdgeMethod::deygout;
  /// @brief Throws std::invalid_argument unless the frequency is positive and finite.
  void validate() const;
  double wavelength() const { return kSpeedOfLight / frequency; }
};

class Obstacles {
 public:
  /// @brief heights: (nx, ny) map of obstacle tops (m), finite and >= 0; antenna_height: the
  /// robots' antenna height above the ground (m), positive. Throws std::invalid_argument
  /// naming the first bad value.
  Obstacles(const Grid& grid, GridMapRef heights, double antenna_height);

  const Grid& grid() const { return grid_; }
  const GridMap& heights() const { return heights_; }
  double antenna_height() const { return antenna_height_; }

  /// @brief Bilinear interpolation of the cell-centre tops at (x, y), constant beyond the
  /// outermost centres: the surface the diffraction profile is sampled from.
  double profile_height(double x, double y) const;

  /// @brief Throws std::invalid_argument if the base is not valid or stands over an obstacle
  /// cell (the base may lie outside the workspace).
  void check_base(const Base& base) const;

  /// @brief Geometry of the path from the base antenna to a robot's antenna at (x, y), which
  /// must lie in the workspace.
  PathGeometry path(const Base& base, double x, double y, const Radio& radio) const;
  /// @brief path() for each row of `points` (OpenMP over rows; deterministic).
  GeometryArrays at(const Base& base, PointsRef points, const Radio& radio) const;
  /// @brief at() with the gradients of obstructed_length and diffraction_db with respect to
  /// (x, y), in `grad`, from one walk of each path on dual numbers carrying d/dx and d/dy
  /// (forward-mode differentiation of the crossings, the bilinear profile, the ray height,
  /// each edge's nu, J(nu) and the Deygout construction). Both are piecewise smooth: where
  /// the walk gains or loses a lattice crossing, the principal edge changes or a max/min
  /// switches branch, the gradient is that of the branch taken at (x, y). The values are
  /// at()'s: the same los and crossings, obstructed_length and diffraction_db to rounding
  /// (~1e-15 relative; the compiler may fuse the dual number's multiply-adds differently
  /// from the double walk's, so use at() where the values must be its bit for bit). With
  /// `diffraction` false the profile is not sampled and diffraction_db and its gradient are 0.
  GeometryArrays at(const Base& base, PointsRef points, const Radio& radio,
                    GeometryGradients& grad, bool diffraction = true) const;
  /// @brief path() to every cell centre, entry flat(i, j) (OpenMP over cells).
  GeometryArrays map(const Base& base, const Radio& radio) const;

  /// @brief Geometry of the path between two robots' antennas at (ax, ay) and (bx, by), both
  /// antenna_height above the ground (the walk of path() with the first robot as a base of
  /// height 0), for the robot-robot links. With `diffraction` false only los,
  /// obstructed_length and crossings are computed (diffraction_db = 0). Symmetric in the two
  /// ends up to rounding. Throws std::invalid_argument for a point outside the workspace.
  PathGeometry between(double ax, double ay, double bx, double by, const Radio& radio,
                       bool diffraction = true) const;

  /// @brief The diffraction profile of the path (the samples path() uses), for inspection
  /// and tests: heights after the near-antenna taper.
  std::vector<ProfilePoint> profile(const Base& base, double x, double y) const;

 private:
  template <class T>
  friend struct detail::PathWalk;
  GeometryArrays trace_many(const Base& base, PointsRef points, const Radio& radio,
                            GeometryGradients* grad, bool diffraction) const;
  void check_point(double x, double y, Eigen::Index row) const;

  Grid grid_;
  GridMap heights_;
  double antenna_height_;
  std::vector<unsigned char> near_;  // 1 where a cell or one of its 8 neighbours has a top
};

}  // namespace commfield
