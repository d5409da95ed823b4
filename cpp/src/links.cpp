#include "commfield/links.hpp"

#include <algorithm>
#include <cmath>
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
int counted(int n_robots) {
  require_at_least_one("n_robots", n_robots);
  return n_robots;
}
}  // namespace

LinkModel::LinkModel(const LinkConfig& config, int n_robots)
    : cfg_(config),
      kind_(kind_of(config.kind)),
      n_(counted(n_robots)),
      links_(static_cast<std::size_t>(n_) * static_cast<std::size_t>(n_), 0) {
  cfg_.validate();
  // Always and never: once and for all.
  for (int a = 0; a < n_; ++a)
    for (int b = 0; b < n_; ++b) links_[index(a, b)] = a == b || kind_ == Kind::Always;
}

bool LinkModel::pair_linked(const Points& pos, int a, int b, Rng& rng) const {
  switch (kind_) {
    case Kind::Always: return true;
    case Kind::Never: return false;
    case Kind::Disk:
    case Kind::Fading: break;
  }
  const double dx = pos(a, 0) - pos(b, 0), dy = pos(a, 1) - pos(b, 1);
  const double d = std::sqrt(dx * dx + dy * dy);
  if (kind_ == Kind::Disk) {
    if (!(d <= cfg_.radius)) return false;
    return !obstacles_ || obstacles_->between(pos(a, 0), pos(a, 1), pos(b, 0), pos(b, 1),
                                              radio_, false)
                              .los;
  }
  // Path loss plus a fresh fading draw per pair and step.
  const double gain =
      cfg_.K - 10.0 * cfg_.n * std::log10(std::max(d, 1e-3)) + cfg_.sigma * rng.normal();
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
  for (int a = 0; a < n_; ++a) {
    links_[index(a, a)] = 1;
    for (int b = a + 1; b < n_; ++b)
      links_[index(a, b)] = links_[index(b, a)] = pair_linked(pos, a, b, rng) ? 1 : 0;
  }
}

}  // namespace commfield
