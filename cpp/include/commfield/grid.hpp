#pragma once
/// @brief The workspace: an axis-aligned rectangle of square cells. The one owner of the
/// cell <-> position mapping.
#include <array>

#include "commfield/types.hpp"

namespace commfield {

/// Index range [i0, i1) x [j0, j1) of cells, clipped to the grid.
struct CellRange {
  int i0, i1, j0, j1;
};

class Grid {
 public:
  /// @brief nx x ny cells of side `cell` metres, lower-left corner at (x0, y0).
  Grid(double x0, double y0, double cell, int nx, int ny);

  double x0() const { return x0_; }
  double y0() const { return y0_; }
  double cell() const { return cell_; }
  int nx() const { return nx_; }
  int ny() const { return ny_; }
  long size() const { return static_cast<long>(nx_) * ny_; }
  double cell_area() const { return cell_ * cell_; }

  /// @brief Centre of cell (i, j).
  double cx(int i) const { return x0_ + (i + 0.5) * cell_; }
  double cy(int j) const { return y0_ + (j + 0.5) * cell_; }
  /// @brief Flat index of cell (i, j) in a row-major [i, j] map.
  long flat(int i, int j) const { return static_cast<long>(i) * ny_ + j; }

  /// @brief All cell centres, row k = flat(i, j).
  Points centers() const;
  /// @brief Whether a point lies in the closed rectangle.
  bool contains(double x, double y) const;
  /// @brief Cell (i, j) containing each point; throws std::invalid_argument for a point
  /// outside the workspace.
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> cell_of(PointsRef p) const;
  /// @brief Cells whose centres may lie within distance r of (x, y), clipped to the grid.
  CellRange disk_range(double x, double y, double r) const;

 private:
  double x0_, y0_, cell_;
  int nx_, ny_;
};

}  // namespace commfield
