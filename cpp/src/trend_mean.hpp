#pragma once
// Private: the covariates' part of a predictor's mean, G_extra(q) c, and of its gradient,
// (dG_extra/dq) c, added after the paper's trend and the kriging term (the variance, with a
// plug-in trend, does not depend on it). Shared by the dense and the local predictor.
#include "commfield/trend.hpp"

namespace commfield::detail {

template <bool kGrad>
void add_covariate_trend(const TrendCovariates& cov, const Vector& coef, PointsRef Q,
                         double* mean, Points* gmean) {
  const Eigen::Index n = Q.rows();
  if (n == 0) return;
  const Vector extra = cov.values(Q) * coef;
  for (Eigen::Index k = 0; k < n; ++k) mean[k] += extra(k);
  if constexpr (kGrad) {
    Matrix gx, gy;
    cov.gradients(Q, gx, gy);
    gmean->col(0) += gx * coef;
    gmean->col(1) += gy * coef;
  }
}

}  // namespace commfield::detail
