#include "commfield/obstacles.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "commfield/validation.hpp"
#include "dual.hpp"

namespace commfield {

namespace {

using detail::value;

constexpr double kInf = std::numeric_limits<double>::infinity();

/// A profile point on scalar T: ProfilePoint for T = double, with the derivatives for Dual.
template <class T>
struct DualPoint {
  T s, height;
};
template <class T>
using PointOf = std::conditional_t<std::is_same_v<T, double>, ProfilePoint, DualPoint<T>>;

/// J(nu) of Eq. (31) on scalar T.
template <class T>
T knife_edge(const T& nu) {
  using std::log10;
  using std::sqrt;
  if (!(nu > kNuCut)) return T(0.0);  // includes nu = -inf (no edge)
  const T u = nu - 0.1;
  // Beyond sqrt(DBL_MAX) u * u overflows; there sqrt(u^2 + 1) = u to double precision, so
  // J = 6.9 + 20 log10(2 u), written so that 2 u cannot overflow either (a finite loss for
  // every finite nu; below, the formula of Eq. (31) as it is).
  if (u > 1e154) return 6.9 + 20.0 * (0.3010299956639812 + log10(u));
  return std::max(T(0.0), 6.9 + 20.0 * log10(sqrt(u * u + 1.0) + u));
}

/// nu of a profile point relative to the line from (s0, z0) to (s1, z1) (P.526 Eq. 26), with
/// the fade of low tops: at height 0 the point lies below nu = -1, whatever the geometry.
template <class T>
T edge_nu(const PointOf<T>& p, const T& s0, const T& z0, const T& s1, const T& z1,
          double two_over_lambda) {
  using std::abs;
  using std::sqrt;
  const T d1 = p.s - s0, d2 = s1 - p.s;
  if (!(d1 > 0.0 && d2 > 0.0)) return T(-kInf);
  const T zl = z0 + (z1 - z0) * (d1 / (s1 - s0));
  const T w = sqrt(two_over_lambda * (1.0 / d1 + 1.0 / d2));
  T nu = (p.height - zl) * w;
  if (p.height < kFadeHeight) nu -= (1.0 - p.height / kFadeHeight) * (abs(zl) * w + 1.0);
  return nu;
}

/// A point's values (the point itself for T = double).
inline const ProfilePoint& value_point(const ProfilePoint& p) { return p; }
template <class T>
ProfilePoint value_point(const DualPoint<T>& p) {
  return {value(p.s), value(p.height)};
}

// The edges are chosen on the values; only the chosen ones are evaluated on T (so a dual
// number's derivatives are computed for the edges the loss depends on, not for every point).

/// Index of the largest nu over the points with s in (s0, s1), relative to the line
/// (s0, z0)-(s1, z1); -1 if none.
template <class T>
long argmax_nu(const std::vector<PointOf<T>>& pts, double s0, double z0, double s1, double z1,
               double two_over_lambda) {
  double best = -kInf;
  long at = -1;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double nu = edge_nu<double>(value_point(pts[k]), s0, z0, s1, z1, two_over_lambda);
    if (nu > best) {
      best = nu;
      at = static_cast<long>(k);
    }
  }
  return at;
}

/// The loss of the secondary edge on one side (step -1: towards the base, +1: towards the
/// robot) of the principal point p, relative to the sub-path from (s0, z0) to (s1, z1). A
/// point counts as a separate edge in proportion to how far the profile dips between it and
/// p: e = 1 - m / min(h_p, h_k), m the lowest top from p to it (1 across a gap down to the
/// ground, 0 on the principal's own obstacle). The largest e J(nu') is the secondary loss.
template <class T>
T secondary_db(const std::vector<PointOf<T>>& pts, std::size_t p, int step, const T& s0,
               const T& z0, const T& s1, const T& z1, double two_over_lambda) {
  const double hp = value(pts[p].height);
  double lowest = hp, best = 0.0;
  long at = -1, at_lowest = static_cast<long>(p), lowest_k = at_lowest;
  for (long k = static_cast<long>(p) + step; k >= 0 && k < static_cast<long>(pts.size());
       k += step) {
    const ProfilePoint& q = value_point(pts[static_cast<std::size_t>(k)]);
    if (q.height < lowest) {  // lowest = min(lowest, q.height)
      lowest = q.height;
      lowest_k = k;
    }
    if (!(q.height > 0.0)) continue;  // ground: never an edge
    const double e = 1.0 - lowest / std::min(hp, q.height);
    if (!(e > 0.0)) continue;  // still on the principal's obstacle
    const double nu =
        edge_nu<double>(q, value(s0), value(z0), value(s1), value(z1), two_over_lambda);
    if (!(nu > kNuCut)) continue;
    const double l = e * knife_edge(nu);
    if (best < l) {  // best = max(best, l)
      best = l;
      at = k;
      at_lowest = lowest_k;
    }
  }
  if (at < 0) return T(0.0);
  const PointOf<T>& q = pts[static_cast<std::size_t>(at)];
  const T e =
      1.0 - pts[static_cast<std::size_t>(at_lowest)].height / std::min(pts[p].height, q.height);
  return e * knife_edge(edge_nu<T>(q, s0, z0, s1, z1, two_over_lambda));
}

/// Deygout's secondary losses with point p as the principal edge, on each side relative to
/// the sub-path through its top.
template <class T>
T secondaries_db(const std::vector<PointOf<T>>& pts, std::size_t p, double z_tx, double z_rx,
                 const T& distance, double two_over_lambda) {
  const PointOf<T>& e = pts[p];
  return secondary_db<T>(pts, p, -1, T(0.0), T(z_tx), e.s, e.height, two_over_lambda) +
         secondary_db<T>(pts, p, +1, e.s, e.height, distance, T(z_rx), two_over_lambda);
}

template <class T>
T diffraction(const std::vector<PointOf<T>>& pts, double z_tx, double z_rx, const T& distance,
              double wavelength, EdgeMethod method) {
  using std::exp;
  const double k2 = 2.0 / wavelength;  // 2 / lambda of Eq. (26)
  const double dist = value(distance);
  const long p = argmax_nu<T>(pts, 0.0, z_tx, dist, z_rx, k2);
  if (p < 0) return T(0.0);
  const T nu_p = edge_nu<T>(pts[static_cast<std::size_t>(p)], T(0.0), T(z_tx), distance,
                            T(z_rx), k2);
  if (nu_p <= kNuCut) return T(0.0);
  const T lp = knife_edge(nu_p);
  if (method == EdgeMethod::single) return lp;
  // Deygout: L = Lp + T (Lt + Lr), T = 1 - exp(-Lp / 6). Every point within kPrincipalBlend
  // of the largest nu is taken as the principal for the secondary edges, and their losses
  // averaged with weights (1 - x^2)^2, x its shortfall over kPrincipalBlend: the weights vary
  // continuously, so the loss does not jump when two edges swap as principal.
  T sum_w(0.0), sum_l(0.0);
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double nu = edge_nu<double>(value_point(pts[k]), 0.0, z_tx, dist, z_rx, k2);
    if (!((value(nu_p) - nu) / kPrincipalBlend < 1.0)) continue;
    const T x =
        (nu_p - edge_nu<T>(pts[k], T(0.0), T(z_tx), distance, T(z_rx), k2)) / kPrincipalBlend;
    const T w = (1.0 - x * x) * (1.0 - x * x);
    sum_w += w;
    sum_l += w * secondaries_db<T>(pts, k, z_tx, z_rx, distance, k2);
  }
  return lp + (1.0 - exp(-lp / 6.0)) * (sum_l / sum_w);
}

/// Bilinear interpolation of the cell-centre tops at (x, y), constant beyond the outermost
/// centres (Obstacles::profile_height), on scalar T.
template <class T>
T bilinear(const Grid& grid, const GridMap& heights, const T& x, const T& y) {
  const int nx = grid.nx(), ny = grid.ny();
  const T fx = std::clamp(T((x - grid.x0()) / grid.cell() - 0.5), T(0.0), T(nx - 1.0));
  const T fy = std::clamp(T((y - grid.y0()) / grid.cell() - 0.5), T(0.0), T(ny - 1.0));
  const int i0 = std::min(static_cast<int>(value(fx)), std::max(nx - 2, 0));
  const int j0 = std::min(static_cast<int>(value(fy)), std::max(ny - 2, 0));
  const int i1 = std::min(i0 + 1, nx - 1), j1 = std::min(j0 + 1, ny - 1);
  const T tx = fx - i0, ty = fy - j0;
  const double* h = heights.data();
  const double h00 = h[grid.flat(i0, j0)], h10 = h[grid.flat(i1, j0)];
  const double h01 = h[grid.flat(i0, j1)], h11 = h[grid.flat(i1, j1)];
  return (1.0 - ty) * ((1.0 - tx) * h00 + tx * h10) + ty * ((1.0 - tx) * h01 + tx * h11);
}

}  // namespace

double knife_edge_loss_db(double nu) {
  if (std::isnan(nu)) throw std::invalid_argument("nu must be a number, got nan");
  return knife_edge(nu);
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
  const double loss = diffraction<double>(sorted, z_tx, z_rx, distance, wavelength, method);
  if (!std::isfinite(loss)) {  // an edge's nu beyond double range (tops, or 1 / wavelength)
    std::ostringstream m;
    m << "the diffraction loss over the profile is not finite: tops up to "
      << std::max_element(sorted.begin(), sorted.end(),
                          [](const ProfilePoint& a, const ProfilePoint& b) {
                            return a.height < b.height;
                          })->height
      << " m at a wavelength of " << wavelength << " m are out of the range a double holds";
    throw std::domain_error(m.str());
  }
  return loss;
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
      if (h > kMaxHeight) {
        std::ostringstream m;
        m << "obstacle heights must be at most 1e+150 m (the path geometry squares them); "
             "cell (" << i << ", " << j << ") is " << h;
        throw std::invalid_argument(m.str());
      }
    }
  require_positive("antenna_height (m)", antenna_height);
  require_height("antenna_height (m)", antenna_height);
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
  require_point("profile_height's (x, y)", x, y);  // a NaN would become a cell index
  return bilinear(grid_, heights_, x, y);
}

void Obstacles::check_base(const Base& base) const {
  base.validate();
  // The walk of a path counts half cells from the grid's origin in doubles: a base so far
  // away (for the cell size) that the count is not finite is refused, not walked.
  const double ux = (base.x - grid_.x0()) / grid_.cell(), uy = (base.y - grid_.y0()) / grid_.cell();
  if (!(std::abs(ux) <= 1e300 && std::abs(uy) <= 1e300)) {
    std::ostringstream m;
    m << "the base at (" << base.x << ", " << base.y << ") lies too far from the workspace: "
      << "at most 1e+300 cells of " << grid_.cell() << " m from the grid's origin ("
      << grid_.x0() << ", " << grid_.y0() << ") are allowed";
    throw std::invalid_argument(m.str());
  }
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

namespace {

/// Liang-Barsky: the part [t0, t1] of t in [0, 1] where (x + t dx, y + t dy) is in the box.
template <class T>
bool clip(double x, double y, const T& dx, const T& dy, const Grid& g, T& t0, T& t1) {
  const double lo[2] = {g.x0(), g.y0()};
  const double hi[2] = {g.x0() + g.nx() * g.cell(), g.y0() + g.ny() * g.cell()};
  const double p[2] = {x, y};
  const T d[2] = {dx, dy};
  t0 = 0.0;
  t1 = 1.0;
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0) {
      if (p[k] < lo[k] || p[k] > hi[k]) return false;
      continue;
    }
    T ta = (lo[k] - p[k]) / d[k], tb = (hi[k] - p[k]) / d[k];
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

/// PathGeometry on scalar T.
template <class T>
struct PathResult {
  bool los = true;
  T obstructed_length = T(0.0);
  int crossings = 0;
  T diffraction_db = T(0.0);
};

}  // namespace

namespace detail {

/// The walk of one path over the half-cell lattice: lines u = k (x = x0 + k cell / 2) and
/// v = l, with t in [0, 1] the fraction of the way from the base to the robot. On scalar T:
/// double, or Dual for the geometry's gradient with respect to the robot's position.
template <class T>
struct PathWalk {
  using Profile = std::vector<PointOf<T>>;

  const Obstacles& o;
  double bx, by;
  T dx, dy, dist;
  double z_b, z_r;
  PathResult<T>& g;
  Profile* prof;
  bool in_run = false;

  // One piece [ta, tb] of the path inside the half cell (a, b), i.e. inside cell (a/2, b/2).
  void piece(int a, int b, const T& ta, const T& tb) {
    if (!(tb > ta)) return;  // a touch at a corner neither blocks nor ends a run
    const double h = o.heights_(a >> 1, b >> 1);
    T from = tb;  // start of the stretch below the top (the segment descends)
    if (h > 0.0) {
      if (z_b == z_r) {
        if (h > z_r) from = ta;
      } else {
        from = std::max(ta, T((z_b - h) / (z_b - z_r)));  // z(t) < h for t > from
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
  void sample(int a, int b, const T& t) {
    if (!prof || !(t > 0.0 && t < 1.0)) return;
    // The four centres around a point of cell c lie in c's 3 x 3 neighbourhood.
    T h = o.near_[static_cast<std::size_t>(o.grid_.flat(a >> 1, b >> 1))]
              ? bilinear(o.grid_, o.heights_, T(bx + t * dx), T(by + t * dy))
              : T(0.0);
    const T s = t * dist;
    if (h > 0.0) {
      const T r = std::min(s, T(dist - s));
      const double cell = o.grid_.cell();
      if (r < cell) h *= r / cell;  // an antenna's own surroundings are not an edge
    }
    // Bare ground is no edge; one point of height 0 marks each gap between obstacles.
    if (h > 0.0 || (!prof->empty() && prof->back().height > 0.0)) prof->push_back({s, h});
  }

  static void walk(const Obstacles& o, const Base& base, const T& x, const T& y,
                   PathResult<T>& g, Profile* prof) {
    using std::hypot;
    g = PathResult<T>{};
    if (prof) prof->clear();
    const T dx = x - base.x, dy = y - base.y;
    const T dist = hypot(dx, dy);
    if (!(dist > 0.0)) return;
    const Grid& grid = o.grid_;
    T t0 = 0.0, t1 = 1.0;
    if (!clip(base.x, base.y, dx, dy, grid, t0, t1)) return;
    PathWalk w{o, base.x, base.y, dx, dy, dist, o.antenna_height_ + base.height,
               o.antenna_height_, g, prof};

    const double half = 0.5 * grid.cell();
    const int nu = 2 * grid.nx(), nv = 2 * grid.ny();
    const double ub = (base.x - grid.x0()) / half, vb = (base.y - grid.y0()) / half;
    const T du = dx / half, dv = dy / half;
    int a = start_index(value(ub + t0 * du), value(du), nu);
    int b = start_index(value(vb + t0 * dv), value(dv), nv);
    const int su = du > 0.0 ? 1 : -1, sv = dv > 0.0 ? 1 : -1;
    // Next lattice line ahead and the t at which the path reaches it (exact, not accumulated).
    int ku = du > 0.0 ? a + 1 : a, kv = dv > 0.0 ? b + 1 : b;
    T tu = du != 0.0 ? (ku - ub) / du : T(kInf), tv = dv != 0.0 ? (kv - vb) / dv : T(kInf);
    if (t0 > 0.0) w.sample(a, b, t0);  // entering the workspace from a base outside it
    T t = t0;
    for (;;) {
      const T tn = std::min({tu, tv, t1});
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

  // The walk and, with `diffraction`, the loss over its profile.
  static PathResult<T> trace(const Obstacles& o, const Base& base, const T& x, const T& y,
                             const Radio& radio, Profile& prof, bool diffraction) {
    using std::hypot;
    PathResult<T> g;
    walk(o, base, x, y, g, diffraction ? &prof : nullptr);
    if (diffraction && !prof.empty())
      g.diffraction_db =
          commfield::diffraction<T>(prof, o.antenna_height_ + base.height, o.antenna_height_,
                                    hypot(x - base.x, y - base.y), radio.wavelength(),
                                    radio.method);
    return g;
  }
};

}  // namespace detail

namespace {

using Walk = detail::PathWalk<double>;

PathGeometry as_geometry(const PathResult<double>& r) {
  PathGeometry g;
  g.los = r.los;
  g.obstructed_length = r.obstructed_length;
  g.crossings = r.crossings;
  g.diffraction_db = r.diffraction_db;
  return g;
}

}  // namespace

PathGeometry Obstacles::path(const Base& base, double x, double y, const Radio& radio) const {
  check_base(base);
  radio.validate();
  require_point("the path's end (x, y)", x, y);
  check_point(x, y, 0);
  std::vector<ProfilePoint> prof;
  return as_geometry(Walk::trace(*this, base, x, y, radio, prof, true));
}

PathGeometry Obstacles::between(double ax, double ay, double bx, double by, const Radio& radio,
                                bool diffraction) const {
  require_point("the first robot's (x, y)", ax, ay);
  require_point("the second robot's (x, y)", bx, by);
  check_point(ax, ay, 0);
  check_point(bx, by, 1);
  const Base a{ax, ay, 0.0};  // both antennas in the robots' antenna plane
  if (diffraction) radio.validate();
  thread_local std::vector<ProfilePoint> prof;  // the links call this for every pair and step
  return as_geometry(Walk::trace(*this, a, bx, by, radio, prof, diffraction));
}

std::vector<ProfilePoint> Obstacles::profile(const Base& base, double x, double y) const {
  check_base(base);
  require_point("the path's end (x, y)", x, y);
  check_point(x, y, 0);
  PathResult<double> g;
  std::vector<ProfilePoint> prof;
  Walk::walk(*this, base, x, y, g, &prof);
  return prof;
}

GeometryArrays Obstacles::trace_many(const Base& base, PointsRef points, const Radio& radio,
                                     GeometryGradients* grad, bool diffraction) const {
  const Eigen::Index n = points.rows();
  GeometryArrays out(n);
  if (grad) {
    grad->obstructed_length.resize(n, 2);
    grad->diffraction_db.resize(n, 2);
  }
  // Rays differ in length by orders of magnitude: dynamic chunks balance the threads; each
  // entry depends on its own ray only, so the result does not depend on the schedule.
#pragma omp parallel
  {
    std::vector<ProfilePoint> prof;
    std::vector<PointOf<detail::Dual>> dual_prof;
    if (grad)
      dual_prof.reserve(512);
    else
      prof.reserve(512);
#pragma omp for schedule(dynamic, 256)
    for (Eigen::Index k = 0; k < n; ++k) {
      const double x = points(k, 0), y = points(k, 1);
      if (grad) {
        // One walk on dual numbers seeded with dx/dx = 1 and dy/dy = 1.
        const PathResult<detail::Dual> g = detail::PathWalk<detail::Dual>::trace(
            *this, base, detail::Dual(x, 1.0, 0.0), detail::Dual(y, 0.0, 1.0), radio, dual_prof,
            diffraction);
        out.los(k) = g.los;
        out.obstructed_length(k) = g.obstructed_length.v;
        out.crossings(k) = g.crossings;
        out.diffraction_db(k) = g.diffraction_db.v;
        grad->obstructed_length.row(k) << g.obstructed_length.dx, g.obstructed_length.dy;
        grad->diffraction_db.row(k) << g.diffraction_db.dx, g.diffraction_db.dy;
      } else {
        const PathResult<double> g = Walk::trace(*this, base, x, y, radio, prof, diffraction);
        out.los(k) = g.los;
        out.obstructed_length(k) = g.obstructed_length;
        out.crossings(k) = g.crossings;
        out.diffraction_db(k) = g.diffraction_db;
      }
    }
  }
  // Finite heights (<= kMaxHeight) give a finite loss unless the frequency is so high (or
  // the cells so small) that an edge's nu is beyond double range: an error, not an inf.
  for (Eigen::Index k = 0; k < n; ++k)
    if (!std::isfinite(out.diffraction_db(k)) || !std::isfinite(out.obstructed_length(k)) ||
        (grad && !(grad->diffraction_db.row(k).allFinite() &&
                   grad->obstructed_length.row(k).allFinite()))) {
      std::ostringstream m;
      m << "the path geometry to point " << k << " = (" << points(k, 0) << ", "
        << points(k, 1) << ") is not finite (diffraction loss " << out.diffraction_db(k)
        << " dB, or its gradient): the frequency " << radio.frequency << " Hz with obstacle tops up to "
        << heights_.maxCoeff() << " m over " << grid_.cell()
        << " m cells is out of the range a double holds; use a radio frequency (Hz)";
      throw std::domain_error(m.str());
    }
  return out;
}

GeometryArrays Obstacles::at(const Base& base, PointsRef points, const Radio& radio) const {
  check_base(base);
  radio.validate();
  require_points(points, "points");
  for (Eigen::Index k = 0; k < points.rows(); ++k) check_point(points(k, 0), points(k, 1), k);
  return trace_many(base, points, radio, nullptr, true);
}

GeometryArrays Obstacles::at(const Base& base, PointsRef points, const Radio& radio,
                             GeometryGradients& grad, bool diffraction) const {
  check_base(base);
  radio.validate();
  require_points(points, "points");
  for (Eigen::Index k = 0; k < points.rows(); ++k) check_point(points(k, 0), points(k, 1), k);
  return trace_many(base, points, radio, &grad, diffraction);
}

GeometryArrays Obstacles::map(const Base& base, const Radio& radio) const {
  check_base(base);
  radio.validate();
  return trace_many(base, grid_.centers(), radio, nullptr, true);
}

}  // namespace commfield
