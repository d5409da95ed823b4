// commfield._core.Mission, its robot modes and event names, and the destination search:
// argument conversion only.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <sstream>
#include <string>

#include "commfield/kriging.hpp"
#include "commfield/local_kriging.hpp"
#include "commfield/mission.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;
using commfield::bindings::released;

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string shape_of(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s << (d ? ", " : "") << a.shape(d);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

DoubleArray as_doubles(const py::handle& obj, const char* name) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be an array-like of numbers");
  }
  return a;
}

// Unless a grid-shaped input is 2-D (the core checks that it has the grid's shape).
void require_2d(const py::array& a, const Grid& g, const char* name) {
  if (a.ndim() == 2) return;
  std::ostringstream s;
  s << name << " must have the grid's shape (" << g.nx() << ", " << g.ny() << "), got "
    << shape_of(a);
  throw py::value_error(s.str());
}

// A grid map: any 2-D array-like, viewed without a copy when already a C-ordered float64 array.
Eigen::Map<const GridMap> grid_map(const DoubleArray& a, const Grid& g, const char* name) {
  require_2d(a, g, name);
  return Eigen::Map<const GridMap>(a.data(), a.shape(0), a.shape(1));
}

// A grid-shaped mask (None: none, an empty BoolMap), copied.
BoolMap bool_map(const py::handle& obj, const Grid& g, const char* name) {
  if (obj.is_none()) return BoolMap();
  using BoolArrayC = py::array_t<bool, py::array::c_style | py::array::forcecast>;
  const BoolArrayC a = BoolArrayC::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be an array-like of booleans or None");
  }
  require_2d(a, g, name);
  return Eigen::Map<const BoolMap>(a.data(), a.shape(0), a.shape(1));
}

// One mask per listed robot from None (no masks) or a sequence of masks and Nones.
std::vector<BoolMap> bool_maps(const py::object& obj, const Grid& g, const char* name) {
  std::vector<BoolMap> out;
  if (obj.is_none()) return out;
  if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::str>(obj))
    throw py::type_error(std::string(name) + " must be None or a sequence of one mask (or None) "
                         "per listed robot");
  for (const py::handle item : obj) out.push_back(bool_map(item, g, name));
  return out;
}

// Points: shape (n, 2); with one_ok also a single point of shape (2,).
Eigen::Map<const Points> points(const DoubleArray& a, const char* name, bool one_ok) {
  if (a.ndim() == 2 && a.shape(1) == 2) return Eigen::Map<const Points>(a.data(), a.shape(0), 2);
  if (one_ok && a.ndim() == 1 && a.shape(0) == 2) return Eigen::Map<const Points>(a.data(), 1, 2);
  throw py::value_error(std::string(name) + " must have shape (n, 2)" +
                        (one_ok ? " or (2,)" : "") + ", got " + shape_of(a));
}

Eigen::Vector2d point(const py::handle& obj, const char* name) {
  const DoubleArray a = as_doubles(obj, name);
  if (a.size() != 2 || a.ndim() > 2 || (a.ndim() == 2 && a.shape(0) != 1))
    throw py::value_error(std::string(name) + " must be one point (x, y) of shape (2,), got " +
                          shape_of(a));
  return Eigen::Vector2d(a.data()[0], a.data()[1]);
}

// Modes: integers (an integral float array is accepted), shape (n,).
Eigen::VectorXi int_modes(const py::handle& obj) {
  py::array raw = py::array::ensure(obj);
  if (!raw) {
    PyErr_Clear();
    throw py::type_error("modes must be an array-like of integers 0..3");
  }
  if (raw.ndim() != 1) throw py::value_error("modes must have shape (n,), got " + shape_of(raw));
  const char kind = raw.dtype().kind();
  if (kind != 'i' && kind != 'u' && kind != 'b' && kind != 'f')
    throw py::type_error("modes must be integers 0..3");
  const DoubleArray a = as_doubles(raw, "modes");
  Eigen::VectorXi m(a.shape(0));
  for (py::ssize_t k = 0; k < a.shape(0); ++k) {
    const double v = a.data()[k];
    if (!(v >= -1e9 && v <= 1e9) || v != std::floor(v)) {
      std::ostringstream s;
      s << "mode of robot " << k << " must be an integer 0..3, got " << v;
      throw py::value_error(s.str());
    }
    m(k) = static_cast<int>(v);
  }
  return m;
}

py::array_t<std::int64_t> int64_array(const Eigen::VectorXi& v) {
  py::array_t<std::int64_t> out(v.size());
  auto* p = out.mutable_data();
  for (Eigen::Index k = 0; k < v.size(); ++k) p[k] = v(k);
  return out;
}

// The exact source over a channel predictor: a _core.Kriging or _core.LocalKriging, or a
// fitted commfield.ChannelModel (its predictor; an unfitted one raises its NotFittedError).
std::shared_ptr<const ConnectivitySource> predictor_source(const py::object& model,
                                                           double threshold, double spread) {
  if (!std::isfinite(threshold)) {
    std::ostringstream s;
    s << "threshold must be a finite SNR in dB, got " << threshold;
    throw py::value_error(s.str());
  }
  py::object p = model;
  if (!py::isinstance<Kriging>(p) && !py::isinstance<LocalKriging>(p) &&
      py::hasattr(p, "_fitted"))
    p = p.attr("_fitted")();
  if (py::isinstance<Kriging>(p))
    return std::make_shared<PredictorConnectivity<Kriging>>(p.cast<std::shared_ptr<Kriging>>(),
                                                            threshold, spread);
  if (py::isinstance<LocalKriging>(p))
    return std::make_shared<PredictorConnectivity<LocalKriging>>(
        p.cast<std::shared_ptr<LocalKriging>>(), threshold, spread);
  throw py::type_error("model must be a fitted commfield.ChannelModel or a commfield._core."
                       "Kriging or LocalKriging, got " +
                       py::str(py::type::of(model).attr("__name__")).cast<std::string>());
}

const Grid& unwrap_grid(const py::object& grid) {
  if (py::isinstance<Grid>(grid)) return grid.cast<const Grid&>();
  if (py::hasattr(grid, "_core") && py::isinstance<Grid>(grid.attr("_core")))
    return grid.attr("_core").cast<const Grid&>();
  throw py::type_error("grid must be a commfield.Grid or a commfield._core.Grid");
}

// Robot modes as an enum.IntEnum (the member names of commfield.strategies.Mode).
void register_modes(py::module_& m) {
  py::native_enum<Mode>(m, "Mode", "enum.IntEnum",
                        "Robot modes of the switching strategy (Sec. III-B, Fig. 2), as the "
                        "kernel numbers them")
      .value("STOPPED", Mode::Stopped, "stay")
      .value("GRADIENT", Mode::Gradient, "the gradient controller of Eq. (8)")
      .value("GOTO", Mode::GoTo, "go to q* by Eq. (13)")
      .value("WAIT", Mode::Wait, "stay until the local uncertainty drops")
      .finalize();
}

// Mission::advance with Ctrl-C noticed: the steps run with the GIL released in slices of at
// most about kSlice of wall time; between two slices the GIL is taken back and Python's
// signal handlers run (PyErr_CheckSignals, which does nothing outside the main thread), so a
// KeyboardInterrupt ends the call there, after whole steps (the mission stays consistent and
// may be advanced again). The slices run the same steps in the same order as one call:
// Mission::advance(a) then advance(b) is advance(a + b) whenever the first raises no event.
// Within a slice, advance runs batches of steps that double while they are fast, so that the
// clock is read rarely on cheap steps.
constexpr std::chrono::milliseconds kSlice{50};

std::vector<Event> advance_interruptible(Mission& self, std::int64_t max_steps) {
  // 0: records the first history row only; < 0: the core's error.
  if (max_steps <= 0) return released([&] { return self.advance(max_steps); });
  using Clock = std::chrono::steady_clock;
  std::int64_t left = max_steps, batch = 1;
  for (;;) {
    bool sliced = false;
    std::vector<Event> ev = released([&] {
      const Clock::time_point until = Clock::now() + kSlice;
      for (;;) {
        const std::int64_t n = std::min(left, batch);
        const Clock::time_point t0 = Clock::now();
        std::vector<Event> e = self.advance(n);
        if (!e.empty()) return e;
        left -= n;
        if (left == 0) return e;
        const Clock::time_point t1 = Clock::now();
        if (t1 - t0 < kSlice / 16 && batch < (std::int64_t{1} << 20)) batch *= 2;
        if (t1 >= until) {
          sliced = true;
          return e;
        }
      }
    });
    if (!sliced) return ev;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
  }
}

}  // namespace

void register_mission(py::module_& m) {
  register_modes(m);
  // Events travel as the core's names (event_name): strategies compare, hash, log and store
  // them as the strings they have always been. The names, in the order of the core's kinds:
  py::list names;
  for (const EventKind k : kEventKinds) names.append(event_name(k));
  m.attr("EVENT_KINDS") = py::tuple(names);

  py::class_<Mission>(m, "Mission",
                      "The mission kernel: fusion-center filter, local assessments, links, "
                      "controller and motion, advanced until an event")
      .def(py::init([](const py::object& grid, const MissionConfig& c) {
             return Mission(unwrap_grid(grid), c);
           }),
           py::arg("grid"), py::arg("config"))
      .def_property_readonly("grid", &Mission::grid)
      .def_property_readonly("config", &Mission::config)
      .def(
          "set_field",
          [](Mission& self, const py::object& s) {
            const DoubleArray a = as_doubles(s, "s");
            self.set_field(grid_map(a, self.grid(), "s"));
          },
          py::arg("s"), "The true field s(q), (nx, ny)")
      .def(
          "set_snr",
          [](Mission& self, const py::object& snr, double threshold) {
            const DoubleArray a = as_doubles(snr, "snr_db");
            self.set_snr(grid_map(a, self.grid(), "snr_db"), threshold);
          },
          py::arg("snr_db"), py::arg("threshold"),
          "True SNR map (dB), (nx, ny); delivered iff snr_db at the robot's cell >= threshold")
      .def(
          "set_free_cells",
          [](Mission& self, const py::object& free) {
            if (free.is_none()) throw py::value_error("free must be a boolean (nx, ny) array, got None");
            self.set_free_cells(bool_map(free, self.grid(), "free"));
          },
          py::arg("free"),
          "The free cells (no obstacle), (nx, ny) bool: the history's mean_P_free is the mean "
          "of P over them from the next recorded row on (NaN before and without this call)")
      .def(
          "set_connectivity",
          [](Mission& self, const py::object& lam, const py::object& gx, const py::object& gy,
             const std::optional<int>& robot) {
            const DoubleArray a = as_doubles(lam, "lambda_bar"), b = as_doubles(gx, "grad_x"),
                              c = as_doubles(gy, "grad_y");
            if (robot && *robot < 0)
              throw py::value_error("set_connectivity: robot must be None (every robot) or an "
                                    "index >= 0, got " + std::to_string(*robot));
            self.set_connectivity(grid_map(a, self.grid(), "lambda_bar"),
                                  grid_map(b, self.grid(), "grad_x"),
                                  grid_map(c, self.grid(), "grad_y"), robot.value_or(-1));
          },
          py::arg("lambda_bar"), py::arg("grad_x"), py::arg("grad_y"), py::arg("robot") = py::none(),
          "The planner's lambda_bar and its gradient at cell centres, each (nx, ny), for every "
          "robot (robot=None) or for one robot's own model: the destination search (Eq. 12) "
          "reads it, and the controller (Eq. 9) interpolates it at the robot's position (this "
          "call undoes set_connectivity_model for those robots)")
      .def(
          "set_connectivity_model",
          [](Mission& self, const py::object& model, double threshold,
             const std::optional<int>& robot, double spread) {
            if (robot && *robot < 0)
              throw py::value_error("set_connectivity_model: robot must be None (every robot) or "
                                    "an index >= 0, got " + std::to_string(*robot));
            self.set_connectivity_source(predictor_source(model, threshold, spread),
                                         robot.value_or(-1));
          },
          py::arg("model"), py::arg("threshold"), py::arg("robot") = py::none(),
          py::arg("spread") = 0.0,
          "The controller (Eq. 9) of every robot (robot=None) or of one robot evaluates "
          "lambda_bar and its gradient with this channel model (a fitted ChannelModel, or a "
          "_core.Kriging / LocalKriging) at the robot's exact position, for the SNR threshold "
          "(dB), from now on (spread > 0 dB: Phi((mean - threshold) / spread), the predicted "
          "mean's connectivity); the destination search (Eq. 12) keeps the map of "
          "set_connectivity, and set_connectivity makes that map the controller's source again")
      .def(
          "set_link_obstacles",
          [](Mission& self, const Obstacles& obstacles, double frequency, EdgeMethod method) {
            Radio radio;
            radio.frequency = frequency;
            radio.method = method;
            self.set_link_obstacles(obstacles, radio);
          },
          py::arg("obstacles"), py::arg("frequency") = 2.4e9,
          py::arg_v("method", EdgeMethod::deygout, "EdgeMethod.deygout"),
          "The robot-robot links see these obstacles (a _core.Obstacles on the mission's grid) "
          "from the next step on: disk links need line of sight, fading links lose the "
          "knife-edge diffraction loss at this frequency (Hz) over the path between the robots")
      .def(
          "links",
          [](const Mission& self) {
            const LinkModel& l = self.links();
            const int n = l.n_robots();
            py::array_t<bool> out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(n)});
            auto v = out.mutable_unchecked<2>();
            for (int a = 0; a < n; ++a)
              for (int b = 0; b < n; ++b) v(a, b) = l.linked(a, b);
            return out;
          },
          "(N, N) bool: which robots were linked in the last step (symmetric, diagonal true)")
      .def(
          "lambda_eval",
          [](const Mission& self, int k) { return std::string(lambda_eval_name(self.lambda_eval(k))); },
          py::arg("k"),
          "How robot k's controller evaluates lambda_bar now: 'exact' (a channel model at its "
          "position) or 'interpolated' (the map of set_connectivity)")
      .def(
          "take_measurements",
          [](Mission& self, int k) {
            const Mission::Measurements m = self.take_measurements(k);
            py::array_t<std::int64_t> cells({static_cast<py::ssize_t>(m.cells.rows()), py::ssize_t{2}});
            if (m.cells.size() > 0)
              std::memcpy(cells.mutable_data(), m.cells.data(),
                          sizeof(std::int64_t) * static_cast<std::size_t>(m.cells.size()));
            return py::make_tuple(cells, Vector(m.snr_db));
          },
          py::arg("k"),
          "(cells (m, 2) int64 [i, j], snr_db (m,)): the cells robot k measured or received "
          "over a link since the last call, each once per mission (needs measure_snr)")
      .def(
          "set_robots",
          [](Mission& self, const py::object& pos, const py::object& modes,
             const py::object& targets) {
            const DoubleArray p = as_doubles(pos, "positions"), t = as_doubles(targets, "targets");
            const Eigen::VectorXi md = int_modes(modes);
            self.set_robots(points(p, "positions", false), md, points(t, "targets", false));
          },
          py::arg("positions"), py::arg("modes"), py::arg("targets"),
          "Positions (N, 2), modes (N,) in 0..3, targets (N, 2)")
      .def(
          "set_robot",
          [](Mission& self, int k, int mode, const py::object& target) {
            self.set_robot(k, mode, point(target, "target"));
          },
          py::arg("k"), py::arg("mode"), py::arg("target"), "One robot's mode and target (2,)")
      .def("time", &Mission::time)
      .def("step", &Mission::step)
      .def("positions", [](const Mission& self) { return Points(self.positions()); })
      .def("modes", [](const Mission& self) { return int64_array(self.modes()); })
      .def("targets", [](const Mission& self) { return Points(self.targets()); })
      .def("P", &Mission::P, "Fusion-center error variance, (nx, ny)")
      .def("s_hat", &Mission::s_hat, "Fusion-center estimate, (nx, ny)")
      .def("P_local", &Mission::P_local, py::arg("k"), "Robot k's assessment P_k, (nx, ny)")
      .def("delivered_counts", [](const Mission& self) {
        const auto c = self.delivered_counts();
        py::array_t<std::int64_t> out(c.size());
        std::memcpy(out.mutable_data(), c.data(), sizeof(std::int64_t) * static_cast<std::size_t>(c.size()));
        return out;
      })
      .def(
          "advance",
          [](Mission& self, std::int64_t max_steps) {
            const std::vector<Event> ev = advance_interruptible(self, max_steps);
            py::list out;
            for (const Event& e : ev) out.append(py::make_tuple(e.robot, event_name(e.kind)));
            return out;
          },
          py::arg("max_steps"),
          "Run steps until one raises events (returned as [(robot, kind)], kind one of "
          "EVENT_KINDS: 'stalled', 'arrived', 'gradient', 'wait_check', 'samples', 'end'; robot "
          "-1 for 'end') or max_steps ran ([]). The GIL is released while the steps run and "
          "taken back about every 50 ms to run Python's signal handlers: Ctrl-C raises "
          "KeyboardInterrupt after whole steps (the mission may be advanced again)")
      .def("history", [](const Mission& self) {
        const History& h = self.history();
        const auto T = static_cast<py::ssize_t>(h.rows());
        const py::ssize_t N = h.n_robots;
        py::array_t<double> time(T), pos({T, N, py::ssize_t{2}}), mean_P(T), mean_C(T), mean_F(T);
        py::array_t<std::int64_t> mode({T, N});
        py::array_t<bool> delivered({T, N});
        std::memcpy(time.mutable_data(), h.time.data(), sizeof(double) * h.time.size());
        std::memcpy(pos.mutable_data(), h.position.data(), sizeof(double) * h.position.size());
        std::memcpy(mean_P.mutable_data(), h.mean_P.data(), sizeof(double) * h.mean_P.size());
        std::memcpy(mean_C.mutable_data(), h.mean_P_connected.data(),
                    sizeof(double) * h.mean_P_connected.size());
        std::memcpy(mean_F.mutable_data(), h.mean_P_free.data(),
                    sizeof(double) * h.mean_P_free.size());
        auto* mp = mode.mutable_data();
        for (std::size_t k = 0; k < h.mode.size(); ++k) mp[k] = h.mode[k];
        auto* dp = delivered.mutable_data();
        for (std::size_t k = 0; k < h.delivered.size(); ++k) dp[k] = h.delivered[k] != 0;
        py::dict d;
        d["time"] = time;
        d["position"] = pos;
        d["mode"] = mode;
        d["delivered"] = delivered;
        d["mean_P"] = mean_P;
        d["mean_P_connected"] = mean_C;
        d["mean_P_free"] = mean_F;
        return d;
      }, "time (T,), position (T, N, 2), mode (T, N), delivered (T, N), mean_P (T,), "
         "mean_P_connected (T,), mean_P_free (T,; NaN without set_free_cells)")
      .def(
          "controller_terms",
          [](const Mission& self, int k, const py::object& xi) {
            const ControlTerms t = self.controller_terms(k, point(xi, "xi"));
            return py::make_tuple(t.A, Eigen::Vector2d(t.B));
          },
          py::arg("k"), py::arg("xi"), "(A, B (2,)): the disk sums of Eq. (9) for P_k at xi")
      .def(
          "control", [](const Mission& self, int k) { return Eigen::Vector2d(self.control(k)); },
          py::arg("k"), "f of Eq. (9) at robot k's position, (2,)")
      .def(
          "lambda_at",
          [](const Mission& self, const py::object& pts, int robot) {
            const DoubleArray a = as_doubles(pts, "points");
            const auto r = self.lambda_at(points(a, "points", true), robot);
            return py::make_tuple(r.lam, r.grad);
          },
          py::arg("points"), py::arg("robot") = 0,
          "(lam (n,), grad (n, 2)): the lambda_bar and gradient robot `robot`'s controller "
          "reads at the points (interpolated from its map, or exact from its channel model)")
      .def(
          "destinations",
          [](Mission& self, const std::vector<int>& robots, const py::object& exclude,
             double min_distance) {
            const std::vector<BoolMap> masks = bool_maps(exclude, self.grid(), "exclude");
            const Mission::Destinations d =
                released([&] { return self.destinations(robots, masks, min_distance); });
            return py::make_tuple(d.targets, d.found);
          },
          py::arg("robots"), py::arg("exclude") = py::none(), py::arg("min_distance") = 0.0,
          "(targets (n, 2), found (n,)): Eq. (12) for each listed robot; exclude: None or one "
          "(nx, ny) bool mask (or None) per listed robot of cells it may not go to; cells nearer "
          "than min_distance (m) to the robot are not candidates either. found is False (and "
          "the target the robot's position) when no cell with P_l > Pbar is left. With "
          "obstacles psi(d) takes the shortest free path length; with run.stop_when_done a "
          "robot whose predicted connected region is explored is done: found False and the "
          "target where it should hold (see done())")
      .def(
          "done",
          [](const Mission& self) {
            py::array_t<bool> out(static_cast<py::ssize_t>(self.done().size()));
            for (std::size_t k = 0; k < self.done().size(); ++k) out.mutable_data()[k] = self.done()[k] != 0;
            return out;
          },
          "(N,) bool: robots done (stop_when_done: their predicted connected region explored)")
      .def("done_time", [](const Mission& self) { return self.done_time(); },
           "(N,) the time each robot became done (NaN: not done)")
      .def("ended_early", &Mission::ended_early,
           "Whether the mission ended before n_steps (stop_when_done)")
      .def("blocked", &Mission::blocked, py::arg("i"), py::arg("j"),
           "Whether cell (i, j) is blocked (False without obstacles)")
      .def("senses", &Mission::senses, py::arg("k"), py::arg("x"), py::arg("y"),
           "Whether robot k, where it stands, senses the cell holding (x, y): Psi > 0 there "
           "(its centre strictly within dmax and, with obstacles and sensing.occlusion, in "
           "view)");

  m.def(
      "find_destination",
      [](const py::object& grid, const py::object& info, double Pbar, const py::object& lambda_bar,
         double varsigma, const py::object& xi, const py::object& exclude, double min_distance) {
        const Grid& g = unwrap_grid(grid);
        const DoubleArray a = as_doubles(info, "info"), b = as_doubles(lambda_bar, "lambda_bar");
        const GridMap I = grid_map(a, g, "info"), L = grid_map(b, g, "lambda_bar");
        const BoolMap mask = bool_map(exclude, g, "exclude");
        DestinationLimits limits;
        limits.exclude = mask.size() > 0 ? &mask : nullptr;
        limits.min_distance = min_distance;
        const Destination d = find_destination(g, I, Pbar, L, varsigma, point(xi, "xi"), limits);
        return py::make_tuple(Eigen::Vector2d(d.q), d.found);
      },
      py::arg("grid"), py::arg("info"), py::arg("Pbar"), py::arg("lambda_bar"), py::arg("varsigma"),
      py::arg("xi"), py::arg("exclude") = py::none(), py::arg("min_distance") = 0.0,
      "(q (2,), found): Eq. (12) from a local assessment's information map info = 1/P_l, as "
      "Mission.destinations searches it for one robot");
}
