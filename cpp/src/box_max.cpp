#include "box_max.hpp"

#include <cmath>
#include <limits>
#include <new>
#include <sstream>
#include <stdexcept>

namespace commfield::detail {

void resolve_bounds(const CovarianceBounds& b, double s2, double diameter, Eigen::Vector3d& lo,
                    Eigen::Vector3d& hi) {
  const Eigen::Vector3d dlo(1e-4 * s2, 1e-3 * diameter, 1e-6 * s2);
  const Eigen::Vector3d dhi(1e3 * s2, 1e2 * diameter, 10.0 * s2);
  for (int k = 0; k < 3; ++k) {
    lo(k) = std::isfinite(b.lower(k)) && b.lower(k) > 0 ? b.lower(k) : dlo(k);
    hi(k) = std::isfinite(b.upper(k)) && b.upper(k) > 0 ? b.upper(k) : dhi(k);
    if (!(lo(k) < hi(k))) {
      std::ostringstream m;
      m << "bounds for " << kCovNames[k] << " must satisfy lower < upper, got [" << lo(k)
        << ", " << hi(k) << "]";
      throw std::invalid_argument(m.str());
    }
  }
}

Subsample strided(const PointsRef& X, const VectorRef& y, Eigen::Index size) {
  const Eigen::Index m = X.rows();
  const Eigen::Index stride = (m + size - 1) / size;
  const Eigen::Index ms = (m + stride - 1) / stride;
  Subsample s{Points(ms, 2), Vector(ms)};
  for (Eigen::Index i = 0; i < ms; ++i) {
    s.X.row(i) = X.row(i * stride);
    s.y(i) = y(i * stride);
  }
  return s;
}

namespace {

template <int N>
struct Tracker {
  using Point = Eigen::Matrix<double, N, 1>;
  const LogLikelihoodN<N>* f;
  int evaluations = 0;
  double best = -std::numeric_limits<double>::infinity();
  Point best_x = Point::Zero();
};

template <int N>
double objective(unsigned n, const double* x, double* grad, void* data) {
  using Point = Eigen::Matrix<double, N, 1>;
  auto* t = static_cast<Tracker<N>*>(data);
  ++t->evaluations;
  const Point th = Eigen::Map<const Point>(x);
  Point g = Point::Zero();
  double ll = (*t->f)(th, grad ? &g : nullptr);
  if (!std::isfinite(ll)) {
    ll = -1e300;  // not positive definite: a wall, not a NaN
    g.setZero();
  }
  if (grad)
    for (unsigned k = 0; k < n; ++k) grad[k] = g(static_cast<Eigen::Index>(k));
  if (ll > t->best) {
    t->best = ll;
    t->best_x = th;
  }
  return ll;
}

}  // namespace

template <int N>
BoxMaximumN<N> maximise(const LogLikelihoodN<N>& f, nlopt::algorithm algorithm,
                        const Eigen::Matrix<double, N, 1>& start,
                        const Eigen::Matrix<double, N, 1>& lo,
                        const Eigen::Matrix<double, N, 1>& hi, const BoxSettings& s) {
  using Point = Eigen::Matrix<double, N, 1>;
  Tracker<N> t{&f};
  nlopt::opt opt(algorithm, N);  // RAII: the handle is freed with `opt`
  opt.set_lower_bounds(std::vector<double>(lo.data(), lo.data() + N));
  opt.set_upper_bounds(std::vector<double>(hi.data(), hi.data() + N));
  opt.set_max_objective(objective<N>, &t);
  opt.set_xtol_rel(s.xtol_rel);
  if (s.xtol_abs > 0) opt.set_xtol_abs(s.xtol_abs);
  if (s.ftol_abs > 0) opt.set_ftol_abs(s.ftol_abs);
  opt.set_maxeval(s.max_evaluations);
  if (s.vector_storage > 0) opt.set_vector_storage(static_cast<unsigned>(s.vector_storage));
  if (!s.initial_step.empty()) opt.set_initial_step(s.initial_step);
  std::vector<double> x(start.data(), start.data() + N);
  double fx = -std::numeric_limits<double>::infinity();
  BoxMaximumN<N> r{start, fx, nlopt::FAILURE, false, false, 0};
  try {
    r.code = opt.optimize(x, fx);
  } catch (const nlopt::roundoff_limited&) {
    r.code = nlopt::ROUNDOFF_LIMITED;  // usually at the optimum, to within rounding
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception&) {
    r.threw = true;
  }
  r.theta = Eigen::Map<const Point>(x.data());
  r.ll = fx;
  if (t.best > fx) {  // the best point evaluated (NLopt may stop elsewhere after a failure)
    r.theta = t.best_x;
    r.ll = t.best;
  }
  r.failed = r.threw || !std::isfinite(r.ll) || r.ll <= -1e300;
  r.evaluations = t.evaluations;
  return r;
}

template BoxMaximumN<2> maximise<2>(const LogLikelihoodN<2>&, nlopt::algorithm,
                                    const Eigen::Vector2d&, const Eigen::Vector2d&,
                                    const Eigen::Vector2d&, const BoxSettings&);
template BoxMaximumN<3> maximise<3>(const LogLikelihoodN<3>&, nlopt::algorithm,
                                    const Eigen::Vector3d&, const Eigen::Vector3d&,
                                    const Eigen::Vector3d&, const BoxSettings&);

}  // namespace commfield::detail
