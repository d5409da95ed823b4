#pragma once
/// @brief Channel learning at large M: the Gaussian likelihood with a tapered, sparse sample
/// covariance U = zeta2 exp(-D / beta) o W(D / theta) + omega2 I factorised by CHOLMOD.
///
/// W is Wendland's compactly supported taper W(r) = (1 - r)_+^4 (1 + 4 r), positive definite
/// in up to three dimensions, so the tapered covariance (a Schur product of two positive
/// definite functions) is positive definite too and vanishes beyond the taper range theta.
#include <memory>

#include "commfield/learning.hpp"

namespace commfield {

/// @brief Wendland's taper (1 - h/theta)_+^4 (1 + 4 h/theta): 1 at h = 0, 0 for h >= theta.
double wendland_taper(double h, double theta);

/// @brief A taper range from the sample density: the median over samples of the distance to
/// the n-th nearest other sample (at most M - 1), so a sample has about n neighbours inside
/// it and the sparse covariance about (n + 1) M / 2 entries in its lower triangle. Throws
/// std::invalid_argument for n < 1, fewer than 2 samples or a zero median distance.
double suggest_taper_range(PointsRef X, int n_neighbours);

/// @brief The profiled (GLS trend) Gaussian log-likelihood with the tapered covariance.
/// The neighbour pairs (within theta, by a k-d tree) and CHOLMOD's fill-reducing ordering
/// are computed once; an evaluation refills the values and refactorises. Evaluations are
/// serialised (one factor per object); the object can be moved, not copied.
class SparseLikelihood {
 public:
  /// @brief Throws std::invalid_argument on mismatched, non-finite or too few samples, all
  /// samples at one position or one distance from the base, or a taper range that is not
  /// finite and positive.
  SparseLikelihood(PointsRef X, VectorRef y, const Base& base, double taper_range);
  ~SparseLikelihood();
  SparseLikelihood(SparseLikelihood&&) noexcept;
  SparseLikelihood& operator=(SparseLikelihood&&) noexcept;
  SparseLikelihood(const SparseLikelihood&) = delete;
  SparseLikelihood& operator=(const SparseLikelihood&) = delete;

  Eigen::Index size() const;
  double taper_range() const;
  /// @brief Stored entries of the lower triangle of U, diagonal included.
  Eigen::Index nnz() const;
  /// @brief Entries of the Cholesky factor after the last successful factorisation (0 before).
  Eigen::Index factor_nnz() const;
  /// @brief Largest distance between two samples is at most this (m): the diagonal of the
  /// samples' bounding box.
  double extent() const;
  /// @brief Ordinary least-squares path loss (K_PL, n_PL) and the residual variance (M - 2
  /// degrees of freedom).
  Eigen::Vector2d ols_trend(double* residual_variance = nullptr) const;

  /// @brief Log-likelihood with the trend profiled out by GLS at theta = (ln zeta2, ln beta,
  /// ln omega2); -infinity if the tapered U is not numerically positive definite (CHOLMOD's
  /// factor.minor < M). Optionally the GLS trend (K_PL, n_PL) and its covariance
  /// (Gamma^T U^{-1} Gamma)^{-1}.
  double profiled(const Eigen::Vector3d& theta, Eigen::Vector2d* trend = nullptr,
                  Eigen::Matrix2d* trend_cov = nullptr) const;
  /// @brief Log-likelihood at all five parameters (trend given, not profiled).
  double full(const ChannelParams& p) const;

 private:
  double evaluate(double zeta2, double beta, double omega2, const Eigen::Vector2d* trend_in,
                  Eigen::Vector2d* trend_out, Eigen::Matrix2d* trend_cov) const;
  struct State;
  std::unique_ptr<State> s_;
};

struct SparseMleOptions {
  /// Taper range theta (m); <= 0: from the data, min(10 beta0, r_n) with beta0 the starting
  /// point's beta and r_n = suggest_taper_range(X, taper_neighbours). (Measured: the maximum
  /// of the tapered likelihood of the exponential model underestimates zeta2 / beta by 20 %
  /// at theta = 8 beta and by 12 % at 10 beta, and by far more below.)
  double taper_range = 0.0;
  int taper_neighbours = 64;
  /// The search starts from a dense MLE (fit_mle, n_starts starts) on an evenly strided
  /// subsample of at most this many samples.
  Eigen::Index explore_size = 1000;
  int n_starts = 4;
  int max_evaluations = 200;  ///< of the tapered likelihood (BOBYQA)
  double xtol_rel = 1e-5;     ///< on the log-parameters
  CovarianceBounds bounds;    ///< as for fit_mle; the diameter is the bounding-box diagonal
};

/// @brief A tapered fit and the taper it used.
struct SparseFitResult : FitResult {
  double taper_range = 0.0;     ///< theta (m)
  double start_beta = 0.0;      ///< beta of the dense subsample MLE the search started from
  Eigen::Index nnz = 0;         ///< stored entries of the lower triangle of U
  Eigen::Index factor_nnz = 0;  ///< entries of its Cholesky factor
};

/// @brief Maximum tapered likelihood of (K_PL, n_PL, zeta2, beta, omega2), trend by GLS,
/// over log(zeta2, beta, omega2) by NLopt's derivative-free BOBYQA. (The gradient's trace
/// terms tr(U^{-1} dU) need the entries of U^{-1} on the pattern of U, a selected inverse
/// that CHOLMOD does not provide; three parameters make a derivative-free search cheap.)
/// Standard errors: the trend's from (Gamma^T U^{-1} Gamma)^{-1}; NaN for the covariance
/// parameters.
SparseFitResult fit_mle_sparse(PointsRef X, VectorRef y, const Base& base,
                               const SparseMleOptions& opt = {});

}  // namespace commfield
