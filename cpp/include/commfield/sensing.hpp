#pragma once
/// @brief The sensing model of the paper's Sec. II: Psi(d), the inverse variance of an
/// observation taken at distance d (zero beyond the sensing radius d_max), its derivative
/// Psi'(d), the exploration weight Phi of Eq. (9), and the cells of a sensing disk.
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "commfield/grid.hpp"
#include "commfield/validation.hpp"

namespace commfield {

/// @brief Psi, pluggable: the paper's quartic, or a table of Psi and Psi' on d = 0..d_max.
class Sensing {
 public:
  /// @brief Psi(d) = alpha (d^2 - dmax^2)^2 for d < dmax, else 0 (the paper's Sec. IV).
  static Sensing quartic(double alpha, double dmax);
  /// @brief Psi and Psi' given at m >= 2 equally spaced distances d_k = k dmax / (m - 1),
  /// linearly interpolated, 0 for d >= dmax. psi must be finite and >= 0 with psi.back() = 0
  /// (Psi(dmax) = 0, so that the controller's disk integrals are continuous in xi).
  static Sensing table(double dmax, std::vector<double> psi, std::vector<double> dpsi);

  bool is_quartic() const { return psi_.empty(); }
  double dmax() const { return dmax_; }
  double alpha() const { return alpha_; }
  const std::vector<double>& psi_table() const { return psi_; }
  const std::vector<double>& dpsi_table() const { return dpsi_; }

  /// @brief Psi(d) (0 for d >= dmax).
  double psi(double d) const;
  /// @brief Psi'(d) (0 for d >= dmax).
  double dpsi(double d) const;

 private:
  Sensing() = default;
  double alpha_ = 0.0, dmax_ = 0.0;
  std::vector<double> psi_, dpsi_;
};

/// @brief Phi(P) = P^2 if P > Pbar else 0 (Eq. 9).
inline double phi(double P, double Pbar) { return P > Pbar ? P * P : 0.0; }

/// @brief Psi evaluated from the squared distance d2 < dmax^2, for the per-cell loops. The
/// quartic needs no square root: sqrt(Psi) = sqrt(alpha) (dmax^2 - d2) and
/// Psi'(d) / d = 4 alpha (d2 - dmax^2).
namespace psi_kernel {

struct Quartic {
  double alpha, r2, sqrt_alpha;
  double psi(double d2) const {
    const double u = d2 - r2;
    return alpha * u * u;
  }
  double sqrt_psi(double d2) const { return sqrt_alpha * (r2 - d2); }
  double dpsi_over_d(double d2) const { return 4.0 * alpha * (d2 - r2); }
};

struct Table {
  const double* psi_t;
  const double* dpsi_t;
  int m;
  double dmax;
  double interp(const double* t, double d) const {
    const double u = std::min(d, dmax) / dmax * (m - 1);
    const int k = std::min(static_cast<int>(u), m - 2);
    const double w = u - k;
    return t[k] * (1.0 - w) + t[k + 1] * w;
  }
  double psi(double d2) const { return interp(psi_t, std::sqrt(d2)); }
  double sqrt_psi(double d2) const { return std::sqrt(psi(d2)); }
  // The cell at d = 0 has no direction; its term in Eq. (9) is zero.
  double dpsi_over_d(double d2) const {
    const double d = std::sqrt(d2);
    return d > 0.0 ? interp(dpsi_t, d) / d : 0.0;
  }
};

/// @brief Calls fn(kernel) with the kernel type matching s (one branch per call, not per cell).
template <class Fn>
decltype(auto) dispatch(const Sensing& s, Fn&& fn) {
  if (s.is_quartic())
    return fn(Quartic{s.alpha(), s.dmax() * s.dmax(), std::sqrt(s.alpha())});
  return fn(Table{s.psi_table().data(), s.dpsi_table().data(),
                  static_cast<int>(s.psi_table().size()), s.dmax()});
}

}  // namespace psi_kernel

/// @brief Cells (i, j0..j1-1) of one row of a disk, with dx = cx(i) - x.
struct DiskRow {
  int i, j0, j1;
  double dx;
};

/// @brief A sensing disk: the cells whose centres lie strictly inside the sensing radius of
/// a robot at (x, y), dx^2 + dy^2 < dmax^2 with dx = cx(i) - x, dy = cy(j) - y (exactly the
/// cells with Psi > 0), row by row, with Psi, sqrt(Psi) and Psi'(d)/d of each cell, so that
/// the kernels applying one disk several times in a step (fusion center, every linked
/// assessment, controller) evaluate Psi once. Placing allocates nothing.
///
/// Occlusion (set_occluder): with a grid-shaped mask (true: blocked) a cell whose centre the
/// robot cannot see gets Psi = sqrt(Psi) = Psi'(d)/d = 0 (not sensed, and no pull in
/// Eq. 9). Seen means segment_free (paths.hpp) from the robot to the cell centre: the
/// segment enters only free cells, so blocked cells are never sensed and a segment that only
/// grazes a blocked cell's edge or corner sees past it. The cells stay in the disk (rows and
/// n_cells() do not change), so every consumer takes the occluded disk as it is. Without a
/// mask the disk is exactly the free-space one.
class Disk {
 public:
  Disk(const Grid& g, const Sensing& sensing);
  /// @brief The disk with occlusion by `occluder` (null: none), see set_occluder().
  Disk(const Grid& g, const Sensing& sensing, std::shared_ptr<const BoolMap> occluder);

  /// @brief Occlusion by `occluder` (grid-shaped, true: blocked; null: none) from the next
  /// place() on. Throws std::invalid_argument for a mask of another shape than the grid's.
  void set_occluder(const Grid& g, std::shared_ptr<const BoolMap> occluder);
  bool occludes() const { return occluder_ != nullptr; }
  /// @brief Cells of the last placement that the occluder hid (0 without one).
  long n_occluded() const { return n_occluded_; }

  /// @brief Moves the disk's centre to (x, y) and recomputes its cells and their Psi.
  void place(const Grid& g, double x, double y);
  /// @brief Whether the disk has been placed at exactly (x, y).
  bool placed_at(double x, double y) const { return placed_ && x == x_ && y == y_; }

  double x() const { return x_; }
  double y() const { return y_; }
  double radius() const { return sensing_.dmax(); }
  const Sensing& sensing() const { return sensing_; }
  /// @brief The rows, for range-for.
  struct Rows {
    const DiskRow *b, *e;
    const DiskRow* begin() const { return b; }
    const DiskRow* end() const { return e; }
    std::size_t size() const { return static_cast<std::size_t>(e - b); }
  };
  Rows rows() const { return {rows_.data(), rows_.data() + n_rows_}; }
  long n_cells() const { return n_cells_; }
  /// @brief Per cell, in row order (cell t of row r is j = r.j0 + t - offset of r):
  /// dy, Psi, sqrt(Psi) and Psi'(d)/d (0 at d = 0 for a table).
  const double* dy() const { return dy_.data(); }
  const double* psi() const { return psi_.data(); }
  const double* sqrt_psi() const { return sqrt_psi_.data(); }
  const double* dpsi_over_d() const { return dpsi_d_.data(); }

 private:
  void occlude(const Grid& g);  // zeroes the cells the occluder hides
  Sensing sensing_;
  double r2_ = 0.0, x_ = 0.0, y_ = 0.0;
  std::vector<DiskRow> rows_;  // capacity for every row of the bounding box; n_rows_ used
  std::size_t n_rows_ = 0;
  std::vector<double> dy_, psi_, sqrt_psi_, dpsi_d_;
  std::vector<double> guess_;  // per row of the bounding box: dx, interval guess, exactness
  std::shared_ptr<const BoolMap> occluder_;
  long n_cells_ = 0, n_occluded_ = 0;
  bool placed_ = false;
};

}  // namespace commfield
