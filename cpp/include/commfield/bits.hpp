#pragma once
/// @file
/// @brief Walking the set bits of a bit set held in 64-bit words.
#include <cstddef>
#include <cstdint>

namespace commfield {

/// @brief fn(k) for each set bit k of the n_words words (bit k is bit k % 64 of word
/// k / 64), in increasing k.
template <class Fn>
void for_each_bit(const std::uint64_t* words, std::size_t n_words, Fn&& fn) {
  for (std::size_t w = 0; w < n_words; ++w)
    for (std::uint64_t b = words[w]; b != 0; b &= b - 1)
      fn(static_cast<int>(w * 64) + __builtin_ctzll(b));
}

}  // namespace commfield
