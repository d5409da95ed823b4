#pragma once
/// @brief Argument checks shared by the whole core. Each throws std::invalid_argument with a
/// message that starts with the name of the bad value and says what is allowed.
#include <sstream>
#include <stdexcept>
#include <string>

#include "commfield/grid.hpp"
#include "commfield/types.hpp"

namespace commfield {

/// @brief A map of flags over the grid, indexed [i, j] like GridMap (NumPy bool, C order).
using BoolMap = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using BoolMapRef = Eigen::Ref<const BoolMap>;

/// @brief Throws std::invalid_argument(message): the one way the core reports a bad argument.
[[noreturn]] inline void bad(const std::string& message) { throw std::invalid_argument(message); }
/// @brief A value as its message text (operator<<).
template <class T>
std::string str(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// @brief "name must be a finite positive number, got v" unless 0 < v < inf.
void require_positive(const char* name, double v);
/// @brief "name must be a finite non-negative number, got v" unless 0 <= v < inf.
void require_nonnegative(const char* name, double v);
/// @brief "name must be finite, got v" unless v is finite.
void require_finite(const char* name, double v);

/// @brief The largest |coordinate| (m) a position may have: differences of two positions and
/// their squares (distances, path lengths) stay finite.
inline constexpr double kMaxCoordinate = 1e150;
/// @brief The highest obstacle top or antenna (m): as for coordinates, its square stays finite
/// (commfield.channel.MAX_HEIGHT on the Python side).
inline constexpr double kMaxHeight = 1e150;
/// @brief Unless x and y are finite and within +-kMaxCoordinate: "name must be a finite point,
/// got (x, y)" or "name must be a point within +-1e+150 m of the origin, got (x, y)". The one
/// check of every coordinate pair a caller gives (a NaN would become a cell index).
void require_point(const char* name, double x, double y);
/// @brief require_point for every row: "name must be finite; row i is (x, y)" or "name must
/// lie within +-1e+150 m of the origin; row i is (x, y)".
void require_points(const PointsRef& a, const std::string& name);
/// @brief "name must be a finite number in [0, 1e+150] m, got v" unless 0 <= v <= kMaxHeight.
void require_height(const char* name, double v);
/// @brief "name must be an integer >= 1, got v" unless v >= 1.
template <class I>
void require_at_least_one(const char* name, I v) {
  if (v < 1) {
    std::ostringstream m;
    m << name << " must be an integer >= 1, got " << v;
    throw std::invalid_argument(m.str());
  }
}

/// @brief Unless all entries are finite (what: a name for the message).
void require_finite(const Eigen::Ref<const Eigen::MatrixXd>& a, const std::string& what);
void require_finite(const PointsRef& a, const std::string& what);
/// @brief Unless every entry of a grid map is finite ("name must be finite; entry [i, j] is v").
void require_finite_map(const GridMapRef& m, const char* name);

/// @brief Unless a rows x cols map has the grid's shape (nx, ny): the one shape check of every
/// grid-shaped input ("name must have the grid's shape (nx, ny), got (rows, cols)").
void require_grid_shape(Eigen::Index rows, Eigen::Index cols, const Grid& g, const char* name);
template <class Map>
void require_grid_shape(const Map& m, const Grid& g, const char* name) {
  require_grid_shape(m.rows(), m.cols(), g, name);
}

/// @brief The largest |SNR sample| (dB) taken: the samples' squares, and so their variance
/// and the covariance parameters learned from them, stay finite.
inline constexpr double kMaxSnrDb = 1e150;
/// @brief Unless X has a row per entry of y, at least `minimum` of them, positions finite and
/// within +-kMaxCoordinate, values finite and within +-kMaxSnrDb. The message for too few
/// names what needs them (`needs`: "kriging", "channel learning").
void require_samples(const PointsRef& X, const VectorRef& y, Eigen::Index minimum,
                     const char* needs);

}  // namespace commfield
