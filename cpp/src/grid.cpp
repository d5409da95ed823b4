#include "commfield/grid.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "commfield/validation.hpp"

namespace commfield {

Grid::Grid(double x0, double y0, double cell, int nx, int ny)
    : x0_(x0), y0_(y0), cell_(cell), nx_(nx), ny_(ny) {
  require_point("grid origin", x0, y0);
  if (!(cell > 0.0) || !std::isfinite(cell)) {
    std::ostringstream m;
    m << "grid cell size must be a positive finite number of metres, got " << cell;
    throw std::invalid_argument(m.str());
  }
  if (nx < 1 || ny < 1) {
    std::ostringstream m;
    m << "grid needs at least one cell along each axis, got nx=" << nx << ", ny=" << ny;
    throw std::invalid_argument(m.str());
  }
  if (static_cast<long long>(nx) * ny > 2147483647LL) {
    std::ostringstream m;
    m << "grid of nx=" << nx << " x ny=" << ny << " cells has " << static_cast<long long>(nx) * ny
      << "; at most 2147483647 cells are allowed (a map of them must fit in memory)";
    throw std::invalid_argument(m.str());
  }
  // The far corner within +-kMaxCoordinate too: cell centres, distances and the lattice
  // walks of obstacles.cpp stay finite.
  require_point("grid's far corner (x0 + nx cell, y0 + ny cell)", x0 + nx * cell, y0 + ny * cell);
}

Points Grid::centers() const {
  Points c(size(), 2);
  for (int i = 0; i < nx_; ++i)
    for (int j = 0; j < ny_; ++j) {
      c(flat(i, j), 0) = cx(i);
      c(flat(i, j), 1) = cy(j);
    }
  return c;
}

bool Grid::contains(double x, double y) const {
  return x >= x0_ && x <= x0_ + nx_ * cell_ && y >= y0_ && y <= y0_ + ny_ * cell_;
}

Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> Grid::cell_of(PointsRef p) const {
  require_finite(p, "points");
  Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor> ij(p.rows(), 2);
  for (Eigen::Index k = 0; k < p.rows(); ++k) {
    const double x = p(k, 0), y = p(k, 1);
    if (!contains(x, y)) {
      std::ostringstream m;
      m << "point " << k << " = (" << x << ", " << y << ") lies outside the workspace ["
        << x0_ << ", " << x0_ + nx_ * cell_ << "] x [" << y0_ << ", " << y0_ + ny_ * cell_
        << "]";
      throw std::invalid_argument(m.str());
    }
    // The upper edge belongs to the last cell.
    ij(k, 0) = std::min(nx_ - 1, static_cast<int>(std::floor((x - x0_) / cell_)));
    ij(k, 1) = std::min(ny_ - 1, static_cast<int>(std::floor((y - y0_) / cell_)));
  }
  return ij;
}

CellRange Grid::disk_range(double x, double y, double r) const {
  // Clamped before the cast to int, so that a disk far outside the grid (or an infinite
  // radius) is an empty (or the whole) range, not an out-of-range conversion.
  auto index = [](double v, int n) { return v > 0.0 ? static_cast<int>(std::min(v, double(n))) : 0; };
  auto lo = [&](double v, double o) { return std::floor((v - r - o) / cell_ - 0.5); };
  auto hi = [&](double v, double o) { return std::ceil((v + r - o) / cell_ - 0.5) + 1.0; };
  return {index(lo(x, x0_), nx_), index(hi(x, x0_), nx_), index(lo(y, y0_), ny_),
          index(hi(y, y0_), ny_)};
}

}  // namespace commfield
