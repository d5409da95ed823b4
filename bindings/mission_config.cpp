// commfield._core.MissionConfig and its sections (RunConfig, SensingConfig, ControllerConfig,
// LinkConfig, LearningConfig), and the flat names of the sections' fields. Conversion only;
// every check is the core's validate().
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>
#include <string>
#include <utility>

#include "commfield/mission.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;
using commfield::bindings::def_fields;
using commfield::bindings::joined;

namespace {

// The flat names of the kernel's earlier one-level config (config.kappa1, config.link_radius,
// config.psi_alpha) stay valid for strategies' configure() hooks: a name that is no field of
// MissionConfig is looked up in its sections as it is, then without the prefix "link_" in
// links or "psi_" in sensing (the names validate() reports).
std::optional<std::pair<py::object, std::string>> flat_field(const py::object& self,
                                                             const std::string& name) {
  if (name.empty() || name[0] == '_') return std::nullopt;  // Python's own protocol names
  const py::object cls = py::type::of(self);
  const char* const prefixed[][2] = {{"link_", "links"}, {"psi_", "sensing"}};
  for (const py::handle f : cls.attr("fields").cast<py::tuple>()) {
    const py::object section = self.attr(f);
    if (py::hasattr(py::type::of(section), "fields") && py::hasattr(section, name.c_str()))
      return std::make_pair(section, name);
  }
  for (const auto& [prefix, section] : prefixed) {
    const std::string p(prefix);
    if (name.size() > p.size() && name.compare(0, p.size(), p) == 0 &&
        py::hasattr(self.attr(section), name.substr(p.size()).c_str()))
      return std::make_pair(self.attr(section), name.substr(p.size()));
  }
  return std::nullopt;
}

py::object get_flat(const py::object& self, const std::string& name) {
  if (const auto f = flat_field(self, name)) return f->first.attr(f->second.c_str());
  throw py::attribute_error("MissionConfig has no field '" + name + "'; fields: " +
                            joined(py::type::of(self).attr("fields").cast<py::tuple>()));
}

void set_flat(const py::object& self, const std::string& name, const py::object& value) {
  const py::tuple fields = py::type::of(self).attr("fields").cast<py::tuple>();
  for (const py::handle f : fields)
    if (py::str(f).cast<std::string>() == name) {
      py::module_::import("builtins").attr("object").attr("__setattr__")(self, name, value);
      return;
    }
  const auto f = flat_field(self, name);
  if (!f)
    throw py::attribute_error("MissionConfig has no field '" + name + "'; fields: " +
                              joined(fields));
  f->first.attr(f->second.c_str()) = value;
}

}  // namespace

void register_mission_config(py::module_& m) {
  py::class_<RunConfig> run(m, "RunConfig", "The run: step, length and history period");
  run.def_readwrite("dt", &RunConfig::dt, "step (s) > 0")
      .def_readwrite("n_steps", &RunConfig::n_steps, "steps >= 1; T = n_steps * dt")
      .def_readwrite("record_every", &RunConfig::record_every, "history period (steps) >= 1")
      .def_readwrite("stop_when_done", &RunConfig::stop_when_done,
                     "end early once every robot is done (connected region explored) and stopped");
  def_fields(run);

  py::class_<SensingConfig> sensing(m, "SensingConfig", "Psi and the filters' prior P0");
  sensing.def_readwrite("P0", &SensingConfig::P0, "initial error variance > 0")
      .def_readwrite("alpha", &SensingConfig::alpha, "quartic Psi's alpha > 0")
      .def_readwrite("dmax", &SensingConfig::dmax, "sensing radius (m) > 0")
      .def_readwrite("psi_table", &SensingConfig::psi_table,
                     "Psi on d = 0..dmax, uniform (replaces the quartic when non-empty)")
      .def_readwrite("dpsi_table", &SensingConfig::dpsi_table, "Psi' on the same distances")
      .def_readwrite("occlusion", &SensingConfig::occlusion,
                     "with obstacles: cells a robot cannot see (blocked cells and cells behind "
                     "them) are not sensed; no effect without obstacles");
  def_fields(sensing);

  py::class_<ControllerConfig> controller(m, "ControllerConfig",
                                          "The controller (Eqs. 8, 9, 12, 13) and its events");
  controller.def_readwrite("Pbar", &ControllerConfig::Pbar, "Phi's threshold > 0")
      .def_readwrite("kappa1", &ControllerConfig::kappa1, "mode-1 speed (m/s) > 0")
      .def_readwrite("kappa2", &ControllerConfig::kappa2, "mode-2 gain (1/s) > 0")
      .def_readwrite("rho", &ControllerConfig::rho, "weight of grad(lambda_bar) >= 0")
      .def_readwrite("eps1", &ControllerConfig::eps1, "stall threshold on ||f|| >= 0")
      .def_readwrite("varsigma", &ControllerConfig::varsigma, "Eq. (12) distance weight (1/m) > 0")
      .def_readwrite("speed_limit", &ControllerConfig::speed_limit,
                     "speed limit in every mode (m/s), <= 0: none")
      .def_readwrite("accel_limit", &ControllerConfig::accel_limit,
                     "the speed rises by at most this per second (m/s^2), 0: none")
      .def_readwrite("connected_level", &ControllerConfig::connected_level,
                     "predicted connected region lambda_bar >= this, in (0, 1]")
      .def_readwrite("arrive_tol", &ControllerConfig::arrive_tol, "mode-2 arrival distance (m) > 0")
      .def_readwrite("mode2_exit_on_gradient", &ControllerConfig::mode2_exit_on_gradient,
                     "raise 'gradient' in mode 2 once ||f|| >= eps1 (the paper's literal rule)")
      .def_readwrite("wait_check_steps", &ControllerConfig::wait_check_steps,
                     "'wait_check' period in mode 3 (steps) >= 1");
  def_fields(controller);

  py::class_<LinkConfig> links(m, "LinkConfig", "Robot-robot links");
  links.def_readwrite("kind", &LinkConfig::kind, "'always', 'never', 'disk' or 'fading'")
      .def_readwrite("radius", &LinkConfig::radius, "disk link radius (m) > 0")
      .def_readwrite("K", &LinkConfig::K, "fading link K (dB)")
      .def_readwrite("n", &LinkConfig::n, "fading link path-loss exponent >= 0")
      .def_readwrite("sigma", &LinkConfig::sigma, "fading draw std (dB) >= 0")
      .def_readwrite("threshold", &LinkConfig::threshold, "fading link threshold (dB)");
  def_fields(links);

  py::class_<LearningConfig> learning(m, "LearningConfig", "The robots' SNR measurements");
  learning
      .def_readwrite("measure_snr", &LearningConfig::measure_snr,
                     "robots keep the SNR of every cell they measure or receive over a link")
      .def_readwrite("sample_event_count", &LearningConfig::sample_event_count,
                     "raise 'samples' when a robot holds this many untaken cells (0: never)");
  def_fields(learning);

  py::class_<MissionConfig> cfg(m, "MissionConfig",
                                "Every parameter of a mission kernel (m, s, dB) by section; "
                                "MissionConfig(**fields) also takes the sections' flat names "
                                "(kappa1, link_radius, psi_alpha, ...), as do its attributes");
  cfg.def_readwrite("n_robots", &MissionConfig::n_robots, "number of robots N >= 1")
      .def_readwrite("seed", &MissionConfig::seed, "seed of the one generator (uint64)")
      .def_readwrite("run", &MissionConfig::run)
      .def_readwrite("sensing", &MissionConfig::sensing)
      .def_readwrite("controller", &MissionConfig::controller)
      .def_readwrite("links", &MissionConfig::links)
      .def_readwrite("learning", &MissionConfig::learning)
      .def_property(
          "blocked", [](const MissionConfig& c) -> py::object {
            if (c.blocked.size() == 0) return py::none();
            return py::cast(c.blocked);
          },
          [](MissionConfig& c, const py::object& v) {
            if (v.is_none()) {
              c.blocked = BoolMap();
              return;
            }
            using BoolArrayC = py::array_t<bool, py::array::c_style | py::array::forcecast>;
            const BoolArrayC a = BoolArrayC::ensure(v);
            if (!a) {
              PyErr_Clear();
              throw py::type_error("blocked must be None or a 2-D array-like of booleans");
            }
            if (a.ndim() != 2)
              throw py::value_error("blocked must be None or 2-D (nx, ny), got " +
                                    std::to_string(a.ndim()) + "-D");
            c.blocked = Eigen::Map<const BoolMap>(a.data(), a.shape(0), a.shape(1));
          },
          "cells no robot may enter, (nx, ny) bool, or None (no obstacles)")
      .def_readwrite("footprint", &MissionConfig::footprint,
                     "footprint radius (m) the blocked mask was inflated by, >= 0");
  def_fields(cfg);
  cfg.def("__getattr__", &get_flat, py::arg("name"), "A section's field by its flat name")
      .def("__setattr__", &set_flat, py::arg("name"), py::arg("value"),
           "A field, or a section's field by its flat name");
}
