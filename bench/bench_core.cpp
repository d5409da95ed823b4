// Benchmarks of the channel core (Google Benchmark; not a test).
//   commfield_bench [--benchmark_filter=Predict]
// Kriging::predict on a 200 x 200 grid of queries (a 100 m x 100 m workspace at 0.5 m)
// from M = 50, 500, 2000 samples, Kriging::predict_grad at 1000 points, the Kriging
// set-up (Cholesky of U) and fit_mle at M = 200 and 2000; and the machine's DGEMM rate
// (an n x n product through Eigen, which hands it to the same OpenBLAS as the core), the
// yardstick of the kriging rows' GFLOP/s. Samples are cells of the same
// grid drawn without replacement. For prediction the values are the paper's path loss plus
// independent Gaussian scatter (its cost does not depend on the values); the fits get
// samples drawn with the model's covariance.
// Times are wall-clock (the core runs OpenMP threads and a multithreaded BLAS).
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "commfield/kriging.hpp"
#include "commfield/learning.hpp"

namespace {

using commfield::Base;
using commfield::ChannelParams;
using commfield::Points;
using commfield::Vector;

constexpr int kGridSide = 200;     // cells per side
constexpr double kCell = 0.5;      // m
const Base kBase{10.0, 10.0, 0.5};
const ChannelParams kPaper{60.0, 2.0, 20.0, 50.0, 0.0};

Points grid_centres() {
  Points q(kGridSide * kGridSide, 2);
  for (int i = 0; i < kGridSide; ++i)
    for (int j = 0; j < kGridSide; ++j) q.row(i * kGridSide + j) << (i + 0.5) * kCell, (j + 0.5) * kCell;
  return q;
}

struct Samples {
  Points X;
  Vector y;
};

// M distinct grid cells and their SNR: path loss + N(0, zeta2) scatter.
Samples make_samples(Eigen::Index m, std::uint64_t seed) {
  const Points cells = grid_centres();
  std::vector<Eigen::Index> idx(cells.rows());
  std::iota(idx.begin(), idx.end(), Eigen::Index{0});
  std::mt19937_64 rng(seed);
  std::shuffle(idx.begin(), idx.end(), rng);
  std::normal_distribution<double> n01;
  Samples s{Points(m, 2), Vector(m)};
  for (Eigen::Index i = 0; i < m; ++i) {
    s.X.row(i) = cells.row(idx[i]);
    s.y(i) = kPaper.K_PL + kPaper.n_PL * kBase.gamma2(s.X(i, 0), s.X(i, 1)) +
             std::sqrt(kPaper.zeta2) * n01(rng);
  }
  return s;
}

// Samples with the model's covariance (paper's parameters plus omega2 = 0.5 dB^2), drawn
// through the Cholesky factor of U: the fits must see correlated data.
Samples make_correlated_samples(Eigen::Index m, std::uint64_t seed) {
  Samples s = make_samples(m, seed);
  commfield::Matrix u(m, m);
  for (Eigen::Index j = 0; j < m; ++j)
    for (Eigen::Index i = 0; i < m; ++i)
      u(i, j) = kPaper.zeta2 * std::exp(-(s.X.row(i) - s.X.row(j)).norm() / kPaper.beta);
  u.diagonal().array() += 0.5;  // a little multipath
  const Eigen::LLT<commfield::Matrix> llt(u);
  std::mt19937_64 rng(seed + 1);
  std::normal_distribution<double> n01;
  Vector z(m);
  for (Eigen::Index i = 0; i < m; ++i) z(i) = n01(rng);
  const Vector e = llt.matrixL() * z;
  for (Eigen::Index i = 0; i < m; ++i)
    s.y(i) = kPaper.K_PL + kPaper.n_PL * kBase.gamma2(s.X(i, 0), s.X(i, 1)) + e(i);
  return s;
}

void BM_Dgemm(benchmark::State& state) {
  const Eigen::Index n = state.range(0);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  commfield::Matrix a(n, n), b(n, n), c(n, n);
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < n; ++i) a(i, j) = u(rng), b(i, j) = u(rng);
  for (auto _ : state) {
    c.noalias() = a * b;  // EIGEN_USE_BLAS: one dgemm
    benchmark::DoNotOptimize(c.data());
  }
  const double nd = static_cast<double>(n);
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * nd * nd * nd * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}

void BM_KrigingSetup(benchmark::State& state) {
  const Eigen::Index m = state.range(0);
  const Samples s = make_samples(m, 1);
  for (auto _ : state) {
    commfield::Kriging k(s.X, s.y, kPaper, kBase);
    benchmark::DoNotOptimize(k);
  }
  const double md = static_cast<double>(m);
  state.counters["GFLOP/s"] = benchmark::Counter(md * md * md / 3.0 * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Predict(benchmark::State& state) {
  const Eigen::Index m = state.range(0);
  const Samples s = make_samples(m, 1);
  const Points q = grid_centres();
  const commfield::Kriging k(s.X, s.y, kPaper, kBase);
  for (auto _ : state) {
    commfield::Prediction p = k.predict(q);
    benchmark::DoNotOptimize(p.mean.data());
    benchmark::DoNotOptimize(p.var.data());
  }
  const double n = static_cast<double>(q.rows()), md = static_cast<double>(m);
  state.SetItemsProcessed(state.iterations() * q.rows());
  // Dominant flops: the triangular solve (M^2 n) and the mean (2 M n).
  state.counters["GFLOP/s"] = benchmark::Counter((md * md * n + 2.0 * md * n) * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
  state.counters["M"] = md;
}

void BM_PredictGrad(benchmark::State& state) {
  const Eigen::Index m = state.range(0);
  const Eigen::Index n = 1000;
  const Samples s = make_samples(m, 2);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, kGridSide * kCell);
  Points q(n, 2);
  for (Eigen::Index i = 0; i < n; ++i) q.row(i) << u(rng), u(rng);
  const commfield::Kriging k(s.X, s.y, kPaper, kBase);
  for (auto _ : state) {
    commfield::PredictionGrad p = k.predict_grad(q);
    benchmark::DoNotOptimize(p.grad_std.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.counters["M"] = static_cast<double>(m);
}

void BM_FitMle(benchmark::State& state) {
  const Eigen::Index m = state.range(0);
  const Samples s = make_correlated_samples(m, 4);
  int evaluations = 0;
  bool converged = false;
  for (auto _ : state) {
    const commfield::FitResult f = commfield::fit_mle(s.X, s.y, kBase);
    evaluations = f.report.n_evaluations;
    converged = f.report.converged;
    benchmark::DoNotOptimize(f.params.zeta2);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["M"] = static_cast<double>(m);
  state.counters["evaluations"] = evaluations;
  state.counters["converged"] = converged ? 1.0 : 0.0;
}

}  // namespace

BENCHMARK(BM_Dgemm)->Arg(2000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_KrigingSetup)->Arg(50)->Arg(500)->Arg(2000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Predict)->Arg(50)->Arg(500)->Arg(2000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PredictGrad)->Arg(50)->Arg(500)->Arg(2000)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FitMle)->Arg(200)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FitMle)->Arg(2000)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK_MAIN();
