// The Gaussian log-likelihood of SNR samples: value against a direct dense evaluation,
// analytic gradients (full and profiled) against central finite differences, the GLS
// profile, and rejection of inputs the channel cannot be learned from.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "commfield/likelihood.hpp"
#include "channel_data.hpp"
#include "near.hpp"

using commfield::Base;
using namespace commfield::testing;  // channel_data.hpp
using commfield::ChannelParams;
using commfield::Likelihood;
using commfield::Matrix;
using commfield::Points;
using commfield::Vector;
using commfield::Vector5;

namespace {

constexpr double kPi = 3.141592653589793;

// The multivariate normal log-density evaluated directly in scalar type T (long double
// gives a reference about 2000 times more precise than the library's doubles).
template <typename T>
struct Reference {
  using MatT = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using VecT = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  MatT dist, gam;
  VecT y;

  Reference(const Points& X, const Vector& yd) : dist(X.rows(), X.rows()), gam(X.rows(), 2) {
    const Eigen::Index m = X.rows();
    y = yd.cast<T>();
    for (Eigen::Index i = 0; i < m; ++i) {
      const T dx = T(X(i, 0)) - T(kBase.x), dy = T(X(i, 1)) - T(kBase.y);
      gam(i, 0) = T(1);
      gam(i, 1) = T(-5) * std::log10(dx * dx + dy * dy + T(kBase.height) * T(kBase.height));
      for (Eigen::Index j = 0; j < m; ++j) {
        const T ex = T(X(i, 0)) - T(X(j, 0)), ey = T(X(i, 1)) - T(X(j, 1));
        dist(i, j) = std::sqrt(ex * ex + ey * ey);
      }
    }
  }
  MatT cov(T zeta2, T beta, T omega2) const {
    MatT u = zeta2 * (-dist.array() / beta).exp().matrix();
    u.diagonal().array() += omega2;
    return u;
  }
  static T gauss(const Eigen::LLT<MatT>& llt, const VecT& r) {
    const MatT l = llt.matrixL();
    const T logdet = T(2) * l.diagonal().array().log().sum();
    return T(-0.5) * (T(r.size()) * std::log(T(2) * T(kPi)) + logdet + r.dot(llt.solve(r)));
  }
  T full(const ChannelParams& p) const {
    const Eigen::LLT<MatT> llt(cov(T(p.zeta2), T(p.beta), T(p.omega2)));
    const VecT th = (VecT(2) << T(p.K_PL), T(p.n_PL)).finished();
    return gauss(llt, y - gam * th);
  }
  T profiled(const Eigen::Vector3d& theta) const {
    const Eigen::LLT<MatT> llt(cov(std::exp(T(theta(0))), std::exp(T(theta(1))),
                                   std::exp(T(theta(2)))));
    const MatT ug = llt.solve(gam);
    const VecT th = (gam.transpose() * ug).ldlt().solve(ug.transpose() * y);  // GLS
    return gauss(llt, y - gam * th);
  }
};

double log_density(const Points& X, const Vector& y, const ChannelParams& p) {
  return static_cast<double>(Reference<double>(X, y).full(p));
}

struct Case {
  std::string name;
  Points X;
  Vector y;
  ChannelParams at;  // where the likelihood and its gradient are evaluated (not the truth)
};

Case easy_case() {
  Points X(4, 2);
  X << 20.0, 20.0, 60.0, 30.0, 40.0, 80.0, 90.0, 90.0;
  Vector y(4);
  y << 40.0, 30.0, 28.0, 22.0;
  return {"easy", X, y, ChannelParams{58.0, 1.8, 15.0, 30.0, 0.5}};
}

Case near_singular_case() {
  std::mt19937_64 rng(31);
  Points X = uniform_points(30, rng);
  X.row(29) = X.row(28);
  X(29, 1) += 1e-6;  // two samples 1 micrometre apart
  const ChannelParams truth{60.0, 2.0, 20.0, 50.0, 1e-6};
  return {"near_singular", X, draw_samples(X, truth, rng),
          ChannelParams{61.0, 2.1, 18.0, 45.0, 2e-6}};
}

Case random_case() {
  std::mt19937_64 rng(32);
  const Points X = uniform_points(120, rng);
  const ChannelParams truth{60.0, 2.0, 20.0, 15.0, 1.0};
  return {"random", X, draw_samples(X, truth, rng), ChannelParams{59.0, 1.9, 25.0, 10.0, 2.0}};
}

class LikelihoodCase : public ::testing::TestWithParam<Case> {};

// Central difference with one Richardson step: error O(h^4) instead of O(h^2), so that h
// can stay well above the rounding noise of the likelihood.
template <typename F>
double richardson(F&& f, double h) {
  const double d1 = (f(h) - f(-h)) / (2 * h);
  const double d2 = (f(h / 2) - f(-h / 2)) / h;
  return (4 * d2 - d1) / 3;
}

Vector5 as_vector(const ChannelParams& p) { return Vector5(p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2); }
ChannelParams as_params(const Vector5& v) { return ChannelParams{v(0), v(1), v(2), v(3), v(4)}; }

}  // namespace

TEST_P(LikelihoodCase, FullEqualsMultivariateNormalDensity) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  EXPECT_EQ(lik.size(), c.X.rows());
  const double want = log_density(c.X, c.y, c.at);
  EXPECT_NEAR(lik.full(c.at), want, 1e-10 * std::abs(want));
  Vector5 g;
  EXPECT_NEAR(lik.full(c.at, &g), want, 1e-10 * std::abs(want));  // same with a gradient
}

// Near-singular U (cond ~ 1e8) puts rounding noise of ~1e-9 on the double likelihood, and
// a difference quotient of it is good to a few 1e-6 only; the long-double reference's is
// good to ~1e-9, so the analytic gradient is held to 1e-7 against that.
static double fd_tolerance(const Case& c) { return c.name == "near_singular" ? 2e-5 : 1e-6; }

TEST_P(LikelihoodCase, FullGradientMatchesFiniteDifferences) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  const Reference<long double> ref(c.X, c.y);
  Vector5 g;
  lik.full(c.at, &g);
  const Vector5 x0 = as_vector(c.at);
  Vector5 fd, fd_ref;
  for (int k = 0; k < 5; ++k) {
    // Relative steps for the positive parameters (the likelihood is steep in a small omega2).
    const double h = k < 2 ? 1e-4 : 1e-3 * x0(k);
    const auto at = [&](double t) {
      Vector5 x = x0;
      x(k) += t;
      return as_params(x);
    };
    fd(k) = richardson([&](double t) { return lik.full(at(t)); }, h);
    fd_ref(k) = richardson([&](double t) { return static_cast<double>(ref.full(at(t))); }, h);
  }
  EXPECT_MATRIX_RELNEAR(g, fd, fd_tolerance(c));
  EXPECT_MATRIX_RELNEAR(g, fd_ref, 1e-7);
  EXPECT_GT(g.cwiseAbs().minCoeff(), 0.0);
}

// The analytic Hessian against central differences (with a Richardson step) of the
// analytic gradient: 2p gradients, the way the standard errors were computed before.
TEST_P(LikelihoodCase, ObservedInformationMatchesDifferencesOfTheGradient) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  const commfield::Matrix5 info = lik.observed_information(c.at);
  EXPECT_TRUE(info.isApprox(info.transpose(), 1e-12));
  const Vector5 x0 = as_vector(c.at);
  commfield::Matrix5 fd;
  for (int k = 0; k < 5; ++k) {
    const double h = k < 2 ? 1e-4 : 1e-4 * x0(k);
    const auto grad = [&](double t) {
      Vector5 x = x0, g;
      x(k) += t;
      lik.full(as_params(x), &g);
      return g;
    };
    const Vector5 d1 = (grad(h) - grad(-h)) / (2 * h);
    const Vector5 d2 = (grad(h / 2) - grad(-h / 2)) / h;
    fd.col(k) = -(4 * d2 - d1) / 3;
  }
  const double scale = info.cwiseAbs().maxCoeff();
  // near_singular: omega2 = 2e-6 makes the (omega2, omega2) entry ~3e11 and its difference
  // quotient good to a few 1e-5 only.
  const double tol = c.name == "near_singular" ? 1e-4 : 1e-5;
  for (int k = 0; k < 5; ++k)
    for (int l = 0; l < 5; ++l)
      EXPECT_NEAR(info(k, l), fd(k, l), tol * (std::abs(fd(k, l)) + 1e-3 * scale))
          << c.name << " (" << k << ", " << l << ")";
}

TEST_P(LikelihoodCase, ProfiledGradientMatchesFiniteDifferences) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  const Reference<long double> ref(c.X, c.y);
  const Eigen::Vector3d th(std::log(c.at.zeta2), std::log(c.at.beta), std::log(c.at.omega2));
  Eigen::Vector3d g;
  const double ll = lik.profiled(th, &g);
  EXPECT_DOUBLE_EQ(ll, lik.profiled(th));
  EXPECT_NEAR(ll, static_cast<double>(ref.profiled(th)), 1e-10 * std::abs(ll));
  Eigen::Vector3d fd, fd_ref;
  for (int k = 0; k < 3; ++k) {
    const auto at = [&](double t) {
      Eigen::Vector3d x = th;
      x(k) += t;
      return x;
    };
    fd(k) = richardson([&](double t) { return lik.profiled(at(t)); }, 1e-3);
    fd_ref(k) = richardson([&](double t) { return static_cast<double>(ref.profiled(at(t))); }, 1e-3);
  }
  EXPECT_MATRIX_RELNEAR(g, fd, fd_tolerance(c));
  EXPECT_MATRIX_RELNEAR(g, fd_ref, 1e-7);
}

// zeta2 profiled out: the closed form is the maximum of `profiled` along omega2 = r zeta2,
// and the Hessian matches central differences of the analytic gradient.
TEST_P(LikelihoodCase, ConcentratedIsTheProfileOverZeta2WithItsHessian) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  const Eigen::Vector2d eta(std::log(c.at.beta), std::log(c.at.omega2 / c.at.zeta2));
  const commfield::ConcentratedPoint p = lik.concentrated(eta, 2);
  ASSERT_TRUE(std::isfinite(p.log_likelihood));
  const auto along = [&](double lz) {
    return lik.profiled(Eigen::Vector3d(lz, eta(0), eta(1) + lz));
  };
  const double lz = std::log(p.zeta2);
  EXPECT_NEAR(p.log_likelihood, along(lz), 1e-10 * std::abs(p.log_likelihood));
  for (const double d : {-1e-2, 1e-2, -0.5, 0.5}) EXPECT_LT(along(lz + d), p.log_likelihood);
  Eigen::Vector2d fd;
  Eigen::Matrix2d fh;
  for (int k = 0; k < 2; ++k) {
    const auto at = [&](double t) {
      Eigen::Vector2d x = eta;
      x(k) += t;
      return x;
    };
    fd(k) = richardson([&](double t) { return lik.concentrated(at(t), 0).log_likelihood; }, 1e-3);
    for (int j = 0; j < 2; ++j)
      fh(j, k) = richardson([&](double t) { return lik.concentrated(at(t), 1).gradient(j); }, 1e-3);
  }
  EXPECT_MATRIX_RELNEAR(p.gradient, fd, fd_tolerance(c));
  EXPECT_MATRIX_RELNEAR(p.hessian, fh, fd_tolerance(c));
  EXPECT_MATRIX_RELNEAR(lik.concentrated(eta, 1).gradient, p.gradient, 1e-9);
  EXPECT_THROW(lik.concentrated(eta, 3), std::invalid_argument);
}

TEST_P(LikelihoodCase, ProfiledEqualsFullAtTheGlsTrend) {
  const Case& c = GetParam();
  const Likelihood lik(c.X, c.y, kBase);
  const Eigen::Vector3d th(std::log(c.at.zeta2), std::log(c.at.beta), std::log(c.at.omega2));
  commfield::Vector trend;
  Eigen::Vector3d gp;
  const double lp = lik.profiled(th, &gp, &trend);
  // At exp(th), as profiled evaluates: exp(log x) can be x's neighbour, and the
  // near-singular case's conditioning (~1e7) turns one ulp into ~1e-9 of the likelihood.
  const Eigen::Vector3d p = th.array().exp();
  const ChannelParams at{trend(0), trend(1), p(0), p(1), p(2)};
  Vector5 gf;
  const double lf = lik.full(at, &gf);
  EXPECT_NEAR(lp, lf, 1e-11 * std::abs(lf));
  EXPECT_NEAR(lp, log_density(c.X, c.y, at), 1e-10 * std::abs(lf));
  // GLS maximises over the trend: a stationary point there, lower anywhere else...
  const Eigen::Vector2d scale(1.0, std::abs(lik.gamma().col(1).mean()));
  EXPECT_LT(std::abs(gf(0)), 1e-8 * c.X.rows());
  EXPECT_LT(std::abs(gf(1)), 1e-8 * c.X.rows() * scale(1));
  for (const auto& d : {Eigen::Vector2d(0.1, 0.0), Eigen::Vector2d(0.0, -0.01),
                        Eigen::Vector2d(-1.0, 0.05)}) {
    ChannelParams off = at;
    off.K_PL += d(0);
    off.n_PL += d(1);
    EXPECT_LT(lik.full(off), lp);
  }
  // ...and by the envelope theorem the profiled gradient is the full one, in log parameters.
  const Eigen::Vector3d chain(gf(2) * c.at.zeta2, gf(3) * c.at.beta, gf(4) * c.at.omega2);
  EXPECT_MATRIX_RELNEAR(gp, chain, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(Inputs, LikelihoodCase,
                         ::testing::Values(easy_case(), near_singular_case(), random_case()),
                         [](const ::testing::TestParamInfo<Case>& i) { return i.param.name; });

TEST(Likelihood, DistancesTrendRegressorsAndOls) {
  const Case c = random_case();
  const Likelihood lik(c.X, c.y, kBase);
  const Eigen::Index m = c.X.rows();
  double diam = 0.0;
  Matrix d(m, m), gam(m, 2);
  for (Eigen::Index i = 0; i < m; ++i) {
    gam(i, 0) = 1.0;
    gam(i, 1) = gamma2(c.X(i, 0), c.X(i, 1));
    for (Eigen::Index j = 0; j < m; ++j) {
      d(i, j) = (c.X.row(i) - c.X.row(j)).norm();
      diam = std::max(diam, d(i, j));
    }
  }
  EXPECT_MATRIX_NEAR(lik.distances(), d, 1e-12);
  EXPECT_NEAR(lik.diameter(), diam, 1e-12);
  EXPECT_MATRIX_NEAR(lik.gamma(), gam, 1e-12);
  EXPECT_MATRIX_NEAR(lik.y(), c.y, 0.0);
  // OLS from the normal equations.
  const Eigen::Vector2d want = (gam.transpose() * gam).ldlt().solve(gam.transpose() * c.y);
  Vector res;
  const Eigen::Vector2d got = lik.ols_trend(&res);
  EXPECT_MATRIX_RELNEAR(got, want, 1e-9);
  EXPECT_MATRIX_NEAR(res, c.y - gam * want, 1e-8);
  EXPECT_NEAR(gam.col(0).dot(res), 0.0, 1e-8 * m);  // residuals orthogonal to the regressors
}

TEST(Likelihood, ZeroNuggetIsAllowed) {
  const Case c = random_case();
  const Likelihood lik(c.X, c.y, kBase);
  const ChannelParams p{60.0, 2.0, 20.0, 15.0, 0.0};
  EXPECT_NEAR(lik.full(p), log_density(c.X, c.y, p), 1e-10 * std::abs(log_density(c.X, c.y, p)));
  // ln omega2 = -inf is omega2 = 0.
  const Eigen::Vector3d th(std::log(20.0), std::log(15.0), -kInf);
  commfield::Vector trend;
  const double lp = lik.profiled(th, nullptr, &trend);
  EXPECT_NEAR(lp, lik.full(ChannelParams{trend(0), trend(1), 20.0, 15.0, 0.0}), 1e-9 * std::abs(lp));
}

TEST(Likelihood, NeverNaNOverAWideBox) {
  const Case c = near_singular_case();
  const Likelihood lik(c.X, c.y, kBase);
  for (const double lz : {-12.0, 0.0, 12.0})
    for (const double lb : {-10.0, 0.0, 10.0})
      for (const double lw : {-30.0, -5.0, 5.0}) {
        Eigen::Vector3d g;
        const double ll = lik.profiled(Eigen::Vector3d(lz, lb, lw), &g);
        EXPECT_FALSE(std::isnan(ll)) << lz << " " << lb << " " << lw;
        if (std::isfinite(ll)) {
          EXPECT_TRUE(g.allFinite()) << lz << " " << lb << " " << lw;
        }
      }
}

TEST(Likelihood, RejectsBadInput) {
  const Case c = easy_case();
  EXPECT_THROW(Likelihood(c.X, c.y.head(3), kBase), std::invalid_argument);
  EXPECT_THROW(Likelihood(c.X.topRows(3), c.y, kBase), std::invalid_argument);
  Points xn = c.X;
  xn(2, 0) = kNaN;
  EXPECT_THROW(Likelihood(xn, c.y, kBase), std::invalid_argument);
  Points xi = c.X;
  xi(0, 1) = -kInf;
  EXPECT_THROW(Likelihood(xi, c.y, kBase), std::invalid_argument);
  Vector yn = c.y;
  yn(1) = kNaN;
  EXPECT_THROW(Likelihood(c.X, yn, kBase), std::invalid_argument);
  // Fewer than 3 samples.
  EXPECT_THROW(Likelihood(c.X.topRows(2), c.y.head(2), kBase), std::invalid_argument);
  EXPECT_THROW(Likelihood(Points(0, 2), Vector(0), kBase), std::invalid_argument);
  // All samples at one point.
  Points same(6, 2);
  same.rowwise() = Eigen::RowVector2d(30.0, 40.0);
  EXPECT_THROW(Likelihood(same, Vector::LinSpaced(6, 20, 30), kBase), std::invalid_argument);
  // All samples at one distance from the base: the path loss is not identified.
  Points ring(4, 2);
  ring << 30.0, 10.0, 10.0, 30.0, -10.0, 10.0, 10.0, -10.0;
  EXPECT_THROW(Likelihood(ring, c.y, kBase), std::invalid_argument);
  Points circle(12, 2);
  for (int i = 0; i < 12; ++i)
    circle.row(i) << kBase.x + 25.0 * std::cos(0.5 * i), kBase.y + 25.0 * std::sin(0.5 * i);
  EXPECT_THROW(Likelihood(circle, Vector::LinSpaced(12, 20, 30), kBase), std::invalid_argument);
  EXPECT_THROW(Likelihood(c.X, c.y, Base{kNaN, 10.0, 0.5}), std::invalid_argument);

  const Likelihood lik(c.X, c.y, kBase);
  for (const ChannelParams& bad :
       {ChannelParams{kNaN, 2, 20, 50, 0}, ChannelParams{60, 2, 0, 50, 0},
        ChannelParams{60, 2, 20, -5, 0}, ChannelParams{60, 2, 20, 50, -1}}) {
    EXPECT_THROW(lik.full(bad), std::invalid_argument);
    Vector5 g;
    EXPECT_THROW(lik.full(bad, &g), std::invalid_argument);
  }
}
