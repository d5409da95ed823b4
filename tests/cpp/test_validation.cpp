// The argument checks shared by the core: what they accept and the messages they give.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "commfield/channel.hpp"
#include "commfield/validation.hpp"
#include "messages.hpp"

using namespace commfield;
using commfield::testing::invalid_argument_message;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

TEST(Validation, Scalars) {
  EXPECT_NO_THROW(require_positive("a", 1e-300));
  EXPECT_EQ(invalid_argument_message([] { require_positive("a", 0.0); }), "a must be a finite positive number, got 0");
  EXPECT_EQ(invalid_argument_message([] { require_positive("a", kInf); }), "a must be a finite positive number, got inf");
  EXPECT_NO_THROW(require_nonnegative("b", 0.0));
  EXPECT_EQ(invalid_argument_message([] { require_nonnegative("b", -1.0); }),
            "b must be a finite non-negative number, got -1");
  EXPECT_EQ(invalid_argument_message([] { require_nonnegative("b", kNaN); }),
            "b must be a finite non-negative number, got nan");
  EXPECT_NO_THROW(require_finite("c", -1e300));
  EXPECT_EQ(invalid_argument_message([] { require_finite("c", -kInf); }), "c must be finite, got -inf");
  EXPECT_NO_THROW(require_at_least_one("n", 1));
  EXPECT_EQ(invalid_argument_message([] { require_at_least_one("n", std::int64_t{0}); }), "n must be an integer >= 1, got 0");
}

TEST(Validation, Arrays) {
  Points p = Points::Zero(3, 2);
  EXPECT_NO_THROW(require_finite(PointsRef(p), "X"));
  p(2, 1) = kNaN;
  EXPECT_EQ(invalid_argument_message([&] { require_finite(PointsRef(p), "X"); }), "X must be finite; row 2 is (0, nan)");
  GridMap m = GridMap::Zero(2, 3);
  EXPECT_NO_THROW(require_finite_map(m, "s"));
  m(1, 2) = kInf;
  EXPECT_EQ(invalid_argument_message([&] { require_finite_map(m, "s"); }), "s must be finite; entry [1, 2] is inf");
  Vector y = Vector::Zero(3);
  EXPECT_NO_THROW(require_samples(Points::Zero(3, 2), y, 3, "learning"));
  EXPECT_EQ(invalid_argument_message([&] { require_samples(Points::Zero(2, 2), y, 1, "kriging"); }),
            "X has 2 rows but y has 3 values");
  EXPECT_EQ(invalid_argument_message([&] { require_samples(Points::Zero(3, 2), y, 4, "learning"); }),
            "learning needs at least 4 samples, got 3");
}

TEST(Validation, GridShapeIsTheOneShapeCheck) {
  const Grid g(0.0, 0.0, 1.0, 4, 3);
  EXPECT_NO_THROW(require_grid_shape(GridMap::Zero(4, 3), g, "lambda_bar"));
  EXPECT_NO_THROW(require_grid_shape(BoolMap::Constant(4, 3, true), g, "mask"));
  EXPECT_EQ(invalid_argument_message([&] { require_grid_shape(GridMap::Zero(3, 4), g, "lambda_bar"); }),
            "lambda_bar must have the grid's shape (4, 3), got (3, 4)");
  EXPECT_EQ(invalid_argument_message([&] { require_grid_shape(0, 3, g, "mask"); }),
            "mask must have the grid's shape (4, 3), got (0, 3)");
}

TEST(Validation, PointsAndHeights) {
  EXPECT_NO_THROW(require_point("xi", -1e150, 1e150));
  EXPECT_EQ(invalid_argument_message([] { require_point("xi", kNaN, 5.0); }),
            "xi must be a finite point, got (nan, 5)");
  EXPECT_EQ(invalid_argument_message([] { require_point("xi", 1.0, -kInf); }),
            "xi must be a finite point, got (1, -inf)");
  EXPECT_EQ(invalid_argument_message([] { require_point("xi", 1e200, 0.0); }),
            "xi must be a point within +-1e+150 m of the origin, got (1e+200, 0)");
  Points p = Points::Zero(3, 2);
  EXPECT_NO_THROW(require_points(PointsRef(p), "Q"));
  p(1, 0) = kInf;
  EXPECT_EQ(invalid_argument_message([&] { require_points(PointsRef(p), "Q"); }), "Q must be finite; row 1 is (inf, 0)");
  p(1, 0) = -2e150;
  EXPECT_EQ(invalid_argument_message([&] { require_points(PointsRef(p), "Q"); }),
            "Q must lie within +-1e+150 m of the origin; row 1 is (-2e+150, 0)");
  EXPECT_NO_THROW(require_height("h", 0.0));
  EXPECT_NO_THROW(require_height("h", kMaxHeight));
  EXPECT_EQ(invalid_argument_message([] { require_height("h", 1e154); }), "h must be a finite number in [0, 1e+150] m, got 1e+154");
  EXPECT_EQ(invalid_argument_message([] { require_height("h", kNaN); }), "h must be a finite number in [0, 1e+150] m, got nan");
  // Samples of absurd size are named with the range allowed.
  Vector y = Vector::Constant(3, 1.0);
  y(2) = -1e200;
  EXPECT_EQ(invalid_argument_message([&] { require_samples(Points::Zero(3, 2), y, 1, "kriging"); }),
            "samples y must be SNR values within +-1e+150 dB; entry 2 is -1e+200");
}

TEST(Validation, BasePositionAndHeight) {
  EXPECT_NO_THROW((Base{1.0, 2.0, 0.5}.validate()));
  EXPECT_EQ(invalid_argument_message([] { Base{kNaN, 2.0, 0.5}.validate(); }), "base position must be a finite point, got (nan, 2)");
  EXPECT_EQ(invalid_argument_message([] { Base{1.0, 2.0, 1e300}.validate(); }),
            "base_height must be a finite number in [0, 1e+150] m, got 1e+300");
  // With height 0 the path loss is log(0) at the base: points there are refused.
  const Base b{1.0, 2.0, 0.0};
  Points p(2, 2);
  p << 3.0, 4.0, 1.0, 2.0;
  EXPECT_EQ(invalid_argument_message([&] { b.check_points(PointsRef(p), "Q"); }),
            "Q row 1 = (1, 2) is at the base antenna (1, 2) of height 0: the path-loss trend -10 n_PL log10(distance) "
            "is undefined at distance 0; use a positive base_height or leave out that point");
  EXPECT_NO_THROW((Base{1.0, 2.0, 0.5}.check_points(PointsRef(p), "Q")));
}
