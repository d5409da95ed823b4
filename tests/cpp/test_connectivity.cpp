// lambda-bar (Eq. 7) from a prediction, and the planner's map of it over the grid.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "commfield/connectivity.hpp"
#include "commfield/random.hpp"

using namespace commfield;

namespace {

// A prediction at n points with the given means and deviations and gradients.
PredictionGrad prediction(const Vector& mean, const Vector& std, const Points& gmean,
                          const Points& gstd, bool singular = false) {
  return {mean, std, gmean, gstd, BoolArray::Constant(mean.size(), singular)};
}

// A prediction at one point q with mean and std linear in q: m0 + gm.q and s0 + gs.q.
constexpr double kM0 = 26.0, kS0 = 3.0, kTh = 25.0;
const Eigen::RowVector2d kGm(0.7, -0.4), kGs(0.05, 0.2);
Connectivity linear_at(const Eigen::RowVector2d& q, double spread) {
  Vector mean(1), std(1);
  mean << kM0 + kGm.dot(q);
  std << kS0 + kGs.dot(q);
  return connectivity_from(prediction(mean, std, kGm, kGs), kTh, spread);
}

// The gradient of lambda-bar of linear_at at q against central differences.
void expect_gradient_matches_finite_differences(const Eigen::RowVector2d& q, double spread) {
  const Connectivity c = linear_at(q, spread);
  const double h = 1e-6;
  for (int a = 0; a < 2; ++a) {
    Eigen::RowVector2d e = Eigen::RowVector2d::Zero();
    e(a) = h;
    const double fd =
        (linear_at(q + e, spread).lambda(0) - linear_at(q - e, spread).lambda(0)) / (2 * h);
    EXPECT_NEAR(c.grad(0, a), fd, 1e-8) << "axis " << a << ", spread " << spread;
  }
}

}  // namespace

TEST(Connectivity, IsTheNormalProbabilityAboveTheThreshold) {
  Vector mean(3), std(3);
  mean << 25.0, 27.0, 20.0;
  std << 2.0, 2.0, 5.0;
  const Connectivity c = connectivity_from(prediction(mean, std, Points::Zero(3, 2), Points::Zero(3, 2)), 25.0);
  EXPECT_DOUBLE_EQ(c.lambda(0), 0.5);
  EXPECT_NEAR(c.lambda(1), 0.8413447460685429, 1e-15);  // Phi(1)
  EXPECT_NEAR(c.lambda(2), 0.15865525393145707, 1e-15);  // Phi(-1)
}

TEST(Connectivity, GradientMatchesFiniteDifferences) {
  // mean and std linear in q: lambda(q) = Phi((m0 + gm.q - TH) / (s0 + gs.q)).
  expect_gradient_matches_finite_differences(Eigen::RowVector2d(0.3, -0.8), 0.0);
  // No gradient where the predictor has none (at a sample or the base).
  Vector mean(1), std(1);
  mean << kM0;
  std << kS0;
  EXPECT_EQ(connectivity_from(prediction(mean, std, kGm, kGs, true), kTh).grad.norm(), 0.0);
}

TEST(Connectivity, KnownValueIsAStep) {
  Prediction p{Vector(3), Vector::Zero(3)};
  p.mean << 26.0, 24.0, 25.0;
  const Connectivity c = connectivity_from(p, 25.0);
  EXPECT_EQ(c.lambda(0), 1.0);
  EXPECT_EQ(c.lambda(1), 0.0);
  EXPECT_EQ(c.lambda(2), 0.5);
  EXPECT_EQ(c.grad.norm(), 0.0);
  EXPECT_THROW(require_threshold(std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_NO_THROW(require_threshold(-3.0));
}

TEST(Connectivity, FixedSpreadIsTheMeansConnectivity) {
  // spread > 0: Phi((mean - TH) / spread) whatever the prediction's std, gradient
  // phi(z) grad_mean / spread (finite differences of a mean linear in q, std varying).
  const double spread = 1.5;
  const Eigen::RowVector2d q(0.3, -0.8);
  const double z = (kM0 + kGm.dot(q) - kTh) / spread;
  EXPECT_NEAR(linear_at(q, spread).lambda(0), 0.5 * std::erfc(-z / std::sqrt(2.0)), 1e-15);
  expect_gradient_matches_finite_differences(q, spread);
  // A known value (std 0) keeps the margin; spread 0 is Eq. 7.
  Vector mean(1), std(1);
  mean << 26.0;
  std << 0.0;
  const PredictionGrad known = prediction(mean, std, kGm, kGs);
  EXPECT_NEAR(connectivity_from(known, kTh, 2.0).lambda(0), 0.6914624612740131, 1e-15);
  EXPECT_EQ(connectivity_from(known, kTh, 0.0).lambda(0), 1.0);
  EXPECT_THROW(require_spread(-1.0), std::invalid_argument);
  EXPECT_THROW(require_spread(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_NO_THROW(require_spread(0.0));
}

TEST(ConnectivityMap, Interpolation) {
  const Grid g(1.0, -2.0, 0.5, 6, 5);
  ConnectivityMap c(g);
  // Default: the oblivious planner.
  EXPECT_EQ(c.at(2.0, 0.0).lam, 1.0);
  EXPECT_EQ(c.at(2.0, 0.0).grad.norm(), 0.0);
  GridMap lam(6, 5), gx(6, 5), gy(6, 5);
  Rng rng(4);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 5; ++j) {
      lam(i, j) = rng.uniform();
      gx(i, j) = rng.normal();
      gy(i, j) = rng.normal();
    }
  c.set(lam, gx, gy);
  // Cell centres give the map values.
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 5; ++j) {
      const auto v = c.at(g.cx(i), g.cy(j));
      EXPECT_NEAR(v.lam, lam(i, j), 1e-15);
      EXPECT_NEAR(v.grad.x(), gx(i, j), 1e-15);
      EXPECT_NEAR(v.grad.y(), gy(i, j), 1e-15);
    }
  // Between centres: bilinear.
  const double tx = 0.3, ty = 0.8;
  const double x = g.cx(2) + tx * 0.5, y = g.cy(3) + ty * 0.5;
  const double want = (1 - tx) * (1 - ty) * lam(2, 3) + (1 - tx) * ty * lam(2, 4) +
                      tx * (1 - ty) * lam(3, 3) + tx * ty * lam(3, 4);
  EXPECT_NEAR(c.at(x, y).lam, want, 1e-14);
  // Clamped beyond the outermost centres.
  EXPECT_NEAR(c.at(1.0, -2.0).lam, lam(0, 0), 1e-15);
  EXPECT_NEAR(c.at(4.0, 0.5).lam, lam(5, 4), 1e-15);
  EXPECT_NEAR(c.at(1.1, g.cy(2)).lam, lam(0, 2), 1e-15);
  // A linear map is reproduced exactly between the centres.
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 5; ++j) lam(i, j) = 0.1 + 0.05 * g.cx(i) + 0.03 * g.cy(j);
  c.set(lam, gx, gy);
  EXPECT_NEAR(c.at(2.37, -0.41).lam, 0.1 + 0.05 * 2.37 + 0.03 * -0.41, 1e-14);
  // A one-cell-wide grid works.
  const Grid thin(0.0, 0.0, 1.0, 1, 3);
  ConnectivityMap t(thin);
  GridMap l1(1, 3);
  l1 << 0.2, 0.4, 0.8;
  t.set(l1, GridMap::Zero(1, 3), GridMap::Zero(1, 3));
  EXPECT_NEAR(t.at(0.3, 1.0).lam, 0.3, 1e-15);
}

TEST(ConnectivityMap, RejectsBadMaps) {
  const Grid g(0.0, 0.0, 1.0, 4, 3);
  ConnectivityMap c(g);
  const GridMap ok = GridMap::Constant(4, 3, 0.5);
  auto msg = [&](const GridMap& a, const GridMap& b, const GridMap& d) {
    try {
      c.set(a, b, d);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("<no exception>");
  };
  EXPECT_NE(msg(GridMap::Constant(4, 3, 1.5), ok, ok).find("lambda_bar"), std::string::npos);
  EXPECT_NE(msg(ok, GridMap::Zero(3, 4), ok).find("grad_x"), std::string::npos);
  GridMap nan = ok;
  nan(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(msg(ok, ok, nan).find("grad_y"), std::string::npos);
  EXPECT_NE(msg(nan, ok, ok).find("lambda_bar"), std::string::npos);
}
