#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "commfield/obstacles.hpp"

using commfield::Base;
using commfield::EdgeMethod;
using commfield::GridMap;
using commfield::Grid;
using commfield::knife_edge_loss_db;
using commfield::Obstacles;
using commfield::PathGeometry;
using commfield::ProfilePoint;
using commfield::Radio;

namespace {

/// P.526 Eq. (30), the exact knife-edge loss, with the Fresnel integrals C and S by Simpson's
/// rule: J(nu) = -20 log10(sqrt((1 - C - S)^2 + (C - S)^2) / 2).
double exact_knife_edge_db(double nu) {
  const int n = 40000;  // even
  const double h = nu / n;
  double c = 0.0, s = 0.0;
  for (int k = 0; k <= n; ++k) {
    const double t = k * h, w = (k == 0 || k == n) ? 1.0 : (k % 2 ? 4.0 : 2.0);
    const double phase = M_PI * t * t / 2.0;
    c += w * std::cos(phase);
    s += w * std::sin(phase);
  }
  c *= h / 3.0;
  s *= h / 3.0;
  const double a = 1.0 - c - s, b = c - s;
  return -20.0 * std::log10(std::sqrt(a * a + b * b) / 2.0);
}

/// Brute force: the path sampled at n points t_k = (k + 1/2) / n; a sample is obstructed when
/// the top of the cell under it is above the path's height there.
struct March {
  bool los = true;
  double length = 0.0;
  int crossings = 0;
  int transitions = 0;
};

March march(const Grid& g, const GridMap& h, const Base& b, double ant, double x, double y,
            int n) {
  March m;
  const double zb = ant + b.height, zr = ant, dist = std::hypot(x - b.x, y - b.y);
  bool prev = false;
  for (int k = 0; k < n; ++k) {
    const double t = (k + 0.5) / n;
    const double px = b.x + t * (x - b.x), py = b.y + t * (y - b.y);
    bool blocked = false;
    if (g.contains(px, py)) {
      const int i = std::min(g.nx() - 1, static_cast<int>(std::floor((px - g.x0()) / g.cell())));
      const int j = std::min(g.ny() - 1, static_cast<int>(std::floor((py - g.y0()) / g.cell())));
      blocked = h(i, j) > zb + (zr - zb) * t;
    }
    if (blocked) {
      m.los = false;
      m.length += dist / n;
      if (!prev) ++m.crossings;
    }
    if (blocked != prev) ++m.transitions;
    prev = blocked;
  }
  return m;
}

GridMap random_city(int nx, int ny, double fill, double hmax, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  GridMap h = GridMap::Zero(nx, ny);
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j)
      if (u(rng) < fill) h(i, j) = hmax * u(rng);
  return h;
}

}  // namespace

TEST(KnifeEdge, Eq31AtHandValues) {
  // 6.9 + 20 log10(sqrt((nu - 0.1)^2 + 1) + nu - 0.1), worked by hand:
  EXPECT_NEAR(knife_edge_loss_db(0.0), 6.9 + 20.0 * std::log10(std::sqrt(1.01) - 0.1), 1e-12);
  EXPECT_NEAR(knife_edge_loss_db(0.0), 6.03285, 1e-5);
  EXPECT_NEAR(knife_edge_loss_db(1.0), 13.92573, 1e-5);   // sqrt(1.81) + 0.9 = 2.24536
  EXPECT_NEAR(knife_edge_loss_db(2.0), 19.04286, 1e-5);   // sqrt(4.61) + 1.9 = 4.04709
  EXPECT_NEAR(knife_edge_loss_db(-0.78), 0.00404, 1e-5);  // just above the cut
  EXPECT_EQ(knife_edge_loss_db(-0.7807), 0.0);
  EXPECT_EQ(knife_edge_loss_db(-5.0), 0.0);
  EXPECT_EQ(knife_edge_loss_db(-std::numeric_limits<double>::infinity()), 0.0);
  // Continuous at the cut nu_0, the zero of Eq. (31).
  EXPECT_NEAR(knife_edge_loss_db(commfield::kNuCut + 1e-9), 0.0, 1e-7);
  // Large nu: J ~ 6.9 + 20 log10(2 nu - 0.2) (-> the familiar 13 + 20 log10 nu).
  EXPECT_NEAR(knife_edge_loss_db(50.0), 6.9 + 20.0 * std::log10(2.0 * 49.9), 1e-3);
  // Where (nu - 0.1)^2 would overflow, the same asymptote, finite: 6.9 + 20 log10(2 (nu - 0.1)).
  EXPECT_DOUBLE_EQ(knife_edge_loss_db(1e300), 6.9 + 20.0 * (std::log10(2.0) + 300.0));
  EXPECT_NEAR(knife_edge_loss_db(2e154) - knife_edge_loss_db(0.5e154), 20.0 * std::log10(4.0), 1e-9);
  EXPECT_THROW(knife_edge_loss_db(std::nan("")), std::invalid_argument);
}

TEST(KnifeEdge, Eq31FollowsTheExactLossEq30) {
  // Grazing incidence: exactly half the field, 20 log10 2 = 6.02 dB (P.526 Fig. 9).
  EXPECT_NEAR(exact_knife_edge_db(0.0), 20.0 * std::log10(2.0), 1e-9);
  for (double nu = -0.78; nu <= 10.0; nu += 0.01) {
    EXPECT_NEAR(knife_edge_loss_db(nu), exact_knife_edge_db(nu), 0.13) << "nu = " << nu;
  }
  // Monotone.
  double prev = 0.0;
  for (double nu = -1.0; nu <= 20.0; nu += 0.001) {
    const double j = knife_edge_loss_db(nu);
    EXPECT_GE(j, prev);
    prev = j;
  }
}

TEST(KnifeEdge, SingleEdgeIsEq26AndEq31) {
  // An edge 3 m above the line between two antennas 2 m above the ground, 40 m and 60 m away.
  const double lambda = 0.125;
  const std::vector<ProfilePoint> p{{40.0, 5.0}};
  const double nu = 3.0 * std::sqrt(2.0 / lambda * (1.0 / 40.0 + 1.0 / 60.0));  // Eq. (26)
  for (EdgeMethod m : {EdgeMethod::single, EdgeMethod::deygout})
    EXPECT_NEAR(commfield::profile_diffraction_db(p, 2.0, 2.0, 100.0, lambda, m),
                knife_edge_loss_db(nu), 1e-12);
  // Eq. (28), nu = sqrt(2 h theta / lambda), theta the angle of diffraction (small angles).
  const double theta = std::atan(3.0 / 40.0) + std::atan(3.0 / 60.0);
  EXPECT_NEAR(nu, std::sqrt(2.0 * 3.0 * theta / lambda), 0.01 * nu);
  // Edges below the cut, or no edge at all: no loss.
  EXPECT_EQ(commfield::profile_diffraction_db({{40.0, 0.5}}, 9.0, 9.0, 100.0, lambda,
                                              EdgeMethod::deygout),
            0.0);
  EXPECT_EQ(commfield::profile_diffraction_db({}, 2.0, 2.0, 100.0, lambda, EdgeMethod::single),
            0.0);
}

TEST(KnifeEdge, DeygoutTwoEdgesByHand) {
  // Base antenna 10 m, robot antenna 1.5 m, 100 m apart, lambda = 0.125 m; edges of heights
  // 14 m at s = 40 m and 9 m at s = 70 m.
  //   direct line at s = 40: 10 - 8.5 * 0.4 = 6.6, h1 = 7.4,
  //     nu1 = 7.4 sqrt(16 (1/40 + 1/60)) = 7.4 * 0.8164966 = 6.0420747       (Eq. 26)
  //   direct line at s = 70: 10 - 8.5 * 0.7 = 4.05, h2 = 4.95,
  //     nu2 = 4.95 sqrt(16 (1/70 + 1/30)) = 4.95 * 0.8728716 = 4.3207142
  //   principal: edge 1. Sub-path (40, 14) -> (100, 1.5) at s = 70: 14 - 12.5 * 0.5 = 7.75,
  //     h2' = 1.25, nu2' = 1.25 sqrt(16 (1/30 + 1/30)) = 1.25 * 1.0327956 = 1.2909944
  //   Lp = J(6.0420747) = 28.460219, Lr = J(1.2909944) = 15.674443               (Eq. 31)
  //   T = 1 - exp(-28.460219 / 6) = 0.9912908;  L = Lp + T Lr = 43.998150 dB.
  // (The ground between them, marked by a point of height 0, makes them separate edges.)
  const std::vector<ProfilePoint> p{{40.0, 14.0}, {55.0, 0.0}, {70.0, 9.0}};
  EXPECT_NEAR(knife_edge_loss_db(6.0420747), 28.460219, 1e-5);
  EXPECT_NEAR(knife_edge_loss_db(1.2909944), 15.674443, 1e-5);
  EXPECT_NEAR(commfield::profile_diffraction_db(p, 10.0, 1.5, 100.0, 0.125, EdgeMethod::deygout),
              43.998150, 1e-5);
  EXPECT_NEAR(commfield::profile_diffraction_db(p, 10.0, 1.5, 100.0, 0.125, EdgeMethod::single),
              28.460219, 1e-5);
  // The order of the points does not matter; a third, lower edge on the base side of the
  // principal that stays below the sub-path adds nothing.
  const std::vector<ProfilePoint> q{{70.0, 9.0}, {30.0, 0.0}, {20.0, 3.0}, {55.0, 0.0},
                                    {40.0, 14.0}};
  EXPECT_NEAR(commfield::profile_diffraction_db(q, 10.0, 1.5, 100.0, 0.125, EdgeMethod::deygout),
              43.998150, 1e-5);
  // Without the gap the two tops are one obstacle, whose loss is the principal edge's; a
  // profile that dips halfway to the ground between them counts the second edge by half.
  const std::vector<ProfilePoint> one{{40.0, 14.0}, {70.0, 9.0}};
  EXPECT_NEAR(commfield::profile_diffraction_db(one, 10.0, 1.5, 100.0, 0.125,
                                                EdgeMethod::deygout),
              28.460219, 1e-5);
  const std::vector<ProfilePoint> half{{40.0, 14.0}, {55.0, 4.5}, {70.0, 9.0}};
  EXPECT_NEAR(commfield::profile_diffraction_db(half, 10.0, 1.5, 100.0, 0.125,
                                                EdgeMethod::deygout),
              28.460219 + 0.9912908 * 0.5 * 15.674443, 1e-5);
}

TEST(KnifeEdge, ProfileRejectsBadInput) {
  const std::vector<ProfilePoint> p{{40.0, 5.0}};
  EXPECT_THROW(commfield::profile_diffraction_db(p, 2, 2, 0.0, 0.1, EdgeMethod::single),
               std::invalid_argument);
  EXPECT_THROW(commfield::profile_diffraction_db(p, 2, 2, 10.0, -0.1, EdgeMethod::single),
               std::invalid_argument);
  EXPECT_THROW(commfield::profile_diffraction_db({{1.0, NAN}}, 2, 2, 10, 0.1, EdgeMethod::single),
               std::invalid_argument);
  EXPECT_THROW(commfield::profile_diffraction_db({{1.0, -1}}, 2, 2, 10, 0.1, EdgeMethod::single),
               std::invalid_argument);
}

TEST(Obstacles, RejectsBadInput) {
  const Grid g(0, 0, 1.0, 6, 5);
  GridMap h = GridMap::Zero(6, 5);
  EXPECT_THROW(Obstacles(g, GridMap::Zero(5, 6), 1.5), std::invalid_argument);
  h(2, 3) = NAN;
  try {
    Obstacles(g, h, 1.5);
    FAIL() << "NaN accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(2, 3)"), std::string::npos) << e.what();
  }
  h(2, 3) = -1.0;
  EXPECT_THROW(Obstacles(g, h, 1.5), std::invalid_argument);
  h(2, 3) = 4.0;
  EXPECT_THROW(Obstacles(g, h, 0.0), std::invalid_argument);
  const Obstacles o(g, h, 1.5);
  try {
    o.check_base(Base{2.5, 3.5, 5.0});
    FAIL() << "base over an obstacle accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("(2, 3)"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(o.check_base(Base{-3.0, 2.0, 5.0}));  // outside the workspace is fine
  EXPECT_THROW(o.path(Base{0.5, 0.5, 1.0}, 7.0, 1.0, Radio{}), std::invalid_argument);
  Radio bad;
  bad.frequency = 0.0;
  EXPECT_THROW(o.path(Base{0.5, 0.5, 1.0}, 3.0, 1.0, bad), std::invalid_argument);
}

TEST(Obstacles, NoObstaclesMeansLineOfSightAndNoLoss) {
  const Grid g(-5, 3, 0.5, 40, 30);
  const Obstacles o(g, GridMap::Zero(40, 30), 1.5);
  for (double bh : {0.0, 10.0}) {
    const auto m = o.map(Base{1.0, 7.0, bh}, Radio{});
    EXPECT_TRUE(m.los.all());
    EXPECT_EQ(m.obstructed_length.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(m.crossings.cwiseAbs().maxCoeff(), 0);
    EXPECT_EQ(m.diffraction_db.cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(Obstacles, OneWallByHand) {
  // A wall 10 m high over x in [10, 12), the whole height of the grid; the base antenna at
  // 1.5 + 8.5 = 10 m at x = 0.5, the robot's at 1.5 m at x = 20.5. The segment's height
  // 10 - 8.5 t (x = 0.5 + 20 t) is 5.96 m at x = 10: the whole 2 m of wall obstruct.
  const Grid g(0, 0, 1.0, 30, 10);
  GridMap h = GridMap::Zero(30, 10);
  h.middleRows(10, 2).setConstant(10.0);
  const Obstacles o(g, h, 1.5);
  const Base b{0.5, 5.5, 8.5};
  const PathGeometry p = o.path(b, 20.5, 5.5, Radio{});
  EXPECT_FALSE(p.los);
  EXPECT_EQ(p.crossings, 1);
  EXPECT_NEAR(p.obstructed_length, 2.0, 1e-12);
  EXPECT_GT(p.diffraction_db, 20.0);
  // Base outside the workspace, on the same line: the same wall, the same answer.
  const PathGeometry r = o.path(Base{-9.5, 5.5, 8.5}, 20.5, 5.5, Radio{});
  EXPECT_FALSE(r.los);
  EXPECT_EQ(r.crossings, 1);
  EXPECT_NEAR(r.obstructed_length, 2.0, 1e-12);
  // A wall lower than the robots' antennas never obstructs.
  h.middleRows(10, 2).setConstant(1.0);
  const Obstacles low(g, h, 1.5);
  const PathGeometry q = low.path(b, 20.5, 5.5, Radio{});
  EXPECT_TRUE(q.los);
  EXPECT_EQ(q.obstructed_length, 0.0);
}

TEST(Obstacles, PartlyObstructedCellByHand) {
  // One cell x in [10, 11) of height 6 m; base at x = 0.5, robot at x = 20.5 (x = 0.5 + 20 t),
  // antennas 1.5 m, so the segment's height is 1.5 + bh (1 - t) for a base height bh.
  //   bh = 20: 12 m at x = 10, 11 m at x = 11: clear.
  //   bh = 10: 6.75 m at x = 10, 6.25 m at x = 11: clear.
  //   bh = 6: 4.65 m at x = 10: the whole cell obstructs.
  //   bh = 10 over a top of 6.3 m: 11.5 - 10 t = 6.3 at t = 0.52, x = 10.9: 0.1 m obstruct.
  const Grid g(0, 0, 1.0, 22, 1);
  GridMap h = GridMap::Zero(22, 1);
  h(10, 0) = 6.0;
  const Obstacles o(g, h, 1.5);
  EXPECT_TRUE(o.path(Base{0.5, 0.5, 20.0}, 20.5, 0.5, Radio{}).los);
  EXPECT_TRUE(o.path(Base{0.5, 0.5, 10.0}, 20.5, 0.5, Radio{}).los);
  EXPECT_NEAR(o.path(Base{0.5, 0.5, 6.0}, 20.5, 0.5, Radio{}).obstructed_length, 1.0, 1e-12);
  h(10, 0) = 6.3;
  const Obstacles o2(g, h, 1.5);
  const PathGeometry p = o2.path(Base{0.5, 0.5, 10.0}, 20.5, 0.5, Radio{});
  EXPECT_FALSE(p.los);
  EXPECT_NEAR(p.obstructed_length, 0.1, 1e-12);
  EXPECT_EQ(p.crossings, 1);
}

TEST(Obstacles, LineOfSightAgreesWithBruteForceRayMarch) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Grid g(-10.0, 5.0, 2.0, 30, 25);
  const GridMap h = random_city(30, 25, 0.3, 20.0, rng);
  const Obstacles o(g, h, 1.5);
  int n_rays = 0, agree_los = 0, agree_cross = 0, blocked = 0;
  for (int trial = 0; trial < 600; ++trial) {
    // Bases inside over free cells and outside the workspace, base heights 0..15 m.
    Base b{-14.0 + 68.0 * u(rng), 1.0 + 58.0 * u(rng), 15.0 * u(rng)};
    try {
      o.check_base(b);
    } catch (const std::invalid_argument&) {
      continue;
    }
    const double x = -10.0 + 60.0 * u(rng), y = 5.0 + 50.0 * u(rng);
    const PathGeometry p = o.path(b, x, y, Radio{});
    const double dist = std::hypot(x - b.x, y - b.y);
    const int n = 500 * static_cast<int>(std::ceil(dist / g.cell()) + 1);
    const March m = march(g, h, b, 1.5, x, y, n);
    ++n_rays;
    blocked += !p.los;
    // Exact line of sight is never contradicted by a sample; a sample that is obstructed
    // lies in an obstructed stretch the exact walk found.
    if (p.los) {
      EXPECT_TRUE(m.los) << "trial " << trial;
    }
    const double step = dist / n;
    EXPECT_NEAR(p.obstructed_length, m.length, (m.transitions + 2) * step) << "trial " << trial;
    agree_los += p.los == m.los;
    agree_cross += p.crossings == m.crossings;
  }
  EXPECT_GT(n_rays, 300);
  EXPECT_GT(blocked, n_rays / 4);
  EXPECT_LT(blocked, n_rays);
  // Disagreement needs an obstructed stretch or gap shorter than a march step (1/500 cell).
  EXPECT_GE(agree_los, n_rays - 1);
  EXPECT_GE(agree_cross, n_rays - 3);
}

TEST(Obstacles, MapEqualsPathPerCellAndIsDeterministic) {
  std::mt19937 rng(11);
  const Grid g(0.0, 0.0, 1.0, 37, 29);
  GridMap h = random_city(37, 29, 0.25, 15.0, rng);
  h(5, 5) = 0.0;
  const Obstacles o(g, h, 1.5);
  const Base b{5.5, 5.5, 6.0};
  const auto m1 = o.map(b, Radio{});
  const auto m2 = o.map(b, Radio{});
  EXPECT_TRUE((m1.diffraction_db.array() == m2.diffraction_db.array()).all());
  EXPECT_TRUE((m1.obstructed_length.array() == m2.obstructed_length.array()).all());
  const auto at = o.at(b, g.centers(), Radio{});
  EXPECT_TRUE((at.diffraction_db.array() == m1.diffraction_db.array()).all());
  for (int i = 0; i < g.nx(); i += 3)
    for (int j = 0; j < g.ny(); j += 2) {
      const PathGeometry p = o.path(b, g.cx(i), g.cy(j), Radio{});
      const long k = g.flat(i, j);
      EXPECT_EQ(p.los, m1.los(k));
      EXPECT_EQ(p.crossings, m1.crossings(k));
      EXPECT_EQ(p.obstructed_length, m1.obstructed_length(k));
      EXPECT_EQ(p.diffraction_db, m1.diffraction_db(k));
      EXPECT_GE(p.diffraction_db, 0.0);
      if (p.los) {
        EXPECT_EQ(p.crossings, 0);
      }
    }
  // The base's own cell: no path, no loss.
  EXPECT_TRUE(m1.los(g.flat(5, 5)));
  EXPECT_EQ(m1.diffraction_db(g.flat(5, 5)), 0.0);
}

TEST(Obstacles, ProfileIsTheBilinearSurfaceAtLatticeCrossings) {
  const Grid g(0.0, 0.0, 2.0, 10, 10);
  GridMap h = GridMap::Zero(10, 10);
  h(4, 4) = 8.0;
  h(5, 4) = 4.0;
  const Obstacles o(g, h, 1.5);
  // Centres (9, 9) and (11, 9): halfway between them the surface is 6 m.
  EXPECT_NEAR(o.profile_height(10.0, 9.0), 6.0, 1e-12);
  EXPECT_NEAR(o.profile_height(9.0, 10.0), 4.0, 1e-12);  // halfway to the free centre (9, 11)
  EXPECT_EQ(o.profile_height(-5.0, -5.0), 0.0);          // constant beyond the outer centres
  // Along y = 9 from x = 1 to x = 19, crossings every metre (boundaries at even x, centre
  // lines at odd x); the tops there, scaled down within one cell (2 m) of either end.
  const auto p = o.profile(Base{1.0, 9.0, 0.0}, 19.0, 9.0);
  ASSERT_FALSE(p.empty());
  for (const ProfilePoint& q : p) {
    const double x = 1.0 + q.s;
    const double r = std::min(q.s, 18.0 - q.s);
    const double taper = std::min(1.0, r / 2.0);
    EXPECT_NEAR(q.height, o.profile_height(x, 9.0) * taper, 1e-12) << x;
    EXPECT_NEAR(std::remainder(x, 1.0), 0.0, 1e-12) << x;
  }
}

TEST(Obstacles, LossIsContinuousAlongALine) {
  // A robot driving along a street past the corners of random blocks: the largest step of the
  // loss shrinks with the step of the positions (a jump would not).
  std::mt19937 rng(3);
  const Grid g(0.0, 0.0, 1.0, 60, 60);
  GridMap h = random_city(60, 60, 0.35, 25.0, rng);
  h.middleRows(28, 3).setZero();  // the street x in [28, 31)
  h.block(0, 0, 4, 4).setZero();
  const Obstacles o(g, h, 1.5);
  const Base b{2.0, 2.0, 10.0};
  for (EdgeMethod method : {EdgeMethod::single, EdgeMethod::deygout}) {
    Radio radio;
    radio.method = method;
    auto max_step = [&](int n) {
      commfield::Points q(n + 1, 2);
      for (int k = 0; k <= n; ++k) q.row(k) << 29.5, 10.0 + 40.0 * k / n;
      const auto d = o.at(b, q, radio).diffraction_db;
      return (d.tail(n) - d.head(n)).cwiseAbs().maxCoeff();
    };
    const double coarse = max_step(20000), fine = max_step(200000);
    EXPECT_GT(coarse, 0.0);
    EXPECT_LT(fine, 0.3 * coarse) << coarse << " -> " << fine;
  }
}

// at() with gradients walks each path once on dual numbers: its values are at()'s (the same
// LOS and crossings, the lengths and losses to rounding; both edge methods, a base inside
// and outside the workspace, and without the loss), and its gradients are the Richardson-
// extrapolated central differences of at()'s values wherever the two step pairs agree (no
// kink of the walk in the stencil).
TEST(Obstacles, GradientsAreOneDualWalkAndTheDifferencesOfItsValues) {
  std::mt19937 rng(5);
  const Grid g(0.0, 0.0, 0.5, 60, 50);
  GridMap h = random_city(60, 50, 0.2, 18.0, rng);
  h.block(0, 0, 4, 4).setZero();
  const Obstacles o(g, h, 1.5);
  std::uniform_real_distribution<double> ux(1e-3, 30.0 - 1e-3), uy(1e-3, 25.0 - 1e-3);
  commfield::Points q(600, 2);
  for (Eigen::Index k = 0; k < q.rows(); ++k) q.row(k) << ux(rng), uy(rng);
  const double step = 2e-4;
  int checked = 0, skipped = 0;
  for (const Base& b : {Base{1.0, 1.0, 3.0}, Base{-4.0, 11.0, 5.0}})
    for (const EdgeMethod m : {EdgeMethod::deygout, EdgeMethod::single}) {
      Radio r;
      r.method = m;
      commfield::GeometryGradients grad;
      const auto v = o.at(b, q, r, grad);
      const auto v0 = o.at(b, q, r);
      EXPECT_TRUE((v.los == v0.los).all());
      EXPECT_TRUE((v.crossings.array() == v0.crossings.array()).all());
      // The continuous values to rounding: the compiler may fuse the dual number's
      // multiply-adds differently (27 of 600 losses differ, by at most 1.1e-13 dB).
      const auto near = [](const commfield::Vector& a, const commfield::Vector& b) {
        return ((a - b).array().abs() <= 1e-14 * (1.0 + b.array().abs())).all();
      };
      EXPECT_TRUE(near(v.obstructed_length, v0.obstructed_length));
      EXPECT_TRUE(near(v.diffraction_db, v0.diffraction_db));
      commfield::GeometryGradients no_loss;
      const auto w = o.at(b, q, r, no_loss, false);
      EXPECT_TRUE(near(w.obstructed_length, v0.obstructed_length));
      EXPECT_TRUE((w.diffraction_db.array() == 0.0).all());
      EXPECT_TRUE((no_loss.obstructed_length.array() == grad.obstructed_length.array()).all());
      for (int axis = 0; axis < 2; ++axis) {
        // Central differences at steps s, s/2, s/4 and two Richardson extrapolations.
        auto diff = [&](double s, bool length) {
          commfield::Points p = q, n = q;
          p.col(axis).array() += s;
          n.col(axis).array() -= s;
          const auto gp = o.at(b, p, r), gn = o.at(b, n, r);
          return length ? commfield::Vector((gp.obstructed_length - gn.obstructed_length) / (2 * s))
                        : commfield::Vector((gp.diffraction_db - gn.diffraction_db) / (2 * s));
        };
        for (const bool length : {false, true}) {
          const commfield::Vector d1 = diff(step, length), d2 = diff(step / 2, length),
                                  d3 = diff(step / 4, length);
          const commfield::Vector r1 = (4 * d2 - d1) / 3, r2 = (4 * d3 - d2) / 3;
          const commfield::Points& gr = length ? grad.obstructed_length : grad.diffraction_db;
          for (Eigen::Index k = 0; k < q.rows(); ++k) {
            const double scale = 1.0 + std::abs(r2(k));
            if (std::abs(r1(k) - r2(k)) > 1e-7 * scale) {
              ++skipped;
              continue;
            }
            ++checked;
            EXPECT_NEAR(gr(k, axis), r2(k), 1e-7 * scale) << k << " " << axis << " " << length;
          }
        }
      }
    }
  EXPECT_GT(checked, 9000);
  EXPECT_LT(skipped, 400);  // of 9600 (point, axis, column) checks
}
