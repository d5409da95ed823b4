#include "commfield/mission.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "commfield/validation.hpp"

namespace commfield {

namespace {

const MissionConfig& validated(const MissionConfig& c) {
  c.validate();
  return c;
}

// Teams of at least this many robots add their local assessments' deferred updates
// regrouped by sender (LocalAssessments::Order::Regrouped: one map update per linked pair
// and batch); smaller teams, the paper's two robots among them, keep the eager order bit
// for bit, where regrouping gains nothing.
constexpr int kRegroupFrom = 8;

// Teams of at least this many robots prefetch each robot's cells while the robot before it
// is handled (the maps outgrow the caches; a hint only, no value changes).
constexpr int kPrefetchFrom = 16;

LocalAssessments::Order local_order(int n_robots) {
  return n_robots >= kRegroupFrom ? LocalAssessments::Order::Regrouped
                                  : LocalAssessments::Order::Eager;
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
  require_nonnegative("accel_limit", accel_limit);
  if (!(connected_level > 0.0 && connected_level <= 1.0))
    bad("connected_level must be in (0, 1], got " + str(connected_level));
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
  require_nonnegative("footprint", footprint);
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
             cfg_.n_robots, 0, local_order(cfg_.n_robots)),
      links_(cfg_.links, cfg_.n_robots),
      conn_(static_cast<std::size_t>(cfg_.n_robots), std::make_shared<const ConnectivityMap>(grid)),
      source_(conn_.begin(), conn_.end()),
      truth_{GridMap::Zero(grid.nx(), grid.ny()), GridMap::Zero(grid.nx(), grid.ny()),
             BoolMap::Constant(grid.nx(), grid.ny(), true), false},
      pos_(Points::Zero(cfg_.n_robots, 2)),
      target_(Points::Zero(cfg_.n_robots, 2)),
      mode_(static_cast<std::size_t>(cfg_.n_robots), 0),
      wait_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_count_(static_cast<std::size_t>(cfg_.n_robots), 0),
      delivered_(static_cast<std::size_t>(cfg_.n_robots), 0),
      probe_(grid, sensing_),
      speed_(static_cast<std::size_t>(cfg_.n_robots), 0.0),
      route_(static_cast<std::size_t>(cfg_.n_robots)),
      done_(static_cast<std::size_t>(cfg_.n_robots), 0),
      done_time_(static_cast<std::size_t>(cfg_.n_robots), std::numeric_limits<double>::quiet_NaN()),
      last_delivered_(Points::Constant(cfg_.n_robots, 2, std::numeric_limits<double>::quiet_NaN())) {
  if (obstacles()) require_grid_shape(cfg_.blocked, grid_, "blocked");
  if (obstacles() && cfg_.sensing.occlusion) {
    occluder_ = std::make_shared<const BoolMap>(cfg_.blocked);
    probe_.set_occluder(grid_, occluder_);
  }
  for (int k = 0; k < cfg_.n_robots; ++k) disks_.emplace_back(grid, sensing_, occluder_);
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

void Mission::set_free_cells(const BoolMapRef& free) {
  require_grid_shape(free, grid_, "free");
  fusion_.set_free(free);
  free_set_ = true;
}

void Mission::set_connectivity(const GridMapRef& lambda_bar, const GridMapRef& grad_x,
                               const GridMapRef& grad_y, int robot) {
  if (robot != -1) check_robot(robot, "set_connectivity");
  auto map = std::make_shared<ConnectivityMap>(grid_);
  map->set(lambda_bar, grad_x, grad_y);
  if (robot == -1) {
    std::fill(conn_.begin(), conn_.end(), map);
    std::fill(source_.begin(), source_.end(), map);
  } else {
    const auto k = static_cast<std::size_t>(robot);
    source_[k] = map;
    conn_[k] = std::move(map);
  }
}

void Mission::set_connectivity_source(std::shared_ptr<const ConnectivitySource> source,
                                      int robot) {
  if (robot != -1) check_robot(robot, "set_connectivity_source");
  if (!source) bad("set_connectivity_source: source must not be null");
  if (robot == -1)
    std::fill(source_.begin(), source_.end(), source);
  else
    source_[static_cast<std::size_t>(robot)] = std::move(source);
}

void Mission::set_link_obstacles(const Obstacles& obstacles, const Radio& radio) {
  const Grid& g = obstacles.grid();
  if (g.nx() != grid_.nx() || g.ny() != grid_.ny() || g.x0() != grid_.x0() ||
      g.y0() != grid_.y0() || g.cell() != grid_.cell())
    bad("set_link_obstacles: the obstacle map's grid (" + str(g.nx()) + " x " + str(g.ny()) +
        " cells of " + str(g.cell()) + " m at (" + str(g.x0()) + ", " + str(g.y0()) +
        ")) must be the mission's (" + str(grid_.nx()) + " x " + str(grid_.ny()) +
        " cells of " + str(grid_.cell()) + " m at (" + str(grid_.x0()) + ", " +
        str(grid_.y0()) + "))");
  links_.set_obstacles(std::make_shared<const Obstacles>(obstacles), radio);
}

LambdaEval Mission::lambda_eval(int k) const {
  check_robot(k, "lambda_eval");
  return source(k).evaluation();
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
  // Every mode keeps its target (a later mode 2 may not give one): never a NaN.
  require_point(("target of robot " + str(k)).c_str(), x, y);
  if (mode != static_cast<int>(Mode::GoTo)) return;
  if (!grid_.contains(x, y))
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
    if (obstacles() && cfg_.blocked.data()[cell_index(x, y)])
      bad("position of robot " + str(k) + " = (" + str(x) + ", " + str(y) +
          ") lies in a blocked cell; start positions must lie in free cells");
    check_mode(k, modes(k));
    check_target(k, modes(k), targets(k, 0), targets(k, 1));
  }
  pos_ = positions;
  target_ = targets;
  for (int k = 0; k < n; ++k) {
    set_mode(k, modes(k));
    route_[static_cast<std::size_t>(k)].reset();
    if (modes(k) == static_cast<int>(Mode::GoTo) && obstacles()) (void)route(k);
  }
  robots_set_ = true;
}

void Mission::set_robot(int k, int mode, const Eigen::Vector2d& target) {
  check_robot(k, "set_robot");
  check_mode(k, mode);
  check_target(k, mode, target.x(), target.y());
  if (mode == static_cast<int>(Mode::GoTo) && obstacles()) {
    const Eigen::Vector2d old = target_.row(k).transpose();
    const int old_mode = mode_[static_cast<std::size_t>(k)];
    target_.row(k) = target.transpose();
    try {
      (void)route(k);  // throws for a blocked or unreachable target
    } catch (...) {
      target_.row(k) = old.transpose();
      mode_[static_cast<std::size_t>(k)] = old_mode;
      throw;
    }
  }
  set_mode(k, mode);
  target_.row(k) = target.transpose();
}

bool Mission::blocked(int i, int j) const {
  if (i < 0 || i >= grid_.nx() || j < 0 || j >= grid_.ny())
    bad("blocked: cell (" + str(i) + ", " + str(j) + ") must lie in the grid");
  return obstacles() && cfg_.blocked(i, j);
}

// Robot k's distance field from its target's cell, rebuilt when that cell changed; throws
// when the target lies in a blocked cell or the robot cannot reach it.
const DistanceField& Mission::route(int k) {
  const auto kk = static_cast<std::size_t>(k);
  const long t = static_cast<long>(cell_index(target_(k, 0), target_(k, 1)));
  if (cfg_.blocked.data()[t])
    bad("target of robot " + str(k) + " (mode 2) = (" + str(target_(k, 0)) + ", " +
        str(target_(k, 1)) + ") lies in a blocked cell");
  const long here = static_cast<long>(cell_index(pos_(k, 0), pos_(k, 1)));
  if (!route_[kk] || route_[kk]->source != t || !route_[kk]->reachable(here)) {
    // Dijkstra from the target until a little beyond the robot's cell: every cell the robot
    // passes on its way is nearer the target, so settled.
    const int ti = static_cast<int>(t / grid_.ny()), tj = static_cast<int>(t % grid_.ny());
    double limit = std::numeric_limits<double>::infinity();
    const double margin = 2.0 * grid_.cell();
    route_[kk] = distance_field(grid_, cfg_.blocked, ti, tj, 0.0, [&](long f, double d) {
      if (f == here) limit = d + margin;
      return d <= limit;
    });
  }
  if (!route_[kk]->reachable(here))
    bad("target of robot " + str(k) + " (mode 2) = (" + str(target_(k, 0)) + ", " +
        str(target_(k, 1)) + ") cannot be reached from its position (" + str(pos_(k, 0)) +
        ", " + str(pos_(k, 1)) + ") without entering a blocked cell");
  return *route_[kk];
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
  return control_input(terms_at(k, disk), source(k).connectivity_at(disk.x(), disk.y()),
                       cfg_.controller.rho);
}

ControlTerms Mission::controller_terms(int k, const Eigen::Vector2d& xi) const {
  check_robot(k, "controller_terms");
  if (!xi.allFinite()) bad("controller_terms: xi must be finite, got (" + str(xi.x()) + ", " + str(xi.y()) + ")");
  Disk d = make_disk();
  d.place(grid_, xi.x(), xi.y());
  return terms_at(k, d);
}

Eigen::Vector2d Mission::control(int k) const {
  check_robot(k, "control");
  Disk d = make_disk();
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
    const auto v = source(robot).connectivity_at(x, y);
    out.lam(r) = v.lam;
    out.grad.row(r) = v.grad.transpose();
  }
  return out;
}

Mission::Destinations Mission::destinations(const std::vector<int>& robots,
                                            const std::vector<BoolMap>& exclude,
                                            double min_distance) {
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
    if (cfg_.run.stop_when_done && explored(k, limits)) {
      const auto kk = static_cast<std::size_t>(k);
      if (!done_[kk]) {
        done_[kk] = 1;
        done_time_[kk] = time();
      }
      // Hold where it is if its packets get through, else at the centre of the cell it last
      // delivered from (a connected cell; arrive_tol <= h / 2 arrives inside it).
      if (delivers(k) || !std::isfinite(last_delivered_(k, 0))) {
        out.targets.row(r) = pos_.row(k);
      } else {
        const CellOf c = cell_of_point(grid_, last_delivered_.row(k).transpose());
        out.targets.row(r) = Eigen::RowVector2d(grid_.cx(c.i), grid_.cy(c.j));
      }
      out.found(r) = false;
      continue;
    }
    const Eigen::Vector2d xi = pos_.row(k).transpose();
    // With obstacles psi(d) takes the shortest free path from the robot (Eq. 12).
    const Destination d =
        obstacles() ? find_destination_on_paths(grid_, local_information(k), cfg_.controller.Pbar,
                                                conn(k).lambda_bar(), cfg_.controller.varsigma, xi,
                                                cfg_.blocked, limits)
                    : find_destination(grid_, local_information(k), cfg_.controller.Pbar,
                                       conn(k).lambda_bar(), cfg_.controller.varsigma, xi, limits);
    out.targets.row(r) = d.q.transpose();
    out.found(r) = d.found;
  }
  return out;
}

// Whether robot k has nothing left to explore in its predicted connected region: no cell
// with lambda_bar >= connected_level and P_k > Pbar that it may go to (not excluded; with
// obstacles reachable: a Dijkstra from the robot that stops at the first such cell).
bool Mission::explored(int k, const DestinationLimits& limits) const {
  const double* I = local_information(k).data();
  const double* L = conn(k).lambda_bar().data();
  const bool* X = limits.exclude ? limits.exclude->data() : nullptr;
  const double level = cfg_.controller.connected_level, Pbar = cfg_.controller.Pbar;
  auto open = [&](long f) { return L[f] >= level && 1.0 / I[f] > Pbar && !(X && X[f]); };
  if (!obstacles()) {
    for (long f = 0; f < grid_.size(); ++f)
      if (open(f)) return false;
    return true;
  }
  bool found = false;
  const CellOf c = cell_of_point(grid_, pos_.row(k).transpose());
  (void)distance_field(grid_, cfg_.blocked, c.i, c.j, 0.0, [&](long f, double) {
    found = open(f);
    return !found;
  });
  return !found;
}

// ---------------------------------------------------------------------------------- stepping

bool Mission::senses(int k, double x, double y) const {
  check_robot(k, "senses");
  if (!std::isfinite(x) || !std::isfinite(y) || !grid_.contains(x, y))
    bad("senses: point (" + str(x) + ", " + str(y) + ") must lie in the workspace");
  const CellOf c = cell_of_point(grid_, Eigen::Vector2d(x, y));
  const Eigen::Vector2d from(pos_(k, 0), pos_(k, 1)), centre(grid_.cx(c.i), grid_.cy(c.j));
  const double dmax = sensing_.dmax();
  if ((centre - from).squaredNorm() >= dmax * dmax) return false;
  return !occluder_ || segment_free(grid_, BoolMapRef(*occluder_), from, centre);
}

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
  hist_.mean_P_free.push_back(free_set_ && fusion_.free_size() > 0
                                  ? fusion_.sum_P_free() / static_cast<double>(fusion_.free_size())
                                  : std::numeric_limits<double>::quiet_NaN());
}

// 1. Who reaches the fusion center (Eq. 2), and the sensing disks at the held positions.
void Mission::place_robots() {
  for (int k = 0; k < cfg_.n_robots; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    delivered_[kk] = delivers(k) ? 1 : 0;
    if (delivered_[kk]) last_delivered_.row(k) = pos_.row(k);
    if (!disks_[kk].placed_at(pos_(k, 0), pos_(k, 1))) disks_[kk].place(grid_, pos_(k, 0), pos_(k, 1));
  }
}

// 2b. SNR measurements, kept by each robot and shared over its links.
void Mission::share_measurements() {
  const int n = cfg_.n_robots;
  for (int l = 0; l < n; ++l) {
    links_.for_each_linked(l, [&](int j) {
      memory_->receive(l, static_cast<std::int64_t>(cell_index(pos_(j, 0), pos_(j, 1))));
    });
    if (memory_->samples_due(l)) events_.push_back({l, EventKind::Samples});
  }
}

// 3.-4. The fusion center (Eq. 3) and the local assessments (Eq. 10).
void Mission::observe() {
  const int n = cfg_.n_robots;
  const double dt = cfg_.run.dt;
  // With many robots the maps are far larger than the caches: each robot's cells are asked
  // for while the robot before it is observed.
  const bool hint = n >= kPrefetchFrom;
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (!delivered_[kk]) continue;
    if (hint)
      for (int k2 = k + 1; k2 < n; ++k2)
        if (delivered_[static_cast<std::size_t>(k2)]) {
          fusion_.prefetch(disks_[static_cast<std::size_t>(k2)], truth_.field);
          break;
        }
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
    links_.for_each_linked(l, [&](int j) {
      if (delivered_[static_cast<std::size_t>(j)]) local_.receive(l, j, dt);
    });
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
  const double s = step_length(k, cfg_.run.dt * cfg_.controller.kappa1) / norm;
  const Eigen::Vector2d from = pos_.row(k).transpose();
  Eigen::Vector2d to(std::clamp(from.x() + s * f.x(), x0, x1), std::clamp(from.y() + s * f.y(), y0, y1));
  if (obstacles()) {
    to = slide(from, to);
    if (to == from) {  // every component of the step enters a blocked cell
      events_.push_back({k, EventKind::Stalled});
      return;
    }
  }
  pos_.row(k) = to.transpose();
}

// The length of a step that wants `wanted` metres: at most speed_limit dt and (v +
// accel_limit dt) dt; exactly `wanted` without limits.
double Mission::step_length(int k, double wanted) const {
  const double dt = cfg_.run.dt, v = cfg_.controller.speed_limit, a = cfg_.controller.accel_limit;
  double len = wanted;
  if (v > 0.0) len = std::min(len, v * dt);
  if (a > 0.0) len = std::min(len, (speed_[static_cast<std::size_t>(k)] + a * dt) * dt);
  return len;
}

// Mode-1 sliding: the whole step if its segment stays in free cells, else its components
// one axis at a time, the larger first, each kept only if its segment stays free.
Eigen::Vector2d Mission::slide(const Eigen::Vector2d& from, const Eigen::Vector2d& to) const {
  if (segment_free(grid_, cfg_.blocked, from, to)) return to;
  const int first = std::abs(to.x() - from.x()) >= std::abs(to.y() - from.y()) ? 0 : 1;
  Eigen::Vector2d p = from;
  for (const int axis : {first, 1 - first}) {
    Eigen::Vector2d q = p;
    q(axis) = to(axis);
    if (q != p && segment_free(grid_, cfg_.blocked, p, q)) p = q;
  }
  return p;
}

// Mode 2 among obstacles: along the shortest free path to the target (see the class
// comment), the remaining length L shrinking as Eq. (13) integrated exactly, or by limit dt
// while kappa2 L > limit > 0.
Eigen::Vector2d Mission::follow_route(int k, double kappa2, double dt, double limit) {
  const DistanceField& f = route(k);
  const Eigen::Vector2d q = target_.row(k).transpose();
  const int ny = grid_.ny();
  auto centre = [&](long c) {
    return Eigen::Vector2d(grid_.cx(static_cast<int>(c / ny)), grid_.cy(static_cast<int>(c % ny)));
  };
  Eigen::Vector2d p = pos_.row(k).transpose();
  const long c0 = static_cast<long>(cell_index(p.x(), p.y()));
  // Waypoints: the next cell's centre, then on along the field, the target cell's centre,
  // q; from inside the target cell straight to q.
  long c = c0 == f.source ? -1 : f.next[static_cast<std::size_t>(c0)];
  const double tail = (centre(f.source) - q).norm();
  const double L = c < 0 ? (q - p).norm() : (centre(c) - p).norm() + f.at(c) + tail;
  double s = L * (1.0 - std::exp(-kappa2 * dt));
  if (limit > 0.0 && kappa2 * L > limit) s = std::min(limit * dt, L);
  while (s > 0.0) {
    const Eigen::Vector2d w = c < 0 ? q : centre(c);
    const double d = (w - p).norm();
    if (s < d) {
      p += (w - p) * (s / d);
      break;
    }
    p = w;
    s -= d;
    if (c < 0) break;  // at q
    c = c == f.source ? -1 : f.next[static_cast<std::size_t>(c)];
  }
  return p;
}

// 5, mode 2: Eq. (13) exactly; "arrived" within arrive_tol, "gradient" (the literal rule).
void Mission::move_goto(int k) {
  const Eigen::Vector2d q = target_.row(k).transpose();
  const double dt = cfg_.run.dt;
  double limit = cfg_.controller.speed_limit;
  if (cfg_.controller.accel_limit > 0.0) {
    const double v = speed_[static_cast<std::size_t>(k)] + cfg_.controller.accel_limit * dt;
    limit = limit > 0.0 ? std::min(limit, v) : v;
  }
  const Eigen::Vector2d xi = obstacles()
                                 ? follow_route(k, cfg_.controller.kappa2, dt, limit)
                                 : goto_step(pos_.row(k).transpose(), q, cfg_.controller.kappa2, dt, limit);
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
  const int n = cfg_.n_robots;
  for (int k = 0; k < n; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    // The next mode-1 robot's cells of its map, read by its controller (see observe()).
    if (n >= kPrefetchFrom && k + 1 < n && mode_[kk + 1] == static_cast<int>(Mode::Gradient))
      local_.prefetch(local_.map_of(k + 1), disks_[kk + 1]);
    const double px = pos_(k, 0), py = pos_(k, 1);
    switch (static_cast<Mode>(mode_[kk])) {
      case Mode::Gradient: move_gradient(k); break;
      case Mode::GoTo: move_goto(k); break;
      case Mode::Wait:
        if (++wait_count_[kk] % cfg_.controller.wait_check_steps == 0)
          events_.push_back({k, EventKind::WaitCheck});
        break;
      case Mode::Stopped: break;
    }
    const double dx = pos_(k, 0) - px, dy = pos_(k, 1) - py;
    speed_[kk] = std::sqrt(dx * dx + dy * dy) / cfg_.run.dt;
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
  hist_.mean_P_free.reserve(rows);
}

// stop_when_done: every robot done and stopped.
bool Mission::all_done() const {
  if (!cfg_.run.stop_when_done) return false;
  for (int k = 0; k < cfg_.n_robots; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (!done_[kk] || mode_[kk] != static_cast<int>(Mode::Stopped)) return false;
  }
  return true;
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
    if (step_ >= cfg_.run.n_steps || ended_early_) return {{-1, EventKind::End}};
    if (all_done()) {  // the mission ends now; its last state is the history's last row
      ended_early_ = true;
      if (hist_.time.back() != time()) {
        record();
      } else {  // the last row is this step's: it takes the stops decided after it
        const std::size_t n = static_cast<std::size_t>(cfg_.n_robots);
        std::copy(mode_.begin(), mode_.end(), hist_.mode.end() - static_cast<std::ptrdiff_t>(n));
      }
      return {{-1, EventKind::End}};
    }
    events_.clear();
    step_once();
    if (!events_.empty()) return events_;
  }
  return {};
}

}  // namespace commfield
