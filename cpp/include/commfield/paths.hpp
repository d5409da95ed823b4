#pragma once
/// @brief Where a ground robot can be and how far it has to drive: the free-space map of a
/// grid with obstacles (cells a robot of a given footprint may occupy) and shortest free
/// paths over it (8-connected Dijkstra).
///
/// The graph: one node per free cell; edges to the 4 side neighbours (cost h, the cell
/// side) and to the 4 diagonal neighbours (cost sqrt(2) h) only when both side neighbours
/// the diagonal passes are free too (no corner cutting). The segment between the centres of
/// two cells joined by an edge then stays inside free cells, and so does the segment from any
/// point of a cell to the centre of a neighbour it is joined to: a robot following a path of
/// cell centres never touches a blocked cell.
#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "commfield/grid.hpp"
#include "commfield/validation.hpp"

namespace commfield {

/// @brief The cells a robot may occupy: `obstacle` cells, inflated by the footprint radius.
/// A cell is blocked iff some obstacle cell's square comes closer to its centre than `radius`
/// (m): the robot's disk of that radius about the cell centre would overlap the obstacle
/// (radius 0, or below h / 2: the obstacle cells only). Throws std::invalid_argument for a
/// mask of another shape than the grid's or a negative or non-finite radius.
BoolMap inflate_obstacles(const Grid& g, const BoolMapRef& obstacle, double radius);

/// @brief inflate_obstacles of the cells whose obstacle top is higher than `robot_height`
/// (heights in m above the ground, per cell; NaN is an error).
BoolMap blocked_cells(const Grid& g, const GridMapRef& heights, double robot_height,
                      double radius);

/// @brief Shortest free path lengths from one source to every cell and the next cell on a
/// shortest path back to the source.
struct DistanceField {
  int nx = 0, ny = 0;
  long source = -1;            ///< flat index of the source cell
  GridMap distance;            ///< (nx, ny) path length (m); +inf where unreachable or blocked
  std::vector<long> next;      ///< per cell: the neighbour one edge nearer the source (-1: none)
  double at(long flat) const { return distance.data()[flat]; }
  bool reachable(long flat) const { return std::isfinite(distance.data()[flat]); }
};

/// @brief Dijkstra over the free cells of `blocked` (true: blocked) from cell (i, j), which
/// must be free; `offset` (m, >= 0) is added to every distance (the way from a point to its
/// cell's centre). Deterministic: a binary heap ordered by (distance, flat index).
DistanceField distance_field(const Grid& g, const BoolMapRef& blocked, int i, int j,
                             double offset = 0.0);

/// @brief distance_field that calls visit(flat, distance) on each cell as Dijkstra settles
/// it (in order of distance, the source first) and stops when visit returns false: cells
/// not settled by then keep +inf (and next -1), so the field is exact only up to there.
DistanceField distance_field(const Grid& g, const BoolMapRef& blocked, int i, int j,
                             double offset, const std::function<bool(long, double)>& visit);

/// @brief The shortest free path from the field's source to cell (i, j) as the centres of the
/// cells it passes, source first, goal last (not smoothed: each segment joins two neighbours,
/// so the polyline stays in free cells and its length is the field's distance). Empty when
/// the goal is unreachable.
Points extract_path(const Grid& g, const DistanceField& field, int i, int j);

/// @brief Whether the segment a -> b (both inside the workspace) crosses only free cells: the
/// cells of its end points (a point on a cell edge belongs to the cell above / right of it,
/// as everywhere in the core) and every cell whose interior it passes through. A segment
/// that only grazes a cell's edge or corner does not enter it.
bool segment_free(const Grid& g, const BoolMapRef& blocked, const Eigen::Vector2d& a,
                  const Eigen::Vector2d& b);

}  // namespace commfield
