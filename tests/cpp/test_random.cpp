#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "commfield/random.hpp"

using commfield::Rng;

TEST(Random, XoshiroReferenceOutput) {
  // xoshiro256++ from the state {1, 2, 3, 4}: rotl(1 + 4, 23) + 1 = 5 * 2^23 + 1.
  Rng r = Rng::from_state({1, 2, 3, 4});
  EXPECT_EQ(r.next(), 41943041ULL);
  // The state update of the reference algorithm after one call.
  const auto s = r.state();
  EXPECT_EQ(s[0], 7ULL);   // s0 ^= s3' where s3' = 4 ^ 2 = 6, s0 = 1 ^ 6
  EXPECT_EQ(s[1], 0ULL);   // s1 ^= s2' with s2' = 3 ^ 1 = 2: 2 ^ 2
  EXPECT_EQ(s[2], 2ULL ^ (2ULL << 17));
  EXPECT_EQ(s[3], (6ULL << 45) | (6ULL >> 19));
  EXPECT_THROW(Rng::from_state({0, 0, 0, 0}), std::invalid_argument);
}

TEST(Random, SeedFixesTheStream) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int k = 0; k < 100; ++k) {
    const auto x = a.next();
    EXPECT_EQ(x, b.next());
    differs = differs || x != c.next();
  }
  EXPECT_TRUE(differs);
  Rng d(7), e(7);
  std::vector<double> v(1000);
  d.fill_normal(v.data(), v.size());
  for (double x : v) EXPECT_EQ(x, e.normal());
}

TEST(Random, UniformInUnitInterval) {
  Rng r(1);
  double lo = 1.0, hi = 0.0, sum = 0.0;
  const int n = 200000;
  for (int k = 0; k < n; ++k) {
    const double u = r.uniform();
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    sum += u;
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(sum / n, 0.5, 5.0 * std::sqrt(1.0 / 12.0 / n));
}

TEST(Random, NormalMatchesTheGaussianLaw) {
  Rng r(2024);
  const int n = 1000000;
  std::vector<double> x(n);
  r.fill_normal(x.data(), x.size());
  double m = 0.0, m2 = 0.0, m4 = 0.0;
  long beyond_R = 0, beyond_4 = 0;
  for (double v : x) {
    m += v;
    m2 += v * v;
    m4 += v * v * v * v;
    beyond_R += std::fabs(v) > 3.442619855899;
    beyond_4 += std::fabs(v) > 4.0;
  }
  m /= n;
  m2 /= n;
  m4 /= n;
  EXPECT_NEAR(m, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(m2, 1.0, 5.0 * std::sqrt(2.0 / n));
  EXPECT_NEAR(m4, 3.0, 5.0 * std::sqrt(96.0 / n));
  // The ziggurat's tail (beyond R) and far tail have the Gaussian frequencies (5 sigma).
  const double pR = std::erfc(3.442619855899 / std::sqrt(2.0)), p4 = std::erfc(4.0 / std::sqrt(2.0));
  EXPECT_NEAR(beyond_R, n * pR, 5.0 * std::sqrt(n * pR));
  EXPECT_NEAR(beyond_4, n * p4, 5.0 * std::sqrt(n * p4));
  // Kolmogorov-Smirnov against Phi(x): sqrt(n) D < 1.95 holds with probability 0.999.
  std::sort(x.begin(), x.end());
  double D = 0.0;
  for (int k = 0; k < n; ++k) {
    const double F = 0.5 * std::erfc(-x[static_cast<std::size_t>(k)] / std::sqrt(2.0));
    D = std::max({D, F - static_cast<double>(k) / n, static_cast<double>(k + 1) / n - F});
  }
  EXPECT_LT(std::sqrt(static_cast<double>(n)) * D, 1.95);
}
