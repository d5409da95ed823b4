#include "commfield/paths.hpp"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <queue>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "commfield/validation.hpp"

namespace commfield {

BoolMap inflate_obstacles(const Grid& g, const BoolMapRef& obstacle, double radius) {
  require_grid_shape(obstacle, g, "obstacle");
  if (!(radius >= 0.0) || !std::isfinite(radius))
    bad("footprint radius must be a finite number >= 0 (m), got " + str(radius));
  const int nx = g.nx(), ny = g.ny();
  const double h = g.cell();
  BoolMap out = obstacle;
  // Cell offsets (di, dj) whose square comes closer than r to a cell's centre: the nearest
  // point of the square at offset (di, dj) is (|di| - 1/2)+ h, (|dj| - 1/2)+ h away per axis.
  // Offsets beyond the grid reach no cell: at most max(nx, ny) cells each way.
  const int reach = static_cast<int>(std::min(std::ceil(radius / h + 0.5),
                                              static_cast<double>(std::max(nx, ny))));
  std::vector<std::pair<int, int>> offsets;
  for (int di = -reach; di <= reach; ++di)
    for (int dj = -reach; dj <= reach; ++dj) {
      if (di == 0 && dj == 0) continue;
      const double ex = std::max(std::abs(di) - 0.5, 0.0) * h;
      const double ey = std::max(std::abs(dj) - 0.5, 0.0) * h;
      if (ex * ex + ey * ey < radius * radius) offsets.emplace_back(di, dj);
    }
  if (offsets.empty()) return out;
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      if (!obstacle(i, j)) continue;
      for (const auto& [di, dj] : offsets) {
        const int a = i + di, b = j + dj;
        if (a >= 0 && a < nx && b >= 0 && b < ny) out(a, b) = true;
      }
    }
  return out;
}

BoolMap blocked_cells(const Grid& g, const GridMapRef& heights, double robot_height,
                      double radius) {
  require_grid_shape(heights, g, "heights");
  if (!std::isfinite(robot_height) || !(robot_height >= 0.0))
    bad("robot_height must be a finite number >= 0 (m), got " + str(robot_height));
  for (Eigen::Index i = 0; i < heights.rows(); ++i)
    for (Eigen::Index j = 0; j < heights.cols(); ++j)
      if (std::isnan(heights(i, j)))
        bad("heights must not hold NaN; entry [" + str(i) + ", " + str(j) + "] is NaN");
  const BoolMap tall = heights.array() > robot_height;
  return inflate_obstacles(g, tall, radius);
}

DistanceField distance_field(const Grid& g, const BoolMapRef& blocked, int i, int j,
                             double offset) {
  return distance_field(g, blocked, i, j, offset, nullptr);
}

DistanceField distance_field(const Grid& g, const BoolMapRef& blocked, int i, int j,
                             double offset, const std::function<bool(long, double)>& visit) {
  require_grid_shape(blocked, g, "blocked");
  const int nx = g.nx(), ny = g.ny();
  if (i < 0 || i >= nx || j < 0 || j >= ny)
    bad("source cell (" + str(i) + ", " + str(j) + ") must lie in the grid [0, " + str(nx) +
        ") x [0, " + str(ny) + ")");
  if (blocked(i, j)) bad("source cell (" + str(i) + ", " + str(j) + ") is blocked");
  if (!(offset >= 0.0) || !std::isfinite(offset))
    bad("offset must be a finite number >= 0 (m), got " + str(offset));
  const double inf = std::numeric_limits<double>::infinity();
  DistanceField f;
  f.nx = nx;
  f.ny = ny;
  f.source = g.flat(i, j);
  f.distance = GridMap::Constant(nx, ny, inf);
  f.next.assign(static_cast<std::size_t>(g.size()), -1);
  double* D = f.distance.data();
  const bool* B = blocked.data();
  const double h = g.cell(), hd = std::sqrt(2.0) * h;
  using Item = std::pair<double, long>;  // (distance, flat): the smallest first
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  std::vector<std::uint8_t> settled(visit ? static_cast<std::size_t>(g.size()) : 0, 0);
  D[f.source] = offset;
  heap.emplace(offset, f.source);
  while (!heap.empty()) {
    const double d = heap.top().first;
    const long c = heap.top().second;
    heap.pop();
    if (d > D[c]) continue;  // a stale entry
    if (visit) {
      settled[static_cast<std::size_t>(c)] = 1;
      if (!visit(c, d)) {  // stopped: only the settled cells are exact; forget the others
        for (long k = 0; k < g.size(); ++k)
          if (!settled[static_cast<std::size_t>(k)]) {
            D[k] = inf;
            f.next[static_cast<std::size_t>(k)] = -1;
          }
        return f;
      }
    }
    const int ci = static_cast<int>(c / ny), cj = static_cast<int>(c % ny);
    auto relax = [&](int a, int b, double cost) {
      const long n = g.flat(a, b);
      const double nd = d + cost;
      if (nd < D[n]) {
        D[n] = nd;
        f.next[static_cast<std::size_t>(n)] = c;
        heap.emplace(nd, n);
      }
    };
    // Side neighbours, then diagonals (only between two free side neighbours).
    const bool w = ci > 0 && !B[c - ny], e = ci + 1 < nx && !B[c + ny];
    const bool s = cj > 0 && !B[c - 1], n = cj + 1 < ny && !B[c + 1];
    if (w) relax(ci - 1, cj, h);
    if (e) relax(ci + 1, cj, h);
    if (s) relax(ci, cj - 1, h);
    if (n) relax(ci, cj + 1, h);
    if (w && s && !B[c - ny - 1]) relax(ci - 1, cj - 1, hd);
    if (w && n && !B[c - ny + 1]) relax(ci - 1, cj + 1, hd);
    if (e && s && !B[c + ny - 1]) relax(ci + 1, cj - 1, hd);
    if (e && n && !B[c + ny + 1]) relax(ci + 1, cj + 1, hd);
  }
  return f;
}

Points extract_path(const Grid& g, const DistanceField& field, int i, int j) {
  if (field.nx != g.nx() || field.ny != g.ny())
    bad("extract_path: the field is of a (" + str(field.nx) + ", " + str(field.ny) +
        ") grid, the grid is (" + str(g.nx()) + ", " + str(g.ny()) + ")");
  if (i < 0 || i >= g.nx() || j < 0 || j >= g.ny())
    bad("goal cell (" + str(i) + ", " + str(j) + ") must lie in the grid [0, " + str(g.nx()) +
        ") x [0, " + str(g.ny()) + ")");
  const long goal = g.flat(i, j);
  if (!field.reachable(goal)) return Points(0, 2);
  std::vector<long> cells;
  for (long c = goal; c != -1; c = field.next[static_cast<std::size_t>(c)]) cells.push_back(c);
  std::reverse(cells.begin(), cells.end());
  Points p(static_cast<Eigen::Index>(cells.size()), 2);
  for (std::size_t k = 0; k < cells.size(); ++k) {
    const int a = static_cast<int>(cells[k] / g.ny()), b = static_cast<int>(cells[k] % g.ny());
    p(static_cast<Eigen::Index>(k), 0) = g.cx(a);
    p(static_cast<Eigen::Index>(k), 1) = g.cy(b);
  }
  return p;
}

bool segment_free(const Grid& g, const BoolMapRef& blocked, const Eigen::Vector2d& a,
                  const Eigen::Vector2d& b) {
  const int nx = g.nx(), ny = g.ny();
  const double h = g.cell();
  auto col = [&](double x) { return std::clamp(static_cast<int>(std::floor((x - g.x0()) / h)), 0, nx - 1); };
  auto row = [&](double y) { return std::clamp(static_cast<int>(std::floor((y - g.y0()) / h)), 0, ny - 1); };
  if (blocked(col(a.x()), row(a.y())) || blocked(col(b.x()), row(b.y()))) return false;
  // Cells whose open interior the segment meets: per column strip, the segment's y-range
  // over the strip's x-range, against the rows' open intervals (a tolerance of 1e-9 h keeps
  // grazing an edge or corner out).
  const double tol = 1e-9 * h;
  const double xlo = std::min(a.x(), b.x()), xhi = std::max(a.x(), b.x());
  const int i0 = col(xlo), i1 = col(xhi);
  const double dx = b.x() - a.x(), dy = b.y() - a.y();
  for (int i = i0; i <= i1; ++i) {
    const double sx0 = g.x0() + i * h, sx1 = sx0 + h;
    const double ux0 = std::max(xlo, sx0), ux1 = std::min(xhi, sx1);
    double ylo, yhi;
    if (std::abs(dx) > tol) {
      const double y0 = a.y() + (ux0 - a.x()) / dx * dy, y1 = a.y() + (ux1 - a.x()) / dx * dy;
      ylo = std::min(y0, y1);
      yhi = std::max(y0, y1);
      if (ux1 - ux0 <= tol) continue;  // only touches the strip's edge
    } else {
      ylo = std::min(a.y(), b.y());
      yhi = std::max(a.y(), b.y());
      if (a.x() - sx0 <= tol || sx1 - a.x() <= tol) continue;  // on a column edge
    }
    const int j0 = row(ylo), j1 = row(yhi);
    for (int j = j0; j <= j1; ++j) {
      const double sy0 = g.y0() + j * h, sy1 = sy0 + h;
      if (yhi > sy0 + tol && ylo < sy1 - tol && blocked(i, j)) return false;
    }
  }
  return true;
}

}  // namespace commfield
