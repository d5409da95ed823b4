#include "commfield/mission.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace commfield {

namespace {

enum LinkKind { kAlways = 0, kNever = 1, kDisk = 2, kFading = 3 };

[[noreturn]] void bad(const std::string& msg) { throw std::invalid_argument(msg); }

template <class T>
std::string str(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void positive(const char* name, double v) {
  if (!(v > 0.0) || !std::isfinite(v))
    bad(std::string(name) + " must be a finite number > 0, got " + str(v));
}
void nonnegative(const char* name, double v) {
  if (!(v >= 0.0) || !std::isfinite(v))
    bad(std::string(name) + " must be a finite number >= 0, got " + str(v));
}
void finite(const char* name, double v) {
  if (!std::isfinite(v)) bad(std::string(name) + " must be finite, got " + str(v));
}
template <class I>
void at_least_one(const char* name, I v) {
  if (v < 1) bad(std::string(name) + " must be an integer >= 1, got " + str(v));
}

int link_kind_of(const std::string& kind) {
  if (kind == "always") return kAlways;
  if (kind == "never") return kNever;
  if (kind == "disk") return kDisk;
  if (kind == "fading") return kFading;
  bad("link_kind must be one of \"always\", \"never\", \"disk\", \"fading\", got \"" + kind +
      "\"");
}

const MissionConfig& validated(const MissionConfig& c) {
  c.validate();
  return c;
}

Sensing make_sensing(const MissionConfig& c) {
  if (c.psi_table.empty() && c.dpsi_table.empty()) return Sensing::quartic(c.psi_alpha, c.psi_dmax);
  return Sensing::table(c.psi_dmax, c.psi_table, c.dpsi_table);
}

void require_map_shape(const GridMapRef& m, const Grid& g, const char* name) {
  if (m.rows() != g.nx() || m.cols() != g.ny())
    bad(std::string(name) + " must have the grid's shape (" + str(g.nx()) + ", " + str(g.ny()) +
        "), got (" + str(m.rows()) + ", " + str(m.cols()) + ")");
}

}  // namespace

const char* event_name(EventKind kind) {
  switch (kind) {
    case EventKind::Stalled: return "stalled";
    case EventKind::Arrived: return "arrived";
    case EventKind::Gradient: return "gradient";
    case EventKind::WaitCheck: return "wait_check";
    case EventKind::Samples: return "samples";
    case EventKind::End: return "end";
  }
  return "unknown";
}

void MissionConfig::validate() const {
  at_least_one("n_robots", n_robots);
  positive("dt", dt);
  at_least_one("n_steps", n_steps);
  positive("P0", P0);
  positive("psi_alpha", psi_alpha);
  positive("psi_dmax", psi_dmax);
  if (!psi_table.empty() || !dpsi_table.empty())
    (void)Sensing::table(psi_dmax, psi_table, dpsi_table);  // throws naming the table
  positive("Pbar", Pbar);
  positive("kappa1", kappa1);
  positive("kappa2", kappa2);
  nonnegative("rho", rho);
  nonnegative("eps1", eps1);
  positive("varsigma", varsigma);
  finite("speed_limit", speed_limit);
  positive("arrive_tol", arrive_tol);
  at_least_one("wait_check_steps", wait_check_steps);
  const int kind = link_kind_of(link_kind);
  if (kind == kDisk) positive("link_radius", link_radius);
  if (kind == kFading) {
    finite("link_K", link_K);
    nonnegative("link_n", link_n);
    nonnegative("link_sigma", link_sigma);
    finite("link_threshold", link_threshold);
  }
  at_least_one("record_every", record_every);
  if (sample_event_count < 0)
    bad("sample_event_count must be an integer >= 0 (0: never), got " + str(sample_event_count));
}

Mission::Mission(const Grid& grid, const MissionConfig& config)
    : grid_(grid),
      cfg_(validated(config)),
      sensing_(make_sensing(cfg_)),
      link_kind_(link_kind_of(cfg_.link_kind)),
      rng_(cfg_.seed),
      fusion_(grid, cfg_.P0),
      conn_(static_cast<std::size_t>(cfg_.n_robots), std::make_shared<const ConnectivityMap>(grid)),
      field_(GridMap::Zero(grid.nx(), grid.ny())),
      snr_(GridMap::Zero(grid.nx(), grid.ny())),
      connected_(static_cast<std::size_t>(grid.size()), 1),
      pos_(Points::Zero(cfg_.n_robots, 2)),
      target_(Points::Zero(cfg_.n_robots, 2)),
      mode_(static_cast<std::size_t>(cfg_.n_robots), 0),
      wait_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_(static_cast<std::size_t>(cfg_.n_robots), 0),
      links_(static_cast<std::size_t>(cfg_.n_robots) * static_cast<std::size_t>(cfg_.n_robots), 0),
      probe_(grid, sensing_) {
  // With links "always" every robot receives every delivered observation: the N assessments
  // are identical, bit for bit, and one map holds them.
  const int n_local = link_kind_ == kAlways ? 1 : cfg_.n_robots;
  local_.reserve(static_cast<std::size_t>(n_local));
  for (int k = 0; k < n_local; ++k) local_.emplace_back(grid, cfg_.P0);
  for (int k = 0; k < cfg_.n_robots; ++k) disks_.emplace_back(grid, sensing_);
  events_.reserve(static_cast<std::size_t>(3 * cfg_.n_robots + 1));
  if (link_kind_ == kAlways || link_kind_ == kNever) draw_links();  // once and for all
  hist_.n_robots = cfg_.n_robots;
  if (cfg_.measure_snr) {
    known_.assign(static_cast<std::size_t>(cfg_.n_robots) * static_cast<std::size_t>(grid.size()), 0);
    new_cells_.resize(static_cast<std::size_t>(cfg_.n_robots));
    samples_raised_.assign(static_cast<std::size_t>(cfg_.n_robots), 0);
  }
}

// ---------------------------------------------------------------------------------- set-up

void Mission::set_field(const GridMapRef& s) {
  require_map_shape(s, grid_, "s");
  for (Eigen::Index i = 0; i < s.rows(); ++i)
    for (Eigen::Index j = 0; j < s.cols(); ++j)
      if (!std::isfinite(s(i, j)))
        bad("s must be finite; entry [" + str(i) + ", " + str(j) + "] is " + str(s(i, j)));
  field_ = s;
}

void Mission::set_snr(const GridMapRef& snr_db, double threshold) {
  require_map_shape(snr_db, grid_, "snr_db");
  finite("threshold", threshold);
  for (Eigen::Index i = 0; i < snr_db.rows(); ++i)
    for (Eigen::Index j = 0; j < snr_db.cols(); ++j)
      if (std::isnan(snr_db(i, j)))
        bad("snr_db must not hold NaN; entry [" + str(i) + ", " + str(j) + "] is NaN");
  for (int i = 0; i < grid_.nx(); ++i)
    for (int j = 0; j < grid_.ny(); ++j)
      connected_[static_cast<std::size_t>(grid_.flat(i, j))] = snr_db(i, j) >= threshold;
  fusion_.set_region(connected_);
  snr_ = snr_db;
  snr_set_ = true;
}

void Mission::set_connectivity(const GridMapRef& lambda_bar, const GridMapRef& grad_x,
                               const GridMapRef& grad_y, int robot) {
  if (robot != -1) check_robot(robot, "set_connectivity");
  auto map = std::make_shared<ConnectivityMap>(grid_);
  map->set(lambda_bar, grad_x, grad_y);
  if (robot == -1)
    std::fill(conn_.begin(), conn_.end(), map);
  else
    conn_[static_cast<std::size_t>(robot)] = std::move(map);
}

void Mission::check_robot(int k, const char* what) const {
  if (k < 0 || k >= cfg_.n_robots)
    bad(std::string(what) + ": robot index must be in [0, " + str(cfg_.n_robots) + "), got " +
        str(k));
}

namespace {
void check_mode(int k, int mode) {
  if (mode < 0 || mode > 3)
    bad("mode of robot " + str(k) + " must be 0 (stopped), 1 (gradient), 2 (go to target) or "
        "3 (wait), got " + str(mode));
}
}  // namespace

void Mission::check_target(int k, int mode, double x, double y) const {
  if (mode != static_cast<int>(Mode::GoTo)) return;
  if (!std::isfinite(x) || !std::isfinite(y) || !grid_.contains(x, y))
    bad("target of robot " + str(k) + " (mode 2) = (" + str(x) + ", " + str(y) +
        ") must lie inside the workspace");
}

void Mission::set_robots(const PointsRef& positions, const Eigen::Ref<const Eigen::VectorXi>& modes,
                         const PointsRef& targets) {
  const int n = cfg_.n_robots;
  if (positions.rows() != n)
    bad("positions must have shape (" + str(n) + ", 2), got (" + str(positions.rows()) + ", 2)");
  if (targets.rows() != n)
    bad("targets must have shape (" + str(n) + ", 2), got (" + str(targets.rows()) + ", 2)");
  if (modes.size() != n)
    bad("modes must have shape (" + str(n) + "), got (" + str(modes.size()) + ")");
  for (int k = 0; k < n; ++k) {
    const double x = positions(k, 0), y = positions(k, 1);
    if (!std::isfinite(x) || !std::isfinite(y) || !grid_.contains(x, y))
      bad("position of robot " + str(k) + " = (" + str(x) + ", " + str(y) +
          ") must lie inside the workspace");
    check_mode(k, modes(k));
    check_target(k, modes(k), targets(k, 0), targets(k, 1));
  }
  pos_ = positions;
  target_ = targets;
  for (int k = 0; k < n; ++k) set_mode(k, modes(k));
  robots_set_ = true;
}

void Mission::set_robot(int k, int mode, const Eigen::Vector2d& target) {
  check_robot(k, "set_robot");
  check_mode(k, mode);
  check_target(k, mode, target.x(), target.y());
  set_mode(k, mode);
  target_.row(k) = target.transpose();
}

void Mission::set_mode(int k, int mode) {
  const auto kk = static_cast<std::size_t>(k);
  const int wait = static_cast<int>(Mode::Wait);
  if (mode != wait || mode_[kk] != wait) wait_count_[kk] = 0;
  mode_[kk] = mode;
}

// ---------------------------------------------------------------------------------- getters

Eigen::VectorXi Mission::modes() const {
  return Eigen::Map<const Eigen::VectorXi>(mode_.data(), cfg_.n_robots);
}

GridMap Mission::P_local(int k) const {
  check_robot(k, "P_local");
  return local(k).P();
}

Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> Mission::delivered_counts() const {
  return Eigen::Map<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>(delivered_count_.data(),
                                                                          cfg_.n_robots);
}

// ---------------------------------------------------------------------------------- controller

ControlTerms Mission::terms_at(int k, const Disk& disk) const {
  return commfield::controller_terms(grid_, disk, local(k).information(),
                                     cfg_.Pbar);
}

Eigen::Vector2d Mission::f_at(int k, const Disk& disk) const {
  return control_input(terms_at(k, disk), conn(k).at(disk.x(), disk.y()), cfg_.rho);
}

ControlTerms Mission::controller_terms(int k, const Eigen::Vector2d& xi) const {
  check_robot(k, "controller_terms");
  if (!xi.allFinite()) bad("controller_terms: xi must be finite, got (" + str(xi.x()) + ", " + str(xi.y()) + ")");
  Disk d(grid_, sensing_);
  d.place(grid_, xi.x(), xi.y());
  return terms_at(k, d);
}

Eigen::Vector2d Mission::control(int k) const {
  check_robot(k, "control");
  Disk d(grid_, sensing_);
  d.place(grid_, pos_(k, 0), pos_(k, 1));
  return f_at(k, d);
}

Mission::LambdaAt Mission::lambda_at(const PointsRef& points, int robot) const {
  check_robot(robot, "lambda_at");
  LambdaAt out{Vector(points.rows()), Points(points.rows(), 2)};
  for (Eigen::Index r = 0; r < points.rows(); ++r) {
    const double x = points(r, 0), y = points(r, 1);
    if (!std::isfinite(x) || !std::isfinite(y))
      bad("lambda_at: point " + str(r) + " = (" + str(x) + ", " + str(y) + ") must be finite");
    const auto v = conn(robot).at(x, y);
    out.lam(r) = v.lam;
    out.grad.row(r) = v.grad.transpose();
  }
  return out;
}

Mission::Destinations Mission::destinations(const std::vector<int>& robots) const {
  for (int k : robots) check_robot(k, "destinations");
  const auto n = static_cast<Eigen::Index>(robots.size());
  Destinations out{Points(n, 2), BoolArray(n)};
  for (Eigen::Index r = 0; r < n; ++r) {
    const int k = robots[static_cast<std::size_t>(r)];
    const Destination d =
        find_destination(grid_, local(k).information(), cfg_.Pbar,
                         conn(k).lambda_bar(), cfg_.varsigma, pos_.row(k).transpose());
    out.targets.row(r) = d.q.transpose();
    out.found(r) = d.found;
  }
  return out;
}

// ---------------------------------------------------------------------------------- stepping

std::size_t Mission::cell_index(double x, double y) const {
  // The cell of a point inside the workspace; the upper edges belong to the last cells.
  const int i = std::clamp(static_cast<int>(std::floor((x - grid_.x0()) / grid_.cell())), 0,
                           grid_.nx() - 1);
  const int j = std::clamp(static_cast<int>(std::floor((y - grid_.y0()) / grid_.cell())), 0,
                           grid_.ny() - 1);
  return static_cast<std::size_t>(grid_.flat(i, j));
}

bool Mission::delivers(double x, double y) const { return connected_[cell_index(x, y)] != 0; }

void Mission::measure() {
  const int n = cfg_.n_robots;
  const auto cells = static_cast<std::size_t>(grid_.size());
  for (int l = 0; l < n; ++l) {
    const auto ll = static_cast<std::size_t>(l);
    for (int j = 0; j < n; ++j) {
      if (!links_[ll * static_cast<std::size_t>(n) + static_cast<std::size_t>(j)]) continue;
      const std::size_t c = cell_index(pos_(j, 0), pos_(j, 1));
      if (known_[ll * cells + c]) continue;
      known_[ll * cells + c] = 1;
      new_cells_[ll].push_back(static_cast<std::int64_t>(c));
    }
    if (cfg_.sample_event_count > 0 && !samples_raised_[ll] &&
        static_cast<std::int64_t>(new_cells_[ll].size()) >= cfg_.sample_event_count) {
      samples_raised_[ll] = 1;
      events_.push_back({l, EventKind::Samples});
    }
  }
}

Mission::Measurements Mission::take_measurements(int k) {
  check_robot(k, "take_measurements");
  if (!cfg_.measure_snr)
    throw std::logic_error("take_measurements: the mission was built with measure_snr = false");
  auto& cells = new_cells_[static_cast<std::size_t>(k)];
  const auto m = static_cast<Eigen::Index>(cells.size());
  Measurements out{decltype(Measurements::cells)(m, 2), Vector(m)};
  for (Eigen::Index r = 0; r < m; ++r) {
    const std::int64_t c = cells[static_cast<std::size_t>(r)];
    const std::int64_t i = c / grid_.ny(), j = c % grid_.ny();
    out.cells(r, 0) = i;
    out.cells(r, 1) = j;
    out.snr_db(r) = snr_(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
  }
  cells.clear();
  samples_raised_[static_cast<std::size_t>(k)] = 0;
  return out;
}

void Mission::draw_links() {
  const int n = cfg_.n_robots;
  const auto at = [n](int a, int b) { return static_cast<std::size_t>(a) * static_cast<std::size_t>(n) + static_cast<std::size_t>(b); };
  for (int a = 0; a < n; ++a) {
    links_[at(a, a)] = 1;
    for (int b = a + 1; b < n; ++b) {
      bool linked = false;
      switch (link_kind_) {
        case kAlways: linked = true; break;
        case kNever: linked = false; break;
        case kDisk:
        case kFading: {
          const double dx = pos_(a, 0) - pos_(b, 0), dy = pos_(a, 1) - pos_(b, 1);
          const double d = std::sqrt(dx * dx + dy * dy);
          if (link_kind_ == kDisk) {
            linked = d <= cfg_.link_radius;
          } else {
            // Path loss plus a fresh fading draw per pair and step, pairs (a < b) in order.
            const double gain = cfg_.link_K - 10.0 * cfg_.link_n * std::log10(std::max(d, 1e-3)) +
                                cfg_.link_sigma * rng_.normal();
            linked = gain >= cfg_.link_threshold;
          }
          break;
        }
      }
      links_[at(a, b)] = links_[at(b, a)] = linked ? 1 : 0;
    }
  }
}

void Mission::record() {
  hist_.time.push_back(time());
  for (int k = 0; k < cfg_.n_robots; ++k) {
    hist_.position.push_back(pos_(k, 0));
    hist_.position.push_back(pos_(k, 1));
    hist_.mode.push_back(mode_[static_cast<std::size_t>(k)]);
    hist_.delivered.push_back(delivered_[static_cast<std::size_t>(k)]);
  }
  hist_.mean_P.push_back(fusion_.sum_P() / static_cast<double>(grid_.size()));
  hist_.mean_P_connected.push_back(fusion_.region_size() > 0
                                       ? fusion_.sum_P_region() /
                                             static_cast<double>(fusion_.region_size())
                                       : std::numeric_limits<double>::quiet_NaN());
}

void Mission::step_once() {
  const int n = cfg_.n_robots;
  const double dt = cfg_.dt;
  // 1. Who reaches the fusion center (Eq. 2), and the sensing disks at the held positions.
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    delivered_[kk] = delivers(pos_(k, 0), pos_(k, 1)) ? 1 : 0;
    if (!disks_[kk].placed_at(pos_(k, 0), pos_(k, 1))) disks_[kk].place(grid_, pos_(k, 0), pos_(k, 1));
  }
  // 2. Robot-robot links.
  if (link_kind_ == kDisk || link_kind_ == kFading) draw_links();  // else fixed
  // 2b. SNR measurements, kept by each robot and shared over its links.
  if (cfg_.measure_snr) measure();
  // 3. Fusion center (Eq. 3).
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (!delivered_[kk]) continue;
    fusion_.observe(disks_[kk], dt, field_, rng_);
    ++delivered_count_[kk];
  }
  // 4. Local assessments (Eq. 10).
  if (link_kind_ == kAlways) {
    for (int j = 0; j < n; ++j)
      if (delivered_[static_cast<std::size_t>(j)]) local_[0].observe(disks_[static_cast<std::size_t>(j)], dt);
  } else {
    for (int l = 0; l < n; ++l)
      for (int j = 0; j < n; ++j) {
        const auto jj = static_cast<std::size_t>(j);
        if (delivered_[jj] && links_[static_cast<std::size_t>(l) * static_cast<std::size_t>(n) + jj])
          local_[static_cast<std::size_t>(l)].observe(disks_[jj], dt);
      }
  }
  // 5. Controls (with this step's P_l) and motion.
  const double x0 = grid_.x0(), y0 = grid_.y0();
  const double x1 = x0 + grid_.nx() * grid_.cell(), y1 = y0 + grid_.ny() * grid_.cell();
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    switch (static_cast<Mode>(mode_[kk])) {
      case Mode::Gradient: {  // Eq. (8)
        const Eigen::Vector2d f = f_at(k, disks_[kk]);
        const double norm = std::sqrt(f.x() * f.x() + f.y() * f.y());
        // f = 0 has no direction: a stall even with eps1 = 0.
        if (norm < cfg_.eps1 || !(norm > 0.0)) {
          events_.push_back({k, EventKind::Stalled});
        } else {
          const double s = dt * cfg_.kappa1 / norm;
          pos_(k, 0) = std::clamp(pos_(k, 0) + s * f.x(), x0, x1);
          pos_(k, 1) = std::clamp(pos_(k, 1) + s * f.y(), y0, y1);
        }
        break;
      }
      case Mode::GoTo: {  // Eq. (13)
        const Eigen::Vector2d q = target_.row(k).transpose();
        const Eigen::Vector2d xi =
            goto_step(pos_.row(k).transpose(), q, cfg_.kappa2, dt, cfg_.speed_limit);
        pos_.row(k) = xi.transpose();
        const Eigen::Vector2d e = xi - q;
        if (std::sqrt(e.x() * e.x() + e.y() * e.y()) < cfg_.arrive_tol)
          events_.push_back({k, EventKind::Arrived});
        if (cfg_.mode2_exit_on_gradient) {
          probe_.place(grid_, xi.x(), xi.y());
          const Eigen::Vector2d f = f_at(k, probe_);
          if (std::sqrt(f.x() * f.x() + f.y() * f.y()) >= cfg_.eps1)
            events_.push_back({k, EventKind::Gradient});
        }
        break;
      }
      case Mode::Wait:
        if (++wait_count_[kk] % cfg_.wait_check_steps == 0)
          events_.push_back({k, EventKind::WaitCheck});
        break;
      case Mode::Stopped: break;
    }
  }
  // 6.-7. Time, history, end.
  ++step_;
  if (step_ % cfg_.record_every == 0) record();
  if (step_ == cfg_.n_steps) events_.push_back({-1, EventKind::End});
}

std::vector<Event> Mission::advance(std::int64_t max_steps) {
  if (max_steps < 0) bad("max_steps must be >= 0, got " + str(max_steps));
  if (!robots_set_) throw std::logic_error("Mission.advance: call set_robots first");
  if (cfg_.measure_snr && !snr_set_)
    throw std::logic_error("Mission.advance: measure_snr needs the SNR map; call set_snr first");
  if (hist_.rows() == 0) {
    // Room for the whole run's rows (up to a million; beyond, the vectors grow as needed).
    const std::size_t rows = static_cast<std::size_t>(
        std::min<std::int64_t>(cfg_.n_steps / cfg_.record_every + 1, std::int64_t{1} << 20));
    const std::size_t n = static_cast<std::size_t>(cfg_.n_robots);
    hist_.time.reserve(rows);
    hist_.position.reserve(rows * 2 * n);
    hist_.mode.reserve(rows * n);
    hist_.delivered.reserve(rows * n);
    hist_.mean_P.reserve(rows);
    hist_.mean_P_connected.reserve(rows);
    for (int k = 0; k < cfg_.n_robots; ++k)
      delivered_[static_cast<std::size_t>(k)] = delivers(pos_(k, 0), pos_(k, 1)) ? 1 : 0;
    record();
  }
  for (std::int64_t s = 0; s < max_steps; ++s) {
    if (step_ >= cfg_.n_steps) return {{-1, EventKind::End}};
    events_.clear();
    step_once();
    if (!events_.empty()) return events_;
  }
  return {};
}

}  // namespace commfield
