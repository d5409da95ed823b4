// The inverse from a Cholesky factor (lapack.hpp, private): the recursive triangular
// inverse below kSerialSize and dpotri above it, against Eigen's own solve of A X = I, and
// LAPACK's info for a singular triangle.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "lapack.hpp"

using commfield::Matrix;

namespace {

Matrix spd(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> z;
  Matrix b(n, n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) b(i, j) = z(rng);
  Matrix a = b * b.transpose() / n;
  a.diagonal().array() += 0.1;
  return a;
}

}  // namespace

class InverseFromCholesky : public ::testing::TestWithParam<int> {};

TEST_P(InverseFromCholesky, EqualsEigensSolve) {
  const int n = GetParam();
  const Matrix a = spd(n, 7u + static_cast<unsigned>(n));
  Matrix l = a;
  ASSERT_EQ(commfield::lapack::cholesky_lower(l), 0);
  Matrix upper_before = l.triangularView<Eigen::StrictlyUpper>();
  ASSERT_EQ(commfield::lapack::inverse_from_cholesky_lower(l), 0);
  const Matrix ref = a.llt().solve(Matrix::Identity(n, n));
  const Matrix got = l.triangularView<Eigen::Lower>();
  const Matrix want = ref.triangularView<Eigen::Lower>();
  EXPECT_LE((got - want).cwiseAbs().maxCoeff(), 1e-11 * ref.cwiseAbs().maxCoeff()) << "n = " << n;
  // The strict upper triangle is left as it was (callers mirror the lower one themselves).
  EXPECT_EQ(Matrix(l.triangularView<Eigen::StrictlyUpper>()), upper_before);
}

// 1..32: the unblocked base; 33..499: the recursion (odd and even halves); >= 500: dpotri.
INSTANTIATE_TEST_SUITE_P(Sizes, InverseFromCholesky,
                         ::testing::Values(1, 2, 31, 32, 33, 64, 65, 127, 200, 257, 499, 500, 611));

TEST(TriangularInverseRecursive, ReportsTheZeroDiagonalEntryAsLapackDoes) {
  for (int n : {20, 70, 300}) {
    for (int k : {0, n / 3, n - 1}) {
      Matrix l = spd(n, 3u).llt().matrixL();
      l(k, k) = 0.0;
      EXPECT_EQ(commfield::lapack::triangular_inverse_recursive(l.data(), n, n), k + 1)
          << "n = " << n << ", zero at " << k;
    }
  }
}
