#pragma once
/// @brief The mission kernel: N robots estimating a field for a fusion center over fading
/// channels (the paper's Secs. II-III). It owns the fusion-center filter, the robots' local
/// assessments, the robot-robot links, the controller and the motion of each mode, and runs
/// step after step until an event that the driving strategy must decide on.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "commfield/connectivity.hpp"
#include "commfield/control.hpp"
#include "commfield/filter.hpp"
#include "commfield/grid.hpp"
#include "commfield/links.hpp"
#include "commfield/measurements.hpp"
#include "commfield/obstacles.hpp"
#include "commfield/paths.hpp"
#include "commfield/random.hpp"
#include "commfield/sensing.hpp"

namespace commfield {

/// @brief The run: step and length of the mission and the history's period.
struct RunConfig {
  double dt = 0.1;              ///< step (s) > 0
  std::int64_t n_steps = 1000;  ///< >= 1; the operation time is T = n_steps dt
  int record_every = 1;         ///< history sample period (steps) >= 1
  /// End the mission early once every robot is done (its predicted connected region
  /// explored, see Mission::destinations) and stopped: the event "end" at that step.
  bool stop_when_done = false;

  void validate() const;
};

/// @brief The sensing model Psi and the filters' prior. validate() names alpha and dmax as
/// psi_alpha and psi_dmax (the kernel's flat names).
struct SensingConfig {
  double P0 = 1.0;                 ///< initial error variance everywhere, > 0
  double alpha = 0.04;             ///< quartic Psi(d) = alpha (d^2 - dmax^2)^2, > 0
  double dmax = 5.0;               ///< sensing radius (m) > 0
  std::vector<double> psi_table;   ///< if non-empty: Psi on d = 0..dmax, uniform, ends in 0
  std::vector<double> dpsi_table;  ///< Psi' on the same distances
  /// With obstacles (MissionConfig::blocked non-empty): a cell whose centre a robot cannot
  /// see (the segment to it enters a blocked cell; blocked cells themselves) is not sensed,
  /// Psi = 0 there (Disk::set_occluder). No effect without obstacles.
  bool occlusion = true;

  void validate() const;
  /// @brief The Psi described: the quartic, or the tables when given.
  Sensing sensing() const;
};

/// @brief The controller (Eqs. 8, 9, 12, 13) and the mode events it raises.
struct ControllerConfig {
  double Pbar = 0.01;            ///< Phi(P) = P^2 if P > Pbar else 0, > 0
  double kappa1 = 0.5;           ///< mode-1 speed (m/s) > 0, Eq. (8)
  double kappa2 = 5.0;           ///< mode-2 gain (1/s) > 0, Eq. (13)
  double rho = 1e4;              ///< weight of grad(lambda_bar) in Eq. (9), >= 0
  double eps1 = 1e-3;            ///< ||f|| < eps1 stalls mode 1, >= 0
  double varsigma = 0.05;        ///< psi(d) = exp(-varsigma d) of Eq. (12) (1/m) > 0
  double speed_limit = 0.0;      ///< speed limit in every mode (m/s); <= 0: none (Eq. 13 literal)
  double accel_limit = 0.0;      ///< a robot's speed rises by at most this per second (m/s^2); 0: none
  double connected_level = 0.5;  ///< the predicted connected region: lambda_bar >= this, in (0, 1]
  double arrive_tol = 0.25;      ///< mode 2 arrives when ||xi - q*|| < arrive_tol (m) > 0
  bool mode2_exit_on_gradient = false;  ///< raise "gradient" in mode 2 once ||f|| >= eps1
  int wait_check_steps = 10;     ///< a mode-3 robot raises "wait_check" every this many steps

  void validate() const;
};

/// @brief Every parameter of a mission (metres, seconds, dB), by section of the scenario.
/// validate() throws std::invalid_argument naming the first bad field and what it allows.
struct MissionConfig {
  int n_robots = 2;        ///< N >= 1
  std::uint64_t seed = 0;  ///< the one generator: observation noise and link draws
  RunConfig run;
  SensingConfig sensing;
  ControllerConfig controller;
  LinkConfig links;         ///< robot-robot links (links.hpp)
  LearningConfig learning;  ///< the robots' SNR measurements (measurements.hpp)
  /// Cells no robot may enter (grid-shaped, true: blocked; empty: none), e.g. blocked_cells()
  /// of an obstacle map for the robots' height and footprint. The Mission checks its shape.
  BoolMap blocked;
  double footprint = 0.0;  ///< the footprint radius (m) `blocked` was inflated by (recorded) >= 0

  void validate() const;
};

/// @brief Robot modes of the switching strategy (Sec. III-B, Fig. 2).
enum class Mode : int { Stopped = 0, Gradient = 1, GoTo = 2, Wait = 3 };

/// @brief What a step can raise for the driving strategy.
enum class EventKind { Stalled, Arrived, Gradient, WaitCheck, Samples, End };
/// @brief Every event kind, in the order of their values.
inline constexpr EventKind kEventKinds[] = {EventKind::Stalled,   EventKind::Arrived,
                                            EventKind::Gradient,  EventKind::WaitCheck,
                                            EventKind::Samples,   EventKind::End};
/// @brief "stalled", "arrived", "gradient", "wait_check", "samples", "end": the one
/// definition of the names a strategy sees.
const char* event_name(EventKind kind);

struct Event {
  int robot;  ///< robot index, -1 for "end"
  EventKind kind;
  bool operator==(const Event& o) const { return robot == o.robot && kind == o.kind; }
};

/// @brief Rows recorded every record_every steps, the first at t = 0. Arrays are flat and
/// row-major: position (rows, N, 2), mode and delivered (rows, N).
struct History {
  int n_robots = 0;
  std::vector<double> time;
  std::vector<double> position;
  std::vector<int> mode;
  std::vector<std::uint8_t> delivered;  ///< the row's step delivered (t = 0: would deliver)
  std::vector<double> mean_P;            ///< sum(P) / n_cells = Pi(t) / |W| (Fig. 5)
  std::vector<double> mean_P_connected;  ///< mean of P over C; NaN if C is empty
  std::vector<double> mean_P_free;  ///< mean of P over the free cells (set_free_cells); else NaN
  std::size_t rows() const { return time.size(); }
};

/// @brief Robot positions and sensing of one mission, advanced step by step.
///
/// One step t -> t + dt, robots held at xi during the step:
///  1. robot k delivers iff snr_db at its cell >= threshold (Eq. 2);
///  2. robot-robot links are drawn (symmetric, diagonal true; fading: one normal per pair
///     a < b in order, before the step's observation noise); with measure_snr each robot l
///     keeps the SNR of the cell of every robot linked to it (itself included), and raises
///     "samples" (before the step's other events) when sample_event_count new cells wait;
///  3. fusion-center filter (Eq. 3) over each delivering robot's disk, robots in index order
///     (with obstacles and sensing.occlusion every disk, the controller's too, leaves out the
///     cells its robot cannot see: Disk::set_occluder);
///  4. local assessments (Eq. 10): P_l takes the disks of every delivering j in {l} and the
///     robots linked to l, j in index order;
///  5. controls with the P_l of this step, then motion by mode: 1 Eq. (8) (clipped to the
///     workspace; ||f|| < eps1, or f = 0, stalls: "stalled", no motion), 2 Eq. (13) exactly
///     ("arrived" when ||xi - q*|| < arrive_tol after the move; with mode2_exit_on_gradient
///     "gradient" when ||f|| >= eps1 at the new position), 3 stays ("wait_check" every
///     wait_check_steps steps), 0 stays;
///     limits: a step is at most speed_limit dt long (speed_limit > 0) and at most
///     (v + accel_limit dt) dt with v the robot's speed over the previous step (accel_limit
///     > 0; braking and turning are not limited);
///     obstacles (config.blocked non-empty): no robot ever enters a blocked cell. Mode 1
///     slides: when the step's segment enters a blocked cell the robot keeps the step's
///     components that stay free, the larger one first, one axis at a time (no free
///     component: "stalled", no motion). Mode 2 follows a shortest free path to q*
///     (paths.hpp: from the robot's position to the centre of the next cell of the path,
///     along the centres, the last leg to q*), the remaining path length L decaying as
///     Eq. (13) integrated exactly, L <- L exp(-kappa2 dt), or moving at the speed limit;
///  6. t = step * dt; after step n_steps the event "end" (robot -1) and no more motion (with
///     stop_when_done also before a step once every robot is done and stopped);
///  7. every record_every steps a history row (delivered: the flags of step 1); an early end
///     (stop_when_done) ends the history with a row of the final state (modes all 0).
/// The first history row (t = 0) is recorded by the first advance(). A seed fixes a run bit
/// for bit for a given build (the SIMD reductions' order is the compiler's).
class Mission {
 public:
  Mission(const Grid& grid, const MissionConfig& config);

  /// @brief The true field s(q) (default 0).
  void set_field(const GridMapRef& s);
  /// @brief The true SNR map (dB) and threshold: a packet from a robot reaches the fusion
  /// center iff snr_db at its cell >= threshold; C = {snr_db >= threshold}. Default: every
  /// cell connected.
  void set_snr(const GridMapRef& snr_db, double threshold);
  /// @brief The free cells of a real place (true: no obstacle), over which the history's
  /// mean_P_free is kept from the next recorded row on (NaN before, and without this call).
  void set_free_cells(const BoolMapRef& free);
  /// @brief The planner's lambda_bar and its gradient at cell centres (default 1 and 0),
  /// for every robot (robot = -1) or for robot k only (its own channel model). The
  /// destination search (Eq. 12) reads this map; so does the controller (Eq. 9), by bilinear
  /// interpolation at the robot's position, until set_connectivity_source gives it another
  /// source (this call makes the map the controller's source again).
  void set_connectivity(const GridMapRef& lambda_bar, const GridMapRef& grad_x,
                        const GridMapRef& grad_y, int robot = -1);
  /// @brief The controller's (Eq. 9) lambda_bar and gradient from now on, for every robot
  /// (robot = -1) or robot k: e.g. a PredictorConnectivity over the robot's channel model,
  /// evaluated at the robot's exact position each step. The destination search keeps the
  /// map of set_connectivity. Throws std::invalid_argument for a null source.
  void set_connectivity_source(std::shared_ptr<const ConnectivitySource> source, int robot = -1);
  /// @brief The robot-robot links see these obstacles from the next step on (links.hpp):
  /// disk links need 3-D line of sight, fading links lose the knife-edge diffraction loss
  /// (the radio's) over the path between the two robots. Without this call the links are
  /// those of free space. Throws std::invalid_argument unless the map lies on the mission's
  /// grid.
  void set_link_obstacles(const Obstacles& obstacles, const Radio& radio);
  /// @brief The links of the last step (before the first: those of the constructor).
  const LinkModel& links() const { return links_; }
  /// @brief How robot k's controller evaluates lambda_bar now.
  LambdaEval lambda_eval(int k) const;
  /// @brief Positions (N, 2) inside the workspace (and in free cells), modes (N) in 0..3,
  /// targets (N, 2) (used in mode 2, where they must lie inside the workspace; with obstacles
  /// in a free cell reachable from the robot's position).
  void set_robots(const PointsRef& positions, const Eigen::Ref<const Eigen::VectorXi>& modes,
                  const PointsRef& targets);
  /// @brief One robot's mode and target. A robot's wait-check count starts when it enters
  /// mode 3.
  void set_robot(int k, int mode, const Eigen::Vector2d& target);

  double time() const { return static_cast<double>(step_) * cfg_.run.dt; }
  std::int64_t step() const { return step_; }
  const Points& positions() const { return pos_; }
  Eigen::VectorXi modes() const;
  const Points& targets() const { return target_; }
  /// @brief Fusion-center variance P and estimate s_hat.
  GridMap P() const { return fusion_.P(); }
  GridMap s_hat() const { return fusion_.s_hat(); }
  /// @brief Robot k's assessment P_k.
  GridMap P_local(int k) const;
  /// @brief Packets delivered to the fusion center per robot (one per step).
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1> delivered_counts() const;

  /// @brief Runs steps until one raises an event (the whole step runs for every robot, and
  /// all of its events are returned, robots in index order, "end" last) or max_steps steps
  /// ran (empty). After the end it runs nothing and returns {(-1, End)}.
  std::vector<Event> advance(std::int64_t max_steps);
  const History& history() const { return hist_; }

  /// @brief The sums of Eq. (9) for robot k's P_k at an arbitrary point xi.
  ControlTerms controller_terms(int k, const Eigen::Vector2d& xi) const;
  /// @brief f of Eq. (9) at robot k's position.
  Eigen::Vector2d control(int k) const;

  struct LambdaAt {
    Vector lam;   ///< (n)
    Points grad;  ///< (n, 2)
  };
  /// @brief The lambda_bar and gradient robot k's controller uses (its source: the
  /// interpolated map or the exact predictor), at each point.
  LambdaAt lambda_at(const PointsRef& points, int robot = 0) const;

  using Measurements = commfield::Measurements;
  /// @brief The cells robot k has measured or received (measure_snr) since the last call,
  /// in the order it got them, each once per mission, with their SNR (dB).
  Measurements take_measurements(int k);

  struct Destinations {
    Points targets;   ///< (n, 2); a robot's own position where none was found
    BoolArray found;  ///< (n)
  };
  /// @brief Eq. (12) for each listed robot, from its P_l, its lambda_bar and its position.
  /// `exclude`: none (empty), or one grid-shaped mask per listed robot of the cells it may
  /// not go to (an empty mask: none); cells nearer than min_distance to the robot are not
  /// candidates either (see find_destination). With obstacles psi(d) of Eq. (12) takes the
  /// shortest free path length from the robot (paths.hpp, plus the way from the robot to
  /// its cell's centre) and unreachable or blocked cells are no candidates.
  /// With run.stop_when_done, a robot whose predicted connected region is explored (no
  /// cell with lambda_bar >= connected_level, P_l > Pbar, reachable and not excluded) is
  /// done: found = false and the target is where it should hold: its position if it
  /// delivers from there, else the centre of the cell it last delivered from (its position
  /// if none).
  /// The first such search records the robot's done time.
  Destinations destinations(const std::vector<int>& robots,
                            const std::vector<BoolMap>& exclude = {},
                            double min_distance = 0.0);

  /// @brief Whether each robot is done (see destinations) and the time it became done (NaN
  /// while not).
  const std::vector<std::uint8_t>& done() const { return done_; }
  const std::vector<double>& done_time() const { return done_time_; }
  /// @brief Whether the mission ended before n_steps (stop_when_done).
  bool ended_early() const { return ended_early_; }
  /// @brief Whether cell (i, j) is blocked (false without obstacles).
  bool blocked(int i, int j) const;
  /// @brief Whether robot k, where it stands now, senses the cell holding (x, y): Psi > 0
  /// there, as its sensing disk holds it (the cell centre strictly within dmax and, with
  /// obstacles and sensing.occlusion, in view: segment_free from the robot to the centre).
  /// Throws std::invalid_argument for a bad robot index or a point outside the workspace.
  bool senses(int k, double x, double y) const;

  const Grid& grid() const { return grid_; }
  const MissionConfig& config() const { return cfg_; }

 private:
  void check_robot(int k, const char* what) const;
  void check_target(int k, int mode, double x, double y) const;
  void set_mode(int k, int mode);
  std::size_t cell_index(double x, double y) const;
  bool delivers(int k) const;
  // One step: its phases, in order.
  void step_once();
  void place_robots();
  void share_measurements();
  void observe();
  void move_robots();
  void move_gradient(int k);
  void move_goto(int k);
  void end_step();
  bool all_done() const;
  bool explored(int k, const DestinationLimits& limits) const;
  double step_length(int k, double wanted) const;
  bool obstacles() const { return cfg_.blocked.size() > 0; }
  const DistanceField& route(int k);
  Eigen::Vector2d slide(const Eigen::Vector2d& from, const Eigen::Vector2d& to) const;
  Eigen::Vector2d follow_route(int k, double kappa2, double dt, double limit);
  void record();
  void reserve_history();

  ControlTerms terms_at(int k, const Disk& disk) const;
  Eigen::Vector2d f_at(int k, const Disk& disk) const;
  /// Robot k's P_k information, every update run.
  const GridMap& local_information(int k) const { return local_.information(local_.map_of(k)); }
  const ConnectivityMap& conn(int k) const { return *conn_[static_cast<std::size_t>(k)]; }
  const ConnectivitySource& source(int k) const { return *source_[static_cast<std::size_t>(k)]; }

  Grid grid_;
  MissionConfig cfg_;
  Sensing sensing_;
  Rng rng_;
  FusionFilter fusion_;
  LocalAssessments local_;  // one per robot; a single shared one for "always"
  LinkModel links_;
  std::optional<SnrMemory> memory_;  // with measure_snr
  // Robot k plans on *conn_[k]; robots without a model of their own share one map.
  std::vector<std::shared_ptr<const ConnectivityMap>> conn_;
  // Robot k's controller (Eq. 9) reads *source_[k]: its map, or an exact source.
  std::vector<std::shared_ptr<const ConnectivitySource>> source_;
  // The truth the robots sense: the field, the SNR map and its connected cells C.
  struct Truth {
    GridMap field, snr_db;
    BoolMap connected;  // snr_db >= threshold
    bool snr_set = false;
  } truth_;

  Points pos_, target_;
  std::vector<int> mode_, wait_count_;
  std::vector<std::int64_t> delivered_count_;
  std::vector<std::uint8_t> delivered_;
  std::vector<Disk> disks_;
  Disk probe_;
  // The occluding mask of the sensing disks (cfg_.blocked; null: no occlusion).
  std::shared_ptr<const BoolMap> occluder_;
  Disk make_disk() const { return Disk(grid_, sensing_, occluder_); }
  std::vector<Event> events_;
  // Motion limits and obstacles: the speed over the last step, each mode-2 robot's
  // distance field from its target cell (rebuilt when the target cell changes), the done
  // state and the last position each robot delivered from (NaN: never).
  std::vector<double> speed_;
  std::vector<std::optional<DistanceField>> route_;
  std::vector<std::uint8_t> done_;
  std::vector<double> done_time_;
  Points last_delivered_;
  bool ended_early_ = false;
  bool robots_set_ = false;
  bool free_set_ = false;  // set_free_cells was called: the history keeps mean_P_free
  std::int64_t step_ = 0;
  History hist_;
};

}  // namespace commfield
