#include "commfield/obstacles.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace commfield {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void require_positive(const char* name, double v) {
  if (!(std::isfinite(v) && v > 0.0)) {
    std::ostringstream m;
    m << name << " must be a finite positive number, got " << v;
    throw std::invalid_argument(m.str());
  }
}

/// nu of a profile point relative to the line from (s0, z0) to (s1, z1) (P.526 Eq. 26), with
/// the fade of low tops: at height 0 the point lies below nu = -1, whatever the geometry.
double edge_nu(const ProfilePoint& p, double s0, double z0, double s1, double z1,
               double two_over_lambda) {
  const double d1 = p.s - s0, d2 = s1 - p.s;
  if (!(d1 > 0.0 && d2 > 0.0)) return -kInf;
  const double zl = z0 + (z1 - z0) * (d1 / (s1 - s0));
  const double w = std::sqrt(two_over_lambda * (1.0 / d1 + 1.0 / d2));
  double nu = (p.height - zl) * w;
  if (p.height < kFadeHeight) nu -= (1.0 - p.height / kFadeHeight) * (std::abs(zl) * w + 1.0);
  return nu;
}

/// Largest nu over the points with s in (s0, s1), relative to the line (s0, z0)-(s1, z1);
/// `at` receives its index (-1 if none).
double max_nu(const std::vector<ProfilePoint>& pts, double s0, double z0, double s1, double z1,
              double two_over_lambda, long& at) {
  double best = -kInf;
  at = -1;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double nu = edge_nu(pts[k], s0, z0, s1, z1, two_over_lambda);
    if (nu > best) {
      best = nu;
      at = static_cast<long>(k);
    }
  }
  return best;
}

/// The loss of the secondary edge on one side (step -1: towards the base, +1: towards the
/// robot) of the principal point p, relative to the sub-path from (s0, z0) to (s1, z1). A
/// point counts as a separate edge in proportion to how far the profile dips between it and
/// p: e = 1 - m / min(h_p, h_k), m the lowest top from p to it (1 across a gap down to the
/// ground, 0 on the principal's own obstacle). The largest e J(nu') is the secondary loss.
double secondary_db(const std::vector<ProfilePoint>& pts, std::size_t p, int step, double s0,
                    double z0, double s1, double z1, double two_over_lambda) {
  const double hp = pts[p].height;
  double lowest = hp, best = 0.0;
  for (long k = static_cast<long>(p) + step; k >= 0 && k < static_cast<long>(pts.size());
       k += step) {
    const ProfilePoint& q = pts[static_cast<std::size_t>(k)];
    lowest = std::min(lowest, q.height);
    if (!(q.height > 0.0)) continue;  // ground: never an edge
    const double e = 1.0 - lowest / std::min(hp, q.height);
    if (!(e > 0.0)) continue;  // still on the principal's obstacle
    const double nu = edge_nu(q, s0, z0, s1, z1, two_over_lambda);
    if (!(nu > kNuCut)) continue;
    best = std::max(best, e * knife_edge_loss_db(nu));
  }
  return best;
}

/// Deygout's secondary losses with point p as the principal edge, on each side relative to
/// the sub-path through its top.
double secondaries_db(const std::vector<ProfilePoint>& pts, std::size_t p, double z_tx,
                      double z_rx, double distance, double two_over_lambda) {
  const ProfilePoint& e = pts[p];
  return secondary_db(pts, p, -1, 0.0, z_tx, e.s, e.height, two_over_lambda) +
         secondary_db(pts, p, +1, e.s, e.height, distance, z_rx, two_over_lambda);
}

double diffraction(const std::vector<ProfilePoint>& pts, double z_tx, double z_rx,
                   double distance, double wavelength, EdgeMethod method) {
  const double k2 = 2.0 / wavelength;  // 2 / lambda of Eq. (26)
  long p = -1;
  const double nu_p = max_nu(pts, 0.0, z_tx, distance, z_rx, k2, p);
  if (p < 0 || nu_p <= kNuCut) return 0.0;
  const double lp = knife_edge_loss_db(nu_p);
  if (method == EdgeMethod::single) return lp;
  // Deygout: L = Lp + T (Lt + Lr), T = 1 - exp(-Lp / 6). Every point within kPrincipalBlend
  // of the largest nu is taken as the principal for the secondary edges, and their losses
  // averaged with weights (1 - x^2)^2, x its shortfall over kPrincipalBlend: the weights vary
  // continuously, so the loss does not jump when two edges swap as principal.
  double sum_w = 0.0, sum_l = 0.0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double x = (nu_p - edge_nu(pts[k], 0.0, z_tx, distance, z_rx, k2)) / kPrincipalBlend;
    if (!(x < 1.0)) continue;
    const double w = (1.0 - x * x) * (1.0 - x * x);
    sum_w += w;
    sum_l += w * secondaries_db(pts, k, z_tx, z_rx, distance, k2);
  }
  return lp + (1.0 - std::exp(-lp / 6.0)) * (sum_l / sum_w);
}

}  // namespace

double knife_edge_loss_db(double nu) {
  if (!(nu > kNuCut)) return 0.0;  // includes nu = -inf (no edge)
  const double u = nu - 0.1;
  return std::max(0.0, 6.9 + 20.0 * std::log10(std::sqrt(u * u + 1.0) + u));
}

double profile_diffraction_db(const std::vector<ProfilePoint>& profile, double z_tx,
                              double z_rx, double distance, double wavelength,
                              EdgeMethod method) {
  require_positive("distance", distance);
  require_positive("wavelength", wavelength);
  if (!std::isfinite(z_tx) || !std::isfinite(z_rx))
    throw std::invalid_argument("antenna heights must be finite");
  for (std::size_t k = 0; k < profile.size(); ++k)
    if (!std::isfinite(profile[k].s) || !std::isfinite(profile[k].height) ||
        profile[k].height < 0.0) {
      std::ostringstream m;
      m << "profile point " << k << " = (" << profile[k].s << ", " << profile[k].height
        << ") must be finite with a non-negative height";
      throw std::invalid_argument(m.str());
    }
  std::vector<ProfilePoint> sorted(profile);
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const ProfilePoint& a, const ProfilePoint& b) { return a.s < b.s; });
  return diffraction(sorted, z_tx, z_rx, distance, wavelength, method);
}

void Radio::validate() const { require_positive("frequency (Hz)", frequency); }

Obstacles::Obstacles(const Grid& grid, GridMapRef heights, double antenna_height)
    : grid_(grid), heights_(heights), antenna_height_(antenna_height) {
  if (heights.rows() != grid.nx() || heights.cols() != grid.ny()) {
    std::ostringstream m;
    m << "obstacle heights must have the grid's shape (" << grid.nx() << ", " << grid.ny()
      << "), got (" << heights.rows() << ", " << heights.cols() << ")";
    throw std::invalid_argument(m.str());
  }
  for (Eigen::Index i = 0; i < heights.rows(); ++i)
    for (Eigen::Index j = 0; j < heights.cols(); ++j) {
      const double h = heights(i, j);
      if (!(std::isfinite(h) && h >= 0.0)) {
        std::ostringstream m;
        m << "obstacle heights must be finite and >= 0 m; cell (" << i << ", " << j
          << ") is " << h;
        throw std::invalid_argument(m.str());
      }
    }
  require_positive("antenna_height (m)", antenna_height);
  const int nx = grid.nx(), ny = grid.ny();
  near_.assign(static_cast<std::size_t>(grid.size()), 0);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      if (!(heights_(i, j) > 0.0)) continue;
      for (int a = std::max(i - 1, 0); a <= std::min(i + 1, nx - 1); ++a)
        for (int b = std::max(j - 1, 0); b <= std::min(j + 1, ny - 1); ++b)
          near_[static_cast<std::size_t>(grid.flat(a, b))] = 1;
    }
}

double Obstacles::profile_height(double x, double y) const {
  const int nx = grid_.nx(), ny = grid_.ny();
  const double fx = std::clamp((x - grid_.x0()) / grid_.cell() - 0.5, 0.0, nx - 1.0);
  const double fy = std::clamp((y - grid_.y0()) / grid_.cell() - 0.5, 0.0, ny - 1.0);
  const int i0 = std::min(static_cast<int>(fx), std::max(nx - 2, 0));
  const int j0 = std::min(static_cast<int>(fy), std::max(ny - 2, 0));
  const int i1 = std::min(i0 + 1, nx - 1), j1 = std::min(j0 + 1, ny - 1);
  const double tx = fx - i0, ty = fy - j0;
  const double* h = heights_.data();
  const double h00 = h[grid_.flat(i0, j0)], h10 = h[grid_.flat(i1, j0)];
  const double h01 = h[grid_.flat(i0, j1)], h11 = h[grid_.flat(i1, j1)];
  return (1.0 - ty) * ((1.0 - tx) * h00 + tx * h10) + ty * ((1.0 - tx) * h01 + tx * h11);
}

void Obstacles::check_base(const Base& base) const {
  base.validate();
  if (!grid_.contains(base.x, base.y)) return;
  Points p(1, 2);
  p << base.x, base.y;
  const auto ij = grid_.cell_of(p);
  const double h = heights_(ij(0, 0), ij(0, 1));
  if (h > 0.0) {
    std::ostringstream m;
    m << "the base at (" << base.x << ", " << base.y << ") stands over obstacle cell ("
      << ij(0, 0) << ", " << ij(0, 1) << ") of height " << h
      << " m; place it over a free cell (height 0)";
    throw std::invalid_argument(m.str());
  }
}

void Obstacles::check_point(double x, double y, Eigen::Index row) const {
  if (!std::isfinite(x) || !std::isfinite(y) || !grid_.contains(x, y)) {
    std::ostringstream m;
    m << "point " << row << " = (" << x << ", " << y << ") lies outside the workspace";
    throw std::invalid_argument(m.str());
  }
}

/// The walk of one path over the half-cell lattice: lines u = k (x = x0 + k cell / 2) and
/// v = l, with t in [0, 1] the fraction of the way from the base to the robot.
struct Obstacles::Walk {
  const Obstacles& o;
  double bx, by, dx, dy, dist, z_b, z_r;
  PathGeometry& g;
  std::vector<ProfilePoint>* prof;
  bool in_run = false;

  // One piece [ta, tb] of the path inside the half cell (a, b), i.e. inside cell (a/2, b/2).
  void piece(int a, int b, double ta, double tb) {
    if (!(tb > ta)) return;  // a touch at a corner neither blocks nor ends a run
    const double h = o.heights_(a >> 1, b >> 1);
    double from = tb;  // start of the stretch below the top (the segment descends)
    if (h > 0.0) {
      if (z_b == z_r) {
        if (h > z_r) from = ta;
      } else {
        from = std::max(ta, (z_b - h) / (z_b - z_r));  // z(t) < h for t > from
      }
    }
    if (from < tb) {
      g.obstructed_length += (tb - from) * dist;
      if (!(in_run && from == ta)) ++g.crossings;
      in_run = true;
    } else {
      in_run = false;
    }
  }

  // A profile point where the path crosses a lattice line, on the boundary of half cell (a, b).
  void sample(int a, int b, double t) {
    if (!prof || !(t > 0.0 && t < 1.0)) return;
    // The four centres around a point of cell c lie in c's 3 x 3 neighbourhood.
    double h = o.near_[static_cast<std::size_t>(o.grid_.flat(a >> 1, b >> 1))]
                   ? o.profile_height(bx + t * dx, by + t * dy)
                   : 0.0;
    const double s = t * dist;
    if (h > 0.0) {
      const double r = std::min(s, dist - s), cell = o.grid_.cell();
      if (r < cell) h *= r / cell;  // an antenna's own surroundings are not an edge
    }
    // Bare ground is no edge; one point of height 0 marks each gap between obstacles.
    if (h > 0.0 || (!prof->empty() && prof->back().height > 0.0)) prof->push_back({s, h});
  }
};

namespace {

/// Liang-Barsky: the part [t0, t1] of t in [0, 1] where (x + t dx, y + t dy) is in the box.
bool clip(double x, double y, double dx, double dy, const Grid& g, double& t0, double& t1) {
  const double lo[2] = {g.x0(), g.y0()};
  const double hi[2] = {g.x0() + g.nx() * g.cell(), g.y0() + g.ny() * g.cell()};
  const double p[2] = {x, y}, d[2] = {dx, dy};
  t0 = 0.0;
  t1 = 1.0;
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0) {
      if (p[k] < lo[k] || p[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - p[k]) / d[k], tb = (hi[k] - p[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

/// The half cell a point at lattice coordinate u lies in, for a walk in direction du (a point
/// on a line belongs to the half cell ahead), clamped to [0, n).
int start_index(double u, double du, int n) {
  double f = std::floor(u);
  if (du < 0.0 && f == u) f -= 1.0;
  return static_cast<int>(std::clamp(f, 0.0, n - 1.0));
}

}  // namespace

void Obstacles::walk(const Base& base, double x, double y, PathGeometry& g,
                     std::vector<ProfilePoint>* prof) const {
  g = PathGeometry{};
  if (prof) prof->clear();
  const double dx = x - base.x, dy = y - base.y;
  const double dist = std::hypot(dx, dy);
  if (!(dist > 0.0)) return;
  double t0 = 0.0, t1 = 1.0;
  if (!clip(base.x, base.y, dx, dy, grid_, t0, t1)) return;
  Walk w{*this, base.x, base.y, dx, dy, dist, antenna_height_ + base.height, antenna_height_,
         g, prof};

  const double half = 0.5 * grid_.cell();
  const int nu = 2 * grid_.nx(), nv = 2 * grid_.ny();
  const double ub = (base.x - grid_.x0()) / half, vb = (base.y - grid_.y0()) / half;
  const double du = dx / half, dv = dy / half;
  int a = start_index(ub + t0 * du, du, nu), b = start_index(vb + t0 * dv, dv, nv);
  const int su = du > 0.0 ? 1 : -1, sv = dv > 0.0 ? 1 : -1;
  // Next lattice line ahead and the t at which the path reaches it (exact, not accumulated).
  int ku = du > 0.0 ? a + 1 : a, kv = dv > 0.0 ? b + 1 : b;
  double tu = du != 0.0 ? (ku - ub) / du : kInf, tv = dv != 0.0 ? (kv - vb) / dv : kInf;
  if (t0 > 0.0) w.sample(a, b, t0);  // entering the workspace from a base outside it
  double t = t0;
  for (;;) {
    const double tn = std::min({tu, tv, t1});
    w.piece(a, b, t, tn);
    if (tn >= t1) break;
    if (tu <= tv) {
      a += su;
      ku += su;
      tu = (ku - ub) / du;
    } else {
      b += sv;
      kv += sv;
      tv = (kv - vb) / dv;
    }
    if (a < 0 || a >= nu || b < 0 || b >= nv) break;
    w.sample(a, b, tn);
    t = tn;
  }
  g.los = g.crossings == 0;
}

PathGeometry Obstacles::trace(const Base& base, double x, double y, const Radio& radio,
                             std::vector<ProfilePoint>& prof) const {
  PathGeometry g;
  walk(base, x, y, g, &prof);
  if (!prof.empty())
    g.diffraction_db = diffraction(prof, antenna_height_ + base.height, antenna_height_,
                                   std::hypot(x - base.x, y - base.y), radio.wavelength(),
                                   radio.method);
  return g;
}

PathGeometry Obstacles::path(const Base& base, double x, double y, const Radio& radio) const {
  check_base(base);
  radio.validate();
  check_point(x, y, 0);
  std::vector<ProfilePoint> prof;
  return trace(base, x, y, radio, prof);
}

PathGeometry Obstacles::between(double ax, double ay, double bx, double by, const Radio& radio,
                                bool diffraction) const {
  check_point(ax, ay, 0);
  check_point(bx, by, 1);
  const Base a{ax, ay, 0.0};  // both antennas in the robots' antenna plane
  if (!diffraction) {
    PathGeometry g;
    walk(a, bx, by, g, nullptr);
    return g;
  }
  radio.validate();
  thread_local std::vector<ProfilePoint> prof;  // the links call this for every pair and step
  return trace(a, bx, by, radio, prof);
}

std::vector<ProfilePoint> Obstacles::profile(const Base& base, double x, double y) const {
  check_base(base);
  check_point(x, y, 0);
  PathGeometry g;
  std::vector<ProfilePoint> prof;
  walk(base, x, y, g, &prof);
  return prof;
}

GeometryArrays Obstacles::trace_many(const Base& base, PointsRef points,
                                     const Radio& radio) const {
  const Eigen::Index n = points.rows();
  GeometryArrays out(n);
  // Rays differ in length by orders of magnitude: dynamic chunks balance the threads; each
  // entry depends on its own ray only, so the result does not depend on the schedule.
#pragma omp parallel
  {
    std::vector<ProfilePoint> prof;
    prof.reserve(512);
#pragma omp for schedule(dynamic, 256)
    for (Eigen::Index k = 0; k < n; ++k) {
      const PathGeometry g = trace(base, points(k, 0), points(k, 1), radio, prof);
      out.los(k) = g.los;
      out.obstructed_length(k) = g.obstructed_length;
      out.crossings(k) = g.crossings;
      out.diffraction_db(k) = g.diffraction_db;
    }
  }
  return out;
}

GeometryArrays Obstacles::at(const Base& base, PointsRef points, const Radio& radio) const {
  check_base(base);
  radio.validate();
  for (Eigen::Index k = 0; k < points.rows(); ++k) check_point(points(k, 0), points(k, 1), k);
  return trace_many(base, points, radio);
}

GeometryArrays Obstacles::map(const Base& base, const Radio& radio) const {
  check_base(base);
  radio.validate();
  return trace_many(base, grid_.centers(), radio);
}

}  // namespace commfield
