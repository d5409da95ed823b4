#pragma once
/// @brief What a channel predictor returns: the SNR's mean and variance (Eq. 4) at query
/// points, optionally with the gradients; and the frame the dense (kriging.hpp) and local
/// (local_kriging.hpp) predictors share around their own evaluation.
#include <type_traits>

#include "commfield/types.hpp"
#include "commfield/validation.hpp"

namespace commfield {

/// Mean and variance of the SNR (dB, dB^2) at query points.
struct Prediction {
  Vector mean;
  Vector var;
};

/// Mean, standard deviation and their gradients (per metre) at query points.
/// `singular` marks queries at a sample position or the base, where the gradients of
/// the kriging mean and deviation do not exist (the paper sets d lambda/dq = 0 there).
struct PredictionGrad {
  Vector mean;
  Vector std;
  Points grad_mean;
  Points grad_std;
  BoolArray singular;
};

/// @brief Distances below this (m) count as "at" a sample or the base.
inline constexpr double kCoincident = 1e-9;

/// @brief A predictor's last step: out.std holds the variance and gvar its gradient;
/// turns them into the deviation and its gradient (none where the deviation vanishes).
void variance_to_std(PredictionGrad& out, const Points& gvar);

/// @brief predict (kGrad false) or predict_grad (kGrad true) around a predictor's evaluation
/// eval(mean, var, grad_mean, grad_var, singular), which fills one entry per query (the
/// gradient outputs are null without kGrad): checks that the queries are finite, allocates
/// the outputs and, with the gradients, turns the variance into the deviation.
template <bool kGrad, class Eval>
std::conditional_t<kGrad, PredictionGrad, Prediction> predict_with(PointsRef Q, Eval&& eval) {
  require_points(Q, "query positions");
  const Eigen::Index n = Q.rows();
  if constexpr (kGrad) {
    PredictionGrad out{Vector(n), Vector(n), Points(n, 2), Points(n, 2), BoolArray(n)};
    Points gvar(n, 2);
    eval(out.mean.data(), out.std.data(), &out.grad_mean, &gvar, &out.singular);
    variance_to_std(out, gvar);
    return out;
  } else {
    Prediction out{Vector(n), Vector(n)};
    eval(out.mean.data(), out.var.data(), nullptr, nullptr, nullptr);
    return out;
  }
}

}  // namespace commfield
