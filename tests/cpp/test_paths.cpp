#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "commfield/paths.hpp"

using namespace commfield;

namespace {

// Brute force: blocked iff the disk of radius r about the centre meets an obstacle square.
BoolMap inflate_brute(const Grid& g, const BoolMap& o, double r) {
  BoolMap out = BoolMap::Constant(g.nx(), g.ny(), false);
  const double h = g.cell();
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j)
      for (int a = 0; a < g.nx(); ++a)
        for (int b = 0; b < g.ny(); ++b) {
          if (!o(a, b)) continue;
          const double x = g.cx(i), y = g.cy(j);
          const double lx = g.x0() + a * h, ly = g.y0() + b * h;
          const double ex = std::max({lx - x, 0.0, x - (lx + h)});
          const double ey = std::max({ly - y, 0.0, y - (ly + h)});
          if ((a == i && b == j) || ex * ex + ey * ey < r * r) out(i, j) = true;
        }
  return out;
}

}  // namespace

TEST(Paths, InflationMatchesBruteForce) {
  const Grid g(0.0, 0.0, 0.5, 17, 13);
  std::mt19937 rng(3);
  std::bernoulli_distribution coin(0.06);
  BoolMap o(17, 13);
  for (int i = 0; i < 17; ++i)
    for (int j = 0; j < 13; ++j) o(i, j) = coin(rng);
  for (const double r : {0.0, 0.2, 0.25, 0.3, 0.7, 1.1, 1.6}) {
    const BoolMap a = inflate_obstacles(g, o, r), b = inflate_brute(g, o, r);
    EXPECT_TRUE((a == b).all()) << "radius " << r;
  }
}

TEST(Paths, EmptyGridGivesOctileDistances) {
  const Grid g(0.0, 0.0, 1.0, 9, 7);
  const BoolMap none = BoolMap::Constant(9, 7, false);
  const DistanceField f = distance_field(g, none, 2, 3);
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 7; ++j) {
      const double dx = std::abs(i - 2), dy = std::abs(j - 3);
      const double octile = std::max(dx, dy) - std::min(dx, dy) + std::sqrt(2.0) * std::min(dx, dy);
      EXPECT_NEAR(f.distance(i, j), octile, 1e-12) << i << ", " << j;
    }
  EXPECT_EQ(f.next[static_cast<std::size_t>(g.flat(2, 3))], -1);
}

TEST(Paths, NoCornerCutting) {
  // Two free cells touching only at a corner, the other two blocked: no diagonal edge.
  const Grid g(0.0, 0.0, 1.0, 2, 2);
  BoolMap b = BoolMap::Constant(2, 2, false);
  b(1, 0) = true;
  b(0, 1) = true;
  const DistanceField f = distance_field(g, b, 0, 0);
  EXPECT_TRUE(std::isinf(f.distance(1, 1)));
  EXPECT_EQ(extract_path(g, f, 1, 1).rows(), 0);
  // One blocked side neighbour is enough to forbid the diagonal: around it costs 2.
  b(0, 1) = false;
  const DistanceField f2 = distance_field(g, b, 0, 0);
  EXPECT_DOUBLE_EQ(f2.distance(1, 1), 2.0);
}

TEST(Paths, PathAroundAWallHasTheFieldsLength) {
  const Grid g(0.0, 0.0, 0.5, 12, 12);
  BoolMap b = BoolMap::Constant(12, 12, false);
  for (int j = 0; j < 10; ++j) b(6, j) = true;  // a wall with a gap at the top
  const DistanceField f = distance_field(g, b, 1, 1);
  const Points p = extract_path(g, f, 10, 1);
  ASSERT_GT(p.rows(), 2);
  double len = 0.0;
  for (Eigen::Index r = 1; r < p.rows(); ++r) {
    len += (p.row(r) - p.row(r - 1)).norm();
    EXPECT_TRUE(segment_free(g, b, p.row(r - 1).transpose(), p.row(r).transpose()));
  }
  EXPECT_NEAR(len, f.distance(10, 1), 1e-12);
  EXPECT_DOUBLE_EQ(p(0, 0), g.cx(1));
  EXPECT_DOUBLE_EQ(p(p.rows() - 1, 0), g.cx(10));
  EXPECT_GT(len, 9 * 0.5);  // longer than the straight line
}

TEST(Paths, SegmentFree) {
  const Grid g(0.0, 0.0, 1.0, 4, 4);
  BoolMap b = BoolMap::Constant(4, 4, false);
  b(2, 2) = true;
  EXPECT_TRUE(segment_free(g, b, {0.5, 0.5}, {3.5, 0.5}));
  EXPECT_FALSE(segment_free(g, b, {0.5, 2.5}, {3.5, 2.5}));    // through (2, 2)
  EXPECT_FALSE(segment_free(g, b, {1.5, 1.5}, {3.5, 3.5}));    // the diagonal's interior
  EXPECT_TRUE(segment_free(g, b, {0.5, 2.0}, {3.5, 2.0}));     // along its lower edge
  EXPECT_FALSE(segment_free(g, b, {1.9, 1.9}, {2.1, 2.05}));   // ends inside it
  EXPECT_TRUE(segment_free(g, b, {2.5, 0.5}, {2.5, 1.99}));    // up to just below it
  EXPECT_FALSE(segment_free(g, b, {2.5, 0.5}, {2.5 + 1e-13, 3.5}));  // nearly vertical, through
}

TEST(Paths, BadInputsNameTheValue) {
  const Grid g(0.0, 0.0, 1.0, 4, 4);
  BoolMap b = BoolMap::Constant(4, 4, false);
  b(1, 1) = true;
  EXPECT_THROW(distance_field(g, b, 1, 1), std::invalid_argument);
  EXPECT_THROW(distance_field(g, b, 4, 0), std::invalid_argument);
  EXPECT_THROW(distance_field(g, b, 0, 0, -1.0), std::invalid_argument);
  EXPECT_THROW(distance_field(g, BoolMap::Constant(3, 4, false), 0, 0), std::invalid_argument);
  EXPECT_THROW(inflate_obstacles(g, b, -0.1), std::invalid_argument);
  EXPECT_THROW(inflate_obstacles(g, b, std::numeric_limits<double>::infinity()),
               std::invalid_argument);
  GridMap h = GridMap::Zero(4, 4);
  h(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(blocked_cells(g, h, 0.0, 0.0), std::invalid_argument);
  try {
    distance_field(g, b, 1, 1);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("source cell (1, 1) is blocked"), std::string::npos);
  }
}

TEST(Paths, BlockedCellsTakeTheRobotsHeight) {
  const Grid g(0.0, 0.0, 1.0, 3, 1);
  GridMap h(3, 1);
  h << 0.0, 0.4, 2.0;
  const BoolMap low = blocked_cells(g, h, 0.0, 0.0), high = blocked_cells(g, h, 1.0, 0.0);
  EXPECT_FALSE(low(0, 0));
  EXPECT_TRUE(low(1, 0));
  EXPECT_TRUE(low(2, 0));
  EXPECT_FALSE(high(1, 0));
  EXPECT_TRUE(high(2, 0));
}
