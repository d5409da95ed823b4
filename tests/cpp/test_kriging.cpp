// Kriging (Eq. 4) and the probability of connectivity (Eq. 7): exactness at the samples,
// the variance's range, agreement with a direct dense solve, and gradients against
// central finite differences — at an easy point, near-singular and random inputs.
#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "commfield/kriging.hpp"
#include "channel_data.hpp"
#include "near.hpp"

using commfield::Base;
using namespace commfield::testing;  // channel_data.hpp
using commfield::ChannelParams;
using commfield::Connectivity;
using commfield::Kriging;
using commfield::Matrix;
using commfield::Points;
using commfield::Prediction;
using commfield::PredictionGrad;
using commfield::Vector;

namespace {

// Eq. (4) by a direct dense solve (Eigen's LLT), independent of the library's path.
Prediction reference(const Points& X, const Vector& y, const ChannelParams& p, const Points& Q) {
  const Eigen::Index m = X.rows(), n = Q.rows();
  const Eigen::LLT<Matrix> llt(covariance(X, p));
  Vector r(m);
  for (Eigen::Index i = 0; i < m; ++i) r(i) = y(i) - trend_at(p, X(i, 0), X(i, 1));
  const Vector alpha = llt.solve(r);
  Prediction out{Vector(n), Vector(n)};
  for (Eigen::Index k = 0; k < n; ++k) {
    Vector phi(m);
    for (Eigen::Index i = 0; i < m; ++i)
      phi(i) = p.zeta2 * std::exp(-(Q.row(k) - X.row(i)).norm() / p.beta);
    out.mean(k) = trend_at(p, Q(k, 0), Q(k, 1)) + phi.dot(alpha);
    out.var(k) = p.zeta2 + p.omega2 - phi.dot(llt.solve(phi));
  }
  return out;
}

// Random queries at least `gap` metres from every sample and from the base.
Points queries_away(const Points& X, Eigen::Index n, double gap, std::mt19937_64& rng) {
  Points q(n, 2);
  std::uniform_real_distribution<double> u(-10.0, 110.0);
  Eigen::Index k = 0;
  while (k < n) {
    const Eigen::RowVector2d c(u(rng), u(rng));
    bool ok = (c - Eigen::RowVector2d(kBase.x, kBase.y)).norm() > gap;
    for (Eigen::Index i = 0; ok && i < X.rows(); ++i) ok = (c - X.row(i)).norm() > gap;
    if (ok) q.row(k++) = c;
  }
  return q;
}

Points shifted(const Points& Q, int axis, double h) {
  Points s = Q;
  s.col(axis).array() += h;
  return s;
}

struct Case {
  std::string name;
  Points X;
  Vector y;
  ChannelParams params;
};

Case easy_case() {
  Points X(3, 2);
  X << 20.0, 20.0, 60.0, 30.0, 40.0, 80.0;
  Vector y(3);
  y << 40.0, 30.0, 28.0;
  return {"easy", X, y, ChannelParams{60.0, 2.0, 20.0, 50.0, 0.0}};
}

Case near_singular_case() {
  std::mt19937_64 rng(11);
  Points X = uniform_points(22, rng);
  X.row(21) = X.row(20);
  X(21, 0) += 1e-6;  // two samples 1 micrometre apart
  const ChannelParams p{60.0, 2.0, 20.0, 50.0, 1e-6};
  return {"near_singular", X, draw_samples(X, p, rng), p};
}

Case random_case() {
  std::mt19937_64 rng(12);
  const Points X = uniform_points(60, rng);
  const ChannelParams p{55.0, 2.5, 12.0, 20.0, 0.0};
  return {"random", X, draw_samples(X, p, rng), p};
}

Case random_nugget_case() {
  std::mt19937_64 rng(13);
  const Points X = uniform_points(80, rng);
  const ChannelParams p{60.0, 2.0, 20.0, 50.0, 2.0};
  return {"random_nugget", X, draw_samples(X, p, rng), p};
}

class KrigingCase : public ::testing::TestWithParam<Case> {};

}  // namespace

TEST_P(KrigingCase, MatchesDirectDenseSolve) {
  const Case& c = GetParam();
  std::mt19937_64 rng(21);
  Points Q(c.X.rows() + 200, 2);
  Q << c.X, uniform_points(200, rng, -20.0, 120.0);
  const Kriging k(c.X, c.y, c.params, kBase);
  EXPECT_EQ(k.size(), c.X.rows());
  const Prediction got = k.predict(Q);
  const Prediction want = reference(c.X, c.y, c.params, Q);
  EXPECT_MATRIX_RELNEAR(got.mean, want.mean, 1e-9);
  // The reference is not clipped at zero: compare up to rounding of the sill.
  EXPECT_MATRIX_NEAR(got.var, want.var.cwiseMax(0.0), 1e-9 * (c.params.zeta2 + c.params.omega2));
}

TEST_P(KrigingCase, VarianceBetweenZeroAndSill) {
  const Case& c = GetParam();
  const double sill = c.params.zeta2 + c.params.omega2;
  // A dense lattice over and around the workspace, the samples and points next to them.
  const int nl = 121;
  Points Q(nl * nl + 2 * c.X.rows(), 2);
  for (int i = 0; i < nl; ++i)
    for (int j = 0; j < nl; ++j) Q.row(i * nl + j) << -10.0 + i, -10.0 + j;
  Q.middleRows(nl * nl, c.X.rows()) = c.X;
  Q.bottomRows(c.X.rows()) = c.X.array() + 1e-7;
  const Prediction p = Kriging(c.X, c.y, c.params, kBase).predict(Q);
  EXPECT_TRUE(p.mean.allFinite());
  EXPECT_GE(p.var.minCoeff(), 0.0);
  EXPECT_LE(p.var.maxCoeff(), sill * (1.0 + 1e-12));
}

TEST_P(KrigingCase, FarAwayReturnsToThePrior) {
  const Case& c = GetParam();
  const double sill = c.params.zeta2 + c.params.omega2;
  Points Q(4, 2);
  Q << 1e5, 1e5, -1e5, 3e4, 50.0, -2e5, 3e3, 40.0;  // 3 km is 60 beta or more
  const Prediction p = Kriging(c.X, c.y, c.params, kBase).predict(Q);
  for (Eigen::Index k = 0; k < Q.rows(); ++k) {
    EXPECT_NEAR(p.var(k), sill, 1e-10 * sill) << "query " << k;
    EXPECT_NEAR(p.mean(k), trend_at(c.params, Q(k, 0), Q(k, 1)), 1e-9) << "query " << k;
  }
}

TEST_P(KrigingCase, PredictAndPredictGradAgree) {
  const Case& c = GetParam();
  std::mt19937_64 rng(22);
  Points Q(c.X.rows() + 300, 2);
  Q << c.X, uniform_points(300, rng, -5.0, 105.0);
  const Kriging k(c.X, c.y, c.params, kBase);
  const Prediction p = k.predict(Q);
  const PredictionGrad g = k.predict_grad(Q);
  EXPECT_MATRIX_RELNEAR(g.mean, p.mean, 1e-13);
  EXPECT_MATRIX_NEAR(g.std, p.var.cwiseSqrt(), 1e-10);
  EXPECT_GE(g.std.minCoeff(), 0.0);
}

TEST_P(KrigingCase, GradientsMatchFiniteDifferences) {
  const Case& c = GetParam();
  std::mt19937_64 rng(23);
  const Points Q = queries_away(c.X, 150, 1.0, rng);
  const Kriging k(c.X, c.y, c.params, kBase);
  const PredictionGrad g = k.predict_grad(Q);
  EXPECT_FALSE(g.singular.any());
  const double h = 1e-4;
  Points fd_mean(Q.rows(), 2), fd_std(Q.rows(), 2);
  for (int a = 0; a < 2; ++a) {
    const Prediction pp = k.predict(shifted(Q, a, h)), pm = k.predict(shifted(Q, a, -h));
    fd_mean.col(a) = (pp.mean - pm.mean) / (2 * h);
    fd_std.col(a) = (pp.var.cwiseSqrt() - pm.var.cwiseSqrt()) / (2 * h);
  }
  EXPECT_MATRIX_RELNEAR(g.grad_mean, fd_mean, 1e-6);
  EXPECT_MATRIX_RELNEAR(g.grad_std, fd_std, 1e-6);
}

TEST_P(KrigingCase, ConnectivityGradientMatchesFiniteDifferences) {
  const Case& c = GetParam();
  std::mt19937_64 rng(24);
  const Points Q = queries_away(c.X, 150, 1.0, rng);
  const Kriging k(c.X, c.y, c.params, kBase);
  // A threshold in the middle of the predicted means, so that lambda is not saturated.
  Vector m = k.predict(Q).mean;
  std::sort(m.data(), m.data() + m.size());
  const double th = m(m.size() / 2);
  const Connectivity cg = k.connectivity(Q, th, true);
  const Connectivity cn = k.connectivity(Q, th, false);
  EXPECT_MATRIX_NEAR(cg.lambda, cn.lambda, 1e-14);
  EXPECT_GE(cn.lambda.minCoeff(), 0.0);
  EXPECT_LE(cn.lambda.maxCoeff(), 1.0);
  EXPECT_MATRIX_NEAR(cn.grad, Points::Zero(Q.rows(), 2), 0.0);  // not asked for
  // Eq. (7) from the prediction itself.
  const Prediction p = k.predict(Q);
  Vector want(Q.rows());
  for (Eigen::Index i = 0; i < Q.rows(); ++i)
    want(i) = 0.5 * std::erfc(-(p.mean(i) - th) / std::sqrt(p.var(i)) / std::sqrt(2.0));
  EXPECT_MATRIX_NEAR(cg.lambda, want, 1e-13);
  const double h = 1e-4;
  Points fd(Q.rows(), 2);
  for (int a = 0; a < 2; ++a)
    fd.col(a) = (k.connectivity(shifted(Q, a, h), th, false).lambda -
                 k.connectivity(shifted(Q, a, -h), th, false).lambda) /
                (2 * h);
  EXPECT_GT(fd.cwiseAbs().maxCoeff(), 1e-4);  // the check is not vacuous
  EXPECT_MATRIX_NEAR(cg.grad, fd, 1e-7);
}

TEST_P(KrigingCase, ConnectivityGradientZeroAtSamplesAndBase) {
  const Case& c = GetParam();
  Points Q(c.X.rows() + 1, 2);
  Q << c.X, kBase.x, kBase.y;
  const Kriging k(c.X, c.y, c.params, kBase);
  const PredictionGrad g = k.predict_grad(Q);
  EXPECT_TRUE(g.singular.all());
  EXPECT_TRUE(g.grad_mean.allFinite());
  EXPECT_TRUE(g.grad_std.allFinite());
  for (const double th : {c.y.minCoeff(), c.y.mean(), c.y.maxCoeff(), 60.0}) {
    const Connectivity cg = k.connectivity(Q, th, true);
    EXPECT_TRUE(cg.lambda.allFinite());
    EXPECT_MATRIX_NEAR(cg.grad, Points::Zero(Q.rows(), 2), 0.0) << "threshold " << th;
  }
  // Just off a sample the gradient exists again.
  Points off = c.X;
  off.col(0).array() += 0.25;
  EXPECT_FALSE(k.predict_grad(off).singular.any());
}

INSTANTIATE_TEST_SUITE_P(Inputs, KrigingCase,
                         ::testing::Values(easy_case(), near_singular_case(), random_case(),
                                           random_nugget_case()),
                         [](const ::testing::TestParamInfo<Case>& i) { return i.param.name; });

TEST(Kriging, InterpolatesSamplesWithoutNugget) {
  for (const Case& c : {easy_case(), random_case()}) {
    ASSERT_EQ(c.params.omega2, 0.0);
    const Kriging k(c.X, c.y, c.params, kBase);
    const Prediction p = k.predict(c.X);
    EXPECT_MATRIX_NEAR(p.mean, c.y, 1e-9) << c.name;
    EXPECT_MATRIX_NEAR(p.var, Vector::Zero(c.y.size()), 1e-9 * c.params.zeta2) << c.name;
    const PredictionGrad g = k.predict_grad(c.X);
    EXPECT_MATRIX_NEAR(g.mean, c.y, 1e-9) << c.name;
    EXPECT_MATRIX_NEAR(g.std, Vector::Zero(c.y.size()), 1e-4) << c.name;
  }
}

TEST(Kriging, BlockedParallelPathMatchesDirectSolveOnAnyThreadCount) {
  // Enough sample-query pairs for the query blocks to run in parallel, with a query count
  // that splits into uneven blocks (the last one short): the same answer as the direct
  // solve, and the same on one thread as on several (up to the summation order).
  std::mt19937_64 rng(24);
  const Points X = uniform_points(300, rng);
  const ChannelParams p{60.0, 2.0, 20.0, 50.0, 0.5};
  const Vector y = draw_samples(X, p, rng);
  Points Q(3001, 2);
  Q << X, uniform_points(Q.rows() - X.rows(), rng, -20.0, 120.0);
  const Kriging k(X, y, p, kBase);
  const Prediction want = reference(X, y, p, Q);
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);
    const Prediction got = k.predict(Q);
    const PredictionGrad g = k.predict_grad(Q);
    EXPECT_MATRIX_RELNEAR(got.mean, want.mean, 1e-9) << threads << " threads";
    EXPECT_MATRIX_NEAR(got.var, want.var.cwiseMax(0.0), 1e-9 * (p.zeta2 + p.omega2))
        << threads << " threads";
    EXPECT_MATRIX_RELNEAR(g.mean, got.mean, 1e-13) << threads << " threads";
    EXPECT_MATRIX_NEAR(g.std, got.var.cwiseSqrt(), 1e-10) << threads << " threads";
  }
  omp_set_num_threads(saved);
}

TEST(Kriging, NuggetKeepsVarianceAtSamplesAboveIt) {
  // With multipath the samples are noisy: the prediction at a sample does not reproduce it,
  // and its variance is that of a fresh measurement there, at least omega2.
  const Case c = random_nugget_case();
  const Prediction p = Kriging(c.X, c.y, c.params, kBase).predict(c.X);
  EXPECT_GE(p.var.minCoeff(), c.params.omega2 * (1.0 - 1e-9));
  EXPECT_LE(p.var.maxCoeff(), c.params.zeta2 + c.params.omega2);
  EXPECT_GT((p.mean - c.y).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Kriging, NearSingularPairIsStable) {
  const Case c = near_singular_case();
  const Kriging k(c.X, c.y, c.params, kBase);
  Points Q(3, 2);
  Q << c.X.row(20), c.X.row(21), 0.5 * (c.X.row(20) + c.X.row(21));
  const Prediction p = k.predict(Q);
  // The pair is one noisy measurement repeated: the prediction between them stays within
  // their range widened by a few noise deviations, and the variance is tiny but not negative.
  const double lo = std::min(c.y(20), c.y(21)), hi = std::max(c.y(20), c.y(21));
  for (Eigen::Index i = 0; i < 3; ++i) {
    EXPECT_GT(p.mean(i), lo - 1e-2);
    EXPECT_LT(p.mean(i), hi + 1e-2);
    EXPECT_GE(p.var(i), 0.0);
    EXPECT_LT(p.var(i), 1e-3 * c.params.zeta2);
  }
}

TEST(Kriging, RejectsBadInput) {
  const Case c = easy_case();
  const ChannelParams& p = c.params;
  EXPECT_THROW(Kriging(c.X, c.y.head(2), p, kBase), std::invalid_argument);
  EXPECT_THROW(Kriging(Points(0, 2), Vector(0), p, kBase), std::invalid_argument);
  Points xn = c.X;
  xn(1, 1) = kNaN;
  EXPECT_THROW(Kriging(xn, c.y, p, kBase), std::invalid_argument);
  Vector yi = c.y;
  yi(2) = kInf;
  EXPECT_THROW(Kriging(c.X, yi, p, kBase), std::invalid_argument);
  for (const ChannelParams& bad :
       {ChannelParams{kNaN, 2, 20, 50, 0}, ChannelParams{60, kInf, 20, 50, 0},
        ChannelParams{60, 2, 0, 50, 0}, ChannelParams{60, 2, -1, 50, 0},
        ChannelParams{60, 2, 20, 0, 0}, ChannelParams{60, 2, 20, kNaN, 0},
        ChannelParams{60, 2, 20, 50, -1e-9}, ChannelParams{60, 2, 20, 50, kInf}})
    EXPECT_THROW(Kriging(c.X, c.y, bad, kBase), std::invalid_argument);
  EXPECT_THROW(Kriging(c.X, c.y, p, Base{kNaN, 0, 0.5}), std::invalid_argument);
  EXPECT_THROW(Kriging(c.X, c.y, p, Base{0, 0, -0.5}), std::invalid_argument);

  const Kriging k(c.X, c.y, p, kBase);
  Points q(2, 2);
  q << 1.0, 2.0, kNaN, 3.0;
  EXPECT_THROW(k.predict(q), std::invalid_argument);
  EXPECT_THROW(k.predict_grad(q), std::invalid_argument);
  EXPECT_THROW(k.connectivity(q, 25.0, true), std::invalid_argument);
  EXPECT_THROW(k.connectivity(c.X, kNaN, false), std::invalid_argument);
  EXPECT_THROW(k.connectivity(c.X, -kInf, true), std::invalid_argument);
  // No queries is not an error.
  EXPECT_EQ(k.predict(Points(0, 2)).mean.size(), 0);
}

TEST(Kriging, DuplicatePointsWithoutNuggetThrowDomainError) {
  {
    const Case c = easy_case();
    Points X(4, 2);
    X << c.X, c.X.row(1);
    Vector y(4);
    y << c.y, c.y(1) + 1.0;
    EXPECT_THROW(Kriging(X, y, c.params, kBase), std::domain_error);
  }
  {
    const Case c = random_case();
    for (const Eigen::Index dup : {Eigen::Index(0), Eigen::Index(17), c.X.rows() - 1}) {
      Points X(c.X.rows() + 1, 2);
      X << c.X, c.X.row(dup);
      Vector y(c.y.size() + 1);
      y << c.y, c.y(dup);
      EXPECT_THROW(Kriging(X, y, c.params, kBase), std::domain_error) << "duplicate of " << dup;
    }
  }
  {
    Points X(5, 2);
    X.rowwise() = Eigen::RowVector2d(3.0, 4.0);
    EXPECT_THROW(Kriging(X, Vector::Constant(5, 30.0), easy_case().params, kBase),
                 std::domain_error);
  }
}

TEST(Kriging, DuplicatePointsWithNuggetAreFine) {
  const Case c = random_case();
  Points X(c.X.rows() + 2, 2);
  X << c.X, c.X.row(3), c.X.row(3);
  Vector y(X.rows());
  y << c.y, c.y(3) + 0.5, c.y(3) - 0.5;
  ChannelParams p = c.params;
  p.omega2 = 1e-3;
  const Prediction pr = Kriging(X, y, p, kBase).predict(X);
  EXPECT_TRUE(pr.mean.allFinite());
  EXPECT_GE(pr.var.minCoeff(), p.omega2 * (1.0 - 1e-9));
  // Three measurements at one place: the prediction there is close to their average.
  EXPECT_NEAR(pr.mean(3), c.y(3), 0.05);
}
