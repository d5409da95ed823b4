#pragma once
// Private: RAII owners for CHOLMOD's workspace, sparse matrices, dense matrices and factors
// (the 64-bit-index "cholmod_l_" interface). Every handle frees itself with the workspace it
// was made with; the workspace lives on the heap so that its address survives moves.
#include <cholmod.h>

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

namespace commfield::detail {

class CholmodCommon {
 public:
  CholmodCommon() : c_(std::make_unique<cholmod_common>()) {
    if (!cholmod_l_start(c_.get())) throw std::runtime_error("CHOLMOD could not start");
    c_->print = 0;               // the core never prints: failures are reported by status
    c_->error_handler = nullptr;
    c_->final_ll = 1;            // keep L L^T (not L D L^T): the diagonal is sqrt(D)
    c_->supernodal = CHOLMOD_AUTO;
  }
  ~CholmodCommon() {
    if (c_) cholmod_l_finish(c_.get());
  }
  CholmodCommon(CholmodCommon&&) noexcept = default;
  CholmodCommon& operator=(CholmodCommon&& o) noexcept {
    if (this != &o) {
      if (c_) cholmod_l_finish(c_.get());
      c_ = std::move(o.c_);
    }
    return *this;
  }
  CholmodCommon(const CholmodCommon&) = delete;
  CholmodCommon& operator=(const CholmodCommon&) = delete;

  cholmod_common* get() const { return c_.get(); }

 private:
  std::unique_ptr<cholmod_common> c_;
};

struct SparseFree {
  cholmod_common* c = nullptr;
  void operator()(cholmod_sparse* a) const { cholmod_l_free_sparse(&a, c); }
};
struct DenseFree {
  cholmod_common* c = nullptr;
  void operator()(cholmod_dense* a) const { cholmod_l_free_dense(&a, c); }
};
struct FactorFree {
  cholmod_common* c = nullptr;
  void operator()(cholmod_factor* a) const { cholmod_l_free_factor(&a, c); }
};
using SparsePtr = std::unique_ptr<cholmod_sparse, SparseFree>;
using DensePtr = std::unique_ptr<cholmod_dense, DenseFree>;
using FactorPtr = std::unique_ptr<cholmod_factor, FactorFree>;

/// Throws std::runtime_error (std::bad_alloc for out-of-memory) if a CHOLMOD call returned
/// nothing.
template <typename T>
T* cholmod_check(T* p, const CholmodCommon& c, const char* what) {
  if (p) return p;
  if (c.get()->status == CHOLMOD_OUT_OF_MEMORY) throw std::bad_alloc();
  throw std::runtime_error(std::string("CHOLMOD failed in ") + what + " (status " +
                           std::to_string(c.get()->status) + ")");
}

/// log det(A) = 2 sum log diag(L) from an L L^T factor, simplicial or supernodal.
inline double cholmod_logdet(const cholmod_factor* L) {
  const auto* x = static_cast<const double*>(L->x);
  double s = 0.0;
  if (L->is_super) {
    const auto* super = static_cast<const SuiteSparse_long*>(L->super);
    const auto* pi = static_cast<const SuiteSparse_long*>(L->pi);
    const auto* px = static_cast<const SuiteSparse_long*>(L->px);
    for (std::size_t k = 0; k < L->nsuper; ++k) {
      const SuiteSparse_long k1 = super[k], k2 = super[k + 1];
      const SuiteSparse_long nrow = pi[k + 1] - pi[k];  // rows of the supernode's panel
      for (SuiteSparse_long j = 0; j < k2 - k1; ++j) s += std::log(x[px[k] + j * nrow + j]);
    }
  } else {
    const auto* p = static_cast<const SuiteSparse_long*>(L->p);
    for (std::size_t j = 0; j < L->n; ++j) s += std::log(x[p[j]]);  // diagonal first
  }
  return 2.0 * s;
}

}  // namespace commfield::detail
