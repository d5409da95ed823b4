#include "commfield/trend.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "commfield/validation.hpp"

namespace commfield {

namespace {
constexpr double kLn10 = 2.302585092994046;
constexpr const char* kNames[] = {"nlos", "nlos_log_distance", "diffraction_db",
                                  "obstructed_length", "crossings"};
constexpr int kKinds = 5;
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
  require_points(Q, "points");
  base_.check_points(Q, "points");  // nlos_log_distance is log(0) there
  Matrix out;
  fill(obstacles_.at(base_, Q, radio_), Q, out);
  return out;
}

void ObstacleCovariates::gradients(PointsRef Q, Matrix& gx, Matrix& gy) const {
  require_points(Q, "points");  // also when no column needs the walk (which checks them)
  base_.check_points(Q, "points");
  const Eigen::Index n = Q.rows();
  const int k = size();
  gx = Matrix::Zero(n, k);
  gy = Matrix::Zero(n, k);
  const auto has = [&](CovariateKind kind) {
    return std::find(kinds_.begin(), kinds_.end(), kind) != kinds_.end();
  };
  const bool diffraction = has(CovariateKind::diffraction_db);
  if (!diffraction && !has(CovariateKind::obstructed_length) &&
      !has(CovariateKind::nlos_log_distance))
    return;  // piecewise constant columns only
  // One walk per point on dual numbers gives the LOS indicator and the analytic gradients
  // of the two continuous columns (the profile only when the loss is asked for).
  GeometryGradients grad;
  const GeometryArrays at_q = obstacles_.at(base_, Q, radio_, grad, diffraction);
  for (int c = 0; c < k; ++c) {
    switch (kinds_[static_cast<std::size_t>(c)]) {
      case CovariateKind::diffraction_db:
        gx.col(c) = grad.diffraction_db.col(0);
        gy.col(c) = grad.diffraction_db.col(1);
        break;
      case CovariateKind::obstructed_length:
        gx.col(c) = grad.obstructed_length.col(0);
        gy.col(c) = grad.obstructed_length.col(1);
        break;
      case CovariateKind::nlos_log_distance:
        for (Eigen::Index i = 0; i < n; ++i) {
          if (at_q.los(i)) continue;
          const double hx = Q(i, 0) - base_.x, hy = Q(i, 1) - base_.y;
          const double t = -10.0 / kLn10 / base_.dist2(Q(i, 0), Q(i, 1));  // d gamma2 / dq
          gx(i, c) = t * hx;
          gy(i, c) = t * hy;
        }
        break;
      case CovariateKind::nlos:
      case CovariateKind::crossings: break;  // piecewise constant: 0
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
