// The trend covariates of trend.hpp: values against Obstacles::at, gradients against central
// differences away from the LOS boundary, bad kinds and trend sizes; the likelihood, the
// fits and both predictors with covariates against the same model written as a shifted
// response (covariates with known coefficients are a known offset).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "commfield/kriging.hpp"
#include "commfield/learning.hpp"
#include "commfield/likelihood.hpp"
#include "commfield/local_kriging.hpp"
#include "commfield/trend.hpp"

using namespace commfield;

namespace {

const Base kBase{4.0, 4.0, 2.0};

Obstacles city() {
  const Grid g(0.0, 0.0, 1.0, 40, 30);
  GridMap h = GridMap::Zero(40, 30);
  h.block(14, 6, 6, 8).setConstant(12.0);
  h.block(24, 16, 6, 10).setConstant(9.0);
  return Obstacles(g, h, 1.5);
}

std::shared_ptr<const ObstacleCovariates> covariates(const std::vector<std::string>& kinds) {
  return std::make_shared<ObstacleCovariates>(city(), kBase, Radio{}, kinds);
}

Points free_points(int n, unsigned seed) {
  const Obstacles o = city();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0.5, 39.5), uy(0.5, 29.5);
  Points p(n, 2);
  for (int k = 0; k < n;) {
    const double x = ux(rng), y = uy(rng);
    if (o.heights()(static_cast<int>(x), static_cast<int>(y)) > 0.0) continue;
    p.row(k++) << x, y;
  }
  return p;
}

}  // namespace

TEST(Trend, ValuesAreTheGeometry) {
  const auto cov = covariate_names();
  const auto c = covariates(cov);
  EXPECT_EQ(c->size(), 5);
  EXPECT_EQ(c->names(), cov);
  const Points q = free_points(200, 1);
  const Matrix v = c->values(q);
  const GeometryArrays g = city().at(kBase, q, Radio{});
  int nlos = 0;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    const double n = g.los(i) ? 0.0 : 1.0;
    nlos += static_cast<int>(n);
    EXPECT_EQ(v(i, 0), n);
    EXPECT_EQ(v(i, 1), n * kBase.gamma2(q(i, 0), q(i, 1)));
    EXPECT_EQ(v(i, 2), g.diffraction_db(i));
    EXPECT_EQ(v(i, 3), g.obstructed_length(i));
    EXPECT_EQ(v(i, 4), g.crossings(i));
  }
  EXPECT_GT(nlos, 20);
  EXPECT_LT(nlos, 180);
}

TEST(Trend, GradientsAgreeWithCentralDifferences) {
  const auto c = covariates(covariate_names());
  const Points q = free_points(200, 2);
  Matrix gx, gy;
  c->gradients(q, gx, gy);
  const double h = 1e-3;
  Points qx = q, qy = q, qxm = q, qym = q;
  qx.col(0).array() += h;
  qxm.col(0).array() -= h;
  qy.col(1).array() += h;
  qym.col(1).array() -= h;
  const Matrix fx = (c->values(qx) - c->values(qxm)) / (2 * h);
  const Matrix fy = (c->values(qy) - c->values(qym)) / (2 * h);
  int checked = 0;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    // Away from discontinuities: the indicator and the count unchanged across the stencil,
    // and the two difference steps agreeing (no kink of the profile walk inside).
    if (fx.row(i).head(1).norm() + fy.row(i).head(1).norm() != 0.0) continue;
    if ((fx.row(i).tail(1).array() != 0.0).any() || (fy.row(i).tail(1).array() != 0.0).any())
      continue;
    Points p2 = q.row(i), m2 = q.row(i);
    p2(0, 0) += 2 * h;
    m2(0, 0) -= 2 * h;
    const Eigen::RowVectorXd f2 = (c->values(p2) - c->values(m2)).row(0) / (4 * h);
    if ((f2 - fx.row(i)).cwiseAbs().maxCoeff() > 1e-5) continue;
    ++checked;
    for (int k = 0; k < 5; ++k) {
      EXPECT_NEAR(gx(i, k), fx(i, k), 1e-4 * (1 + std::abs(fx(i, k)))) << i << " " << k;
      EXPECT_NEAR(gy(i, k), fy(i, k), 1e-3 * (1 + std::abs(fy(i, k)))) << i << " " << k;
    }
    EXPECT_EQ(gx(i, 0), 0.0);
    EXPECT_EQ(gx(i, 4), 0.0);
  }
  EXPECT_GT(checked, 150);
}

TEST(Trend, BadKindsAndSizes) {
  EXPECT_THROW(covariates({"nlos", "walls"}), std::invalid_argument);
  EXPECT_THROW(covariates({"nlos", "nlos"}), std::invalid_argument);
  EXPECT_THROW(covariates({}), std::invalid_argument);
  EXPECT_THROW(ObstacleCovariates(city(), Base{16.5, 9.5, 2.0}, Radio{}, {"nlos"}),
               std::invalid_argument);  // the base over a building
  try {
    covariates({"rooftops"});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'rooftops'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("diffraction_db"), std::string::npos);
  }
  const auto c = covariates({"nlos", "diffraction_db"});
  ChannelParams p{40.0, 2.0, 5.0, 5.0, 0.1};
  EXPECT_THROW(require_trend_size(p, c.get()), std::invalid_argument);
  p.trend_extra = Vector::Constant(2, 1.0);
  EXPECT_NO_THROW(require_trend_size(p, c.get()));
  EXPECT_THROW(require_trend_size(p, nullptr), std::invalid_argument);
  p.trend_extra(1) = std::nan("");
  EXPECT_THROW(p.validate(), std::invalid_argument);
}

// With the coefficients c of the covariates known, y - G_extra c is a sample of the paper's
// model: the full likelihood and both predictors must agree with the ones without covariates
// on the shifted data (the mean shifted back by G_extra(q) c).
TEST(Trend, KnownCoefficientsAreAnOffset) {
  const auto c = covariates({"nlos", "nlos_log_distance", "diffraction_db"});
  const Points x = free_points(80, 3);
  std::mt19937 rng(4);
  std::normal_distribution<double> n01;
  Vector y(x.rows());
  for (Eigen::Index i = 0; i < y.size(); ++i) y(i) = 40.0 + 2.0 * kBase.gamma2(x(i, 0), x(i, 1)) + 3.0 * n01(rng);
  ChannelParams p{41.0, 1.8, 6.0, 5.0, 0.4};
  p.trend_extra = Eigen::Vector3d(-6.0, 0.5, -0.7);
  const Vector off = c->values(x) * p.trend_extra;
  const Vector shifted = y - off;
  ChannelParams p0 = p;
  p0.trend_extra.resize(0);
  const Likelihood with(x, y, kBase, c), without(x, shifted, kBase);
  EXPECT_NEAR(with.full(p), without.full(p0), 1e-9 * std::abs(without.full(p0)));
  EXPECT_EQ(with.n_params(), 8);
  EXPECT_EQ(with.observed_information(p).rows(), 8);

  const Points q = free_points(50, 5);
  const Vector qoff = c->values(q) * p.trend_extra;
  const Kriging kw(x, y, p, kBase, c), ko(x, shifted, p0, kBase);
  const LocalKriging lw(x, y, p, kBase, 100, c);
  const Prediction a = kw.predict(q), b = ko.predict(q), l = lw.predict(q);
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    EXPECT_NEAR(a.mean(i), b.mean(i) + qoff(i), 1e-9);
    EXPECT_NEAR(a.var(i), b.var(i), 1e-9);
    EXPECT_NEAR(l.mean(i), a.mean(i), 1e-8);
    EXPECT_NEAR(l.var(i), a.var(i), 1e-8);
  }
  EXPECT_THROW(Kriging(x, y, p0, kBase, c), std::invalid_argument);  // no coefficients
  EXPECT_THROW(LocalKriging(x, y, p, kBase, 10), std::invalid_argument);  // no covariates

  const FitResult f = fit_mle(x, y, kBase, MleOptions{}, c);
  EXPECT_EQ(f.params.trend_extra.size(), 3);
  EXPECT_EQ(f.report.stderr_.size(), 8);
  Vector trend;
  const double ll = with.profiled(Eigen::Vector3d(std::log(f.params.zeta2), std::log(f.params.beta),
                                                  std::log(f.params.omega2)),
                                  nullptr, &trend);
  EXPECT_NEAR(ll, f.report.log_likelihood, 1e-9 * std::abs(ll));
  EXPECT_NEAR(with.full(f.params), ll, 1e-9 * std::abs(ll));
}
