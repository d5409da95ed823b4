#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include "commfield/grid.hpp"

namespace py = pybind11;
using commfield::Grid;

void register_grid(py::module_& m) {
  py::class_<Grid>(m, "Grid", "Axis-aligned rectangle of square cells")
      .def(py::init<double, double, double, int, int>(), py::arg("x0"), py::arg("y0"),
           py::arg("cell"), py::arg("nx"), py::arg("ny"))
      .def_property_readonly("x0", &Grid::x0)
      .def_property_readonly("y0", &Grid::y0)
      .def_property_readonly("cell", &Grid::cell)
      .def_property_readonly("nx", &Grid::nx)
      .def_property_readonly("ny", &Grid::ny)
      .def("centers", &Grid::centers, "All cell centres, (nx * ny, 2), row k = i * ny + j")
      .def("cell_of", &Grid::cell_of, py::arg("points"),
           "Cell (i, j) containing each point, (n, 2) int; ValueError outside the workspace");
}
