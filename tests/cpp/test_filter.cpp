#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "commfield/filter.hpp"

using namespace commfield;

namespace {

// Whether the cell centre of (i, j) lies inside the disk (the filter's criterion).
bool in_disk(const Grid& g, int i, int j, double x, double y, double r) {
  const double dx = g.cx(i) - x, dy = g.cy(j) - y;
  return dx * dx + dy * dy < r * r;
}

double dist(const Grid& g, int i, int j, double x, double y) {
  return std::hypot(g.cx(i) - x, g.cy(j) - y);
}

}  // namespace

TEST(FusionFilter, StationaryRobotIsExact) {
  const Grid g(0.0, 0.0, 0.5, 40, 36);
  for (const Sensing& s : {Sensing::quartic(0.04, 5.0),
                           Sensing::table(5.0, {25.0, 12.0, 3.0, 0.0}, {0.0, -8.0, -6.0, -1.0})}) {
    const double P0 = 1.3, dt = 0.1, x = 10.3, y = 9.7;
    const int steps = 3000;
    FusionFilter f(g, P0);
    LocalAssessment local(g, P0);
    Disk disk(g, s);
    disk.place(g, x, y);
    Rng rng(11);
    const GridMap truth = GridMap::Constant(g.nx(), g.ny(), 2.0);
    for (int n = 0; n < steps; ++n) {
      f.observe(disk, dt, truth, rng);
      local.observe(disk, dt);
    }
    const GridMap P = f.P(), sh = f.s_hat(), PL = local.P();
    for (int i = 0; i < g.nx(); ++i)
      for (int j = 0; j < g.ny(); ++j) {
        if (in_disk(g, i, j, x, y, s.dmax())) {
          const double want = 1.0 / (1.0 / P0 + steps * s.psi(dist(g, i, j, x, y)) * dt);
          EXPECT_NEAR(P(i, j), want, 1e-12 * want) << i << "," << j;
          EXPECT_NEAR(PL(i, j), want, 1e-12 * want) << i << "," << j;
        } else {
          // Untouched, bit for bit.
          EXPECT_EQ(f.information()(i, j), 1.0 / P0);
          EXPECT_EQ(local.information()(i, j), 1.0 / P0);
          EXPECT_EQ(sh(i, j), 0.0);
        }
      }
    EXPECT_NEAR(f.sum_P(), P.sum(), 1e-12 * P.sum());
  }
}

TEST(FusionFilter, OverlappingRobotsAddInformation) {
  const Grid g(0.0, 0.0, 0.5, 30, 30);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  FusionFilter f(g, 1.0);
  Disk a(g, s), b(g, s);
  a.place(g, 6.0, 7.0);
  b.place(g, 9.1, 8.2);
  Rng rng(3);
  const GridMap truth = GridMap::Zero(g.nx(), g.ny());
  const int steps = 50;
  for (int n = 0; n < steps; ++n) {
    f.observe(a, 0.2, truth, rng);
    f.observe(b, 0.2, truth, rng);
  }
  const GridMap P = f.P();
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      const double w = s.psi(dist(g, i, j, 6.0, 7.0)) + s.psi(dist(g, i, j, 9.1, 8.2));
      const double want = 1.0 / (1.0 + steps * w * 0.2);
      EXPECT_NEAR(P(i, j), want, 1e-12 * want);
    }
}

TEST(FusionFilter, EstimateConvergesToTheField) {
  const Grid g(0.0, 0.0, 0.5, 30, 30);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  GridMap truth(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) truth(i, j) = std::sin(0.3 * g.cx(i)) + 0.5 * std::cos(0.2 * g.cy(j));
  FusionFilter f(g, 1.0);
  Disk disk(g, s);
  const double x = 7.4, y = 7.6;
  disk.place(g, x, y);
  Rng rng(99);
  auto error_in_core = [&] {
    // RMS error over the cells within 0.8 dmax (observed long enough), and max |error|/sqrt(P).
    const GridMap e = f.s_hat() - truth, P = f.P();
    double sq = 0.0, worst_z = 0.0;
    int n = 0;
    for (int i = 0; i < g.nx(); ++i)
      for (int j = 0; j < g.ny(); ++j)
        if (dist(g, i, j, x, y) < 4.0) {
          sq += e(i, j) * e(i, j);
          worst_z = std::max(worst_z, std::fabs(e(i, j)) / std::sqrt(P(i, j)));
          ++n;
        }
    return std::make_pair(std::sqrt(sq / n), worst_z);
  };
  for (int n = 0; n < 10; ++n) f.observe(disk, 0.1, truth, rng);
  const auto early = error_in_core();
  for (int n = 0; n < 20000; ++n) f.observe(disk, 0.1, truth, rng);
  const auto late = error_in_core();
  EXPECT_LT(late.first, 0.02);
  EXPECT_LT(late.first, 0.1 * early.first);
  EXPECT_LT(late.second, 5.0);  // errors consistent with the reported P
}

TEST(FusionFilter, EstimateVarianceMatchesP) {
  // With the true field drawn from the prior N(0, P0), s_hat - s is N(0, P) exactly: pooled
  // over cells and seeds, z = (s_hat - s) / sqrt(P) has mean 0 and variance 1.
  const Grid g(0.0, 0.0, 0.5, 24, 24);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  const double P0 = 2.0, x = 6.1, y = 5.9;
  Disk disk(g, s);
  disk.place(g, x, y);
  double sum = 0.0, sum2 = 0.0;
  long n = 0;
  // The same for a fixed field: mean I0 (0 - s) / I and variance (I - I0) / I^2.
  double fsum = 0.0, fsum2 = 0.0;
  const int seeds = 400;
  for (int seed = 0; seed < seeds; ++seed) {
    Rng prior(1000 + static_cast<std::uint64_t>(seed));
    GridMap truth(g.nx(), g.ny());
    for (int i = 0; i < g.nx(); ++i)
      for (int j = 0; j < g.ny(); ++j) truth(i, j) = std::sqrt(P0) * prior.normal();
    FusionFilter f(g, P0), ff(g, P0);
    Rng rng(static_cast<std::uint64_t>(seed));
    Rng rng2(static_cast<std::uint64_t>(seed) + 77777);
    const GridMap fixed = GridMap::Constant(g.nx(), g.ny(), 1.5);
    for (int k = 0; k < 20; ++k) {
      f.observe(disk, 0.05, truth, rng);
      ff.observe(disk, 0.05, fixed, rng2);
    }
    const GridMap e = f.s_hat() - truth, P = f.P(), fe = ff.s_hat() - fixed;
    const GridMap& I = ff.information();
    for (int i = 0; i < g.nx(); ++i)
      for (int j = 0; j < g.ny(); ++j) {
        if (!in_disk(g, i, j, x, y, 5.0)) continue;
        const double z = e(i, j) / std::sqrt(P(i, j));
        sum += z;
        sum2 += z * z;
        const double I0 = 1.0 / P0, mean = I0 * (0.0 - 1.5) / I(i, j);
        const double sd = std::sqrt((I(i, j) - I0)) / I(i, j);
        const double fz = (fe(i, j) - mean) / sd;
        fsum += fz;
        fsum2 += fz * fz;
        ++n;
      }
  }
  ASSERT_GT(n, 50000);
  EXPECT_NEAR(sum / n, 0.0, 4.0 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.0, 4.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(fsum / n, 0.0, 4.0 / std::sqrt(n));
  EXPECT_NEAR(fsum2 / n, 1.0, 4.0 * std::sqrt(2.0 / n));
}

TEST(FusionFilter, RegionSumTracksTheMask) {
  const Grid g(0.0, 0.0, 0.5, 30, 20);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  FusionFilter f(g, 1.0);
  BoolMap mask(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) mask(i, j) = (i + 2 * j) % 3 == 0;
  Disk disk(g, s);
  Rng rng(1);
  const GridMap truth = GridMap::Zero(g.nx(), g.ny());
  disk.place(g, 4.0, 4.0);
  for (int k = 0; k < 30; ++k) f.observe(disk, 0.1, truth, rng);
  f.set_region(mask);  // mid-run: recomputed from scratch
  double last = f.sum_P();
  for (int k = 0; k < 60; ++k) {
    disk.place(g, 4.0 + 0.1 * k, 5.0);
    f.observe(disk, 0.1, truth, rng);
    EXPECT_LE(f.sum_P(), last);
    last = f.sum_P();
  }
  const GridMap P = f.P();
  double want = 0.0;
  long count = 0;
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j)
      if (mask(i, j)) {
        want += P(i, j);
        ++count;
      }
  EXPECT_EQ(f.region_size(), count);
  EXPECT_NEAR(f.sum_P_region(), want, 1e-12 * want);
  EXPECT_NEAR(f.sum_P(), P.sum(), 1e-12 * P.sum());
  EXPECT_THROW(f.set_region(BoolMap::Constant(3, 1, true)), std::invalid_argument);
  EXPECT_THROW(FusionFilter(g, 0.0), std::invalid_argument);
}

TEST(FusionFilter, FreeSumTracksItsMaskAndLeavesTheOtherSumsAsTheyWere) {
  const Grid g(0.0, 0.0, 0.5, 30, 20);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  FusionFilter with(g, 1.0), without(g, 1.0);
  BoolMap region(g.nx(), g.ny()), free(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) {
      region(i, j) = (i + 2 * j) % 3 == 0;
      free(i, j) = !(i >= 10 && i < 16 && j >= 4 && j < 12);  // a "building"
    }
  with.set_region(region);
  without.set_region(region);
  EXPECT_EQ(with.free_size(), g.size());  // not set: every cell
  Disk disk(g, s);
  Rng ra(3), rb(3);
  GridMap truth(g.nx(), g.ny());
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j) truth(i, j) = std::sin(0.3 * i) + 0.1 * j;
  for (int k = 0; k < 40; ++k) {
    disk.place(g, 2.0 + 0.2 * k, 3.0 + 0.05 * k);
    with.observe(disk, 0.1, truth, ra);
    without.observe(disk, 0.1, truth, rb);
    if (k == 9) with.set_free(free);  // mid-run: recomputed from scratch
  }
  const GridMap P = with.P();
  double want = 0.0;
  long count = 0;
  for (int i = 0; i < g.nx(); ++i)
    for (int j = 0; j < g.ny(); ++j)
      if (free(i, j)) {
        want += P(i, j);
        ++count;
      }
  EXPECT_EQ(with.free_size(), count);
  EXPECT_LT(count, g.size());
  EXPECT_LT(want, static_cast<double>(count));  // some free cells were observed
  EXPECT_NEAR(with.sum_P_free(), want, 1e-12 * want);
  // The free sum is kept apart: the other sums and the maps are the same bit for bit.
  EXPECT_EQ(with.sum_P(), without.sum_P());
  EXPECT_EQ(with.sum_P_region(), without.sum_P_region());
  EXPECT_TRUE((with.P().array() == without.P().array()).all());
  EXPECT_EQ(without.sum_P_free(), without.sum_P());
  EXPECT_THROW(with.set_free(BoolMap::Constant(3, 1, true)), std::invalid_argument);
}

// The team's deferred assessments against one eager LocalAssessment per robot, observed at
// receive time: robots wandering (small steps and jumps, disks clipped at the edges), random
// deliveries and links, reads of a disk (its cells must agree) and of whole maps, batches of
// 1, 3 and 16 steps and the default. Order::Eager: bit for bit, every comparison exact. Order::Regrouped:
// every cell within 1e-12 of its value (relative), and the run itself reproducible bit for
// bit (a second team given the same inputs).
namespace {
void check_against_eager(LocalAssessments::Order order) {
  using Order = LocalAssessments::Order;
  const Grid g(0.0, 0.0, 0.5, 60, 52);
  const double side_x = 30.0, side_y = 26.0;
  const double rtol = order == Order::Eager ? 0.0 : 1e-12;
  double worst = 0.0;
  bool any_differs = false;
  auto same = [&](double got, double want) {
    const double rel = std::abs(got - want) / std::abs(want);
    worst = std::max(worst, rel);
    any_differs = any_differs || got != want;
    return rel <= rtol;
  };
  for (const Sensing& s : {Sensing::quartic(0.04, 5.0),
                           Sensing::table(3.0, {25.0, 12.0, 3.0, 0.0}, {0.0, -8.0, -6.0, -1.0})}) {
    for (int batch : {1, 3, 16, 0}) {  // 0: the default
      const int n = 7;
      const double P0 = 0.8, dt = 0.1;
      LocalAssessments team(g, P0, n, n, batch, order), twin(g, P0, n, n, batch, order);
      std::vector<LocalAssessment> eager(static_cast<std::size_t>(n), LocalAssessment(g, P0));
      std::vector<Disk> disks(static_cast<std::size_t>(n), Disk(g, s));
      Disk probe(g, s);
      Rng rng(static_cast<std::uint64_t>(100 + batch));
      std::vector<double> x(n), y(n);
      for (int k = 0; k < n; ++k) x[k] = side_x * rng.uniform(), y[k] = side_y * rng.uniform();
      std::size_t most_waiting = 0;
      long region_cells = 0;
      for (int step = 0; step < 400; ++step) {
        std::vector<int> delivered(n);
        for (int k = 0; k < n; ++k) {
          disks[k].place(g, x[k], y[k]);
          delivered[k] = rng.uniform() < 0.85;
        }
        team.begin_step();
        twin.begin_step();
        for (int j = 0; j < n; ++j)
          if (delivered[j]) team.post(j, disks[j]), twin.post(j, disks[j]);
        std::vector<int> link(n * n, 0);
        for (int a = 0; a < n; ++a) {
          link[a * n + a] = 1;
          for (int b = a + 1; b < n; ++b) link[a * n + b] = link[b * n + a] = rng.uniform() < 0.5;
        }
        for (int l = 0; l < n; ++l)
          for (int j = 0; j < n; ++j)
            if (delivered[j] && link[l * n + j]) {
              team.receive(l, j, dt);
              twin.receive(l, j, dt);
              eager[l].observe(disks[j], dt);
            }
        most_waiting = std::max(most_waiting, team.n_waiting());
        // Reads: each robot's own disk (the controller's), now and then a disk elsewhere and
        // a whole map.
        for (int l = 0; l < n; ++l) {
          const Disk* region = &disks[l];
          if (rng.uniform() < 0.1) {
            probe.place(g, side_x * rng.uniform(), side_y * rng.uniform());
            region = &probe;
          }
          const GridMap& got = team.information(l, *region);
          const GridMap& want = eager[l].information();
          const GridMap& again = twin.information(l, *region);
          for (const DiskRow& r : region->rows())
            for (int j = r.j0; j < r.j1; ++j) {
              ASSERT_TRUE(same(got(r.i, j), want(r.i, j)))
                  << "step " << step << " robot " << l << ": " << got(r.i, j) << " vs "
                  << want(r.i, j);
              ASSERT_EQ(got(r.i, j), again(r.i, j));
              ++region_cells;
            }
          if (rng.uniform() < 0.02) {
            const GridMap& all = team.information(l);
            for (long q = 0; q < all.size(); ++q)
              ASSERT_TRUE(same(all.data()[q], want.data()[q])) << "step " << step;
            ASSERT_TRUE(all.cwiseEqual(twin.information(l)).all());
          }
        }
        for (int k = 0; k < n; ++k) {  // move: mostly small steps, sometimes a jump
          const bool jump = rng.uniform() < 0.03;
          const double sx = jump ? side_x : 0.3, sy = jump ? side_y : 0.3;
          x[k] = std::clamp(x[k] + sx * (rng.uniform() - 0.5), 0.0, side_x);
          y[k] = std::clamp(y[k] + sy * (rng.uniform() - 0.5), 0.0, side_y);
        }
      }
      EXPECT_GT(region_cells, 0);
      if (batch > 1) {
        EXPECT_GT(most_waiting, static_cast<std::size_t>(n)) << "nothing deferred";
      }
      for (int l = 0; l < n; ++l) {
        const GridMap& all = team.information(l);
        for (long q = 0; q < all.size(); ++q)
          ASSERT_TRUE(same(all.data()[q], eager[l].information().data()[q])) << l;
        EXPECT_TRUE(all.cwiseEqual(twin.information(l)).all()) << l;
        EXPECT_TRUE(team.P(l).cwiseEqual(all.cwiseInverse()).all());
      }
      EXPECT_EQ(team.n_waiting(), 0u);
    }
  }
  if (order == Order::Regrouped) {
    // The sums were regrouped (else this test would not test the tolerance).
    EXPECT_TRUE(any_differs) << "regrouped sums equal the eager ones bit for bit everywhere";
    ::testing::Test::RecordProperty("worst_relative_difference", std::to_string(worst));
    std::printf("regrouped vs eager: largest relative difference %.3g\n", worst);
  }
}
}  // namespace

TEST(LocalAssessments, DeferredUpdatesEqualTheEagerOnesBitForBit) {
  check_against_eager(LocalAssessments::Order::Eager);
}

TEST(LocalAssessments, RegroupedUpdatesEqualTheEagerOnesTo1e12) {
  check_against_eager(LocalAssessments::Order::Regrouped);
}

TEST(LocalAssessments, OneMapRunsAtOnceAndRefusesPosts) {
  const Grid g(0.0, 0.0, 0.5, 20, 20);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  LocalAssessments one(g, 1.0, 1, 3);
  LocalAssessment eager(g, 1.0);
  Disk d(g, s);
  d.place(g, 4.0, 6.0);
  one.observe(0, d, 0.1);
  eager.observe(d, 0.1);
  EXPECT_EQ(one.map_of(2), 0);
  EXPECT_EQ(one.n_waiting(), 0u);
  EXPECT_TRUE(one.information(0).cwiseEqual(eager.information()).all());
  one.begin_step();
  EXPECT_THROW(one.post(0, d), std::logic_error);
  EXPECT_THROW(LocalAssessments(g, 1.0, 2, 2, -1), std::invalid_argument);
  EXPECT_THROW(LocalAssessments(g, -1.0, 2, 2), std::invalid_argument);
}

// What a deferred update needs: a disk posted this step, taken once per map, with one dt.
TEST(LocalAssessments, ReceiveRefusesWhatCannotWait) {
  const Grid g(0.0, 0.0, 0.5, 20, 20);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  Disk d(g, s);
  d.place(g, 4.0, 6.0);
  for (const auto order : {LocalAssessments::Order::Eager, LocalAssessments::Order::Regrouped}) {
    LocalAssessments team(g, 1.0, 3, 3, 4, order);
    team.begin_step();
    team.post(0, d);
    EXPECT_THROW(team.receive(1, 2, 0.1), std::logic_error);  // robot 2 posted nothing
    team.receive(1, 0, 0.1);
    team.begin_step();  // a new step: robot 0's disk of the last one is gone
    EXPECT_THROW(team.receive(1, 0, 0.1), std::logic_error);
    team.post(0, d);
    team.receive(1, 0, 0.1);
    if (order == LocalAssessments::Order::Regrouped) {
      EXPECT_THROW(team.receive(1, 0, 0.1), std::logic_error);  // twice
      EXPECT_THROW(team.receive(2, 0, 0.2), std::logic_error);  // another dt
    }
    EXPECT_EQ(team.n_waiting(), 2u);
    LocalAssessment eager(g, 1.0);
    eager.observe(d, 0.1);
    eager.observe(d, 0.1);
    const GridMap& got = team.information(1);
    for (long q = 0; q < got.size(); ++q)
      EXPECT_NEAR(got.data()[q], eager.information().data()[q], 1e-12 * eager.information().data()[q]);
    EXPECT_EQ(team.n_waiting(), 0u);
  }
}

// Regrouped keeps a quartic disk without occlusion as its rows and recomputes Psi when it is
// added: batches of one step, read whole (each map takes its senders' disks in index order,
// one at a time, as the eager order does), give the eager maps bit for bit, so the
// recomputed Psi is Disk::place's exactly.
TEST(LocalAssessments, RecomputedPsiIsTheDisksBitForBit) {
  const Grid g(0.3, -0.2, 0.5, 40, 36);
  const Sensing s = Sensing::quartic(0.04, 5.0);
  const int n = 4;
  LocalAssessments team(g, 0.7, n, n, 1, LocalAssessments::Order::Regrouped);
  std::vector<LocalAssessment> eager(static_cast<std::size_t>(n), LocalAssessment(g, 0.7));
  std::vector<Disk> disks(static_cast<std::size_t>(n), Disk(g, s));
  Rng rng(3);
  for (int step = 0; step < 60; ++step) {
    team.begin_step();
    for (int k = 0; k < n; ++k) {
      disks[k].place(g, 0.3 + 20.0 * rng.uniform(), -0.2 + 18.0 * rng.uniform());  // edges too
      team.post(k, disks[k]);
    }
    for (int l = 0; l < n; ++l)
      for (int j = 0; j < n; ++j)
        if (l == j || rng.uniform() < 0.6) {
          team.receive(l, j, 0.1);
          eager[l].observe(disks[j], 0.1);
        }
    for (int l = 0; l < n; ++l)
      ASSERT_TRUE(team.information(l).cwiseEqual(eager[l].information()).all()) << step;
  }
}

// Order::Regrouped against the straightforward computation of what it adds, bit for bit: a
// read of a region adds, sender by sender and then step by step, each waiting disk whose box
// meets the region's, I += Psi dt cell by cell; a whole-map read and the end of a batch add,
// sender by sender, a sender's waiting disks summed in step order (S = 0, S += Psi dt) on the
// box of its disks, then I += S over the box; or, for one disk or disks far apart (the box
// larger than twice their cells), disk by disk. Robots creep (summed groups, disks of the
// same and of different chunk layouts), sometimes jump (disks far apart), touch the edges;
// batches of 5 and 64 steps; the quartic (recomputed Psi) and a table (kept Psi).
TEST(LocalAssessments, RegroupedSumsAreTheStraightforwardOnesBitForBit) {
  using Box = std::array<int, 4>;  // i0, i1, j0, j1 inclusive
  struct Wait {
    int t;
    std::vector<DiskRow> rows;
    std::vector<double> psi;
    Box box;
    long cells;
  };
  auto box_of = [](const Disk& d) {
    Box b{1 << 30, -1, 1 << 30, -1};
    for (const DiskRow& r : d.rows())
      if (r.j1 > r.j0)
        b = {std::min(b[0], r.i), std::max(b[1], r.i), std::min(b[2], r.j0),
             std::max(b[3], r.j1 - 1)};
    return b;
  };
  auto meets = [](const Box& a, const Box& b) {
    return a[0] <= b[1] && b[0] <= a[1] && a[2] <= b[3] && b[2] <= a[3];
  };
  const Grid g(0.0, 0.0, 0.5, 70, 64);
  const double side_x = 35.0, side_y = 32.0, dt = 0.1, P0 = 0.6;
  long summed_groups = 0, disk_groups = 0, region_adds = 0;
  for (const Sensing& s : {Sensing::quartic(0.04, 5.0),
                           Sensing::table(3.0, {25.0, 12.0, 3.0, 0.0}, {0.0, -8.0, -6.0, -1.0})}) {
    for (const int batch : {5, 64}) {
      const int n = 6;
      LocalAssessments team(g, P0, n, n, batch, LocalAssessments::Order::Regrouped);
      std::vector<GridMap> want(static_cast<std::size_t>(n),
                                GridMap::Constant(g.nx(), g.ny(), 1.0 / P0));
      std::vector<std::vector<std::vector<Wait>>> waiting(
          static_cast<std::size_t>(n), std::vector<std::vector<Wait>>(static_cast<std::size_t>(n)));
      std::vector<Disk> disks(static_cast<std::size_t>(n), Disk(g, s));
      Rng rng(static_cast<std::uint64_t>(40 + batch));
      std::vector<double> x(n), y(n);
      for (int k = 0; k < n; ++k) x[k] = side_x * rng.uniform(), y[k] = side_y * rng.uniform();
      auto add_disk = [&](GridMap& I, const Wait& w) {
        long off = 0;
        for (const DiskRow& r : w.rows)
          for (int j = r.j0; j < r.j1; ++j)
            I(r.i, j) += w.psi[static_cast<std::size_t>(off++)] * dt;
      };
      auto add_all = [&](int m) {  // a whole-map read, or the end of a batch
        for (int j = 0; j < n; ++j) {
          auto& ws = waiting[static_cast<std::size_t>(m)][static_cast<std::size_t>(j)];
          if (ws.empty()) continue;
          Box u = ws[0].box;
          long cells = 0;
          for (const Wait& w : ws) {
            u = {std::min(u[0], w.box[0]), std::max(u[1], w.box[1]), std::min(u[2], w.box[2]),
                 std::max(u[3], w.box[3])};
            cells += w.cells;
          }
          const long area = static_cast<long>(u[1] - u[0] + 1) * (u[3] - u[2] + 1);
          if (ws.size() > 1 && area <= 2 * cells) {
            GridMap S = GridMap::Zero(g.nx(), g.ny());
            for (const Wait& w : ws) add_disk(S, w);
            for (int i = u[0]; i <= u[1]; ++i)
              for (int j = u[2]; j <= u[3]; ++j) want[static_cast<std::size_t>(m)](i, j) += S(i, j);
            ++summed_groups;
          } else {
            for (const Wait& w : ws) add_disk(want[static_cast<std::size_t>(m)], w);
            ++disk_groups;
          }
          ws.clear();
        }
      };
      int in_batch = 0;
      for (int step = 0; step < 3 * batch + 7; ++step) {
        if (in_batch == batch) {
          for (int m = 0; m < n; ++m) add_all(m);
          in_batch = 0;
        }
        team.begin_step();
        ++in_batch;
        for (int k = 0; k < n; ++k) {
          disks[k].place(g, x[k], y[k]);
          if (rng.uniform() < 0.9) {
            team.post(k, disks[k]);
            for (int l = 0; l < n; ++l)
              if (l == k || rng.uniform() < 0.6) {
                team.receive(l, k, dt);
                if (disks[k].n_cells() > 0) {
                  const Disk& d = disks[k];
                  waiting[static_cast<std::size_t>(l)][static_cast<std::size_t>(k)].push_back(
                      {step, std::vector<DiskRow>(d.rows().begin(), d.rows().end()),
                       std::vector<double>(d.psi(), d.psi() + d.n_cells()), box_of(d),
                       d.n_cells()});
                }
              }
          }
        }
        for (int l = 0; l < n; ++l) {
          if (rng.uniform() < 0.05) {  // a whole map
            add_all(l);
            ASSERT_TRUE(team.information(l).cwiseEqual(want[static_cast<std::size_t>(l)]).all())
                << step;
            continue;
          }
          // The robot's own disk: the waiting disks that reach it, sender by sender.
          const Box region = box_of(disks[l]);
          if (region[1] < region[0]) continue;
          for (int j = 0; j < n; ++j) {
            auto& ws = waiting[static_cast<std::size_t>(l)][static_cast<std::size_t>(j)];
            std::vector<Wait> keep;
            for (Wait& w : ws) {
              if (meets(w.box, region)) {
                add_disk(want[static_cast<std::size_t>(l)], w);
                ++region_adds;
              } else {
                keep.push_back(std::move(w));
              }
            }
            ws = std::move(keep);
          }
          const GridMap& got = team.information(l, disks[l]);
          for (const DiskRow& r : disks[l].rows())
            for (int j = r.j0; j < r.j1; ++j)
              ASSERT_EQ(got(r.i, j), want[static_cast<std::size_t>(l)](r.i, j)) << "step " << step;
        }
        for (int k = 0; k < n; ++k) {  // creep, sometimes jump
          const bool jump = rng.uniform() < 0.02;
          const double sx = jump ? side_x : 0.25, sy = jump ? side_y : 0.25;
          x[k] = std::clamp(x[k] + sx * (rng.uniform() - 0.5), 0.0, side_x);
          y[k] = std::clamp(y[k] + sy * (rng.uniform() - 0.5), 0.0, side_y);
        }
      }
      for (int m = 0; m < n; ++m) {
        add_all(m);
        ASSERT_TRUE(team.information(m).cwiseEqual(want[static_cast<std::size_t>(m)]).all()) << m;
      }
    }
  }
  EXPECT_GT(summed_groups, 50);
  EXPECT_GT(disk_groups, 10);
  EXPECT_GT(region_adds, 100);
}
