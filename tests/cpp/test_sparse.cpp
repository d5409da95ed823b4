// The tapered sparse likelihood (CHOLMOD): the taper itself, the stored pattern, agreement
// with the same likelihood built densely here, the limit of a very wide taper (the dense
// Likelihood), non-positive-definite covariances, bad input, and the fit.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <utility>

#include "commfield/learning.hpp"
#include "commfield/likelihood.hpp"
#include "commfield/sparse.hpp"
#include "large_testing.hpp"

using commfield::ChannelParams;
using commfield::FitResult;
using commfield::Likelihood;
using commfield::Matrix;
using commfield::Points;
using commfield::SparseLikelihood;
using commfield::SparseMleOptions;
using commfield::Vector;
using commfield::wendland_taper;
using namespace commfield::large_testing;  // all_near, draw_samples, kBase, uniform_points

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kLog2Pi = 1.8378770664093453;

// The profiled log-likelihood of the tapered covariance, written out densely: U built entry
// by entry, Eigen's LLT, the GLS trend from the normal equations.
struct DenseTapered {
  double ll;
  Eigen::Vector2d trend;
};
DenseTapered dense_tapered(const Points& X, const Vector& y, double z2, double beta, double w2,
                           double theta, const Eigen::Vector2d* trend = nullptr) {
  const Eigen::Index m = X.rows();
  Matrix u(m, m), g(m, 2);
  for (Eigen::Index i = 0; i < m; ++i) {
    for (Eigen::Index j = 0; j < m; ++j) {
      const double h = (X.row(i) - X.row(j)).norm();
      const double r = h / theta;
      const double taper = r < 1 ? std::pow(1 - r, 4) * (1 + 4 * r) : 0.0;
      u(i, j) = z2 * std::exp(-h / beta) * taper + (i == j ? w2 : 0.0);
    }
    g(i, 0) = 1.0;
    g(i, 1) = kBase.gamma2(X(i, 0), X(i, 1));
  }
  const Eigen::LLT<Matrix> llt(u);
  EXPECT_EQ(llt.info(), Eigen::Success);
  const Matrix uig = llt.solve(g);
  const Vector uiy = llt.solve(y);
  const Eigen::Vector2d th =
      trend ? *trend : Eigen::Vector2d((g.transpose() * uig).ldlt().solve(g.transpose() * uiy));
  const Vector e = y - g * th;
  const Matrix l = llt.matrixL();
  const double logdet = 2.0 * l.diagonal().array().log().sum();
  return {-0.5 * (m * kLog2Pi + logdet + e.dot(llt.solve(e))), th};
}

struct Data {
  Points X;
  Vector y;
};
Data paper_like(Eigen::Index m, unsigned seed, double omega2 = 0.5) {
  std::mt19937_64 rng(seed);
  Data d{uniform_points(m, rng), Vector()};
  d.y = draw_samples(d.X, ChannelParams{60.0, 2.0, 20.0, 15.0, omega2}, rng);
  return d;
}

}  // namespace

TEST(WendlandTaper, ValuesAndSupport) {
  EXPECT_DOUBLE_EQ(wendland_taper(0.0, 3.0), 1.0);
  EXPECT_DOUBLE_EQ(wendland_taper(1.5, 3.0), 0.0625 * 3.0);  // (1/2)^4 (1 + 2)
  EXPECT_DOUBLE_EQ(wendland_taper(3.0, 3.0), 0.0);
  EXPECT_DOUBLE_EQ(wendland_taper(7.0, 3.0), 0.0);
  double prev = 1.0;
  for (double h = 0.01; h < 3.0; h += 0.01) {  // decreasing, continuous to 0 at theta
    const double w = wendland_taper(h, 3.0);
    EXPECT_LT(w, prev);
    EXPECT_GT(w, 0.0);
    prev = w;
  }
  EXPECT_LT(wendland_taper(2.999, 3.0), 1e-10);
}

TEST(SuggestTaperRange, RegularGrid) {
  Points X(100, 2);
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) X.row(i * 10 + j) << i, j;
  // 64 interior points have their 4 nearest at distance 1: the median is 1.
  EXPECT_NEAR(commfield::suggest_taper_range(X, 4), 1.0, 1e-8);
  // 8 nearest in the interior: 4 at 1 and 4 at sqrt(2).
  EXPECT_NEAR(commfield::suggest_taper_range(X, 8), std::sqrt(2.0), 1e-8);
  EXPECT_THROW(commfield::suggest_taper_range(X, 0), std::invalid_argument);
  EXPECT_THROW(commfield::suggest_taper_range(X.topRows(1), 4), std::invalid_argument);
  Points dup = Points::Zero(10, 2);
  EXPECT_THROW(commfield::suggest_taper_range(dup, 4), std::invalid_argument);
}

TEST(SparseLikelihood, StoresExactlyThePairsWithinTheTaper) {
  const Data d = paper_like(400, 3);
  const double theta = 9.0;
  const SparseLikelihood lik(d.X, d.y, kBase, theta);
  Eigen::Index pairs = 0;
  for (Eigen::Index j = 0; j < d.X.rows(); ++j)
    for (Eigen::Index i = j + 1; i < d.X.rows(); ++i)
      if ((d.X.row(i) - d.X.row(j)).norm() < theta) ++pairs;
  EXPECT_EQ(lik.nnz(), pairs + d.X.rows());
  EXPECT_EQ(lik.size(), 400);
  EXPECT_DOUBLE_EQ(lik.taper_range(), theta);
  EXPECT_EQ(lik.factor_nnz(), 0);  // nothing factorised yet
  lik.profiled(Eigen::Vector3d(std::log(20.0), std::log(15.0), std::log(0.5)));
  EXPECT_GE(lik.factor_nnz(), lik.nnz());
}

TEST(SparseLikelihood, EqualsTheDenseTaperedLikelihood) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const Data d = paper_like(300, seed);
    for (double theta : {4.0, 12.0, 40.0}) {
      const SparseLikelihood lik(d.X, d.y, kBase, theta);
      for (const Eigen::Vector3d& p : {Eigen::Vector3d(20.0, 15.0, 0.5), Eigen::Vector3d(5.0, 60.0, 2.0),
                                      Eigen::Vector3d(40.0, 3.0, 0.01)}) {
        Eigen::Vector2d trend;
        const double ll = lik.profiled(p.array().log(), &trend);
        const DenseTapered ref = dense_tapered(d.X, d.y, p(0), p(1), p(2), theta);
        EXPECT_NEAR(ll, ref.ll, 1e-8 * std::abs(ref.ll)) << "seed " << seed << " theta " << theta;
        EXPECT_TRUE(all_near(trend, ref.trend, 1e-8));
        // The full (unprofiled) likelihood at a given trend.
        const Eigen::Vector2d th(61.0, 2.1);
        const double full = lik.full(ChannelParams{th(0), th(1), p(0), p(1), p(2)});
        const double fref = dense_tapered(d.X, d.y, p(0), p(1), p(2), theta, &th).ll;
        EXPECT_NEAR(full, fref, 1e-8 * std::abs(fref));
      }
    }
  }
}

TEST(SparseLikelihood, NearSingular) {
  // Two samples 1 mm apart and a tiny nugget: ill-conditioned but positive definite.
  Data d = paper_like(200, 5);
  d.X.row(1) = d.X.row(0) + Eigen::RowVector2d(1e-3, 0.0);
  const double theta = 10.0;
  const SparseLikelihood lik(d.X, d.y, kBase, theta);
  const double ll = lik.profiled(Eigen::Vector3d(std::log(20.0), std::log(15.0), std::log(1e-4)));
  const DenseTapered ref = dense_tapered(d.X, d.y, 20.0, 15.0, 1e-4, theta);
  EXPECT_NEAR(ll, ref.ll, 1e-7 * std::abs(ref.ll));
}

TEST(SparseLikelihood, WideTaperIsTheDenseLikelihood) {
  // W(h / theta) = 1 - O((h / theta)^2): with theta = 1e7 m the taper is 1 to 1e-10.
  const Data d = paper_like(250, 7);
  const SparseLikelihood sparse(d.X, d.y, kBase, 1e7);
  const Likelihood dense(d.X, d.y, kBase);
  EXPECT_EQ(sparse.nnz(), 250 * 251 / 2);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(20.0, 15.0, 0.5), Eigen::Vector3d(3.0, 80.0, 1.0)}) {
    Eigen::Vector2d ts;
    commfield::Vector tdv;
    const double ls = sparse.profiled(p.array().log(), &ts);
    const double ld = dense.profiled(p.array().log(), nullptr, &tdv);
    const Eigen::Vector2d td = tdv;
    EXPECT_NEAR(ls, ld, 1e-8 * std::abs(ld));
    EXPECT_TRUE(all_near(ts, td, 1e-8));
  }
}

TEST(SparseLikelihood, NotPositiveDefiniteIsMinusInfinityAndRecovers) {
  // Samples 30 m apart (beyond the 5 m taper) and one duplicated: U is diagonal but for a
  // 2 x 2 block [[16, 16], [16, 16]] when zeta2 = 16 and omega2 = exp(-800) = 0, exactly
  // singular, which CHOLMOD reports only through factor.minor < M.
  Points X(7, 2);
  X << 0, 0, 30, 0, 60, 0, 0, 30, 30, 30, 60, 30, 30, 30;
  Vector y(7);
  y << 50, 45, 40, 47, 44, 41, 44.5;
  const SparseLikelihood lik(X, y, kBase, 5.0);
  EXPECT_EQ(lik.nnz(), 8);
  const double bad = lik.profiled(Eigen::Vector3d(std::log(16.0), std::log(15.0), -800.0));
  EXPECT_EQ(bad, -std::numeric_limits<double>::infinity());
  EXPECT_EQ(lik.factor_nnz(), 0);
  // The next evaluation starts from a fresh analysis and succeeds.
  const double good = lik.profiled(Eigen::Vector3d(std::log(16.0), std::log(15.0), std::log(0.5)));
  EXPECT_NEAR(good, dense_tapered(X, y, 16.0, 15.0, 0.5, 5.0).ll, 1e-10 * std::abs(good));
}

TEST(SparseLikelihood, MovesKeepTheFactor) {
  const Data d = paper_like(120, 11);
  SparseLikelihood a(d.X, d.y, kBase, 10.0);
  const Eigen::Vector3d th(std::log(20.0), std::log(15.0), std::log(0.5));
  const double before = a.profiled(th);
  SparseLikelihood b(std::move(a));
  EXPECT_DOUBLE_EQ(b.profiled(th), before);
  SparseLikelihood c(d.X.topRows(50), d.y.head(50), kBase, 3.0);
  c = std::move(b);
  EXPECT_DOUBLE_EQ(c.profiled(th), before);
  EXPECT_EQ(c.size(), 120);
}

TEST(SparseLikelihood, BadInput) {
  const Data d = paper_like(20, 13);
  EXPECT_THROW(SparseLikelihood(d.X, d.y, kBase, 0.0), std::invalid_argument);
  EXPECT_THROW(SparseLikelihood(d.X, d.y, kBase, -1.0), std::invalid_argument);
  EXPECT_THROW(SparseLikelihood(d.X, d.y, kBase, kNaN), std::invalid_argument);
  EXPECT_THROW(SparseLikelihood(d.X, d.y, kBase, std::numeric_limits<double>::infinity()),
               std::invalid_argument);
  EXPECT_THROW(SparseLikelihood(d.X, d.y.head(19), kBase, 5.0), std::invalid_argument);
  EXPECT_THROW(SparseLikelihood(d.X.topRows(2), d.y.head(2), kBase, 5.0), std::invalid_argument);
  Points xn = d.X;
  xn(4, 1) = kNaN;
  EXPECT_THROW(SparseLikelihood(xn, d.y, kBase, 5.0), std::invalid_argument);
  Vector yn = d.y;
  yn(2) = kNaN;
  EXPECT_THROW(SparseLikelihood(d.X, yn, kBase, 5.0), std::invalid_argument);
  const Points same = Points::Constant(10, 2, 3.0);
  EXPECT_THROW(SparseLikelihood(same, d.y.head(10), kBase, 5.0), std::invalid_argument);
  const SparseLikelihood lik(d.X, d.y, kBase, 5.0);
  EXPECT_THROW(lik.profiled(Eigen::Vector3d(kNaN, 0.0, 0.0)), std::invalid_argument);
  EXPECT_THROW(lik.full(ChannelParams{60, 2, -1.0, 10.0, 0.0}), std::invalid_argument);
}

TEST(FitMleSparse, ReachesTheTaperedMaximum) {
  const Data d = paper_like(600, 17);
  SparseMleOptions opt;
  opt.taper_range = 30.0;
  const commfield::SparseFitResult fit = commfield::fit_mle_sparse(d.X, d.y, kBase, opt);
  EXPECT_EQ(fit.report.method, "mle");
  EXPECT_DOUBLE_EQ(fit.taper_range, 30.0);
  EXPECT_TRUE(fit.report.converged) << fit.report.message;
  const SparseLikelihood lik(d.X, d.y, kBase, 30.0);
  const Eigen::Vector3d best(std::log(fit.params.zeta2), std::log(fit.params.beta),
                             std::log(fit.params.omega2));
  const double at_fit = lik.profiled(best);
  EXPECT_NEAR(fit.report.log_likelihood, at_fit, 1e-8 * std::abs(at_fit));
  // No point nearby, nor the dense MLE's optimum, nor the truth is better.
  const FitResult dense = commfield::fit_mle(d.X, d.y, kBase);
  for (const Eigen::Vector3d& other :
       {Eigen::Vector3d(std::log(dense.params.zeta2), std::log(dense.params.beta),
                        std::log(dense.params.omega2)),
        Eigen::Vector3d(std::log(20.0), std::log(15.0), std::log(0.5)),
        Eigen::Vector3d(best + Eigen::Vector3d(0.05, 0, 0)), Eigen::Vector3d(best - Eigen::Vector3d(0, 0.05, 0)),
        Eigen::Vector3d(best + Eigen::Vector3d(0, 0, 0.05))})
    EXPECT_GE(at_fit, lik.profiled(other) - 1e-6);
  // The trend's standard errors come from the GLS information; none for the covariance.
  EXPECT_TRUE(std::isfinite(fit.report.stderr_(0)) && fit.report.stderr_(0) > 0);
  EXPECT_TRUE(std::isfinite(fit.report.stderr_(1)) && fit.report.stderr_(1) > 0);
  EXPECT_TRUE(std::isnan(fit.report.stderr_(2)));
}

TEST(FitMleSparse, BadOptions) {
  const Data d = paper_like(50, 19);
  SparseMleOptions opt;
  opt.taper_range = kNaN;
  EXPECT_THROW(commfield::fit_mle_sparse(d.X, d.y, kBase, opt), std::invalid_argument);
  opt = SparseMleOptions{};
  opt.taper_neighbours = 0;
  EXPECT_THROW(commfield::fit_mle_sparse(d.X, d.y, kBase, opt), std::invalid_argument);
  opt = SparseMleOptions{};
  opt.max_evaluations = 2;
  EXPECT_THROW(commfield::fit_mle_sparse(d.X, d.y, kBase, opt), std::invalid_argument);
  opt = SparseMleOptions{};
  opt.bounds.lower << 10.0, kNaN, kNaN;
  opt.bounds.upper << 5.0, kNaN, kNaN;
  EXPECT_THROW(commfield::fit_mle_sparse(d.X, d.y, kBase, opt), std::invalid_argument);
}

TEST(FitMleSparse, DefaultTaperIsTenBetaOrTheNeighbourRange) {
  const Data d = paper_like(800, 23);
  SparseMleOptions opt;
  opt.taper_neighbours = 40;
  const commfield::SparseFitResult fit = commfield::fit_mle_sparse(d.X, d.y, kBase, opt);
  const double rn = commfield::suggest_taper_range(d.X, 40);
  EXPECT_GT(fit.start_beta, 0.0);
  EXPECT_DOUBLE_EQ(fit.taper_range, std::min(10.0 * fit.start_beta, rn));
  EXPECT_EQ(fit.nnz, SparseLikelihood(d.X, d.y, kBase, fit.taper_range).nnz());
  EXPECT_GE(fit.factor_nnz, fit.nnz);
}
