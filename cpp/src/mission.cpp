#include "commfield/mission.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "commfield/validation.hpp"

namespace commfield {

namespace {

[[noreturn]] void bad(const std::string& msg) { throw std::invalid_argument(msg); }

template <class T>
std::string str(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

const MissionConfig& validated(const MissionConfig& c) {
  c.validate();
  return c;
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

void RunConfig::validate() const {
  require_positive("dt", dt);
  require_at_least_one("n_steps", n_steps);
  require_at_least_one("record_every", record_every);
}

void SensingConfig::validate() const {
  require_positive("P0", P0);
  (void)sensing();  // throws naming psi_alpha, psi_dmax or the table
}

Sensing SensingConfig::sensing() const {
  if (psi_table.empty() && dpsi_table.empty()) return Sensing::quartic(alpha, dmax);
  require_positive("psi_alpha", alpha);  // unused by a table, but a config holds a valid one
  return Sensing::table(dmax, psi_table, dpsi_table);
}

void ControllerConfig::validate() const {
  require_positive("Pbar", Pbar);
  require_positive("kappa1", kappa1);
  require_positive("kappa2", kappa2);
  require_nonnegative("rho", rho);
  require_nonnegative("eps1", eps1);
  require_positive("varsigma", varsigma);
  require_finite("speed_limit", speed_limit);
  require_positive("arrive_tol", arrive_tol);
  require_at_least_one("wait_check_steps", wait_check_steps);
}

void MissionConfig::validate() const {
  require_at_least_one("n_robots", n_robots);
  run.validate();
  sensing.validate();
  controller.validate();
  links.validate();
  learning.validate();
}

Mission::Mission(const Grid& grid, const MissionConfig& config)
    : grid_(grid),
      cfg_(validated(config)),
      sensing_(cfg_.sensing.sensing()),
      rng_(cfg_.seed),
      fusion_(grid, cfg_.sensing.P0),
      // With links "always" every robot receives every delivered observation: the N
      // assessments are identical, bit for bit, and one map holds them.
      local_(grid, cfg_.sensing.P0,
             LinkModel::kind_of(cfg_.links.kind) == LinkModel::Kind::Always ? 1 : cfg_.n_robots,
             cfg_.n_robots),
      links_(cfg_.links, cfg_.n_robots),
      conn_(static_cast<std::size_t>(cfg_.n_robots), std::make_shared<const ConnectivityMap>(grid)),
      truth_{GridMap::Zero(grid.nx(), grid.ny()), GridMap::Zero(grid.nx(), grid.ny()),
             BoolMap::Constant(grid.nx(), grid.ny(), true), false},
      pos_(Points::Zero(cfg_.n_robots, 2)),
      target_(Points::Zero(cfg_.n_robots, 2)),
      mode_(static_cast<std::size_t>(cfg_.n_robots), 0),
      wait_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_(static_cast<std::size_t>(cfg_.n_robots), 0),
      probe_(grid, sensing_) {
  for (int k = 0; k < cfg_.n_robots; ++k) disks_.emplace_back(grid, sensing_);
  events_.reserve(static_cast<std::size_t>(3 * cfg_.n_robots + 1));
  hist_.n_robots = cfg_.n_robots;
  if (cfg_.learning.measure_snr) memory_.emplace(grid, cfg_.n_robots, cfg_.learning.sample_event_count);
}

// ---------------------------------------------------------------------------------- set-up

void Mission::set_field(const GridMapRef& s) {
  require_grid_shape(s, grid_, "s");
  require_finite_map(s, "s");
  truth_.field = s;
}

void Mission::set_snr(const GridMapRef& snr_db, double threshold) {
  require_grid_shape(snr_db, grid_, "snr_db");
  require_finite("threshold", threshold);
  for (Eigen::Index i = 0; i < snr_db.rows(); ++i)
    for (Eigen::Index j = 0; j < snr_db.cols(); ++j)
      if (std::isnan(snr_db(i, j)))
        bad("snr_db must not hold NaN; entry [" + str(i) + ", " + str(j) + "] is NaN");
  truth_.connected = snr_db.array() >= threshold;
  fusion_.set_region(truth_.connected);
  truth_.snr_db = snr_db;
  truth_.snr_set = true;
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
  return local_.P(local_.map_of(k));
}

Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> Mission::delivered_counts() const {
  return Eigen::Map<const Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>>(delivered_count_.data(),
                                                                          cfg_.n_robots);
}

// ---------------------------------------------------------------------------------- controller

ControlTerms Mission::terms_at(int k, const Disk& disk) const {
  // The controller reads P_k on the disk's cells only: the updates that reach them run.
  return commfield::controller_terms(grid_, disk, local_.information(local_.map_of(k), disk),
                                     cfg_.controller.Pbar);
}

Eigen::Vector2d Mission::f_at(int k, const Disk& disk) const {
  return control_input(terms_at(k, disk), conn(k).at(disk.x(), disk.y()), cfg_.controller.rho);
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

Mission::Destinations Mission::destinations(const std::vector<int>& robots,
                                            const std::vector<BoolMap>& exclude,
                                            double min_distance) const {
  for (int k : robots) check_robot(k, "destinations");
  if (!exclude.empty() && exclude.size() != robots.size())
    bad("destinations: exclude must hold one mask per listed robot (" + str(robots.size()) +
        "), got " + str(exclude.size()));
  const auto n = static_cast<Eigen::Index>(robots.size());
  Destinations out{Points(n, 2), BoolArray(n)};
  for (Eigen::Index r = 0; r < n; ++r) {
    const auto rr = static_cast<std::size_t>(r);
    const int k = robots[rr];
    DestinationLimits limits;
    limits.min_distance = min_distance;
    if (!exclude.empty() && exclude[rr].size() > 0) limits.exclude = &exclude[rr];
    const Destination d =
        find_destination(grid_, local_information(k), cfg_.controller.Pbar,
                         conn(k).lambda_bar(), cfg_.controller.varsigma, pos_.row(k).transpose(), limits);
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

bool Mission::delivers(int k) const {
  return truth_.connected.data()[cell_index(pos_(k, 0), pos_(k, 1))];
}

Mission::Measurements Mission::take_measurements(int k) {
  check_robot(k, "take_measurements");
  if (!memory_)
    throw std::logic_error("take_measurements: the mission was built with measure_snr = false");
  return memory_->take(k, truth_.snr_db);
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

// 1. Who reaches the fusion center (Eq. 2), and the sensing disks at the held positions.
void Mission::place_robots() {
  for (int k = 0; k < cfg_.n_robots; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    delivered_[kk] = delivers(k) ? 1 : 0;
    if (!disks_[kk].placed_at(pos_(k, 0), pos_(k, 1))) disks_[kk].place(grid_, pos_(k, 0), pos_(k, 1));
  }
}

// 2b. SNR measurements, kept by each robot and shared over its links.
void Mission::share_measurements() {
  const int n = cfg_.n_robots;
  for (int l = 0; l < n; ++l) {
    for (int j = 0; j < n; ++j)
      if (links_.linked(l, j))
        memory_->receive(l, static_cast<std::int64_t>(cell_index(pos_(j, 0), pos_(j, 1))));
    if (memory_->samples_due(l)) events_.push_back({l, EventKind::Samples});
  }
}

// 3.-4. The fusion center (Eq. 3) and the local assessments (Eq. 10).
void Mission::observe() {
  const int n = cfg_.n_robots;
  const double dt = cfg_.run.dt;
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (!delivered_[kk]) continue;
    fusion_.observe(disks_[kk], dt, truth_.field, rng_);
    ++delivered_count_[kk];
  }
  if (local_.size() == 1) {  // links "always": one map takes every delivered disk now
    for (int j = 0; j < n; ++j)
      if (delivered_[static_cast<std::size_t>(j)]) local_.observe(0, disks_[static_cast<std::size_t>(j)], dt);
    return;
  }
  // P_l takes the disks of the delivering robots linked to l, j in index order; the updates
  // wait for the reads that need them (LocalAssessments: the same maps, bit for bit).
  local_.begin_step();
  for (int j = 0; j < n; ++j)
    if (delivered_[static_cast<std::size_t>(j)]) local_.post(j, disks_[static_cast<std::size_t>(j)]);
  for (int l = 0; l < n; ++l)
    for (int j = 0; j < n; ++j)
      if (delivered_[static_cast<std::size_t>(j)] && links_.linked(l, j)) local_.receive(l, j, dt);
}

// 5, mode 1: Eq. (8), clipped to the workspace; ||f|| < eps1, or f = 0, stalls.
void Mission::move_gradient(int k) {
  const Eigen::Vector2d f = f_at(k, disks_[static_cast<std::size_t>(k)]);
  const double norm = std::sqrt(f.x() * f.x() + f.y() * f.y());
  // f = 0 has no direction: a stall even with eps1 = 0.
  if (norm < cfg_.controller.eps1 || !(norm > 0.0)) {
    events_.push_back({k, EventKind::Stalled});
    return;
  }
  const double x0 = grid_.x0(), y0 = grid_.y0();
  const double x1 = x0 + grid_.nx() * grid_.cell(), y1 = y0 + grid_.ny() * grid_.cell();
  const double s = cfg_.run.dt * cfg_.controller.kappa1 / norm;
  pos_(k, 0) = std::clamp(pos_(k, 0) + s * f.x(), x0, x1);
  pos_(k, 1) = std::clamp(pos_(k, 1) + s * f.y(), y0, y1);
}

// 5, mode 2: Eq. (13) exactly; "arrived" within arrive_tol, "gradient" (the literal rule).
void Mission::move_goto(int k) {
  const Eigen::Vector2d q = target_.row(k).transpose();
  const Eigen::Vector2d xi =
      goto_step(pos_.row(k).transpose(), q, cfg_.controller.kappa2, cfg_.run.dt, cfg_.controller.speed_limit);
  pos_.row(k) = xi.transpose();
  const Eigen::Vector2d e = xi - q;
  if (std::sqrt(e.x() * e.x() + e.y() * e.y()) < cfg_.controller.arrive_tol)
    events_.push_back({k, EventKind::Arrived});
  if (cfg_.controller.mode2_exit_on_gradient) {
    probe_.place(grid_, xi.x(), xi.y());
    const Eigen::Vector2d f = f_at(k, probe_);
    if (std::sqrt(f.x() * f.x() + f.y() * f.y()) >= cfg_.controller.eps1)
      events_.push_back({k, EventKind::Gradient});
  }
}

// 5. Controls with this step's P_l, then motion by mode.
void Mission::move_robots() {
  for (int k = 0; k < cfg_.n_robots; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    switch (static_cast<Mode>(mode_[kk])) {
      case Mode::Gradient: move_gradient(k); break;
      case Mode::GoTo: move_goto(k); break;
      case Mode::Wait:
        if (++wait_count_[kk] % cfg_.controller.wait_check_steps == 0)
          events_.push_back({k, EventKind::WaitCheck});
        break;
      case Mode::Stopped: break;
    }
  }
}

// 6.-7. Time, history, end.
void Mission::end_step() {
  ++step_;
  if (step_ % cfg_.run.record_every == 0) record();
  if (step_ == cfg_.run.n_steps) events_.push_back({-1, EventKind::End});
}

void Mission::step_once() {
  place_robots();
  if (links_.varies()) links_.draw(pos_, rng_);  // 2. else fixed
  if (memory_) share_measurements();
  observe();
  move_robots();
  end_step();
}

// Room for the whole run's rows (up to a million; beyond, the vectors grow as needed).
void Mission::reserve_history() {
  const std::size_t rows = static_cast<std::size_t>(
      std::min<std::int64_t>(cfg_.run.n_steps / cfg_.run.record_every + 1, std::int64_t{1} << 20));
  const std::size_t n = static_cast<std::size_t>(cfg_.n_robots);
  hist_.time.reserve(rows);
  hist_.position.reserve(rows * 2 * n);
  hist_.mode.reserve(rows * n);
  hist_.delivered.reserve(rows * n);
  hist_.mean_P.reserve(rows);
  hist_.mean_P_connected.reserve(rows);
}

std::vector<Event> Mission::advance(std::int64_t max_steps) {
  if (max_steps < 0) bad("max_steps must be >= 0, got " + str(max_steps));
  if (!robots_set_) throw std::logic_error("Mission.advance: call set_robots first");
  if (memory_ && !truth_.snr_set)
    throw std::logic_error("Mission.advance: measure_snr needs the SNR map; call set_snr first");
  if (hist_.rows() == 0) {
    reserve_history();
    for (int k = 0; k < cfg_.n_robots; ++k) delivered_[static_cast<std::size_t>(k)] = delivers(k) ? 1 : 0;
    record();
  }
  for (std::int64_t s = 0; s < max_steps; ++s) {
    if (step_ >= cfg_.run.n_steps) return {{-1, EventKind::End}};
    events_.clear();
    step_once();
    if (!events_.empty()) return events_;
  }
  return {};
}

}  // namespace commfield
