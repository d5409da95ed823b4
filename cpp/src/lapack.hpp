#pragma once
// Private: the LAPACK routines the dense path needs (provided by OpenBLAS).
#include <omp.h>

#include <cstddef>

#include "commfield/types.hpp"

extern "C" {
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dpotri_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dtrtri_(const char* uplo, const char* diag, const int* n, double* a, const int* lda, int* info);
void dtrti2_(const char* uplo, const char* diag, const int* n, double* a, const int* lda, int* info);
void dlauum_(const char* uplo, const int* n, double* a, const int* lda, int* info);
}
// dtrmm_ is declared by Eigen's BLAS interface (EIGEN_USE_BLAS).

namespace commfield::lapack {

/// Limits the OpenMP (and so OpenBLAS) threads of the calling thread for a scope: small
/// factorisations run faster on one thread than with threads woken for them.
class ScopedThreads {
 public:
  explicit ScopedThreads(bool single) : saved_(omp_get_max_threads()), active_(single) {
    if (active_) omp_set_num_threads(1);
  }
  ~ScopedThreads() {
    if (active_) omp_set_num_threads(saved_);
  }
  ScopedThreads(const ScopedThreads&) = delete;
  ScopedThreads& operator=(const ScopedThreads&) = delete;

 private:
  int saved_;
  bool active_;
};

/// Matrices smaller than this are factorised on one thread.
inline constexpr Eigen::Index kSerialSize = 500;

/// Lower Cholesky factor in place (upper triangle left as is). Returns LAPACK's info:
/// 0 on success, k > 0 if the leading minor of order k is not positive definite.
inline int cholesky_lower(Matrix& a) {
  const int n = static_cast<int>(a.rows());
  int info = 0;
  const char uplo = 'L';
  dpotrf_(&uplo, &n, a.data(), &n, &info);
  return info;
}

/// The inverse of the n x n lower triangle at `a` (leading dimension ld) in place, by
/// halves: inv([A 0; B C]) = [inv(A) 0; -inv(C) B inv(A) inv(C)], the off-diagonal block
/// by two triangular products (Level 3), unblocked below 32. For the small matrices of
/// the likelihood's search, where OpenBLAS's dtrtri runs Level 2 code: 1.8x faster at
/// n = 200 (one thread). The diagonal must be nonzero (triangular_inverse_recursive checks).
inline void triangular_inverse_halves(double* a, int n, int ld) {
  const char uplo = 'L', diag = 'N';
  if (n <= 32) {
    int info = 0;
    dtrti2_(&uplo, &diag, &n, a, &ld, &info);
    return;
  }
  const int n1 = n / 2, n2 = n - n1;
  double* a11 = a;
  double* a21 = a + n1;
  double* a22 = a + n1 + static_cast<std::ptrdiff_t>(n1) * ld;
  triangular_inverse_halves(a11, n1, ld);
  const char right = 'R', left = 'L', none = 'N';
  const double one = 1.0, minus_one = -1.0;
  dtrmm_(&right, &uplo, &none, &diag, &n2, &n1, &minus_one, a11, &ld, a21, &ld);  // -B inv(A)
  triangular_inverse_halves(a22, n2, ld);
  dtrmm_(&left, &uplo, &none, &diag, &n2, &n1, &one, a22, &ld, a21, &ld);  // inv(C) (...)
}

/// triangular_inverse_halves after a check of the diagonal; returns LAPACK's info: k > 0
/// when a(k-1, k-1) is zero (nothing is changed then).
inline int triangular_inverse_recursive(double* a, int n, int ld) {
  for (int k = 0; k < n; ++k)
    if (a[k + static_cast<std::ptrdiff_t>(k) * ld] == 0.0) return k + 1;
  triangular_inverse_halves(a, n, ld);
  return 0;
}

/// From a lower Cholesky factor, the lower triangle of the inverse, in place: dpotri, or
/// below kSerialSize (one thread) the recursive triangular inverse, then dlauum.
inline int inverse_from_cholesky_lower(Matrix& l) {
  const int n = static_cast<int>(l.rows());
  int info = 0;
  const char uplo = 'L';
  if (n >= kSerialSize) {
    dpotri_(&uplo, &n, l.data(), &n, &info);
    return info;
  }
  if ((info = triangular_inverse_recursive(l.data(), n, n)) != 0) return info;
  dlauum_(&uplo, &n, l.data(), &n, &info);
  return info;
}

/// Inverse of a lower-triangular matrix in place (upper triangle untouched).
inline int triangular_inverse_lower(Matrix& l) {
  const int n = static_cast<int>(l.rows());
  int info = 0;
  const char uplo = 'L', diag = 'N';
  dtrtri_(&uplo, &diag, &n, l.data(), &n, &info);
  return info;
}

/// B <- op(L) B for a lower-triangular L (op = transpose if `transpose`); multithreaded BLAS.
inline void triangular_multiply_lower(const Matrix& l, Matrix& b, bool transpose) {
  const int m = static_cast<int>(b.rows()), n = static_cast<int>(b.cols());
  const char side = 'L', uplo = 'L', trans = transpose ? 'T' : 'N', diag = 'N';
  const double one = 1.0;
  dtrmm_(&side, &uplo, &trans, &diag, &m, &n, &one, l.data(), &m, b.data(), &m);
}

}  // namespace commfield::lapack
