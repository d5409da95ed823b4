#pragma once
// Private: the two LAPACK routines the dense path needs (provided by OpenBLAS).
#include <omp.h>

#include "commfield/types.hpp"

extern "C" {
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dpotri_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dtrtri_(const char* uplo, const char* diag, const int* n, double* a, const int* lda, int* info);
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

/// From a lower Cholesky factor, the lower triangle of the inverse, in place.
inline int inverse_from_cholesky_lower(Matrix& l) {
  const int n = static_cast<int>(l.rows());
  int info = 0;
  const char uplo = 'L';
  dpotri_(&uplo, &n, l.data(), &n, &info);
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
