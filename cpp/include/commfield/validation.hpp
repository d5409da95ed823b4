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

/// @brief Unless X has a row per entry of y, at least `minimum` of them, all finite. The
/// message for too few names what needs them (`needs`: "kriging", "channel learning").
void require_samples(const PointsRef& X, const VectorRef& y, Eigen::Index minimum,
                     const char* needs);

}  // namespace commfield
