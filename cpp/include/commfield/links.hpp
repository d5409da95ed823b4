#pragma once
/// @brief The robot-robot links: which robots hear each other during a step, so that a robot's
/// local assessment (Eq. 10) takes the observations of the robots linked to it and its SNR
/// memory (measurements.hpp) their measurements. Always, never, within a disk, or over a
/// fading channel with a fresh draw per pair and step.
///
/// Among obstacles (set_obstacles) the links see the buildings with the geometry of the
/// channel's (obstacles.hpp), on the straight path between the two robots' antennas (both
/// antenna_height above the ground):
///   disk    linked iff d <= radius and the path has 3-D line of sight;
///   fading  the knife-edge diffraction loss L of ITU-R P.526 over the profile between the
///           robots (the channel's diffraction_db covariate, same radio) is subtracted:
///           linked iff K - 10 n log10 d - L + N(0, sigma^2) >= threshold;
///   always, never: unchanged (an idealisation either way).
/// The geometry is computed only for pairs it can unlink (d within the radius; a free-space
/// gain plus the draw above the threshold), after the draw, so the draws and every link of
/// the free-space model are unchanged where no obstacle lies between the robots.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "commfield/bits.hpp"
#include "commfield/obstacles.hpp"
#include "commfield/random.hpp"
#include "commfield/types.hpp"

namespace commfield {

/// @brief The links of a mission (metres, dB). validate() throws std::invalid_argument naming
/// the first bad field as link_<field> (the kernel's flat name).
struct LinkConfig {
  std::string kind = "always";  ///< always, never, disk, fading
  double radius = 20.0;         ///< disk: linked iff distance <= radius (m) > 0
  double K = 60.0;              ///< fading: K (dB)
  double n = 2.0;               ///< fading: path-loss exponent >= 0
  double sigma = 4.0;           ///< fading: std (dB) >= 0 of a fresh draw per pair and step
  double threshold = 25.0;      ///< fading: linked iff K - 10 n log10 d + N(0, sigma^2) >= this

  void validate() const;
};

/// @brief Who is linked to whom: a symmetric N x N relation with every robot linked to itself.
class LinkModel {
 public:
  enum class Kind { Always, Never, Disk, Fading };
  /// @brief The kind named "always", "never", "disk" or "fading"; throws std::invalid_argument
  /// naming link_kind otherwise.
  static Kind kind_of(const std::string& name);

  /// @brief Links among n_robots robots; always and never are set once and for all here.
  LinkModel(const LinkConfig& config, int n_robots);

  Kind kind() const { return kind_; }
  /// @brief Whether draw() changes the links (disk, fading), i.e. they are drawn every step.
  bool varies() const { return kind_ == Kind::Disk || kind_ == Kind::Fading; }
  /// @brief The links of robots at `positions` (N, 2) for one step. Fading draws one
  /// rng.normal() per pair a < b, pairs in order (a, then b); the other kinds draw nothing.
  void draw(const Points& positions, Rng& rng);
  /// @brief From now on the links see these obstacles (see the file comment); the radio sets
  /// the diffraction loss of fading links. Throws std::invalid_argument for a null map or a
  /// bad radio.
  void set_obstacles(std::shared_ptr<const Obstacles> obstacles, const Radio& radio);
  /// @brief The obstacles the links see (null: free space).
  const Obstacles* obstacles() const { return obstacles_.get(); }
  /// @brief Whether robots a and b are linked (a == b: always).
  bool linked(int a, int b) const {
    return (links_[row(a) + static_cast<std::size_t>(b) / 64] >> (b % 64)) & 1U;
  }
  /// @brief fn(b) for every robot b linked to a (a itself included), b in increasing order.
  template <class Fn>
  void for_each_linked(int a, Fn&& fn) const {
    for_each_bit(links_.data() + row(a), words_, fn);
  }
  int n_robots() const { return n_; }
  const LinkConfig& config() const { return cfg_; }

 private:
  bool pair_linked(const Points& positions, int a, int b, Rng& rng) const;
  // A fading pair whose draw is the standard normal z, by the exact gain.
  bool fading_linked(const Points& positions, int a, int b, double z) const;
  std::size_t row(int a) const { return static_cast<std::size_t>(a) * words_; }
  void set(int a, int b, bool on) {
    std::uint64_t& w = links_[row(a) + static_cast<std::size_t>(b) / 64];
    const std::uint64_t bit = std::uint64_t{1} << (b % 64);
    w = on ? (w | bit) : (w & ~bit);
  }

  LinkConfig cfg_;
  Kind kind_;
  int n_;
  std::shared_ptr<const Obstacles> obstacles_;
  Radio radio_;
  std::size_t words_;                 // per row: ceil(N / 64)
  std::vector<std::uint64_t> links_;  // row-major N x N bits, a row of words_ words per robot
  std::vector<double> normals_;      // fading: scratch of draw(), one normal per pair
  std::vector<double> xs_, ys_;      // fading: scratch of draw(), the positions
  std::vector<std::int32_t> code_;   // fading: scratch of draw(), one row of pairs
};

}  // namespace commfield
