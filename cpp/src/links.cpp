#include "commfield/links.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "commfield/validation.hpp"

namespace commfield {

LinkModel::Kind LinkModel::kind_of(const std::string& name) {
  if (name == "always") return Kind::Always;
  if (name == "never") return Kind::Never;
  if (name == "disk") return Kind::Disk;
  if (name == "fading") return Kind::Fading;
  throw std::invalid_argument(
      "link_kind must be one of \"always\", \"never\", \"disk\", \"fading\", got \"" + name + "\"");
}

void LinkConfig::validate() const {
  const LinkModel::Kind k = LinkModel::kind_of(kind);
  if (k == LinkModel::Kind::Disk) require_positive("link_radius", radius);
  if (k == LinkModel::Kind::Fading) {
    require_finite("link_K", K);
    require_nonnegative("link_n", n);
    require_nonnegative("link_sigma", sigma);
    require_finite("link_threshold", threshold);
  }
}

namespace {

// log10(x) within 1e-9 for finite normal x > 0, without a library call.
inline double approx_log10(double x) {
  // x = 2^e m with m in [1, 2); ln m = 2 atanh(s), s = (m - 1) / (m + 1) in [0, 1/3): the
  // series to s^17 leaves < 1e-10 (the next term, 2 s^19 / 19). No branch, so that a loop of
  // these vectorises.
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  // The exponent field k as a double without an integer conversion (AVX2 has none for 64-bit
  // lanes): the double 2^52 + k, exactly, less 2^52.
  const std::uint64_t k = (bits >> 52) | 0x4330000000000000ULL;
  double e;
  std::memcpy(&e, &k, sizeof e);
  e = (e - 0x1.0p52) - 1023.0;
  bits = (bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL;
  double m;
  std::memcpy(&m, &bits, sizeof m);
  const double s = (m - 1.0) / (m + 1.0), s2 = s * s;
  const double t =
      1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0 + s2 * (1.0 / 11.0 + s2 * (1.0 / 13.0 + s2 * (1.0 / 15.0 + s2 * (1.0 / 17.0))))))));
  return (2.0 * s * t + e * 0.6931471805599453) * 0.4342944819032518;
}

int counted(int n_robots) {
  require_at_least_one("n_robots", n_robots);
  return n_robots;
}
}  // namespace

LinkModel::LinkModel(const LinkConfig& config, int n_robots)
    : cfg_(config),
      kind_(kind_of(config.kind)),
      n_(counted(n_robots)),
      words_((static_cast<std::size_t>(n_) + 63) / 64),
      links_(static_cast<std::size_t>(n_) * words_, 0) {
  cfg_.validate();
  // Always and never: once and for all.
  for (int a = 0; a < n_; ++a)
    for (int b = 0; b < n_; ++b) set(a, b, a == b || kind_ == Kind::Always);
}

bool LinkModel::pair_linked(const Points& pos, int a, int b, Rng& rng) const {
  switch (kind_) {
    case Kind::Always: return true;
    case Kind::Never: return false;
    case Kind::Disk: break;
    case Kind::Fading: return fading_linked(pos, a, b, rng.normal());
  }
  const double dx = pos(a, 0) - pos(b, 0), dy = pos(a, 1) - pos(b, 1);
  const double d = std::sqrt(dx * dx + dy * dy);
  if (!(d <= cfg_.radius)) return false;
  return !obstacles_ || obstacles_->between(pos(a, 0), pos(a, 1), pos(b, 0), pos(b, 1),
                                            radio_, false)
                            .los;
}

bool LinkModel::fading_linked(const Points& pos, int a, int b, double z) const {
  const double dx = pos(a, 0) - pos(b, 0), dy = pos(a, 1) - pos(b, 1);
  const double d = std::sqrt(dx * dx + dy * dy);
  // Path loss plus a fresh fading draw per pair and step.
  const double gain = cfg_.K - 10.0 * cfg_.n * std::log10(std::max(d, 1e-3)) + cfg_.sigma * z;
  if (!(gain >= cfg_.threshold)) return false;
  if (!obstacles_) return true;
  // Among obstacles the diffraction loss (>= 0) can only unlink the pair.
  const double loss =
      obstacles_->between(pos(a, 0), pos(a, 1), pos(b, 0), pos(b, 1), radio_).diffraction_db;
  return gain - loss >= cfg_.threshold;
}

void LinkModel::set_obstacles(std::shared_ptr<const Obstacles> obstacles, const Radio& radio) {
  if (!obstacles) throw std::invalid_argument("set_obstacles: the obstacle map is null");
  radio.validate();
  obstacles_ = std::move(obstacles);
  radio_ = radio;
}

void LinkModel::draw(const Points& pos, Rng& rng) {
  if (kind_ == Kind::Fading) {
    // One normal per pair a < b in order, drawn together (the same draws as one by one).
    const std::size_t pairs = static_cast<std::size_t>(n_) * static_cast<std::size_t>(n_ - 1) / 2;
    normals_.resize(pairs);
    rng.fill_normal(normals_.data(), pairs);
    // Per row a, vectorised over b > a: the gain with a cheap log10 (error < 1e-9, no
    // square root) less the threshold, and a margin beyond which the exact gain (within
    // 1e-8 dB of it) has the same sign: those pairs are decided bit for bit as the exact
    // gain decides them; the few near the threshold, or that obstacles may cut, take the
    // exact gain (fading_linked).
    xs_.resize(static_cast<std::size_t>(n_));
    ys_.resize(static_cast<std::size_t>(n_));
    code_.resize(static_cast<std::size_t>(n_));
    for (int k = 0; k < n_; ++k) {
      xs_[static_cast<std::size_t>(k)] = pos(k, 0);
      ys_[static_cast<std::size_t>(k)] = pos(k, 1);
    }
    const double* X = xs_.data();
    const double* Y = ys_.data();
    std::int32_t* C = code_.data();
    const double K = cfg_.K, tn = 10.0 * cfg_.n, sigma = cfg_.sigma, thr = cfg_.threshold;
    const double m0 = 1e-7 * (1.0 + std::abs(K) + tn + std::abs(thr));
    const bool cut = obstacles_ != nullptr;
    std::fill(links_.begin(), links_.end(), std::uint64_t{0});
    std::size_t p = 0;
    for (int a = 0; a < n_; ++a) {
      set(a, a, true);
      const double xa = X[a], ya = Y[a];
      const double* Z = normals_.data() + p;  // pair (a, b): Z[b - a - 1]
      const int n = n_;
#pragma omp simd
      for (int b = a + 1; b < n; ++b) {
        const double dx = xa - X[b], dy = ya - Y[b];
        const double d2 = dx * dx + dy * dy;
        // Below 1 mm (log10 d < -3) the gain takes 1 mm: left to the exact gain below.
        const double l = 0.5 * approx_log10(d2);
        const double fade = sigma * Z[b - a - 1];
        const double over = (K - tn * l + fade) - thr;
        const double margin = m0 + 1e-7 * (tn * std::fabs(l) + std::fabs(fade));
        // Bits 0-1, the side: 0 below the threshold, 1 too near it to say, 2 above it;
        // bit 2: below 1 mm.
        C[b] = static_cast<std::int32_t>(over >= -margin) +
               static_cast<std::int32_t>(over > margin) + (l < -2.99 ? 4 : 0);
      }
      std::uint64_t* row_a = links_.data() + row(a);
      const std::size_t col_a = static_cast<std::size_t>(a) / 64;
      const int bit_a = a % 64;
      for (int b = a + 1; b < n_; ++b, ++p) {
        const int side = C[b] & 3;
        std::uint64_t c = static_cast<std::uint64_t>(side >> 1);
        if ((side == 1) | ((side == 2) & cut) | (C[b] >> 2))
          c = fading_linked(pos, a, b, normals_[p]) ? 1 : 0;
        row_a[static_cast<std::size_t>(b) / 64] |= c << (b % 64);
        links_[row(b) + col_a] |= c << bit_a;
      }
    }
    return;
  }
  for (int a = 0; a < n_; ++a) {
    set(a, a, true);
    for (int b = a + 1; b < n_; ++b) {
      const bool on = pair_linked(pos, a, b, rng);
      set(a, b, on);
      set(b, a, on);
    }
  }
}

}  // namespace commfield
