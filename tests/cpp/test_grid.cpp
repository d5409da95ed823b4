#include <gtest/gtest.h>

#include <stdexcept>

#include "commfield/grid.hpp"

using commfield::Grid;

TEST(Grid, CentersAndCells) {
  const Grid g(0.0, 0.0, 0.5, 200, 100);
  EXPECT_EQ(g.size(), 20000);
  const auto c = g.centers();
  EXPECT_DOUBLE_EQ(c(g.flat(3, 7), 0), 1.75);
  EXPECT_DOUBLE_EQ(c(g.flat(3, 7), 1), 3.75);
  const auto ij = g.cell_of(c);
  for (int i = 0; i < 200; i += 17)
    for (int j = 0; j < 100; j += 13) {
      EXPECT_EQ(ij(g.flat(i, j), 0), i);
      EXPECT_EQ(ij(g.flat(i, j), 1), j);
    }
  commfield::Points edge(1, 2);
  edge << 100.0, 50.0;  // the upper corner belongs to the last cell
  EXPECT_EQ(g.cell_of(edge)(0, 0), 199);
  EXPECT_EQ(g.cell_of(edge)(0, 1), 99);
}

TEST(Grid, RejectsBadInput) {
  EXPECT_THROW(Grid(0, 0, 0.0, 10, 10), std::invalid_argument);
  EXPECT_THROW(Grid(0, 0, 1.0, 0, 10), std::invalid_argument);
  const Grid g(0, 0, 1.0, 10, 10);
  commfield::Points out(1, 2);
  out << 10.5, 3.0;
  EXPECT_THROW(g.cell_of(out), std::invalid_argument);
}

TEST(Grid, DiskRangeCoversDisk) {
  const Grid g(-3.0, 2.0, 0.5, 40, 30);
  const double x = 4.3, y = 9.1, r = 2.2;
  const auto rg = g.disk_range(x, y, r);
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      const double dx = g.cx(i) - x, dy = g.cy(j) - y;
      if (dx * dx + dy * dy <= r * r) {
        EXPECT_TRUE(i >= rg.i0 && i < rg.i1 && j >= rg.j0 && j < rg.j1) << i << "," << j;
      }
    }
}
