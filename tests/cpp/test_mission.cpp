#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "commfield/kriging.hpp"
#include "commfield/local_kriging.hpp"
#include "commfield/mission.hpp"
// After the library's headers: it uses their types.
#include "channel_data.hpp"
#include "messages.hpp"

using namespace commfield;
using commfield::testing::invalid_argument_message;

namespace {

constexpr std::int64_t kForever = std::numeric_limits<std::int64_t>::max();

bool same_bits(const GridMap& a, const GridMap& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(T) * a.size()) == 0;
}

MissionConfig base_config(int n_robots) {
  MissionConfig c;
  c.n_robots = n_robots;
  c.run.dt = 0.1;
  c.run.n_steps = 100;
  c.sensing.P0 = 1.0;
  c.sensing.alpha = 0.04;
  c.sensing.dmax = 5.0;
  c.controller.Pbar = 0.01;
  c.controller.eps1 = 1e-6;
  c.controller.rho = 1.0;
  return c;
}

Points pts(std::initializer_list<std::pair<double, double>> p) {
  Points out(static_cast<Eigen::Index>(p.size()), 2);
  Eigen::Index r = 0;
  for (const auto& [x, y] : p) {
    out(r, 0) = x;
    out(r, 1) = y;
    ++r;
  }
  return out;
}

Eigen::VectorXi modes(std::initializer_list<int> m) {
  Eigen::VectorXi out(static_cast<Eigen::Index>(m.size()));
  Eigen::Index r = 0;
  for (int v : m) out(r++) = v;
  return out;
}

double dist(const Grid& g, int i, int j, double x, double y) {
  return std::hypot(g.cx(i) - x, g.cy(j) - y);
}

// A strategy good enough to exercise every mode: stalled -> go to the Eq. (12) destination,
// arrived / wait_check -> gradient again.
void run_to_end(Mission& m) {
  for (;;) {
    const auto ev = m.advance(kForever);
    bool end = false;
    for (const Event& e : ev) {
      if (e.kind == EventKind::End) {
        end = true;
      } else if (e.kind == EventKind::Stalled) {
        const auto d = m.destinations({e.robot});
        if (d.found(0))
          m.set_robot(e.robot, 2, d.targets.row(0).transpose());
        else
          m.set_robot(e.robot, 3, m.positions().row(e.robot).transpose());
      } else {
        m.set_robot(e.robot, 1, m.positions().row(e.robot).transpose());
      }
    }
    if (end) return;
  }
}

}  // namespace

TEST(Mission, StationaryDeliveringRobotIsExact) {
  const Grid g(0.0, 0.0, 0.5, 60, 60);
  MissionConfig c = base_config(1);
  c.run.n_steps = 4000;
  c.sensing.P0 = 0.7;
  Mission m(g, c);
  const double x = 12.3, y = 14.1;
  m.set_robots(pts({{x, y}}), modes({0}), pts({{0, 0}}));
  const auto ev = m.advance(kForever);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0], (Event{-1, EventKind::End}));
  EXPECT_EQ(m.step(), 4000);
  EXPECT_NEAR(m.time(), 400.0, 1e-9);
  const GridMap P = m.P(), sh = m.s_hat(), PL = m.P_local(0);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  long inside = 0;
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      const double d = dist(g, i, j, x, y);
      const double dx = g.cx(i) - x, dy = g.cy(j) - y;
      if (dx * dx + dy * dy < 25.0) {
        const double want = 1.0 / (1.0 / 0.7 + 4000 * s.psi(d) * 0.1);
        EXPECT_NEAR(P(i, j), want, 1e-12 * want);
        EXPECT_NEAR(PL(i, j), want, 1e-12 * want);
        ++inside;
      } else {
        EXPECT_EQ(P(i, j), 1.0 / (1.0 / 0.7));  // untouched, bit for bit
        EXPECT_EQ(sh(i, j), 0.0);
        EXPECT_EQ(PL(i, j), 1.0 / (1.0 / 0.7));
      }
    }
  EXPECT_GT(inside, 300);
  EXPECT_EQ(m.delivered_counts()(0), 4000);
  const History& h = m.history();
  ASSERT_EQ(h.rows(), 4001u);
  EXPECT_EQ(h.time[0], 0.0);
  EXPECT_NEAR(h.mean_P.back(), P.mean(), 1e-12);
  EXPECT_NEAR(h.mean_P_connected.back(), P.mean(), 1e-12);  // default: every cell connected
  for (std::size_t r = 1; r < h.rows(); ++r) EXPECT_LE(h.mean_P[r], h.mean_P[r - 1]);
  for (std::size_t r = 0; r < h.rows(); ++r) {
    EXPECT_EQ(h.position[2 * r], x);
    EXPECT_EQ(h.delivered[r], 1);
  }
}

TEST(Mission, NonDeliveringRobotChangesNothingAtTheFusionCenter) {
  const Grid g(0.0, 0.0, 0.5, 80, 40);
  GridMap snr(g.nx(), g.ny()), field(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      snr(i, j) = g.cx(i) < 15.0 ? 10.0 : 40.0;  // connected iff x >= 15
      field(i, j) = std::sin(0.2 * g.cx(i)) * std::cos(0.3 * g.cy(j));
    }
  MissionConfig c = base_config(2);
  c.run.n_steps = 300;
  Mission two(g, c);
  two.set_field(field);
  two.set_snr(snr, 25.0);
  two.set_robots(pts({{30.2, 10.1}, {6.0, 10.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  two.advance(kForever);
  MissionConfig c1 = c;
  c1.n_robots = 1;
  Mission one(g, c1);
  one.set_field(field);
  one.set_snr(snr, 25.0);
  one.set_robots(pts({{30.2, 10.1}}), modes({0}), pts({{0, 0}}));
  one.advance(kForever);
  EXPECT_TRUE(same_bits(two.P(), one.P()));
  EXPECT_TRUE(same_bits(two.s_hat(), one.s_hat()));
  EXPECT_TRUE(same_bits(two.P_local(0), one.P_local(0)));
  EXPECT_EQ(two.delivered_counts()(0), 300);
  EXPECT_EQ(two.delivered_counts()(1), 0);
  // Robot 1 is linked to robot 0 ("always"): its own observations are lost (Eq. 10 with
  // lambda = 0), robot 0's arrive.
  EXPECT_TRUE(same_bits(two.P_local(1), one.P_local(0)));
  for (std::size_t r = 0; r < two.history().rows(); ++r) {
    EXPECT_EQ(two.history().delivered[2 * r], 1);
    EXPECT_EQ(two.history().delivered[2 * r + 1], 0);
  }
  // The mean over C.
  const GridMap P = two.P();
  double sumC = 0.0;
  long nC = 0;
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j)
      if (snr(i, j) >= 25.0) {
        sumC += P(i, j);
        ++nC;
      }
  EXPECT_NEAR(two.history().mean_P_connected.back(), sumC / nC, 1e-12);

  // Alone and disconnected: nothing anywhere.
  Mission lone(g, c1);
  lone.set_field(field);
  lone.set_snr(snr, 25.0);
  lone.set_robots(pts({{6.0, 10.0}}), modes({0}), pts({{0, 0}}));
  lone.advance(kForever);
  EXPECT_TRUE(same_bits(lone.P(), GridMap::Constant(g.nx(), g.ny(), 1.0)));
  EXPECT_TRUE(same_bits(lone.s_hat(), GridMap::Zero(g.nx(), g.ny())));
  EXPECT_TRUE(same_bits(lone.P_local(0), GridMap::Constant(g.nx(), g.ny(), 1.0)));
}

TEST(Mission, EmptyConnectedRegionGivesNaN) {
  const Grid g(0.0, 0.0, 1.0, 10, 10);
  Mission m(g, base_config(1));
  m.set_snr(GridMap::Zero(10, 10), 25.0);
  m.set_robots(pts({{5, 5}}), modes({0}), pts({{0, 0}}));
  m.advance(3);
  EXPECT_TRUE(std::isnan(m.history().mean_P_connected.back()));
  EXPECT_EQ(m.history().mean_P.back(), 1.0);
}

namespace {
// Three delivering robots held still, 0 and 1 close (6 m), 2 far (about 25 m).
Mission held_trio(const MissionConfig& c) {
  const Grid g(0.0, 0.0, 0.5, 90, 60);
  Mission m(g, c);
  m.set_robots(pts({{10.0, 10.0}, {16.0, 10.0}, {35.0, 12.0}}), modes({0, 0, 0}),
               pts({{0, 0}, {0, 0}, {0, 0}}));
  m.advance(kForever);
  return m;
}
// The assessment of a robot that only ever has its own observations.
GridMap alone_P(const MissionConfig& c, double x, double y) {
  MissionConfig c1 = c;
  c1.n_robots = 1;
  c1.links.kind = "never";
  Mission m(Grid(0.0, 0.0, 0.5, 90, 60), c1);
  m.set_robots(pts({{x, y}}), modes({0}), pts({{0, 0}}));
  m.advance(kForever);
  return m.P_local(0);
}
}  // namespace

TEST(Mission, LinksNeverKeepAssessmentsIndependent) {
  MissionConfig c = base_config(3);
  c.links.kind = "never";
  const Mission m = held_trio(c);
  EXPECT_TRUE(same_bits(m.P_local(0), alone_P(c, 10.0, 10.0)));
  EXPECT_TRUE(same_bits(m.P_local(1), alone_P(c, 16.0, 10.0)));
  EXPECT_TRUE(same_bits(m.P_local(2), alone_P(c, 35.0, 12.0)));
  EXPECT_FALSE(same_bits(m.P_local(0), m.P_local(1)));
}

TEST(Mission, LinksAlwaysMakeAssessmentsEqual) {
  MissionConfig c = base_config(3);
  c.links.kind = "always";
  const Mission m = held_trio(c);
  EXPECT_TRUE(same_bits(m.P_local(0), m.P_local(1)));
  EXPECT_TRUE(same_bits(m.P_local(1), m.P_local(2)));
  // Every robot delivers: the fusion center's P (the same sums, up to the compiler's
  // choice of fused multiply-adds in the two loops).
  EXPECT_LT((m.P_local(0) - m.P()).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_FALSE(same_bits(m.P_local(0), alone_P(c, 10.0, 10.0)));
}

TEST(Mission, DiskAndFadingLinks) {
  MissionConfig c = base_config(3);
  c.links.kind = "disk";
  c.links.radius = 10.0;
  const Mission disk = held_trio(c);
  EXPECT_TRUE(same_bits(disk.P_local(0), disk.P_local(1)));
  EXPECT_TRUE(same_bits(disk.P_local(2), alone_P(c, 35.0, 12.0)));
  // Fading without spread: linked iff K - 10 n log10 d >= threshold, i.e. d <= 10 m here.
  c.links.kind = "fading";
  c.links.K = 60.0;
  c.links.n = 2.0;
  c.links.sigma = 0.0;
  c.links.threshold = 60.0 - 20.0 * std::log10(10.0);
  const Mission fixed = held_trio(c);
  EXPECT_TRUE(same_bits(fixed.P_local(0), disk.P_local(0)));
  EXPECT_TRUE(same_bits(fixed.P_local(2), disk.P_local(2)));
  // With spread (linked about half the time at 6 m): between own-only and always.
  c.links.sigma = 6.0;
  c.links.threshold = 60.0 - 20.0 * std::log10(6.0);
  const Mission fading = held_trio(c);
  const GridMap own = alone_P(c, 10.0, 10.0), all = fading.P();
  const GridMap mine = fading.P_local(0);
  EXPECT_TRUE(((mine.array() <= own.array()) && (mine.array() >= all.array() - 1e-15)).all());
  EXPECT_FALSE(same_bits(mine, own));
  EXPECT_FALSE(same_bits(mine, all));
}

namespace {
Mission exploring(std::uint64_t seed) {
  const Grid g(0.0, 0.0, 0.5, 80, 80);
  MissionConfig c = base_config(3);
  c.run.n_steps = 1500;
  c.seed = seed;
  c.controller.Pbar = 0.05;
  c.controller.rho = 50.0;
  c.controller.eps1 = 0.5;
  c.links.kind = "fading";
  c.links.sigma = 6.0;
  c.links.threshold = 60.0 - 20.0 * std::log10(15.0);
  c.run.record_every = 7;
  c.controller.wait_check_steps = 5;
  Mission m(g, c);
  GridMap s(g.nx(), g.ny()), snr(g.nx(), g.ny()), lam(g.nx(), g.ny()), gx(g.nx(), g.ny()),
      gy(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      const double x = g.cx(i), y = g.cy(j);
      s(i, j) = std::exp(-((x - 25) * (x - 25) + (y - 15) * (y - 15)) / 50.0);
      const double r = std::hypot(x - 5.0, y - 5.0);
      snr(i, j) = 60.0 - 20.0 * std::log10(r + 0.5);  // connected within about 31 m
      const double e = std::exp((r - 30.0) / 3.0);
      lam(i, j) = 1.0 / (1.0 + e);
      const double dl = -e / ((1.0 + e) * (1.0 + e)) / 3.0;  // d lam / d r
      gx(i, j) = r > 0 ? dl * (x - 5.0) / r : 0.0;
      gy(i, j) = r > 0 ? dl * (y - 5.0) / r : 0.0;
    }
  m.set_field(s);
  m.set_snr(snr, 25.0);
  m.set_connectivity(lam, gx, gy);
  m.set_robots(pts({{6.0, 6.0}, {12.0, 5.0}, {35.0, 35.0}}), modes({1, 1, 1}),
               pts({{0, 0}, {0, 0}, {0, 0}}));
  run_to_end(m);
  return m;
}
}  // namespace

TEST(Mission, SameSeedSameRunBitForBit) {
  const Mission a = exploring(123), b = exploring(123), c = exploring(124);
  const History &ha = a.history(), &hb = b.history();
  ASSERT_EQ(ha.rows(), 1500u / 7 + 1);
  EXPECT_TRUE(same_bits(ha.time, hb.time));
  EXPECT_TRUE(same_bits(ha.position, hb.position));
  EXPECT_TRUE(same_bits(ha.mode, hb.mode));
  EXPECT_TRUE(same_bits(ha.delivered, hb.delivered));
  EXPECT_TRUE(same_bits(ha.mean_P, hb.mean_P));
  EXPECT_TRUE(same_bits(ha.mean_P_connected, hb.mean_P_connected));
  EXPECT_TRUE(same_bits(a.P(), b.P()));
  EXPECT_TRUE(same_bits(a.s_hat(), b.s_hat()));
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(same_bits(a.P_local(k), b.P_local(k)));
  EXPECT_GT((a.s_hat() - c.s_hat()).cwiseAbs().maxCoeff(), 1e-3);
  // The run explored: robots moved, used several modes, and P fell.
  EXPECT_LT(ha.mean_P.back(), 0.95 * ha.mean_P.front());
  bool moved = false, went = false;
  for (std::size_t r = 0; r < ha.rows(); ++r)
    for (int k = 0; k < 3; ++k) {
      went = went || ha.mode[r * 3 + static_cast<std::size_t>(k)] == 2;
      moved = moved || ha.position[(r * 3 + static_cast<std::size_t>(k)) * 2] != ha.position[static_cast<std::size_t>(k) * 2];
    }
  EXPECT_TRUE(moved);
  EXPECT_TRUE(went);
}

TEST(Mission, ControlIsTheGradientOfJ) {
  // rho = 1 and a linear lambda_bar (reproduced exactly by the interpolation, its gradient
  // map constant): f of Eq. (9) is the gradient of J = lambda_bar(xi) A(xi).
  const Grid g(0.0, 0.0, 0.5, 80, 80);
  MissionConfig c = base_config(2);
  c.controller.rho = 1.0;
  c.links.kind = "never";
  Mission m(g, c);
  GridMap lam(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) lam(i, j) = 0.2 + 0.012 * g.cx(i) - 0.004 * g.cy(j) + 0.16;
  m.set_connectivity(lam, GridMap::Constant(g.nx(), g.ny(), 0.012),
                     GridMap::Constant(g.nx(), g.ny(), -0.004));
  // Give robot 0's P_0 some structure, then move it next to what it saw.
  m.set_robots(pts({{15.0, 15.0}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  m.advance(40);
  m.set_robots(pts({{17.3, 18.1}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  m.advance(25);
  m.set_robots(pts({{19.2, 16.4}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  auto J = [&](const Eigen::Vector2d& xi) {
    Points p(1, 2);
    p << xi.x(), xi.y();
    return m.lambda_at(p).lam(0) * m.controller_terms(0, xi).A;
  };
  const Eigen::Vector2d xi = m.positions().row(0).transpose();
  const Eigen::Vector2d f = m.control(0);
  const double e = 1e-5;
  const Eigen::Vector2d fd((J(xi + Eigen::Vector2d(e, 0)) - J(xi - Eigen::Vector2d(e, 0))) / (2 * e),
                           (J(xi + Eigen::Vector2d(0, e)) - J(xi - Eigen::Vector2d(0, e))) / (2 * e));
  ASSERT_GT(f.norm(), 1e-2);
  EXPECT_LT((f - fd).norm(), 1e-6 * f.norm()) << f.transpose() << " vs " << fd.transpose();
  // The same sums as controller_terms at the robot's position.
  const ControlTerms t = m.controller_terms(0, xi);
  const auto v = m.lambda_at(m.positions().topRows(1));
  const Eigen::Vector2d f2 = v.grad.row(0).transpose() * t.A + v.lam(0) * t.B;
  EXPECT_LT((f - f2).norm(), 1e-12 * f.norm());
}

namespace {
// Where the exact-control tests check f: at least 1 m from every sample (exact_data).
// The last is on fresh ground (P_l = 1 over its disk), where the connectivity term leads.
const std::vector<std::pair<double, double>> kExactPoints = {
    {19.2, 16.4}, {16.1, 20.7}, {21.35, 19.05}, {26.3, 11.7}};

// f of Eq. (9) with the controller reading a channel predictor at the robot's exact position
// (rho = 1): the central finite-difference gradient of J(xi) = lambda_bar(xi) A(xi), with
// lambda_bar from the predictor's own connectivity() at each point, in free space.
// The threshold is the predicted mean at the fresh point: lambda_bar = 1/2 there, its
// gradient steepest.
template <class Predictor>
void expect_exact_control_is_gradient_of_J(const std::shared_ptr<const Predictor>& pred) {
  const double threshold = pred->predict(pts({kExactPoints.back()})).mean(0);
  const Grid g(0.0, 0.0, 0.5, 80, 80);
  MissionConfig c = base_config(2);
  c.controller.rho = 1.0;
  c.links.kind = "never";
  Mission m(g, c);
  m.set_connectivity_source(std::make_shared<PredictorConnectivity<Predictor>>(pred, threshold));
  EXPECT_EQ(m.lambda_eval(0), LambdaEval::Exact);
  m.set_robots(pts({{15.0, 15.0}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  m.advance(40);
  m.set_robots(pts({{17.3, 18.1}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  m.advance(25);
  auto lam = [&](const Eigen::Vector2d& xi) {
    Points p(1, 2);
    p << xi.x(), xi.y();
    return pred->connectivity(p, threshold, false).lambda(0);
  };
  auto J = [&](const Eigen::Vector2d& xi) { return lam(xi) * m.controller_terms(0, xi).A; };
  int checked = 0;
  double share = 0.0;  // largest share of the connectivity term in f
  for (const auto& [x, y] : kExactPoints) {
    m.set_robots(pts({{x, y}, {30.0, 30.0}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
    const Eigen::Vector2d xi(x, y);
    const Eigen::Vector2d f = m.control(0);
    const double e = 1e-5;
    const Eigen::Vector2d ex(e, 0), ey(0, e);
    const Eigen::Vector2d fd((J(xi + ex) - J(xi - ex)) / (2 * e), (J(xi + ey) - J(xi - ey)) / (2 * e));
    const auto v = m.lambda_at(pts({{x, y}}));
    const ControlTerms t = m.controller_terms(0, xi);
    share = std::max(share, v.grad.row(0).norm() * t.A / f.norm());
    ASSERT_GT(f.norm(), 1e-2);
    EXPECT_LT((f - fd).norm(), 1e-6 * f.norm()) << f.transpose() << " vs " << fd.transpose();
    EXPECT_DOUBLE_EQ(v.lam(0), lam(xi));
    ++checked;
  }
  EXPECT_EQ(checked, 4);
  // The check sees the gradient of lambda_bar, not only the sensing term.
  EXPECT_GT(share, 0.5);
}

// 60 samples of the paper's channel on the 40 m x 40 m workspace, none within 1 m of the
// points the test above checks.
struct ExactData {
  Points X;
  Vector y;
  ChannelParams p{60.0, 2.0, 20.0, 50.0, 0.0};
};
ExactData exact_data() {
  std::mt19937_64 rng(11);
  ExactData d;
  d.X = commfield::testing::uniform_points(60, rng, 0.0, 40.0);
  d.y = commfield::testing::draw_samples(d.X, d.p, rng);
  for (bool moved = true; moved;) {  // (the exponential covariance has cusps at samples)
    moved = false;
    for (const auto& [x, y] : kExactPoints)
      for (Eigen::Index i = 0; i < d.X.rows(); ++i)
        if (std::hypot(d.X(i, 0) - x, d.X(i, 1) - y) < 1.0) {
          d.X(i, 0) = std::fmod(d.X(i, 0) + 5.0, 40.0);
          moved = true;
        }
  }
  return d;
}
}  // namespace

TEST(Mission, ExactControlIsTheGradientOfJDense) {
  const ExactData d = exact_data();
  auto k = std::make_shared<const Kriging>(d.X, d.y, d.p, commfield::testing::kBase);
  expect_exact_control_is_gradient_of_J<Kriging>(k);
}

TEST(Mission, ExactControlIsTheGradientOfJLocal) {
  // k = 60 of 60: one neighbour set everywhere, so J is smooth; the local code path.
  const ExactData d = exact_data();
  auto k = std::make_shared<const LocalKriging>(d.X, d.y, d.p, commfield::testing::kBase, 60);
  expect_exact_control_is_gradient_of_J<LocalKriging>(k);
}

TEST(Mission, ConnectivitySourceFollowsTheLastCall) {
  const Grid g(0.0, 0.0, 0.5, 40, 40);
  Mission m(g, base_config(2));
  const ExactData d = exact_data();
  auto k = std::make_shared<const Kriging>(d.X, d.y, d.p, commfield::testing::kBase);
  const auto src = std::make_shared<const PredictorConnectivity<Kriging>>(k, 36.0);
  EXPECT_EQ(m.lambda_eval(1), LambdaEval::Interpolated);
  m.set_connectivity_source(src, 1);
  EXPECT_EQ(m.lambda_eval(0), LambdaEval::Interpolated);
  EXPECT_EQ(m.lambda_eval(1), LambdaEval::Exact);
  const Points q = pts({{3.3, 7.7}});
  EXPECT_EQ(m.lambda_at(q, 1).lam(0), k->connectivity(q, 36.0, true).lambda(0));
  EXPECT_EQ(m.lambda_at(q, 0).lam(0), 1.0);
  // A map for robot 1 makes the map its controller's source again; for every robot too.
  m.set_connectivity(GridMap::Constant(40, 40, 0.5), GridMap::Zero(40, 40), GridMap::Zero(40, 40), 1);
  EXPECT_EQ(m.lambda_eval(1), LambdaEval::Interpolated);
  EXPECT_EQ(m.lambda_at(q, 1).lam(0), 0.5);
  m.set_connectivity_source(src);
  EXPECT_EQ(m.lambda_eval(0), LambdaEval::Exact);
  m.set_connectivity(GridMap::Constant(40, 40, 0.25), GridMap::Zero(40, 40), GridMap::Zero(40, 40));
  EXPECT_EQ(m.lambda_eval(0), LambdaEval::Interpolated);
  EXPECT_EQ(m.lambda_eval(1), LambdaEval::Interpolated);
  auto has = [](const std::string& msg, const std::string& what) {
    return msg.find(what) != std::string::npos;
  };
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_connectivity_source(nullptr); }), "source must not be null"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_connectivity_source(src, 2); }), "robot index"));
  EXPECT_TRUE(has(invalid_argument_message([&] { (void)m.lambda_eval(-1); }), "robot index"));
  EXPECT_TRUE(has(invalid_argument_message([&] { PredictorConnectivity<Kriging>(k, NAN); }), "threshold"));
  EXPECT_TRUE(has(invalid_argument_message([&] { PredictorConnectivity<Kriging>(nullptr, 25.0); }), "predictor"));
}

TEST(Mission, GradientModeStallsWhenSymmetricAndMovesAtKappa1) {
  const Grid g(0.0, 0.0, 0.5, 60, 60);
  MissionConfig c = base_config(2);
  c.controller.rho = 1e4;
  c.controller.eps1 = 1e-3;
  Mission m(g, c);
  // lambda_bar = 1: P_l = P0 is symmetric about each robot, f = 0 (footnote 2).
  m.set_robots(pts({{10.0, 10.0}, {20.0, 20.0}}), modes({1, 1}), pts({{0, 0}, {0, 0}}));
  const auto ev = m.advance(kForever);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0], (Event{0, EventKind::Stalled}));
  EXPECT_EQ(ev[1], (Event{1, EventKind::Stalled}));
  EXPECT_EQ(m.step(), 1);
  EXPECT_EQ(m.positions()(0, 0), 10.0);
  // A lambda_bar slope: the first term of Eq. (9) moves the robots up the slope at kappa1.
  GridMap lam(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) lam(i, j) = 0.1 + 0.01 * g.cx(i) + 0.005 * g.cy(j);
  Mission s(g, c);
  s.set_connectivity(lam, GridMap::Constant(60, 60, 0.01), GridMap::Constant(60, 60, 0.005));
  s.set_robots(pts({{10.0, 10.0}, {29.98, 29.99}}), modes({1, 1}), pts({{0, 0}, {0, 0}}));
  EXPECT_TRUE(s.advance(1).empty());
  const Eigen::Vector2d step0 = s.positions().row(0).transpose() - Eigen::Vector2d(10.0, 10.0);
  EXPECT_NEAR(step0.norm(), c.controller.kappa1 * c.run.dt, 1e-12);
  EXPECT_NEAR(step0.normalized().dot(Eigen::Vector2d(2.0, 1.0).normalized()), 1.0, 1e-9);
  // Clipped to the workspace.
  EXPECT_EQ(s.positions()(1, 0), 30.0);
  EXPECT_EQ(s.positions()(1, 1), 30.0);
}

TEST(Mission, GoToTargetArrivesExactly) {
  const Grid g(0.0, 0.0, 0.5, 60, 60);
  for (double dt : {0.05, 0.5, 3.0}) {
    MissionConfig c = base_config(1);
    c.run.dt = dt;
    c.controller.kappa2 = 5.0;
    c.controller.arrive_tol = 0.25;
    c.run.n_steps = 100000;
    Mission m(g, c);
    const Eigen::Vector2d start(3.0, 4.0), q(23.0, 19.0);
    m.set_robots(pts({{start.x(), start.y()}}), modes({2}), pts({{q.x(), q.y()}}));
    const auto ev = m.advance(kForever);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0], (Event{0, EventKind::Arrived}));
    // The first n with 25 exp(-kappa2 n dt) < 0.25.
    const auto n = static_cast<std::int64_t>(std::floor(std::log(25.0 / 0.25) / (5.0 * dt))) + 1;
    EXPECT_EQ(m.step(), n) << "dt = " << dt;
    const Eigen::Vector2d xi = m.positions().row(0).transpose();
    EXPECT_NEAR((xi - q).norm(), 25.0 * std::exp(-5.0 * dt * n), 1e-9);
    EXPECT_GE((xi - q).dot(start - q), 0.0);  // did not overshoot
  }
  // With a speed limit: straight at v first.
  MissionConfig c = base_config(1);
  c.controller.speed_limit = 2.0;
  c.run.n_steps = 100000;
  Mission m(g, c);
  m.set_robots(pts({{3.0, 4.0}}), modes({2}), pts({{23.0, 19.0}}));
  EXPECT_TRUE(m.advance(10).empty());
  EXPECT_NEAR((m.positions().row(0) - Points(pts({{23.0, 19.0}})).row(0)).norm(), 25.0 - 2.0 * 0.1 * 10, 1e-9);
  const auto ev = m.advance(kForever);
  EXPECT_EQ(ev[0], (Event{0, EventKind::Arrived}));
}

TEST(Mission, LiteralRuleRaisesGradientInModeTwo) {
  const Grid g(0.0, 0.0, 0.5, 60, 60);
  MissionConfig c = base_config(1);
  c.controller.rho = 100.0;
  c.controller.eps1 = 1e-3;
  GridMap lam(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) lam(i, j) = 0.1 + 0.01 * g.cx(i);
  for (bool literal : {false, true}) {
    c.controller.mode2_exit_on_gradient = literal;
    Mission m(g, c);
    m.set_connectivity(lam, GridMap::Constant(60, 60, 0.01), GridMap::Zero(60, 60));
    m.set_robots(pts({{5.0, 5.0}}), modes({2}), pts({{25.0, 5.0}}));
    const auto ev = m.advance(1);
    if (literal) {
      ASSERT_EQ(ev.size(), 1u);
      EXPECT_EQ(ev[0], (Event{0, EventKind::Gradient}));
    } else {
      EXPECT_TRUE(ev.empty());
    }
  }
}

TEST(Mission, WaitCheckAndEnd) {
  const Grid g(0.0, 0.0, 1.0, 20, 20);
  MissionConfig c = base_config(2);
  c.controller.wait_check_steps = 4;
  c.run.n_steps = 10;
  c.run.record_every = 3;
  Mission m(g, c);
  m.set_robots(pts({{5, 5}, {15, 15}}), modes({3, 0}), pts({{0, 0}, {0, 0}}));
  auto ev = m.advance(kForever);
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0], (Event{0, EventKind::WaitCheck}));
  EXPECT_EQ(m.step(), 4);
  // Re-entering mode 3 from mode 3 keeps counting; from another mode restarts.
  m.set_robot(0, 3, Eigen::Vector2d(0, 0));
  ev = m.advance(kForever);
  EXPECT_EQ(m.step(), 8);
  m.set_robot(0, 0, Eigen::Vector2d(0, 0));
  m.set_robot(0, 3, Eigen::Vector2d(0, 0));
  ev = m.advance(kForever);  // steps 9, 10: no wait check yet, the end
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0], (Event{-1, EventKind::End}));
  EXPECT_EQ(m.step(), 10);
  EXPECT_NEAR(m.time(), 1.0, 1e-15);
  ev = m.advance(5);  // nothing runs after the end
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, EventKind::End);
  EXPECT_EQ(m.step(), 10);
  const History& h = m.history();
  ASSERT_EQ(h.rows(), 4u);  // steps 0, 3, 6, 9
  EXPECT_NEAR(h.time[3], 0.9, 1e-15);
  EXPECT_EQ(h.mode[0], 3);
  EXPECT_EQ(h.mode[1], 0);
  EXPECT_EQ(std::string(event_name(EventKind::WaitCheck)), "wait_check");
}

TEST(Mission, AdvanceStopsAfterMaxSteps) {
  const Grid g(0.0, 0.0, 1.0, 20, 20);
  MissionConfig c = base_config(1);
  Mission m(g, c);
  EXPECT_THROW(m.advance(1), std::logic_error);
  m.set_robots(pts({{5, 5}}), modes({0}), pts({{0, 0}}));
  EXPECT_TRUE(m.advance(0).empty());
  EXPECT_EQ(m.history().rows(), 1u);
  EXPECT_TRUE(m.advance(10).empty());
  EXPECT_EQ(m.step(), 10);
  EXPECT_THROW(m.advance(-1), std::invalid_argument);
}

TEST(Mission, EventsOfOneStepInRobotOrderEndLast) {
  const Grid g(0.0, 0.0, 0.5, 40, 40);
  MissionConfig c = base_config(3);
  c.run.n_steps = 1;
  c.run.dt = 2.0;
  c.controller.wait_check_steps = 1;
  Mission m(g, c);
  m.set_robots(pts({{5, 5}, {10, 10}, {15, 15}}), modes({2, 1, 3}), pts({{6, 6}, {0, 0}, {0, 0}}));
  const auto ev = m.advance(1);
  ASSERT_EQ(ev.size(), 4u);
  EXPECT_EQ(ev[0], (Event{0, EventKind::Arrived}));
  EXPECT_EQ(ev[1], (Event{1, EventKind::Stalled}));
  EXPECT_EQ(ev[2], (Event{2, EventKind::WaitCheck}));
  EXPECT_EQ(ev[3], (Event{-1, EventKind::End}));
}

TEST(Mission, DestinationsTakeEachRobotsRestrictions) {
  const Grid g(0.0, 0.0, 0.5, 40, 30);
  Mission m(g, base_config(2));
  m.set_robots(pts({{5.2, 5.1}, {14.9, 9.3}}), modes({0, 0}), pts({{0, 0}, {0, 0}}));
  m.advance(20);  // explore a little around both
  const auto free = m.destinations({0, 1});
  ASSERT_TRUE(free.found(0) && free.found(1));
  const auto cell = g.cell_of(free.targets);
  BoolMap mask0 = BoolMap::Constant(g.nx(), g.ny(), false);
  mask0(cell(0, 0), cell(0, 1)) = true;
  const auto limited = m.destinations({0, 1}, {mask0, BoolMap()});
  EXPECT_NE(limited.targets.row(0), free.targets.row(0));  // robot 0 may not go there now
  EXPECT_EQ(limited.targets.row(1), free.targets.row(1));  // robot 1 has no mask
  // The kernel's search is find_destination with the robot's P_l, lambda_bar and position.
  DestinationLimits limits{&mask0, 2.0};
  const Destination want = find_destination(g, m.P_local(0).cwiseInverse(), m.config().controller.Pbar,
                                            GridMap::Ones(g.nx(), g.ny()), m.config().controller.varsigma,
                                            m.positions().row(0).transpose(), limits);
  const auto both = m.destinations({0}, {mask0}, 2.0);
  EXPECT_EQ(both.found(0), want.found);
  EXPECT_EQ(both.targets.row(0), want.q.transpose());
  EXPECT_GE((both.targets.row(0) - m.positions().row(0)).norm(), 2.0);
  EXPECT_THROW(m.destinations({0, 1}, {mask0}), std::invalid_argument);
  EXPECT_THROW(m.destinations({0}, {BoolMap::Constant(3, 3, false)}), std::invalid_argument);
}

TEST(Mission, BadConfigNamesTheField) {
  using Mut = std::function<void(MissionConfig&)>;
  const std::vector<std::pair<std::string, Mut>> cases = {
      {"n_robots", [](MissionConfig& c) { c.n_robots = 0; }},
      {"dt", [](MissionConfig& c) { c.run.dt = 0.0; }},
      {"dt", [](MissionConfig& c) { c.run.dt = std::numeric_limits<double>::quiet_NaN(); }},
      {"n_steps", [](MissionConfig& c) { c.run.n_steps = 0; }},
      {"P0", [](MissionConfig& c) { c.sensing.P0 = -1.0; }},
      {"psi_alpha", [](MissionConfig& c) { c.sensing.alpha = 0.0; }},
      {"psi_dmax", [](MissionConfig& c) { c.sensing.dmax = -5.0; }},
      {"psi_table", [](MissionConfig& c) { c.sensing.psi_table = {1.0, 0.0}; }},
      {"psi_table", [](MissionConfig& c) { c.sensing.psi_table = {1.0, 0.5}; c.sensing.dpsi_table = {0.0, 0.0}; }},
      {"Pbar", [](MissionConfig& c) { c.controller.Pbar = 0.0; }},
      {"kappa1", [](MissionConfig& c) { c.controller.kappa1 = 0.0; }},
      {"kappa2", [](MissionConfig& c) { c.controller.kappa2 = -1.0; }},
      {"rho", [](MissionConfig& c) { c.controller.rho = -1.0; }},
      {"eps1", [](MissionConfig& c) { c.controller.eps1 = -1e-3; }},
      {"varsigma", [](MissionConfig& c) { c.controller.varsigma = 0.0; }},
      {"speed_limit", [](MissionConfig& c) { c.controller.speed_limit = std::numeric_limits<double>::infinity(); }},
      {"arrive_tol", [](MissionConfig& c) { c.controller.arrive_tol = 0.0; }},
      {"wait_check_steps", [](MissionConfig& c) { c.controller.wait_check_steps = 0; }},
      {"link_kind", [](MissionConfig& c) { c.links.kind = "sometimes"; }},
      {"link_radius", [](MissionConfig& c) { c.links.kind = "disk"; c.links.radius = 0.0; }},
      {"link_K", [](MissionConfig& c) { c.links.kind = "fading"; c.links.K = NAN; }},
      {"link_n", [](MissionConfig& c) { c.links.kind = "fading"; c.links.n = -2.0; }},
      {"link_sigma", [](MissionConfig& c) { c.links.kind = "fading"; c.links.sigma = -1.0; }},
      {"link_threshold", [](MissionConfig& c) { c.links.kind = "fading"; c.links.threshold = INFINITY; }},
      {"record_every", [](MissionConfig& c) { c.run.record_every = 0; }},
  };
  const Grid g(0.0, 0.0, 1.0, 10, 10);
  EXPECT_NO_THROW(base_config(2).validate());
  for (const auto& [field, mutate] : cases) {
    MissionConfig c = base_config(2);
    mutate(c);
    const std::string a = invalid_argument_message([&] { c.validate(); });
    const std::string b = invalid_argument_message([&] { Mission(g, c); });
    EXPECT_EQ(a.rfind(field, 0), 0u) << field << ": " << a;  // the message starts with the field
    EXPECT_EQ(a, b);
  }
}

TEST(Mission, BadSetupNamesTheArgument) {
  const Grid g(0.0, 0.0, 1.0, 10, 8);
  Mission m(g, base_config(2));
  auto has = [](const std::string& msg, const std::string& what) {
    return msg.find(what) != std::string::npos;
  };
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_field(GridMap::Zero(8, 10)); }), "s must have the grid's shape (10, 8)"));
  GridMap nan = GridMap::Zero(10, 8);
  nan(2, 3) = NAN;
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_field(nan); }), "s must be finite"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_snr(GridMap::Zero(10, 7), 25.0); }), "snr_db"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_snr(nan, 25.0); }), "snr_db"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_snr(GridMap::Zero(10, 8), NAN); }), "threshold"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_connectivity(GridMap::Ones(10, 8), GridMap::Zero(10, 8), GridMap::Zero(1, 8)); }), "grad_y"));
  const Points two = pts({{1, 1}, {2, 2}});
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robots(pts({{1, 1}}), modes({1, 1}), two); }), "positions"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robots(pts({{1, 1}, {11, 2}}), modes({1, 1}), two); }), "position of robot 1"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robots(two, modes({1, 5}), two); }), "mode of robot 1"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robots(two, modes({1}), two); }), "modes"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robots(two, modes({2, 1}), pts({{-1, 1}, {2, 2}})); }), "target of robot 0"));
  m.set_robots(two, modes({1, 1}), two);
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robot(2, 1, Eigen::Vector2d(1, 1)); }), "robot index"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.set_robot(0, 2, Eigen::Vector2d(1, 99)); }), "target of robot 0"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.P_local(-1); }), "robot index"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.destinations({0, 4}); }), "robot index"));
  EXPECT_TRUE(has(invalid_argument_message([&] { m.controller_terms(0, Eigen::Vector2d(NAN, 1)); }), "xi"));
}
