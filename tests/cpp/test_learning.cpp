// Channel learning: the MLE reaches the likelihood's maximum (not worse than the truth or
// the WLS estimate) on synthetic samples drawn with a known covariance; WLS returns a
// usable estimate; standard errors; bad input is rejected.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "commfield/learning.hpp"
#include "channel_data.hpp"
#include "near.hpp"

using commfield::Base;
using namespace commfield::testing;  // channel_data.hpp
using commfield::ChannelParams;
using commfield::FitResult;
using commfield::Likelihood;
using commfield::Matrix;
using commfield::MleOptions;
using commfield::Points;
using commfield::Vector;
using commfield::Vector5;
using commfield::WlsOptions;

namespace {

const char* const kNames[5] = {"K_PL", "n_PL", "zeta2", "beta", "omega2"};

Eigen::Vector3d log_cov(const ChannelParams& p) {
  return Eigen::Vector3d(std::log(p.zeta2), std::log(p.beta), std::log(p.omega2));
}

bool binds(const FitResult& f, const std::string& name) {
  const auto& b = f.report.bounds_binding;
  return std::find(b.begin(), b.end(), name) != b.end();
}

struct Synthetic {
  std::string name;
  Points X;
  Vector y;
  ChannelParams truth;
};

Synthetic synthetic(const std::string& name, Eigen::Index m, const ChannelParams& truth,
                    std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Points X = uniform_points(m, rng);
  Vector y = draw_samples(X, truth, rng);
  return {name, X, y, truth};
}

std::vector<Synthetic> synthetic_sets() {
  return {
      synthetic("short_beta_nugget", 150, ChannelParams{60.0, 2.0, 20.0, 15.0, 1.0}, 41),
      // The paper's channel: beta is half the workspace and there is no multipath.
      synthetic("paper", 200, ChannelParams{60.0, 2.0, 20.0, 50.0, 0.0}, 42),
      synthetic("random_params", 120, ChannelParams{45.0, 3.0, 8.0, 6.0, 0.5}, 43),
  };
}

class MleOnSynthetic : public ::testing::TestWithParam<Synthetic> {};

}  // namespace

TEST_P(MleOnSynthetic, FindsTheMaximum) {
  const Synthetic& s = GetParam();
  const Likelihood lik(s.X, s.y, kBase);
  const FitResult mle = commfield::fit_mle(s.X, s.y, kBase);
  const FitResult wls = commfield::fit_wls(s.X, s.y, kBase);
  const ChannelParams& p = mle.params;
  ASSERT_NO_THROW(p.validate());
  EXPECT_EQ(mle.report.method, "mle");
  EXPECT_TRUE(mle.report.converged) << mle.report.message;
  EXPECT_GT(mle.report.n_evaluations, 0);

  const double ll = lik.profiled(log_cov(p));
  EXPECT_NEAR(mle.report.log_likelihood, ll, 1e-9 * std::abs(ll));
  EXPECT_NEAR(lik.full(p), ll, 1e-9 * std::abs(ll));  // the trend reported is the GLS one
  const double slack = 1e-8 * std::abs(ll);
  const double ll_truth = lik.profiled(log_cov(s.truth));  // ln 0 = -inf is omega2 = 0
  const double ll_wls = lik.profiled(log_cov(wls.params));
  ASSERT_TRUE(std::isfinite(ll_truth));
  ASSERT_TRUE(std::isfinite(ll_wls));
  EXPECT_GE(ll, ll_truth - slack) << "truth beats the fit";
  EXPECT_GE(ll, ll_wls - slack) << "WLS beats the fit";
  EXPECT_GE(ll, lik.full(s.truth) - slack);

  // A stationary point in the free log-parameters.
  Eigen::Vector3d g;
  lik.profiled(log_cov(p), &g);
  for (int k = 0; k < 3; ++k)
    if (!binds(mle, kNames[2 + k])) {
      EXPECT_LT(std::abs(g(k)), 1e-2) << kNames[2 + k];
    }

  // Standard errors: finite and positive off the bounds, NaN on them.
  for (int k = 0; k < 5; ++k) {
    const double se = mle.report.stderr_(k);
    if (k >= 2 && binds(mle, kNames[k])) {
      EXPECT_TRUE(std::isnan(se)) << kNames[k];
    } else {
      EXPECT_TRUE(std::isfinite(se) && se > 0.0) << kNames[k] << " stderr " << se;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Sets, MleOnSynthetic, ::testing::ValuesIn(synthetic_sets()),
                         [](const ::testing::TestParamInfo<Synthetic>& i) { return i.param.name; });

TEST(FitMle, RespectsAndReportsBounds) {
  const Synthetic s = synthetic_sets()[0];
  MleOptions opt;
  // A box that excludes the optimum in beta from above: beta must end on its upper bound.
  opt.bounds.lower = Eigen::Vector3d(1.0, 1.0, 0.01);
  opt.bounds.upper = Eigen::Vector3d(100.0, 5.0, 10.0);
  const FitResult f = commfield::fit_mle(s.X, s.y, kBase, opt);
  EXPECT_TRUE(binds(f, "beta")) << f.report.message;
  EXPECT_NEAR(f.params.beta, 5.0, 1e-6 * 5.0);
  EXPECT_TRUE(std::isnan(f.report.stderr_(3)));
  EXPECT_TRUE(std::isfinite(f.report.stderr_(0)));
  EXPECT_GE(f.params.zeta2, 1.0);
  EXPECT_LE(f.params.zeta2, 100.0);
  EXPECT_GE(f.params.omega2, 0.01);
  // The constrained optimum is no better than the free one.
  EXPECT_LE(f.report.log_likelihood,
            commfield::fit_mle(s.X, s.y, kBase).report.log_likelihood + 1e-9);
}

TEST(FitMle, NearSingularPairAndDuplicates) {
  std::mt19937_64 rng(44);
  const ChannelParams truth{60.0, 2.0, 20.0, 20.0, 0.5};
  Points X = uniform_points(80, rng);
  X.row(78) = X.row(77);
  X(78, 0) += 1e-6;           // near-singular pair
  X.row(79) = X.row(10);      // an exact duplicate
  const Vector y = draw_samples(X, truth, rng);
  // WLS may clip omega2 to 0, which makes U singular with a duplicate: its likelihood is
  // then -inf (never NaN).
  const FitResult w = commfield::fit_wls(X, y, kBase);
  EXPECT_NO_THROW(w.params.validate());
  EXPECT_FALSE(std::isnan(w.report.log_likelihood));
  const FitResult f = commfield::fit_mle(X, y, kBase);
  EXPECT_NO_THROW(f.params.validate());
  EXPECT_TRUE(std::isfinite(f.report.log_likelihood));
  EXPECT_TRUE(f.report.converged) << f.report.message;
  EXPECT_GT(f.params.omega2, 0.0);  // a duplicate needs a nugget
  const Likelihood lik(X, y, kBase);
  EXPECT_GE(f.report.log_likelihood, lik.profiled(log_cov(w.params)) - 1e-8);
  EXPECT_GE(f.report.log_likelihood, lik.profiled(log_cov(truth)) - 1e-8);
}

TEST(FitMle, MostSamplesRepeatedAtTheirPositions) {
  // A survey that measured most spots several times: the median distance to the nearest
  // other sample is 0, so the screen has no spacing to judge by and runs every start, the
  // same fit as unscreened.
  std::mt19937_64 rng(45);
  const ChannelParams truth{60.0, 2.0, 20.0, 10.0, 2.0};
  const Points spots = uniform_points(40, rng);
  Points X(120, 2);
  for (int k = 0; k < 120; ++k) X.row(k) = spots.row(k % 40);
  const Vector y = draw_samples(X, truth, rng);
  const FitResult f = commfield::fit_mle(X, y, kBase);
  EXPECT_TRUE(f.report.converged) << f.report.message;
  EXPECT_NE(f.report.message.find("from 4 of 4 starts"), std::string::npos) << f.report.message;
  MleOptions all;
  all.screen_starts = false;
  const FitResult g = commfield::fit_mle(X, y, kBase, all);
  EXPECT_EQ(f.report.log_likelihood, g.report.log_likelihood);
  EXPECT_GT(f.params.omega2, 0.0);
}

TEST(FitMle, SingleStartStillConverges) {
  const Synthetic s = synthetic_sets()[2];
  MleOptions one;
  one.n_starts = 1;
  const FitResult a = commfield::fit_mle(s.X, s.y, kBase, one);
  const FitResult b = commfield::fit_mle(s.X, s.y, kBase);
  EXPECT_TRUE(a.report.converged) << a.report.message;
  EXPECT_NEAR(a.report.log_likelihood, b.report.log_likelihood,
              1e-6 * std::abs(b.report.log_likelihood));
}

TEST(FitMle, WarmStartAtTheOptimumStaysThereCheaply) {
  const Synthetic s = synthetic_sets()[2];
  const FitResult full = commfield::fit_mle(s.X, s.y, kBase);
  MleOptions warm;
  warm.n_starts = 1;
  warm.start << full.params.zeta2, full.params.beta, full.params.omega2;
  const FitResult w = commfield::fit_mle(s.X, s.y, kBase, warm);
  EXPECT_TRUE(w.report.converged) << w.report.message;
  EXPECT_NEAR(w.report.log_likelihood, full.report.log_likelihood,
              1e-8 * std::abs(full.report.log_likelihood));
  EXPECT_LT(w.report.n_evaluations, full.report.n_evaluations);
  // From a poor warm start it still reaches the optimum (the start is only a start).
  MleOptions far = warm;
  far.start << 10.0 * full.params.zeta2, 0.2 * full.params.beta, 5.0 * full.params.omega2;
  const FitResult f = commfield::fit_mle(s.X, s.y, kBase, far);
  EXPECT_NEAR(f.report.log_likelihood, full.report.log_likelihood,
              1e-6 * std::abs(full.report.log_likelihood));
  // An invalid start (a non-positive entry) is ignored: the WLS estimate starts instead.
  MleOptions bad = warm;
  bad.start(1) = -1.0;
  MleOptions none;
  none.n_starts = 1;
  EXPECT_EQ(commfield::fit_mle(s.X, s.y, kBase, bad).report.log_likelihood,
            commfield::fit_mle(s.X, s.y, kBase, none).report.log_likelihood);
}

TEST(StandardErrors, TrendAloneIsTheGlsCovariance) {
  // With the covariance fixed the information for (K_PL, n_PL) is Gamma^T U^-1 Gamma.
  const Synthetic s = synthetic_sets()[0];
  const Likelihood lik(s.X, s.y, kBase);
  const Matrix& gam = lik.gamma();
  const Eigen::LLT<Matrix> llt(covariance(s.X, s.truth));
  const Eigen::Matrix2d info = gam.transpose() * llt.solve(gam);
  const Eigen::Matrix2d cov = info.inverse();
  const Vector5 se =
      commfield::standard_errors(lik, s.truth, {false, false, true, true, true}, nullptr);
  EXPECT_NEAR(se(0), std::sqrt(cov(0, 0)), 1e-5 * std::sqrt(cov(0, 0)));
  EXPECT_NEAR(se(1), std::sqrt(cov(1, 1)), 1e-5 * std::sqrt(cov(1, 1)));
  for (int k = 2; k < 5; ++k) EXPECT_TRUE(std::isnan(se(k))) << kNames[k];
  const Vector5 none = commfield::standard_errors(lik, s.truth, std::vector<bool>(5, true));
  EXPECT_TRUE(none.array().isNaN().all());
}

TEST(FitWls, PositiveParametersAndOlsTrend) {
  for (const Synthetic& s : synthetic_sets()) {
    const FitResult f = commfield::fit_wls(s.X, s.y, kBase);
    const ChannelParams& p = f.params;
    EXPECT_EQ(f.report.method, "wls");
    EXPECT_TRUE(std::isfinite(p.zeta2) && p.zeta2 > 0.0) << s.name << " zeta2 " << p.zeta2;
    EXPECT_TRUE(std::isfinite(p.beta) && p.beta > 0.0) << s.name << " beta " << p.beta;
    EXPECT_TRUE(std::isfinite(p.omega2) && p.omega2 >= 0.0) << s.name << " omega2 " << p.omega2;
    // Path loss by ordinary least squares, from the normal equations.
    const Likelihood lik(s.X, s.y, kBase);
    const Matrix& gam = lik.gamma();
    const Eigen::Vector2d ols = (gam.transpose() * gam).ldlt().solve(gam.transpose() * s.y);
    EXPECT_NEAR(p.K_PL, ols(0), 1e-8 * std::abs(ols(0))) << s.name;
    EXPECT_NEAR(p.n_PL, ols(1), 1e-8 * std::max(1.0, std::abs(ols(1)))) << s.name;
    // omega2 = r(0) - zeta2 unless clipped at zero.
    const Vector e = s.y - gam * ols;
    if (p.omega2 > 0.0) {
      EXPECT_NEAR(p.zeta2 + p.omega2, e.squaredNorm() / e.size(), 1e-8 * p.zeta2) << s.name;
    } else {
      EXPECT_TRUE(binds(f, "omega2")) << s.name;
    }
    EXPECT_NEAR(f.report.log_likelihood, lik.full(p), 1e-9 * std::abs(lik.full(p))) << s.name;
  }
}

TEST(FitWls, BinningOptions) {
  const Synthetic s = synthetic_sets()[0];
  WlsOptions opt;
  opt.n_bins = 8;
  opt.max_distance = 40.0;
  opt.min_pairs = 5;
  const FitResult f = commfield::fit_wls(s.X, s.y, kBase, opt);
  EXPECT_GT(f.params.zeta2, 0.0);
  EXPECT_GT(f.params.beta, 0.0);
  // Too few pairs in every bin is a domain error, not a crash.
  opt.min_pairs = 1000000;
  EXPECT_THROW(commfield::fit_wls(s.X, s.y, kBase, opt), std::domain_error);
}

TEST(Fit, RejectsBadInput) {
  const Synthetic s = synthetic_sets()[2];
  const auto both = [&](const Points& X, const Vector& y, const std::string& what) {
    EXPECT_THROW(commfield::fit_mle(X, y, kBase), std::invalid_argument) << "mle: " << what;
    EXPECT_THROW(commfield::fit_wls(X, y, kBase), std::invalid_argument) << "wls: " << what;
  };
  both(s.X, s.y.head(s.y.size() - 1), "mismatched sizes");
  Points xn = s.X;
  xn(5, 1) = kNaN;
  both(xn, s.y, "NaN position");
  Vector yn = s.y;
  yn(7) = kNaN;
  both(s.X, yn, "NaN sample");
  Vector yi = s.y;
  yi(0) = kInf;
  both(s.X, yi, "infinite sample");
  both(s.X.topRows(2), s.y.head(2), "two samples");
  Points same(10, 2);
  same.rowwise() = Eigen::RowVector2d(50.0, 50.0);
  both(same, s.y.head(10), "all samples at one point");
  Points ring(16, 2);
  for (int i = 0; i < 16; ++i)
    ring.row(i) << kBase.x + 30.0 * std::cos(0.4 * i), kBase.y + 30.0 * std::sin(0.4 * i);
  both(ring, s.y.head(16), "all samples at one distance from the base");
  EXPECT_THROW(commfield::fit_mle(s.X, s.y, Base{0, 0, kNaN}), std::invalid_argument);

  MleOptions mo;
  mo.n_starts = 0;
  EXPECT_THROW(commfield::fit_mle(s.X, s.y, kBase, mo), std::invalid_argument);
  mo = MleOptions{};
  mo.max_evaluations = 3;
  EXPECT_THROW(commfield::fit_mle(s.X, s.y, kBase, mo), std::invalid_argument);
  mo = MleOptions{};
  mo.bounds.lower = Eigen::Vector3d(10.0, 1.0, 1.0);
  mo.bounds.upper = Eigen::Vector3d(5.0, 2.0, 2.0);  // zeta2: lower > upper
  EXPECT_THROW(commfield::fit_mle(s.X, s.y, kBase, mo), std::invalid_argument);
  WlsOptions wo;
  wo.n_bins = 1;
  EXPECT_THROW(commfield::fit_wls(s.X, s.y, kBase, wo), std::invalid_argument);
  wo = WlsOptions{};
  wo.min_pairs = 0;
  EXPECT_THROW(commfield::fit_wls(s.X, s.y, kBase, wo), std::invalid_argument);
}
