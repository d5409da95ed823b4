#pragma once
/// @brief Eigen-aware near-asserts for GoogleTest that print where and by how much two
/// arrays differ:
///   EXPECT_MATRIX_NEAR(a, b, tol)      |a_ij - b_ij| <= tol
///   EXPECT_MATRIX_RELNEAR(a, b, rtol)  |a_ij - b_ij| <= rtol * max(1, |b_ij|)
/// (and the ASSERT_ forms). Shapes must agree; a NaN anywhere is a failure.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

namespace commfield::testing {

/// @brief Compares two dense Eigen expressions entry by entry; `rel` scales the tolerance by
/// max(1, |b_ij|).
template <typename A, typename B>
::testing::AssertionResult matrix_near(const char* a_expr, const char* b_expr,
                                       const char* tol_expr, const Eigen::DenseBase<A>& a_in,
                                       const Eigen::DenseBase<B>& b_in, double tol, bool rel) {
  const Eigen::MatrixXd a = a_in.derived().template cast<double>().matrix();
  const Eigen::MatrixXd b = b_in.derived().template cast<double>().matrix();
  if (a.rows() != b.rows() || a.cols() != b.cols()) {
    return ::testing::AssertionFailure()
           << a_expr << " is " << a.rows() << "x" << a.cols() << " but " << b_expr << " is "
           << b.rows() << "x" << b.cols();
  }
  Eigen::Index bad = 0, wi = 0, wj = 0;
  double worst = -1.0;  // largest |a - b| / allowed
  std::ostringstream list;
  list << std::setprecision(17);
  constexpr Eigen::Index kShown = 8;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
      const double d = std::abs(a(i, j) - b(i, j));
      const double allowed = rel ? tol * std::max(1.0, std::abs(b(i, j))) : tol;
      const double ratio = std::isnan(d) ? std::numeric_limits<double>::infinity() : d / allowed;
      if (ratio > worst) {
        worst = ratio;
        wi = i;
        wj = j;
      }
      if (!(d <= allowed)) {
        if (bad < kShown)
          list << "\n  (" << i << ", " << j << "): " << a(i, j) << " vs " << b(i, j)
               << ", diff " << d << " > " << allowed;
        ++bad;
      }
    }
  if (bad == 0) return ::testing::AssertionSuccess();
  auto fail = ::testing::AssertionFailure();
  fail << std::setprecision(17) << a_expr << " and " << b_expr << " differ by more than "
       << (rel ? "rtol " : "tol ") << tol_expr << " = " << tol << " in " << bad << " of "
       << a.size() << " entries; worst at (" << wi << ", " << wj << "): " << a(wi, wj)
       << " vs " << b(wi, wj) << " (diff " << std::abs(a(wi, wj) - b(wi, wj)) << ")"
       << list.str();
  if (bad > kShown) fail << "\n  ... " << bad - kShown << " more";
  if (a.size() <= 36) {
    const Eigen::IOFormat fmt(10, 0, ", ", "\n    ", "[", "]");
    fail << "\n  " << a_expr << " =\n    " << a.format(fmt) << "\n  " << b_expr << " =\n    "
         << b.format(fmt) << "\n  diff =\n    " << (a - b).format(fmt);
  }
  return fail;
}

template <typename A, typename B>
::testing::AssertionResult matrix_near_abs(const char* ae, const char* be, const char* te,
                                           const Eigen::DenseBase<A>& a,
                                           const Eigen::DenseBase<B>& b, double tol) {
  return matrix_near(ae, be, te, a, b, tol, false);
}

template <typename A, typename B>
::testing::AssertionResult matrix_near_rel(const char* ae, const char* be, const char* te,
                                           const Eigen::DenseBase<A>& a,
                                           const Eigen::DenseBase<B>& b, double tol) {
  return matrix_near(ae, be, te, a, b, tol, true);
}

}  // namespace commfield::testing

#define EXPECT_MATRIX_NEAR(a, b, tol) \
  EXPECT_PRED_FORMAT3(::commfield::testing::matrix_near_abs, a, b, tol)
#define ASSERT_MATRIX_NEAR(a, b, tol) \
  ASSERT_PRED_FORMAT3(::commfield::testing::matrix_near_abs, a, b, tol)
#define EXPECT_MATRIX_RELNEAR(a, b, rtol) \
  EXPECT_PRED_FORMAT3(::commfield::testing::matrix_near_rel, a, b, rtol)
#define ASSERT_MATRIX_RELNEAR(a, b, rtol) \
  ASSERT_PRED_FORMAT3(::commfield::testing::matrix_near_rel, a, b, rtol)
