// Free space and shortest free paths (paths.hpp), and the sensing disk they occlude
// (sensing.hpp): argument conversion only.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include "commfield/mission.hpp"
#include "commfield/paths.hpp"
#include "commfield/sensing.hpp"
#include "commfield/validation.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace commfield;

namespace {

using BoolArrayC = py::array_t<bool, py::array::c_style | py::array::forcecast>;

BoolMap mask(const py::object& obj, const Grid& g, const char* name) {
  const BoolArrayC a = BoolArrayC::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + " must be an array-like of booleans");
  }
  if (a.ndim() != 2 || a.shape(0) != g.nx() || a.shape(1) != g.ny())
    throw py::value_error(std::string(name) + " must have the grid's shape (" +
                          std::to_string(g.nx()) + ", " + std::to_string(g.ny()) + "), got " +
                          std::to_string(a.ndim()) + "-d array of " + std::to_string(a.size()) +
                          " entries");
  return Eigen::Map<const BoolMap>(a.data(), a.shape(0), a.shape(1));
}

}  // namespace

void register_paths(py::module_& m) {
  m.def(
      "inflate_obstacles",
      [](const Grid& g, const py::object& obstacle, double radius) {
        const BoolMap o = mask(obstacle, g, "obstacle");
        return BoolMap(inflate_obstacles(g, o, radius));
      },
      py::arg("grid"), py::arg("obstacle"), py::arg("radius"),
      "(nx, ny) bool: cells whose centre is nearer than radius (m) to an obstacle cell's square");
  m.def(
      "blocked_cells",
      [](const Grid& g, const GridMapRef& heights, double robot_height, double radius) {
        return BoolMap(blocked_cells(g, heights, robot_height, radius));
      },
      py::arg("grid"), py::arg("heights"), py::arg("robot_height"), py::arg("radius"),
      "(nx, ny) bool: cells with a top above robot_height, inflated by radius (m)");
  m.def(
      "distance_field",
      [](const Grid& g, const py::object& blocked, int i, int j, double offset) {
        const BoolMap b = mask(blocked, g, "blocked");
        DistanceField f = commfield::bindings::released([&] { return distance_field(g, b, i, j, offset); });
        py::array_t<std::int64_t> next({static_cast<py::ssize_t>(g.nx()), static_cast<py::ssize_t>(g.ny())});
        auto* p = next.mutable_data();
        for (std::size_t k = 0; k < f.next.size(); ++k) p[k] = f.next[k];
        return py::make_tuple(GridMap(f.distance), next);
      },
      py::arg("grid"), py::arg("blocked"), py::arg("i"), py::arg("j"), py::arg("offset") = 0.0,
      "(distance (nx, ny) m, +inf where unreachable; next (nx, ny) int64 flat index of the cell "
      "one edge nearer the source, -1 at the source and where unreachable): 8-connected "
      "Dijkstra from free cell (i, j), no corner cutting");
  m.def(
      "shortest_path",
      [](const Grid& g, const py::object& blocked, int si, int sj, int gi, int gj) {
        const BoolMap b = mask(blocked, g, "blocked");
        const DistanceField f = distance_field(g, b, si, sj);
        if (gi < 0 || gi >= g.nx() || gj < 0 || gj >= g.ny())
          throw py::value_error("goal cell (" + std::to_string(gi) + ", " + std::to_string(gj) +
                                ") must lie in the grid");
        return py::make_tuple(Points(extract_path(g, f, gi, gj)), f.distance(gi, gj));
      },
      py::arg("grid"), py::arg("blocked"), py::arg("si"), py::arg("sj"), py::arg("gi"),
      py::arg("gj"),
      "(points (m, 2) cell centres source .. goal, length m): a shortest free path; (0, 2) "
      "and inf when the goal is unreachable");
  m.def(
      "segment_free",
      [](const Grid& g, const py::object& blocked, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
        const BoolMap bl = mask(blocked, g, "blocked");
        require_point("a", a.x(), a.y());
        require_point("b", b.x(), b.y());
        return segment_free(g, bl, a, b);
      },
      py::arg("grid"), py::arg("blocked"), py::arg("a"), py::arg("b"),
      "Whether the segment a -> b crosses only free cells");
  m.def(
      "sensed_psi",
      [](const Grid& g, const SensingConfig& sensing, const Eigen::Vector2d& xi,
         const py::object& blocked) {
        sensing.validate();
        require_point("xi", xi.x(), xi.y());
        std::shared_ptr<const BoolMap> occ;
        if (!blocked.is_none() && sensing.occlusion)
          occ = std::make_shared<const BoolMap>(mask(blocked, g, "blocked"));
        Disk d(g, sensing.sensing(), occ);
        d.place(g, xi.x(), xi.y());
        GridMap psi = GridMap::Zero(g.nx(), g.ny());
        long t = 0;
        for (const DiskRow& r : d.rows())
          for (int j = r.j0; j < r.j1; ++j, ++t) psi(r.i, j) = d.psi()[t];
        return psi;
      },
      py::arg("grid"), py::arg("sensing"), py::arg("xi"), py::arg("blocked") = py::none(),
      "(nx, ny) Psi of each cell for a robot at xi, as the mission's sensing disk holds it: 0 "
      "beyond dmax and, with blocked given and sensing.occlusion, 0 at the cells the robot "
      "cannot see (blocked cells and cells behind them)");
}
