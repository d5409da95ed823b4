#pragma once
// Private: the two LAPACK routines the dense path needs (provided by OpenBLAS).
#include "commfield/types.hpp"

extern "C" {
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dpotri_(const char* uplo, const int* n, double* a, const int* lda, int* info);
}

namespace commfield::lapack {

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

}  // namespace commfield::lapack
