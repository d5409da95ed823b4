// The robot-robot links: the four kinds, the draw's use of the generator, the checks.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <memory>

#include "commfield/links.hpp"
#include "messages.hpp"

using namespace commfield;
using commfield::testing::invalid_argument_message;

namespace {

LinkConfig config(const char* kind) {
  LinkConfig c;
  c.kind = kind;
  return c;
}

// A fading link with gain K - 10 n log10(d) = 60 - 20 log10(d) dB, shadowing sigma, and a
// threshold.
LinkConfig fading_config(double sigma, double threshold) {
  LinkConfig c = config("fading");
  c.K = 60.0;
  c.n = 2.0;
  c.sigma = sigma;
  c.threshold = threshold;
  return c;
}

// Robots on a line at x = 0, 6, 25 and 31 m.
Points line() {
  Points p(4, 2);
  p << 0.0, 0.0, 6.0, 0.0, 25.0, 0.0, 31.0, 0.0;
  return p;
}

// A wall 8 m tall at x in [10, 11), y in [0, 10) on a 20 m x 20 m grid of 0.5 m cells; the
// robots' antennas at 1.5 m.
std::shared_ptr<const Obstacles> wall() {
  const Grid g(0.0, 0.0, 0.5, 40, 40);
  GridMap h = GridMap::Zero(40, 40);
  h.block(20, 0, 2, 20).setConstant(8.0);
  return std::make_shared<const Obstacles>(g, h, 1.5);
}

// Robots 0-1 across the wall (6 m apart), 2-3 the same distance apart beside it (y = 15 m).
Points around_the_wall() {
  Points p(4, 2);
  p << 7.1, 4.3, 13.1, 4.3, 7.1, 15.3, 13.1, 15.3;
  return p;
}

bool symmetric_with_self_links(const LinkModel& l) {
  for (int a = 0; a < l.n_robots(); ++a) {
    if (!l.linked(a, a)) return false;
    for (int b = 0; b < l.n_robots(); ++b)
      if (l.linked(a, b) != l.linked(b, a)) return false;
  }
  return true;
}

}  // namespace

TEST(LinkModel, AlwaysAndNeverAreFixed) {
  LinkModel always(config("always"), 3), never(config("never"), 3);
  EXPECT_EQ(always.kind(), LinkModel::Kind::Always);
  EXPECT_EQ(never.kind(), LinkModel::Kind::Never);
  EXPECT_FALSE(always.varies());
  EXPECT_FALSE(never.varies());
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      EXPECT_TRUE(always.linked(a, b));
      EXPECT_EQ(never.linked(a, b), a == b);
    }
  // Drawing changes nothing and uses no random numbers.
  Rng rng(3), copy(3);
  always.draw(Points::Constant(3, 2, 1e6), rng);
  never.draw(Points::Zero(3, 2), rng);
  EXPECT_EQ(rng.state(), copy.state());
  EXPECT_TRUE(always.linked(0, 2));
  EXPECT_FALSE(never.linked(0, 2));
}

TEST(LinkModel, DiskLinksWithinTheRadius) {
  LinkConfig c = config("disk");
  c.radius = 6.0;
  LinkModel disk(c, 4);
  EXPECT_TRUE(disk.varies());
  Rng rng(1), copy(1);
  disk.draw(line(), rng);
  EXPECT_EQ(rng.state(), copy.state());
  EXPECT_TRUE(symmetric_with_self_links(disk));
  EXPECT_TRUE(disk.linked(0, 1));   // 6 m: on the radius
  EXPECT_TRUE(disk.linked(2, 3));
  EXPECT_FALSE(disk.linked(1, 2));  // 19 m
  EXPECT_FALSE(disk.linked(0, 3));
  Points far = line();
  far(1, 0) = 6.5;
  disk.draw(far, rng);
  EXPECT_FALSE(disk.linked(0, 1));
}

TEST(LinkModel, FadingDrawsOneNormalPerPairInOrder) {
  LinkConfig c = fading_config(5.0, 40.0);  // the mean gain reaches it at 10 m
  LinkModel fading(c, 4);
  Rng rng(42), ref(42);
  const Points p = line();
  fading.draw(p, rng);
  EXPECT_TRUE(symmetric_with_self_links(fading));
  for (int a = 0; a < 4; ++a)
    for (int b = a + 1; b < 4; ++b) {
      const double d = std::abs(p(a, 0) - p(b, 0));
      const double gain = c.K - 10.0 * c.n * std::log10(d) + c.sigma * ref.normal();
      EXPECT_EQ(fading.linked(a, b), gain >= c.threshold) << a << "-" << b;
    }
  EXPECT_EQ(rng.state(), ref.state());  // 6 pairs, 6 normals
  // Without spread it is the disk of the mean gain.
  c.sigma = 0.0;
  LinkModel fixed(c, 4);
  LinkConfig dc = config("disk");
  dc.radius = 10.0;
  LinkModel disk(dc, 4);
  fixed.draw(p, rng);
  disk.draw(p, rng);
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) EXPECT_EQ(fixed.linked(a, b), disk.linked(a, b));
}

TEST(LinkModel, BadConfigNamesTheField) {
  auto message = [](const LinkConfig& c) { return invalid_argument_message([&] { c.validate(); }); };
  EXPECT_EQ(message(config("sometimes")).rfind("link_kind", 0), 0u);
  EXPECT_THROW(LinkModel::kind_of("disc"), std::invalid_argument);
  EXPECT_THROW(LinkModel(config("always"), 0), std::invalid_argument);
  LinkConfig c = config("disk");
  c.radius = 0.0;
  EXPECT_EQ(message(c).rfind("link_radius", 0), 0u);
  c.kind = "always";  // the radius only matters for disks
  EXPECT_NO_THROW(c.validate());
  c = config("fading");
  c.sigma = -1.0;
  EXPECT_EQ(message(c).rfind("link_sigma", 0), 0u);
  c.sigma = 1.0;
  c.K = NAN;
  EXPECT_EQ(message(c).rfind("link_K", 0), 0u);
}

TEST(LinkModel, AmongObstaclesADiskLinkNeedsLineOfSight) {
  LinkConfig c = config("disk");
  c.radius = 8.0;
  LinkModel free_space(c, 4), walls(c, 4);
  walls.set_obstacles(wall(), Radio{});
  EXPECT_EQ(walls.obstacles()->grid().nx(), 40);
  const Points p = around_the_wall();
  Rng rng(5), copy(5);
  free_space.draw(p, rng);
  walls.draw(p, rng);
  EXPECT_EQ(rng.state(), copy.state());  // no random numbers
  EXPECT_TRUE(symmetric_with_self_links(walls));
  EXPECT_TRUE(free_space.linked(0, 1));
  EXPECT_FALSE(walls.linked(0, 1));  // across the wall
  EXPECT_TRUE(walls.linked(2, 3));   // beside it, the same distance
  EXPECT_FALSE(walls.linked(0, 2));  // 11 m: beyond the radius either way
  EXPECT_FALSE(free_space.linked(0, 2));
}

TEST(LinkModel, AmongObstaclesAFadingLinkLosesTheDiffractionLoss) {
  const LinkConfig c = fading_config(4.0, 30.0);
  const std::shared_ptr<const Obstacles> obs = wall();
  const Radio radio{};
  LinkModel free_space(c, 4), walls(c, 4);
  walls.set_obstacles(obs, radio);
  const Points p = around_the_wall();
  // The loss across the wall is large; beside it there is none; it is the same both ways
  // and the path's loss with robot a as a base of height 0.
  const double loss = obs->between(p(0, 0), p(0, 1), p(1, 0), p(1, 1), radio).diffraction_db;
  EXPECT_GT(loss, 20.0);
  EXPECT_NEAR(obs->between(p(1, 0), p(1, 1), p(0, 0), p(0, 1), radio).diffraction_db, loss,
              1e-9 * loss);
  EXPECT_EQ(obs->path(Base{p(0, 0), p(0, 1), 0.0}, p(1, 0), p(1, 1), radio).diffraction_db, loss);
  EXPECT_EQ(obs->between(p(2, 0), p(2, 1), p(3, 0), p(3, 1), radio).diffraction_db, 0.0);
  EXPECT_FALSE(obs->between(p(0, 0), p(0, 1), p(1, 0), p(1, 1), radio, false).los);
  // Over many steps: the same draws as in free space, pairs in order; every link is the
  // free-space gain minus the pair's loss against the threshold.
  Rng a(11), b(11), ref(11);
  int n_free = 0, n_walls = 0;
  for (int step = 0; step < 400; ++step) {
    free_space.draw(p, a);
    walls.draw(p, b);
    EXPECT_TRUE(symmetric_with_self_links(walls));
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) {
        const double d = std::hypot(p(i, 0) - p(j, 0), p(i, 1) - p(j, 1));
        const double l = obs->between(p(i, 0), p(i, 1), p(j, 0), p(j, 1), radio).diffraction_db;
        const double gain = c.K - 10.0 * c.n * std::log10(d) + c.sigma * ref.normal();
        EXPECT_EQ(free_space.linked(i, j), gain >= c.threshold);
        EXPECT_EQ(walls.linked(i, j), gain - l >= c.threshold);
      }
    n_free += free_space.linked(0, 1);
    n_walls += walls.linked(0, 1);
  }
  EXPECT_EQ(a.state(), ref.state());
  EXPECT_EQ(b.state(), ref.state());
  EXPECT_GT(n_free, 350);  // 6 m in free space: linked nearly always (mean gain 44 dB)
  EXPECT_LT(n_walls, 50);  // across the wall: rarely
}

TEST(LinkModel, SetObstaclesChecksItsArguments) {
  LinkModel l(config("fading"), 2);
  EXPECT_THROW(l.set_obstacles(nullptr, Radio{}), std::invalid_argument);
  Radio bad;
  bad.frequency = -1.0;
  EXPECT_THROW(l.set_obstacles(wall(), bad), std::invalid_argument);
  EXPECT_EQ(l.obstacles(), nullptr);
  const auto obs = wall();
  EXPECT_THROW(obs->between(-1.0, 3.0, 5.0, 5.0, Radio{}), std::invalid_argument);
}

// Many pairs over many steps, among them pairs right at the threshold's distance: every link
// is the straightforward gain K - 10 n log10(max(d, 1e-3)) + sigma N(0, 1) >= threshold,
// pairs in order, bit for bit (the draw decides most pairs with a cheaper log10 first).
TEST(LinkModel, FadingLinksEqualTheStraightforwardGainEverywhere) {
  for (const double sigma : {4.0, 0.0}) {
    const LinkConfig c = fading_config(sigma, 25.0);  // the mean gain reaches it at 10^(35/20) m
    const int n = 40;
    LinkModel fading(c, n);
    Rng rng(7), ref(7), where(8);
    const double edge = std::pow(10.0, 35.0 / 20.0);
    long n_linked = 0, n_pairs = 0;
    for (int step = 0; step < 60; ++step) {
      Points p(n, 2);
      for (int k = 0; k < n; ++k) p.row(k) << 200.0 * where.uniform(), 200.0 * where.uniform();
      // Robot 1 at the threshold's distance from robot 0, give or take an ulp or two; robots
      // 2 and 3 on top of each other (d = 0 counts as 1 mm).
      const double d = std::nextafter(edge, step % 3 == 0 ? 0.0 : step % 3 == 1 ? 1e9 : edge);
      p.row(1) << p(0, 0) + d, p(0, 1);
      p.row(3) = p.row(2);
      fading.draw(p, rng);
      EXPECT_TRUE(symmetric_with_self_links(fading));
      for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b) {
          const double dx = p(a, 0) - p(b, 0), dy = p(a, 1) - p(b, 1);
          const double dist = std::max(std::sqrt(dx * dx + dy * dy), 1e-3);
          const double gain = c.K - 10.0 * c.n * std::log10(dist) + c.sigma * ref.normal();
          ASSERT_EQ(fading.linked(a, b), gain >= c.threshold)
              << "step " << step << " pair " << a << "-" << b << " gain " << gain;
          n_linked += gain >= c.threshold;
          ++n_pairs;
        }
      EXPECT_EQ(rng.state(), ref.state());
    }
    EXPECT_GT(n_linked, n_pairs / 20);  // both answers occur often
    EXPECT_LT(n_linked, n_pairs - n_pairs / 20);
  }
}

// A team of more than 64 robots (rows of several words): linked() and for_each_linked() give
// the straightforward gain's links, for_each_linked() each linked robot once, in order (the
// robot itself among them), the kernel's shared observations read them so.
TEST(LinkModel, ManyRobotsListTheirLinksInOrder) {
  const LinkConfig c = fading_config(4.0, 25.0);
  for (const int n : {64, 65, 130}) {
    LinkModel fading(c, n);
    Rng rng(11), ref(11), where(12);
    long n_linked = 0, n_pairs = 0;
    for (int step = 0; step < 5; ++step) {
      Points p(n, 2);
      for (int k = 0; k < n; ++k) p.row(k) << 300.0 * where.uniform(), 300.0 * where.uniform();
      fading.draw(p, rng);
      std::vector<std::vector<int>> want(static_cast<std::size_t>(n));
      for (int a = 0; a < n; ++a) want[static_cast<std::size_t>(a)].push_back(a);
      for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b) {
          const double dx = p(a, 0) - p(b, 0), dy = p(a, 1) - p(b, 1);
          const double dist = std::max(std::sqrt(dx * dx + dy * dy), 1e-3);
          const double gain = c.K - 10.0 * c.n * std::log10(dist) + c.sigma * ref.normal();
          ASSERT_EQ(fading.linked(a, b), gain >= c.threshold) << n << ": " << a << "-" << b;
          ASSERT_EQ(fading.linked(b, a), gain >= c.threshold) << n << ": " << b << "-" << a;
          if (gain >= c.threshold) {
            want[static_cast<std::size_t>(a)].push_back(b);
            want[static_cast<std::size_t>(b)].push_back(a);
            ++n_linked;
          }
          ++n_pairs;
        }
      for (int a = 0; a < n; ++a) {
        std::vector<int> got;
        fading.for_each_linked(a, [&](int b) { got.push_back(b); });
        std::vector<int>& w = want[static_cast<std::size_t>(a)];
        std::sort(w.begin(), w.end());
        ASSERT_EQ(got, w) << n << ": robot " << a;
      }
    }
    EXPECT_GT(n_linked, n_pairs / 20);
    EXPECT_LT(n_linked, n_pairs - n_pairs / 20);
  }
  LinkModel always(config("always"), 70), never(config("never"), 70);
  std::vector<int> all, self;
  always.for_each_linked(69, [&](int b) { all.push_back(b); });
  never.for_each_linked(69, [&](int b) { self.push_back(b); });
  EXPECT_EQ(all.size(), 70u);
  EXPECT_EQ(all.back(), 69);
  EXPECT_EQ(self, std::vector<int>{69});
}
