#include "commfield/random.hpp"

#include <cmath>
#include <stdexcept>

namespace commfield {

namespace {

std::uint64_t splitmix64(std::uint64_t& x) {
  std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Ziggurat layers for the unnormalised density f(x) = exp(-x^2 / 2) (Doornik 2005, ZIGNOR):
// 128 layers of area V each, the bottom one holding the tail beyond R. The wedge test uses
// tabulated f(x_i), one exp per rejection-tested draw.
constexpr int kLayers = 128;
constexpr double kR = 3.442619855899;
constexpr double kV = 9.91256303526217e-3;

struct Ziggurat {
  double x[kLayers + 1];  // layer edges, x[0] = V / f(R) (virtual width of the bottom layer)
  double f[kLayers + 1];  // f(x[i]) for i >= 1
  double ratio[kLayers];  // x[i + 1] / x[i]: the share of layer i that needs no rejection test
  Ziggurat() {
    double fi = std::exp(-0.5 * kR * kR);
    x[0] = kV / fi;
    x[1] = kR;
    x[kLayers] = 0.0;
    for (int i = 2; i < kLayers; ++i) {
      x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + fi));
      fi = std::exp(-0.5 * x[i] * x[i]);
    }
    for (int i = 0; i <= kLayers; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
    for (int i = 0; i < kLayers; ++i) ratio[i] = x[i + 1] / x[i];
  }
};

const Ziggurat kZig;

// Uniform on (0, 1]: safe under log.
double uniform_open0(Rng& r) { return static_cast<double>((r.next() >> 11) + 1) * 0x1.0p-53; }

// Marsaglia (1964): exact sample of the normal tail beyond R.
double tail(Rng& r, bool negative) {
  double x, y;
  do {
    x = std::log(uniform_open0(r)) / kR;
    y = std::log(uniform_open0(r));
  } while (-2.0 * y < x * x);
  return negative ? x - kR : kR - x;
}

double normal_slow(Rng& r, std::uint64_t bits);

inline double normal_impl(Rng& r) {
  const std::uint64_t bits = r.next();
  const int i = static_cast<int>(bits & 0x7F);                            // bits 0..6: layer
  const double u = static_cast<double>(bits >> 11) * 0x1.0p-52 - 1.0;     // bits 11..63: [-1, 1)
  if (std::fabs(u) < kZig.ratio[i]) return u * kZig.x[i];
  return normal_slow(r, bits);
}

double normal_slow(Rng& r, std::uint64_t bits) {
  for (;;) {
    const int i = static_cast<int>(bits & 0x7F);
    const double u = static_cast<double>(bits >> 11) * 0x1.0p-52 - 1.0;
    if (std::fabs(u) < kZig.ratio[i]) return u * kZig.x[i];
    if (i == 0) return tail(r, u < 0.0);
    // Wedge of layer i: a height uniform between f(x_i) and f(x_{i+1}), accepted below f(x).
    const double x = u * kZig.x[i];
    if (kZig.f[i] + r.uniform() * (kZig.f[i + 1] - kZig.f[i]) < std::exp(-0.5 * x * x)) return x;
    bits = r.next();
  }
}

}  // namespace

Rng::Rng(std::uint64_t seed) {
  std::uint64_t x = seed;
  for (auto& w : s_) w = splitmix64(x);
}

Rng Rng::from_state(const std::array<std::uint64_t, 4>& state) {
  if (state[0] == 0 && state[1] == 0 && state[2] == 0 && state[3] == 0)
    throw std::invalid_argument("xoshiro256++ state must not be all zero");
  Rng r;
  r.s_ = state;
  return r;
}

double Rng::normal() { return normal_impl(*this); }

void Rng::fill_normal(double* out, std::size_t n) {
  // normal_impl() with the state held in registers for the fast path (the state goes back
  // to memory only around the rare rejection path): the same draws, several times faster.
  std::uint64_t s0 = s_[0], s1 = s_[1], s2 = s_[2], s3 = s_[3];
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t bits = rotl(s0 + s3, 23) + s0;
    const std::uint64_t t = s1 << 17;
    s2 ^= s0;
    s3 ^= s1;
    s1 ^= s2;
    s0 ^= s3;
    s2 ^= t;
    s3 = rotl(s3, 45);
    const int i = static_cast<int>(bits & 0x7F);
    const double u = static_cast<double>(bits >> 11) * 0x1.0p-52 - 1.0;
    if (std::fabs(u) < kZig.ratio[i]) {
      out[k] = u * kZig.x[i];
      continue;
    }
    s_ = {s0, s1, s2, s3};
    out[k] = normal_slow(*this, bits);
    s0 = s_[0];
    s1 = s_[1];
    s2 = s_[2];
    s3 = s_[3];
  }
  s_ = {s0, s1, s2, s3};
}

}  // namespace commfield
