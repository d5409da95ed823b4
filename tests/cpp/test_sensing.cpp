#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "commfield/paths.hpp"
#include "commfield/random.hpp"
#include "commfield/sensing.hpp"
#include "messages.hpp"

using namespace commfield;
using commfield::testing::invalid_argument_message;

namespace {

// The quartic tabulated on m points, with its derivative.
Sensing tabulated_quartic(double alpha, double dmax, int m) {
  std::vector<double> p(static_cast<std::size_t>(m)), dp(static_cast<std::size_t>(m));
  for (int k = 0; k < m; ++k) {
    const double d = dmax * k / (m - 1);
    p[static_cast<std::size_t>(k)] = alpha * std::pow(d * d - dmax * dmax, 2);
    dp[static_cast<std::size_t>(k)] = 4.0 * alpha * d * (d * d - dmax * dmax);
  }
  p.back() = 0.0;
  return Sensing::table(dmax, p, dp);
}

}  // namespace

TEST(Sensing, QuarticValuesAndDerivative) {
  const Sensing s = Sensing::quartic(0.04, 5.0);
  EXPECT_DOUBLE_EQ(s.psi(0.0), 0.04 * 625.0);
  EXPECT_EQ(s.psi(5.0), 0.0);
  EXPECT_EQ(s.psi(7.0), 0.0);
  EXPECT_EQ(s.dpsi(5.0), 0.0);
  EXPECT_EQ(s.dpsi(0.0), 0.0);
  for (double d : {0.3, 1.0, 2.2, 3.7, 4.9}) {
    const double e = 1e-6;
    const double fd = (s.psi(d + e) - s.psi(d - e)) / (2 * e);
    EXPECT_NEAR(s.dpsi(d), fd, 1e-7 * std::max(1.0, std::fabs(fd))) << d;
    EXPECT_LE(s.dpsi(d), 0.0);  // non-increasing
  }
}

TEST(Sensing, KernelsOnSquaredDistanceAgree) {
  for (const Sensing& s : {Sensing::quartic(0.04, 5.0), tabulated_quartic(0.04, 5.0, 101)}) {
    psi_kernel::dispatch(s, [&](const auto& k) {
      for (double d : {0.0, 0.25, 1.3, 2.5, 4.0, 4.99}) {
        const double d2 = d * d;
        EXPECT_NEAR(k.psi(d2), s.psi(d), 1e-12 * std::max(1.0, s.psi(d))) << d;
        EXPECT_NEAR(k.sqrt_psi(d2) * k.sqrt_psi(d2), s.psi(d), 1e-12 * std::max(1.0, s.psi(d)));
        if (d > 0) {
          EXPECT_NEAR(k.dpsi_over_d(d2) * d, s.dpsi(d), 1e-12 * std::max(1.0, std::fabs(s.dpsi(d))));
        }
      }
      return 0;
    });
  }
}

TEST(Sensing, TableInterpolatesLinearly) {
  const double dmax = 4.0;
  const std::vector<double> p = {3.0, 2.0, 0.5, 0.0};
  const std::vector<double> dp = {0.0, -1.0, -1.5, -0.5};
  const Sensing s = Sensing::table(dmax, p, dp);
  EXPECT_FALSE(s.is_quartic());
  for (int k = 0; k < 3; ++k) {
    const double d = dmax * k / 3.0;
    EXPECT_DOUBLE_EQ(s.psi(d), p[static_cast<std::size_t>(k)]);
    EXPECT_DOUBLE_EQ(s.dpsi(d), dp[static_cast<std::size_t>(k)]);
    const double mid = dmax * (k + 0.5) / 3.0;
    EXPECT_NEAR(s.psi(mid), 0.5 * (p[static_cast<std::size_t>(k)] + p[static_cast<std::size_t>(k) + 1]), 1e-14);
  }
  EXPECT_EQ(s.psi(dmax), 0.0);
  EXPECT_EQ(s.psi(dmax + 1.0), 0.0);
  // A fine table of the quartic is close to the quartic.
  const Sensing q = Sensing::quartic(0.04, 5.0), t = tabulated_quartic(0.04, 5.0, 2001);
  for (double d = 0.0; d < 5.0; d += 0.0371) EXPECT_NEAR(t.psi(d), q.psi(d), 1e-4);
}

TEST(Sensing, RejectsBadTables) {
  EXPECT_NE(invalid_argument_message([] { Sensing::table(5.0, {1.0, 0.0}, {0.0}); }).find("psi_table"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::table(5.0, {0.0}, {0.0}); }).find("length >= 2"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::table(5.0, {1.0, 0.5}, {0.0, 0.0}); }).find("Psi(dmax) = 0"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::table(5.0, {1.0, -0.5, 0.0}, {0.0, 0.0, 0.0}); }).find("psi_table"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::table(5.0, {1.0, 0.0}, {NAN, 0.0}); }).find("dpsi_table"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::table(0.0, {1.0, 0.0}, {0.0, 0.0}); }).find("psi_dmax"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::quartic(-1.0, 5.0); }).find("psi_alpha"), std::string::npos);
  EXPECT_NE(invalid_argument_message([] { Sensing::quartic(1.0, INFINITY); }).find("psi_dmax"), std::string::npos);
}

TEST(Sensing, PhiThreshold) {
  EXPECT_EQ(phi(0.5, 0.1), 0.25);
  EXPECT_EQ(phi(0.1, 0.1), 0.0);
  EXPECT_EQ(phi(0.05, 0.1), 0.0);
}

TEST(Sensing, DiskHoldsExactlyTheCellsWithinTheRadius) {
  const Grid g(-3.0, 2.0, 0.5, 40, 30);
  Rng rng(5);
  // Radius 2 m: cells exactly 4 cells away from a centre lie on the circle (excluded).
  for (const double radius : {2.2, 2.0, 0.3}) {
    Disk disk(g, Sensing::quartic(1.0, radius));
    std::vector<std::pair<double, double>> centres = {
        {g.cx(7), g.cy(9)},   {g.cx(7) + 0.25, g.cy(9)},  // a centre and a cell edge
        {g.cx(7) + 1e-13, g.cy(9) - 1e-13}, {g.cx(3), g.cy(12) + 0.25},
        {-3.0, 2.0},          {17.0, 17.0},               // corners of the workspace
        {-3.0, 9.4},          {6.1, 17.0}};
    for (int k = 0; k < 200; ++k)
      centres.emplace_back(-3.0 + 20.0 * rng.uniform(), 2.0 + 15.0 * rng.uniform());
    for (const auto& [x, y] : centres) {
      disk.place(g, x, y);
      std::set<long> got, want;
      long t = 0;
      const Sensing& s = disk.sensing();
      for (const DiskRow& r : disk.rows()) {
        EXPECT_DOUBLE_EQ(r.dx, g.cx(r.i) - x);
        for (int j = r.j0; j < r.j1; ++j, ++t) {
          got.insert(g.flat(r.i, j));
          // The per-cell Psi values of the cell list.
          const double d = std::hypot(r.dx, g.cy(j) - y);
          EXPECT_DOUBLE_EQ(disk.dy()[t], g.cy(j) - y);
          EXPECT_NEAR(disk.psi()[t], s.psi(d), 1e-13);
          EXPECT_NEAR(disk.sqrt_psi()[t], std::sqrt(s.psi(d)), 1e-13);
          if (d > 0) {
            EXPECT_NEAR(disk.dpsi_over_d()[t], s.dpsi(d) / d, 1e-12);
          }
        }
      }
      EXPECT_EQ(t, disk.n_cells());
      for (int i = 0; i < g.nx(); ++i)
        for (int j = 0; j < g.ny(); ++j) {
          const double dx = g.cx(i) - x, dy = g.cy(j) - y;
          if (dx * dx + dy * dy < radius * radius) want.insert(g.flat(i, j));
        }
      EXPECT_EQ(got, want) << "disk of radius " << radius << " at (" << x << ", " << y << ")";
      EXPECT_EQ(disk.n_cells(), static_cast<long>(want.size()));
    }
  }
}

TEST(Sensing, DiskLargerThanTheGrid) {
  const Grid g(0.0, 0.0, 0.5, 10, 8);
  Disk disk(g, Sensing::quartic(1e-6, 100.0));
  disk.place(g, 1.3, 2.1);
  EXPECT_EQ(disk.n_cells(), g.size());
  EXPECT_EQ(disk.rows().size(), 10u);
}

// ------------------------------------------------------------------------------ occlusion

namespace {

// Brute force, independent of segment_free's column walk: whether the segment a -> b meets
// the open interior of cell (i, j), by clipping it to the cell's square (Liang-Barsky); a
// segment that only touches an edge or a corner does not.
bool crosses_cell(const Grid& g, double ax, double ay, double bx, double by, int i, int j) {
  const double h = g.cell();
  const double x0 = g.x0() + i * h, y0 = g.y0() + j * h;
  double t0 = 0.0, t1 = 1.0;
  const double dx = bx - ax, dy = by - ay;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {ax - x0, x0 + h - ax, ay - y0, y0 + h - ay};
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0.0) {
      if (q[k] <= 0.0) return false;  // parallel and outside (or on) this side
      continue;
    }
    const double t = q[k] / p[k];
    if (p[k] < 0.0) t0 = std::max(t0, t);
    else t1 = std::min(t1, t);
  }
  // The clipped part must be longer than a point, and not run along an edge.
  if (t1 - t0 <= 1e-12) return false;
  const double mx = ax + 0.5 * (t0 + t1) * dx, my = ay + 0.5 * (t0 + t1) * dy;
  return mx > x0 && mx < x0 + h && my > y0 && my < y0 + h;
}

}  // namespace

TEST(Sensing, OcclusionWithoutBlockedCellsIsTheFreeDisk) {
  const Grid g(-3.0, 2.0, 0.5, 40, 30);
  const Sensing s = Sensing::quartic(0.04, 3.3);
  Disk free_disk(g, s);
  Disk occ(g, s, std::make_shared<const BoolMap>(BoolMap::Constant(g.nx(), g.ny(), false)));
  EXPECT_TRUE(occ.occludes());
  EXPECT_FALSE(free_disk.occludes());
  Rng rng(11);
  for (int k = 0; k < 50; ++k) {
    const double x = -3.0 + 20.0 * rng.uniform(), y = 2.0 + 15.0 * rng.uniform();
    free_disk.place(g, x, y);
    occ.place(g, x, y);
    ASSERT_EQ(occ.n_cells(), free_disk.n_cells());
    EXPECT_EQ(occ.n_occluded(), 0);
    for (long t = 0; t < occ.n_cells(); ++t) {
      EXPECT_EQ(occ.psi()[t], free_disk.psi()[t]);
      EXPECT_EQ(occ.sqrt_psi()[t], free_disk.sqrt_psi()[t]);
      EXPECT_EQ(occ.dpsi_over_d()[t], free_disk.dpsi_over_d()[t]);
    }
  }
}

TEST(Sensing, AWallHidesTheCellsBehindIt) {
  const Grid g(0.0, 0.0, 0.5, 30, 30);
  auto wall = std::make_shared<BoolMap>(BoolMap::Constant(g.nx(), g.ny(), false));
  wall->row(15).setConstant(true);  // the column of cells x in [7.5, 8) m, every y
  const Sensing s = Sensing::quartic(0.04, 4.0);
  Disk free_disk(g, s);
  Disk occ(g, s, wall);
  free_disk.place(g, 6.3, 7.1);
  occ.place(g, 6.3, 7.1);
  long t = 0, behind = 0, front = 0;
  for (const DiskRow& r : occ.rows())
    for (int j = r.j0; j < r.j1; ++j, ++t) {
      if (r.i >= 15) {  // the wall and beyond: not sensed
        EXPECT_EQ(occ.psi()[t], 0.0) << "cell " << r.i << ", " << j;
        EXPECT_EQ(occ.sqrt_psi()[t], 0.0);
        EXPECT_EQ(occ.dpsi_over_d()[t], 0.0);
        EXPECT_GT(free_disk.psi()[t], 0.0);
        ++behind;
      } else {  // the robot's side: as in free space
        EXPECT_EQ(occ.psi()[t], free_disk.psi()[t]);
        EXPECT_GT(occ.psi()[t], 0.0);
        ++front;
      }
    }
  EXPECT_GT(behind, 10);
  EXPECT_GT(front, 10);
  EXPECT_EQ(occ.n_occluded(), behind);
}

TEST(Sensing, OcclusionMatchesABruteForceOnRandomMaps) {
  Rng rng(29);
  long hidden = 0, seen = 0;
  for (int map = 0; map < 40; ++map) {
    const Grid g(-1.0, 0.5, 0.5, 16 + map % 5, 14 + map % 3);
    auto blocked = std::make_shared<BoolMap>(g.nx(), g.ny());
    const double density = 0.05 + 0.25 * rng.uniform();
    for (int i = 0; i < g.nx(); ++i)
      for (int j = 0; j < g.ny(); ++j) (*blocked)(i, j) = rng.uniform() < density;
    Disk free_disk(g, Sensing::quartic(0.04, 3.0));
    Disk occ(g, Sensing::quartic(0.04, 3.0), blocked);
    for (int k = 0; k < 10; ++k) {
      double x = 0.0, y = 0.0;
      int ci = 0, cj = 0;
      do {  // a robot in a free cell
        x = g.x0() + g.nx() * g.cell() * rng.uniform();
        y = g.y0() + g.ny() * g.cell() * rng.uniform();
        ci = static_cast<int>(std::floor((x - g.x0()) / g.cell()));
        cj = static_cast<int>(std::floor((y - g.y0()) / g.cell()));
      } while ((*blocked)(ci, cj));
      free_disk.place(g, x, y);
      occ.place(g, x, y);
      ASSERT_EQ(occ.n_cells(), free_disk.n_cells());
      long t = 0, n_hidden = 0;
      for (const DiskRow& r : occ.rows())
        for (int j = r.j0; j < r.j1; ++j, ++t) {
          bool visible = !(*blocked)(r.i, j);
          for (int a = 0; a < g.nx() && visible; ++a)
            for (int b = 0; b < g.ny() && visible; ++b)
              if ((*blocked)(a, b) && crosses_cell(g, x, y, g.cx(r.i), g.cy(j), a, b))
                visible = false;
          EXPECT_EQ(occ.psi()[t], visible ? free_disk.psi()[t] : 0.0)
              << "map " << map << ", robot (" << x << ", " << y << "), cell " << r.i << ", " << j;
          n_hidden += visible ? 0 : 1;
          (visible ? seen : hidden) += 1;
        }
      EXPECT_EQ(occ.n_occluded(), n_hidden);
    }
  }
  EXPECT_GT(hidden, 1000);  // the maps do hide cells, and leave others in sight
  EXPECT_GT(seen, 1000);
}

TEST(Sensing, OccluderOfAnotherShapeIsRejected) {
  const Grid g(0.0, 0.0, 0.5, 10, 8);
  Disk d(g, Sensing::quartic(0.04, 2.0));
  EXPECT_THROW(d.set_occluder(g, std::make_shared<const BoolMap>(BoolMap::Constant(8, 10, false))),
               std::invalid_argument);
}

TEST(Sensing, OcclusionIsSegmentFreeAlsoThroughCornersAndAlongEdges) {
  // Robots at cell centres (rays to other centres pass exactly through corners), on cell
  // edges and corners (rays along edges), at the workspace's edge and anywhere.
  Rng rng(41);
  const Grid g(-1.0, 0.5, 0.5, 18, 15);
  auto blocked = std::make_shared<BoolMap>(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) (*blocked)(i, j) = rng.uniform() < 0.2;
  const BoolMapRef ref(*blocked);
  Disk occ(g, Sensing::quartic(0.04, 3.2), blocked);
  long n = 0, hidden = 0;
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      if ((*blocked)(i, j)) continue;
      const double xe = g.x0() + i * g.cell(), ye = g.y0() + j * g.cell();
      for (const auto& [x, y] : std::vector<std::pair<double, double>>{
               {g.cx(i), g.cy(j)}, {xe, g.cy(j)}, {g.cx(i), ye}, {xe, ye},
               {xe + g.cell() * rng.uniform(), ye + g.cell() * rng.uniform()}}) {
        occ.place(g, x, y);
        long t = 0;
        for (const DiskRow& r : occ.rows())
          for (int jj = r.j0; jj < r.j1; ++jj, ++t) {
            const bool seen = segment_free(g, ref, Eigen::Vector2d(x, y),
                                           Eigen::Vector2d(g.cx(r.i), g.cy(jj)));
            EXPECT_EQ(occ.psi()[t] > 0.0, seen)  // the quartic is > 0 inside the disk
                << "robot (" << x << ", " << y << "), cell " << r.i << ", " << jj;
            ++n;
            hidden += seen ? 0 : 1;
          }
      }
    }
  EXPECT_GT(hidden, 1000);
  EXPECT_GT(n - hidden, 1000);
}
