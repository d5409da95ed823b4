#include "commfield/trend.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace commfield {

namespace {
constexpr double kLn10 = 2.302585092994046;
constexpr const char* kNames[] = {"nlos", "nlos_log_distance", "diffraction_db",
                                  "obstructed_length", "crossings"};
constexpr int kKinds = 5;

bool needs_difference(CovariateKind k) {
  return k == CovariateKind::diffraction_db || k == CovariateKind::obstructed_length;
}
}  // namespace

CovariateKind covariate_kind(const std::string& name) {
  for (int k = 0; k < kKinds; ++k)
    if (name == kNames[k]) return static_cast<CovariateKind>(k);
  std::ostringstream m;
  m << "unknown trend covariate '" << name << "'; allowed:";
  for (int k = 0; k < kKinds; ++k) m << (k ? ", " : " ") << kNames[k];
  throw std::invalid_argument(m.str());
}

const char* covariate_name(CovariateKind kind) { return kNames[static_cast<int>(kind)]; }

std::vector<std::string> covariate_names() { return {std::begin(kNames), std::end(kNames)}; }

ObstacleCovariates::ObstacleCovariates(Obstacles obstacles, const Base& base,
                                       const Radio& radio, const std::vector<std::string>& kinds)
    : obstacles_(std::move(obstacles)), base_(base), radio_(radio) {
  obstacles_.check_base(base_);
  radio_.validate();
  if (kinds.empty())
    throw std::invalid_argument("ObstacleCovariates needs at least one covariate kind");
  for (const std::string& name : kinds) {
    const CovariateKind k = covariate_kind(name);
    if (std::find(kinds_.begin(), kinds_.end(), k) != kinds_.end())
      throw std::invalid_argument("trend covariate '" + name + "' is given twice");
    kinds_.push_back(k);
  }
}

std::vector<std::string> ObstacleCovariates::names() const {
  std::vector<std::string> out;
  for (const CovariateKind k : kinds_) out.emplace_back(covariate_name(k));
  return out;
}

void ObstacleCovariates::fill(const GeometryArrays& g, PointsRef Q, Matrix& out) const {
  const Eigen::Index n = Q.rows();
  out.resize(n, size());
  for (int c = 0; c < size(); ++c)
    for (Eigen::Index i = 0; i < n; ++i) {
      const double nlos = g.los(i) ? 0.0 : 1.0;
      double v = 0.0;
      switch (kinds_[static_cast<std::size_t>(c)]) {
        case CovariateKind::nlos: v = nlos; break;
        case CovariateKind::nlos_log_distance: v = nlos * base_.gamma2(Q(i, 0), Q(i, 1)); break;
        case CovariateKind::diffraction_db: v = g.diffraction_db(i); break;
        case CovariateKind::obstructed_length: v = g.obstructed_length(i); break;
        case CovariateKind::crossings: v = static_cast<double>(g.crossings(i)); break;
      }
      out(i, c) = v;
    }
}

Matrix ObstacleCovariates::values(PointsRef Q) const {
  Matrix out;
  fill(obstacles_.at(base_, Q, radio_), Q, out);
  return out;
}

void ObstacleCovariates::gradients(PointsRef Q, Matrix& gx, Matrix& gy) const {
  const Eigen::Index n = Q.rows();
  const int k = size();
  gx = Matrix::Zero(n, k);
  gy = Matrix::Zero(n, k);
  const bool any_fd = std::any_of(kinds_.begin(), kinds_.end(), needs_difference);
  const bool any_nlos = std::find(kinds_.begin(), kinds_.end(),
                                  CovariateKind::nlos_log_distance) != kinds_.end();
  GeometryArrays at_q;
  if (any_nlos || any_fd) at_q = obstacles_.at(base_, Q, radio_);
  // Central differences q +- h e_x, q +- h e_y; one-sided where q + h or q - h leaves the
  // workspace (the other point is then q itself).
  Matrix fd_x, fd_y;
  if (any_fd) {
    const Grid& grid = obstacles_.grid();
    const double h = kFdStepCells * grid.cell();
    Points shifted(4 * n, 2);
    Eigen::ArrayXd span_x(n), span_y(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double x = Q(i, 0), y = Q(i, 1);
      const bool xp = grid.contains(x + h, y), xm = grid.contains(x - h, y);
      const bool yp = grid.contains(x, y + h), ym = grid.contains(x, y - h);
      shifted.row(4 * i) << (xp ? x + h : x), y;
      shifted.row(4 * i + 1) << (xm ? x - h : x), y;
      shifted.row(4 * i + 2) << x, (yp ? y + h : y);
      shifted.row(4 * i + 3) << x, (ym ? y - h : y);
      span_x(i) = (xp ? h : 0.0) + (xm ? h : 0.0);
      span_y(i) = (yp ? h : 0.0) + (ym ? h : 0.0);
    }
    const GeometryArrays g = obstacles_.at(base_, shifted, radio_);
    Matrix v;
    fill(g, shifted, v);
    fd_x.resize(n, k);
    fd_y.resize(n, k);
    for (int c = 0; c < k; ++c)
      for (Eigen::Index i = 0; i < n; ++i) {
        fd_x(i, c) = span_x(i) > 0 ? (v(4 * i, c) - v(4 * i + 1, c)) / span_x(i) : 0.0;
        fd_y(i, c) = span_y(i) > 0 ? (v(4 * i + 2, c) - v(4 * i + 3, c)) / span_y(i) : 0.0;
      }
  }
  for (int c = 0; c < k; ++c) {
    const CovariateKind kind = kinds_[static_cast<std::size_t>(c)];
    if (needs_difference(kind)) {
      gx.col(c) = fd_x.col(c);
      gy.col(c) = fd_y.col(c);
    } else if (kind == CovariateKind::nlos_log_distance) {
      for (Eigen::Index i = 0; i < n; ++i) {
        if (at_q.los(i)) continue;
        const double hx = Q(i, 0) - base_.x, hy = Q(i, 1) - base_.y;
        const double t = -10.0 / kLn10 / base_.dist2(Q(i, 0), Q(i, 1));  // d gamma2 / dq
        gx(i, c) = t * hx;
        gy(i, c) = t * hy;
      }
    }
  }
}

Vector trend_coefficients(const ChannelParams& p) {
  Vector t(2 + p.trend_extra.size());
  t(0) = p.K_PL;
  t(1) = p.n_PL;
  t.tail(p.trend_extra.size()) = p.trend_extra;
  return t;
}

void require_trend_size(const ChannelParams& p, const TrendCovariates* covariates) {
  const Eigen::Index want = covariates ? covariates->size() : 0;
  if (p.trend_extra.size() != want) {
    std::ostringstream m;
    m << "the channel parameters carry " << p.trend_extra.size()
      << " extra trend coefficient(s) but the trend has " << want << " covariate(s)";
    if (covariates) {
      m << " (";
      const auto names = covariates->names();
      for (std::size_t k = 0; k < names.size(); ++k) m << (k ? ", " : "") << names[k];
      m << ")";
    }
    throw std::invalid_argument(m.str());
  }
}

}  // namespace commfield
