#include "commfield/control.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "commfield/paths.hpp"

namespace commfield {

namespace {

/// The candidate search of Eq. (12): cell f = (i, j) with `score` replaces the best so far if
/// it scores higher, or as high with a lower flat index (as a full scan in order would keep).
void keep_best(Destination& best, double& best_score, double score, long f, const Grid& g, int i,
               int j) {
  if (score > best_score || (score == best_score && best.found && f < best.cell)) {
    best_score = score;
    best.cell = f;
    best.q = Eigen::Vector2d(g.cx(i), g.cy(j));
    best.found = true;
  }
}

}  // namespace

ControlTerms controller_terms(const Grid& g, const Disk& disk, const GridMap& info,
                              double Pbar) {
  const long ny = g.ny();
  // Per-cell terms first (row loops without reductions vectorise however short the rows),
  // then one reduction over the disk.
  thread_local std::vector<double> terms;
  const auto n = static_cast<std::size_t>(disk.n_cells());
  if (terms.size() < 3 * n) terms.resize(3 * n);
  double* TA = terms.data();
  double* TX = TA + n;
  double* TY = TX + n;
  long off = 0;
  for (const DiskRow& r : disk.rows()) {
    const double dx = r.dx;
    const double* I = info.data() + r.i * ny;
    const long o = off - r.j0;
    const double* PS = disk.psi() + o;
    const double* DPD = disk.dpsi_over_d() + o;
    const double* DY = disk.dy() + o;
    double* a = TA + o;
    double* bx = TX + o;
    double* by = TY + o;
#pragma omp simd
    for (int j = r.j0; j < r.j1; ++j) {
      const double P = 1.0 / I[j];
      const double w = P > Pbar ? P * P : 0.0;  // Phi(P_l)
      a[j] = PS[j] * w;
      // Psi'(d) (xi - q)/d with xi - q = -(dx, dy).
      const double gpd = DPD[j] * w;
      bx[j] = -gpd * dx;
      by[j] = -gpd * DY[j];
    }
    off += r.j1 - r.j0;
  }
  double A = 0.0, Bx = 0.0, By = 0.0;
#pragma omp simd reduction(+ : A, Bx, By)
  for (std::size_t t = 0; t < n; ++t) {
    A += TA[t];
    Bx += TX[t];
    By += TY[t];
  }
  const double area = g.cell() * g.cell();
  ControlTerms t;
  t.A = A * area;
  t.B = Eigen::Vector2d(Bx * area, By * area);
  return t;
}

Destination find_destination(const Grid& g, const GridMap& info, double Pbar,
                             const GridMap& lambda_bar, double varsigma,
                             const Eigen::Vector2d& xi, const DestinationLimits& limits) {
  require_grid_shape(info, g, "info");
  require_grid_shape(lambda_bar, g, "lambda_bar");
  if (limits.exclude) require_grid_shape(*limits.exclude, g, "exclude");
  require_nonnegative("min_distance", limits.min_distance);
  require_positive("Pbar", Pbar);
  require_positive("varsigma", varsigma);
  require_point("xi", xi.x(), xi.y());
  const bool* excluded = limits.exclude ? limits.exclude->data() : nullptr;
  Destination best;
  best.q = xi;
  double best_score = -std::numeric_limits<double>::infinity();
  const int nx = g.nx(), ny = g.ny();
  // Since lambda_bar <= 1, a cell at distance d scores at most exp(-varsigma d): visit rows
  // and, within a row, cells outward from the robot and stop on each side once that bound
  // falls below the best score (ties keep the lowest flat index, as a full scan would). The
  // restrictions only remove candidates, so the bound stands.
  const int ic = std::clamp(static_cast<int>(std::floor((xi.x() - g.x0()) / g.cell())), 0, nx - 1);
  const int jc = std::clamp(static_cast<int>(std::floor((xi.y() - g.y0()) / g.cell())), 0, ny - 1);
  auto consider = [&](int i, int j, double dx2) {
    const long f = g.flat(i, j);
    const double lam = lambda_bar.data()[f];
    if (lam < best_score || !(1.0 / info.data()[f] > Pbar) || (excluded && excluded[f])) return;
    const double dy = g.cy(j) - xi.y();
    const double d = std::sqrt(dx2 + dy * dy);
    if (d < limits.min_distance) return;
    keep_best(best, best_score, lam * std::exp(-varsigma * d), f, g, i, j);
  };
  auto bound = [&](double d) { return std::exp(-varsigma * d); };
  auto row = [&](int i) -> bool {  // false once no cell of the row can reach the best
    const double dx = g.cx(i) - xi.x();
    if (bound(std::abs(dx)) < best_score) return false;
    const double dx2 = dx * dx;
    bool lo = true, hi = true;
    for (int s = 0; lo || hi; ++s) {
      if (lo) {
        const int j = jc - s;
        const double dy = g.cy(j) - xi.y();
        if (j < 0 || bound(std::sqrt(dx2 + dy * dy)) < best_score) lo = false;
        else consider(i, j, dx2);
      }
      if (hi && s > 0) {
        const int j = jc + s;
        const double dy = g.cy(std::min(j, ny - 1)) - xi.y();
        if (j >= ny || bound(std::sqrt(dx2 + dy * dy)) < best_score) hi = false;
        else consider(i, j, dx2);
      }
      if (s == 0 && jc + 1 >= ny) hi = false;
    }
    return true;
  };
  bool left = true, right = true;
  for (int s = 0; left || right; ++s) {
    if (left) left = ic - s >= 0 && row(ic - s);
    if (right && s > 0) right = ic + s < nx && row(ic + s);
    if (s == 0 && ic + 1 >= nx) right = false;
  }
  return best;
}

CellOf cell_of_point(const Grid& g, const Eigen::Vector2d& xi) {
  const int i = std::clamp(static_cast<int>(std::floor((xi.x() - g.x0()) / g.cell())), 0, g.nx() - 1);
  const int j = std::clamp(static_cast<int>(std::floor((xi.y() - g.y0()) / g.cell())), 0, g.ny() - 1);
  const double ox = xi.x() - g.cx(i), oy = xi.y() - g.cy(j);
  return {i, j, std::sqrt(ox * ox + oy * oy)};
}

Destination find_destination_on_paths(const Grid& g, const GridMap& info, double Pbar,
                                      const GridMap& lambda_bar, double varsigma,
                                      const Eigen::Vector2d& xi, const BoolMapRef& blocked,
                                      const DestinationLimits& limits) {
  require_grid_shape(info, g, "info");
  require_grid_shape(lambda_bar, g, "lambda_bar");
  if (limits.exclude) require_grid_shape(*limits.exclude, g, "exclude");
  require_nonnegative("min_distance", limits.min_distance);
  require_positive("Pbar", Pbar);
  require_positive("varsigma", varsigma);
  require_point("xi", xi.x(), xi.y());
  const bool* excluded = limits.exclude ? limits.exclude->data() : nullptr;
  const double* I = info.data();
  const double* L = lambda_bar.data();
  const int ny = g.ny();
  Destination best;
  best.q = xi;
  double best_score = -std::numeric_limits<double>::infinity();
  const CellOf c = cell_of_point(g, xi);
  (void)distance_field(g, blocked, c.i, c.j, c.offset, [&](long f, double d) {
    if (std::exp(-varsigma * d) < best_score) return false;  // no farther cell can win
    const double lam = L[f];
    if (lam < best_score || !(1.0 / I[f] > Pbar) || (excluded && excluded[f])) return true;
    const int i = static_cast<int>(f / ny), j = static_cast<int>(f % ny);
    const double dx = g.cx(i) - xi.x(), dy = g.cy(j) - xi.y();
    if (std::sqrt(dx * dx + dy * dy) < limits.min_distance) return true;
    keep_best(best, best_score, lam * std::exp(-varsigma * d), f, g, i, j);
    return true;
  });
  return best;
}

Eigen::Vector2d goto_step(const Eigen::Vector2d& xi, const Eigen::Vector2d& target,
                          double kappa2, double dt, double speed_limit) {
  const Eigen::Vector2d e = xi - target;
  const double dist = std::sqrt(e.x() * e.x() + e.y() * e.y());
  if (speed_limit > 0.0 && kappa2 * dist > speed_limit) {
    const double step = std::min(speed_limit * dt, dist);
    return xi - e * (step / dist);
  }
  return target + e * std::exp(-kappa2 * dt);
}

}  // namespace commfield
