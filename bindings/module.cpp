// commfield._core: creates the module and registers one area per file. No numerics here.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void register_grid(py::module_& m);
void register_channel(py::module_& m);
void register_kriging(py::module_& m);
void register_learning(py::module_& m);
void register_mission_config(py::module_& m);
void register_mission(py::module_& m);
void register_obstacles(py::module_& m);
void register_trend(py::module_& m);
void register_paths(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "commfield's compiled numeric core (private: import commfield instead)";
  m.attr("__version__") = COMMFIELD_VERSION;
  register_grid(m);
  register_channel(m);
  // Before the predictors and the fits, whose signatures name the trend covariates.
  register_obstacles(m);
  register_trend(m);
  register_kriging(m);
  register_learning(m);
  register_mission_config(m);
  register_mission(m);
  register_paths(m);
}
