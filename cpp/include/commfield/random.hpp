#pragma once
/// @brief The one random generator of a mission: fixed and documented, so that a seed fixes a
/// run bit for bit on every platform with IEEE doubles.
///
/// Bits: xoshiro256++ (Blackman & Vigna, 2019), its state filled from the 64-bit seed by
/// splitmix64. Standard normals: the 128-layer ziggurat of Marsaglia & Tsang (2000) in
/// Doornik's (2005) ZIGNOR form: the layer index from bits 0-6 and the abscissa
/// u = (bits >> 11) 2^-52 - 1 from bits 11-63 of one 64-bit draw; the wedge test against
/// tabulated f(x_i); Marsaglia's (1964) exact tail beyond R = 3.442619855899.
#include <array>
#include <cstddef>
#include <cstdint>

namespace commfield {

class Rng {
 public:
  /// @brief State from splitmix64(seed), splitmix64 iterated four times.
  explicit Rng(std::uint64_t seed);
  /// @brief A generator with the given raw xoshiro256++ state (not all zero).
  static Rng from_state(const std::array<std::uint64_t, 4>& state);

  /// @brief 64 random bits (xoshiro256++).
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[0] + s_[3], 23) + s_[0];
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }
  /// @brief Uniform on [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// @brief One standard normal draw (ziggurat).
  double normal();
  /// @brief n standard normal draws, the same as n calls of normal().
  void fill_normal(double* out, std::size_t n);

  const std::array<std::uint64_t, 4>& state() const { return s_; }

 private:
  Rng() = default;
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::array<std::uint64_t, 4> s_{};
};

}  // namespace commfield
