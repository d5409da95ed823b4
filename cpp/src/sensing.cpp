#include "commfield/sensing.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "commfield/paths.hpp"
#include "commfield/validation.hpp"

namespace commfield {

Sensing Sensing::quartic(double alpha, double dmax) {
  require_positive("psi_alpha", alpha);
  require_positive("psi_dmax", dmax);
  // Psi(0) = alpha dmax^4 and |Psi'| <= 4 alpha dmax^3 must be numbers, not inf.
  const double d2 = dmax * dmax;
  if (!std::isfinite(alpha * d2 * d2) || !std::isfinite(4.0 * alpha * dmax * d2)) {
    std::ostringstream m;
    m << "psi_alpha * psi_dmax^4 (Psi at distance 0) must be finite, got psi_alpha = " << alpha
      << " and psi_dmax = " << dmax;
    throw std::invalid_argument(m.str());
  }
  Sensing s;
  s.alpha_ = alpha;
  s.dmax_ = dmax;
  return s;
}

Sensing Sensing::table(double dmax, std::vector<double> psi, std::vector<double> dpsi) {
  require_positive("psi_dmax", dmax);
  if (psi.size() != dpsi.size() || psi.size() < 2) {
    std::ostringstream m;
    m << "psi_table and dpsi_table must have the same length >= 2, got " << psi.size()
      << " and " << dpsi.size();
    throw std::invalid_argument(m.str());
  }
  for (std::size_t k = 0; k < psi.size(); ++k) {
    if (!std::isfinite(psi[k]) || psi[k] < 0.0) {
      std::ostringstream m;
      m << "psi_table must hold finite values >= 0; entry " << k << " is " << psi[k];
      throw std::invalid_argument(m.str());
    }
    if (!std::isfinite(dpsi[k])) {
      std::ostringstream m;
      m << "dpsi_table must hold finite values; entry " << k << " is " << dpsi[k];
      throw std::invalid_argument(m.str());
    }
  }
  if (psi.back() != 0.0) {
    std::ostringstream m;
    m << "psi_table must end with Psi(dmax) = 0, got " << psi.back();
    throw std::invalid_argument(m.str());
  }
  Sensing s;
  s.alpha_ = 0.0;
  s.dmax_ = dmax;
  s.psi_ = std::move(psi);
  s.dpsi_ = std::move(dpsi);
  return s;
}

double Sensing::psi(double d) const {
  if (!(d < dmax_)) return 0.0;
  if (is_quartic()) {
    const double u = d * d - dmax_ * dmax_;
    return alpha_ * u * u;
  }
  return psi_kernel::Table{psi_.data(), dpsi_.data(), static_cast<int>(psi_.size()), dmax_}
      .interp(psi_.data(), std::max(d, 0.0));
}

double Sensing::dpsi(double d) const {
  if (!(d < dmax_)) return 0.0;
  if (is_quartic()) return 4.0 * alpha_ * d * (d * d - dmax_ * dmax_);
  return psi_kernel::Table{psi_.data(), dpsi_.data(), static_cast<int>(psi_.size()), dmax_}
      .interp(dpsi_.data(), std::max(d, 0.0));
}

Disk::Disk(const Grid& g, const Sensing& sensing)
    : sensing_(sensing), r2_(sensing.dmax() * sensing.dmax()) {
  // The bounding box of a disk, at most the whole grid.
  const double side = 2.0 * std::ceil(sensing.dmax() / g.cell()) + 3.0;
  const auto rows = static_cast<std::size_t>(std::min(side, static_cast<double>(g.nx())));
  const auto cols = static_cast<std::size_t>(std::min(side, static_cast<double>(g.ny())));
  rows_.resize(rows);
  guess_.resize(4 * rows);
  for (auto* v : {&dy_, &psi_, &sqrt_psi_, &dpsi_d_}) v->resize(rows * cols);
}

Disk::Disk(const Grid& g, const Sensing& sensing, std::shared_ptr<const BoolMap> occluder)
    : Disk(g, sensing) {
  set_occluder(g, std::move(occluder));
}

void Disk::set_occluder(const Grid& g, std::shared_ptr<const BoolMap> occluder) {
  if (occluder) require_grid_shape(*occluder, g, "occluder");
  occluder_ = std::move(occluder);
  placed_ = false;
}

void Disk::place(const Grid& g, double x, double y) {
  x_ = x;
  y_ = y;
  placed_ = true;
  n_rows_ = 0;
  n_cells_ = 0;
  n_occluded_ = 0;
  const double inv_h = 1.0 / g.cell(), x0 = g.x0(), y0 = g.y0(), h = g.cell(), r2 = r2_;
  const CellRange rg = g.disk_range(x, y, sensing_.dmax());
  const int nr = rg.i1 - rg.i0;
  if (nr <= 0 || rg.j1 <= rg.j0) return;
  // Pass 1, all rows at once: the row's interval [a, b) from the circle and whether its end
  // cells pass the exact test d2 < r2 (they nearly always do: then no search is needed).
  double* DX = guess_.data();
  double* A = DX + nr;
  double* B = A + nr;
  double* OK = B + nr;
  const double lo = rg.j0, hi = rg.j1;
#pragma omp simd
  for (int k = 0; k < nr; ++k) {
    const double dx = (x0 + ((rg.i0 + k) + 0.5) * h) - x;
    const double dx2 = dx * dx;
    const double half = std::sqrt(std::max(r2 - dx2, 0.0));
    const double a = std::min(std::max(std::ceil((y - half - y0) * inv_h - 0.5), lo), hi);
    const double b = std::min(std::max(std::floor((y + half - y0) * inv_h - 0.5) + 1.0, a), hi);
    // The cell test (the same expressions as in the search below) at a - 1, a, b - 1, b.
    const double d0 = (y0 + (a - 0.5) * h) - y, d1 = (y0 + (a + 0.5) * h) - y;
    const double d2 = (y0 + (b - 0.5) * h) - y, d3 = (y0 + (b + 0.5) * h) - y;
    const bool ok = (dx2 < r2) & (a < b) & (dx2 + d1 * d1 < r2) & (dx2 + d2 * d2 < r2) &
                    ((a <= lo) | !(dx2 + d0 * d0 < r2)) & ((b >= hi) | !(dx2 + d3 * d3 < r2));
    DX[k] = dx;
    A[k] = a;
    B[k] = b;
    OK[k] = ok ? 1.0 : 0.0;
  }
  psi_kernel::dispatch(sensing_, [&](const auto& k) {
    for (int r = 0; r < nr; ++r) {
      const int i = rg.i0 + r;
      const double dx = DX[r];
      const double dx2 = dx * dx;
      int j0 = static_cast<int>(A[r]), j1 = static_cast<int>(B[r]);
      if (OK[r] == 0.0) {
        // The exact search from the guess (rounding at the circle's edge, or an empty row).
        if (!(dx2 < r2)) continue;
        auto inside = [&](int j) {
          const double dy = (y0 + (j + 0.5) * h) - y;
          return dx2 + dy * dy < r2;
        };
        while (j0 > rg.j0 && inside(j0 - 1)) --j0;
        while (j0 < j1 && !inside(j0)) ++j0;
        if (j1 < j0) j1 = j0;
        while (j1 < rg.j1 && inside(j1)) ++j1;
        while (j1 > j0 && !inside(j1 - 1)) --j1;
        if (j0 >= j1) continue;
      }
      DiskRow& row = rows_[n_rows_++];  // field by field: no temporary to copy
      row.i = i;
      row.j0 = j0;
      row.j1 = j1;
      row.dx = dx;
      // Per-cell Psi of the row, with the same dy and d2 as the cell test.
      const long off = n_cells_ - j0;
      double *DY = dy_.data() + off, *PS = psi_.data() + off, *SP = sqrt_psi_.data() + off,
             *DP = dpsi_d_.data() + off;
#pragma omp simd
      for (int j = j0; j < j1; ++j) {
        const double dy = (y0 + (j + 0.5) * h) - y;
        const double d2 = dx2 + dy * dy;
        DY[j] = dy;
        PS[j] = k.psi(d2);
        SP[j] = k.sqrt_psi(d2);
        DP[j] = k.dpsi_over_d(d2);
      }
      n_cells_ += j1 - j0;
    }
    return 0;
  });
  if (occluder_) occlude(g);
}

namespace {

// Whether the segment from (u, v) (grid units, (x - x0) / h, inside the grid) to the centre
// of cell (ti, tj) enters only free cells: an Amanatides-Woo walk through the cells it
// passes, a pass through a corner (to within 1e-9 of the segment) stepping diagonally, as
// segment_free's tolerance does. Returns -1 when the walk cannot decide as segment_free
// would (a segment along a cell edge, or rounding that overshoots): the caller asks it.
int walk_free(const bool* B, int nx, int ny, double u, double v, int ti, int tj) {
  const double du = (ti + 0.5) - u, dv = (tj + 0.5) - v;
  if ((du == 0.0 && std::abs(u - std::round(u)) < 1e-9) ||
      (dv == 0.0 && std::abs(v - std::round(v)) < 1e-9))
    return -1;
  int i = std::clamp(static_cast<int>(std::floor(u)), 0, nx - 1);
  int j = std::clamp(static_cast<int>(std::floor(v)), 0, ny - 1);
  const double inf = std::numeric_limits<double>::infinity();
  const int si = du > 0.0 ? 1 : -1, sj = dv > 0.0 ? 1 : -1;
  const double tdx = du != 0.0 ? 1.0 / std::abs(du) : inf;
  const double tdy = dv != 0.0 ? 1.0 / std::abs(dv) : inf;
  double tx = du > 0.0 ? (i + 1 - u) * tdx : du < 0.0 ? (u - i) * tdx : inf;
  double ty = dv > 0.0 ? (j + 1 - v) * tdy : dv < 0.0 ? (v - j) * tdy : inf;
  const double eps = 1e-9;
  for (int n = std::abs(ti - i) + std::abs(tj - j); n >= 0; --n) {
    if (B[static_cast<long>(i) * ny + j]) return 0;
    if (i == ti && j == tj) return 1;
    if (std::abs(tx - ty) <= eps) {  // through a corner: neither side cell is entered
      i += si;
      j += sj;
      tx += tdx;
      ty += tdy;
      --n;
    } else if (tx < ty) {
      i += si;
      tx += tdx;
    } else {
      j += sj;
      ty += tdy;
    }
    if (i < 0 || i >= nx || j < 0 || j >= ny) return -1;
  }
  return -1;
}

}  // namespace

void Disk::occlude(const Grid& g) {
  const BoolMap& blocked = *occluder_;
  const int nx = g.nx(), ny = g.ny();
  // Nothing to hide unless a blocked cell lies in the rows' span.
  bool any = false;
  for (const DiskRow& r : rows()) {
    const bool* B = blocked.data() + static_cast<long>(r.i) * ny;
    for (int j = r.j0; j < r.j1 && !any; ++j) any = B[j];
    if (any) break;
  }
  if (!any) return;
  const BoolMapRef ref(blocked);
  const Eigen::Vector2d from(x_, y_);
  const double u = (x_ - g.x0()) / g.cell(), v = (y_ - g.y0()) / g.cell();
  long t = 0;
  for (const DiskRow& r : rows()) {
    for (int j = r.j0; j < r.j1; ++j, ++t) {
      int seen = walk_free(blocked.data(), nx, ny, u, v, r.i, j);
      if (seen < 0) seen = segment_free(g, ref, from, Eigen::Vector2d(g.cx(r.i), g.cy(j))) ? 1 : 0;
      if (seen) continue;
      const auto w = static_cast<std::size_t>(t);
      psi_[w] = 0.0;
      sqrt_psi_[w] = 0.0;
      dpsi_d_[w] = 0.0;
      ++n_occluded_;
    }
  }
}

}  // namespace commfield
