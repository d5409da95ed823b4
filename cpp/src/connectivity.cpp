#include "commfield/connectivity.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace commfield {

void require_threshold(double threshold) {
  if (!std::isfinite(threshold)) {
    std::ostringstream s;
    s << "threshold must be a finite SNR in dB, got " << threshold;
    throw std::invalid_argument(s.str());
  }
}

void require_spread(double spread) {
  if (!(std::isfinite(spread) && spread >= 0.0)) {
    std::ostringstream s;
    s << "spread must be a finite number >= 0 dB (0: the prediction's std), got " << spread;
    throw std::invalid_argument(s.str());
  }
}

Connectivity connectivity_from(const Prediction& p, double threshold, double spread) {
  const Eigen::Index n = p.mean.size();
  const PredictionGrad pg{p.mean, p.var.cwiseSqrt(), Points::Zero(n, 2), Points::Zero(n, 2),
                          BoolArray::Constant(n, true)};
  return connectivity_from(pg, threshold, spread);
}

Connectivity connectivity_from(const PredictionGrad& p, double threshold, double spread) {
  const Eigen::Index n = p.mean.size();
  Connectivity out{Vector(n), Points::Zero(n, 2)};
  constexpr double kInvSqrt2 = 0.7071067811865476, kInvSqrt2Pi = 0.3989422804014327;
  // spread > 0: the predicted mean's connectivity with a fixed margin (std = spread, no
  // gradient of the std).
  const bool fixed = spread > 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double s = fixed ? spread : p.std(k), gap = p.mean(k) - threshold;
    if (!(s > 0.0)) {  // a known value: lambda is a step, flat almost everywhere
      out.lambda(k) = gap > 0 ? 1.0 : (gap < 0 ? 0.0 : 0.5);
      continue;
    }
    const double z = gap / s;
    out.lambda(k) = 0.5 * std::erfc(-z * kInvSqrt2);  // Q((TH - mean)/std) = Phi(z)
    if (!p.singular(k)) {
      const double dens = kInvSqrt2Pi * std::exp(-0.5 * z * z);
      const Eigen::RowVector2d dmean = p.grad_mean.row(k);
      out.grad.row(k) = fixed ? Eigen::RowVector2d(dens * dmean / s)
                              : Eigen::RowVector2d(dens * (dmean - z * p.grad_std.row(k)) / s);
    }
  }
  return out;
}

const char* lambda_eval_name(LambdaEval e) {
  return e == LambdaEval::Exact ? "exact" : "interpolated";
}

// ------------------------------------------------------------------------ the planner's map

ConnectivityMap::ConnectivityMap(const Grid& g)
    : grid_(g),
      lam_(GridMap::Ones(g.nx(), g.ny())),
      gx_(GridMap::Zero(g.nx(), g.ny())),
      gy_(GridMap::Zero(g.nx(), g.ny())) {}

namespace {
// Interpolation weights along one axis: cells i0, i1 = i0 + 1 (or i0 at a one-cell axis),
// fraction t of the way from centre i0 to centre i1, clamped to the outermost centres.
struct Axis {
  int i0, i1;
  double t;
};
Axis axis(double v, double origin, double h, int n) {
  double u = (v - origin) / h - 0.5;
  u = std::clamp(u, 0.0, static_cast<double>(n - 1));
  const int i0 = std::min(static_cast<int>(std::floor(u)), std::max(n - 2, 0));
  return {i0, std::min(i0 + 1, n - 1), u - i0};
}
}  // namespace

void ConnectivityMap::set(const GridMapRef& lambda_bar, const GridMapRef& grad_x,
                          const GridMapRef& grad_y) {
  require_grid_shape(lambda_bar, grid_, "lambda_bar");
  require_grid_shape(grad_x, grid_, "grad_x");
  require_grid_shape(grad_y, grid_, "grad_y");
  for (Eigen::Index i = 0; i < lambda_bar.rows(); ++i)
    for (Eigen::Index j = 0; j < lambda_bar.cols(); ++j) {
      const double v = lambda_bar(i, j);
      if (!(v >= 0.0 && v <= 1.0)) {
        std::ostringstream s;
        s << "lambda_bar must be a probability in [0, 1]; entry [" << i << ", " << j << "] is "
          << v;
        throw std::invalid_argument(s.str());
      }
    }
  require_finite_map(grad_x, "grad_x");
  require_finite_map(grad_y, "grad_y");
  lam_ = lambda_bar;
  gx_ = grad_x;
  gy_ = grad_y;
}

ConnectivityMap::Value ConnectivityMap::at(double x, double y) const {
  const Axis ax = axis(x, grid_.x0(), grid_.cell(), grid_.nx());
  const Axis ay = axis(y, grid_.y0(), grid_.cell(), grid_.ny());
  auto bil = [&](const GridMap& m) {
    return (1.0 - ax.t) * ((1.0 - ay.t) * m(ax.i0, ay.i0) + ay.t * m(ax.i0, ay.i1)) +
           ax.t * ((1.0 - ay.t) * m(ax.i1, ay.i0) + ay.t * m(ax.i1, ay.i1));
  };
  Value v;
  v.lam = bil(lam_);
  v.grad = Eigen::Vector2d(bil(gx_), bil(gy_));
  return v;
}

}  // namespace commfield
