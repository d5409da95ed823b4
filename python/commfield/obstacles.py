"""Obstacles on the workspace grid and the geometry of the radio paths over them.

:class:`Obstacles` holds, per cell, the height (m) of the obstacle top above the ground (0: a
free cell) and the robots' antenna height above the ground. From it the compiled core
computes, for the path from the base antenna to a robot's antenna at every cell (or at any
points):

- ``los``: 3-D line of sight, exact over the blocky cells (an Amanatides-Woo walk);
- ``obstructed_length``: horizontal metres of the path below an obstacle top;
- ``crossings``: the number of separate obstructed stretches (obstacles crossed);
- ``diffraction_db``: a knife-edge diffraction loss after Recommendation ITU-R P.526,
  ``nu = h sqrt(2/lambda (1/d1 + 1/d2))`` (Eq. 26) and
  ``J(nu) = 6.9 + 20 log10(sqrt((nu - 0.1)^2 + 1) + nu - 0.1)`` (Eq. 31), for the
  principal edge alone (``method="single"``) or the three-edge Deygout construction
  (``method="deygout"``). The profile of tops is sampled where the path crosses the cell
  boundaries and cell-centre lines, with heights interpolated bilinearly between the cell
  centres, so that the loss is continuous in the robot's position. The header
  ``cpp/include/commfield/obstacles.hpp`` states every choice and what it cites.

The base antenna stands ``base_height`` above the robots' antenna plane, as in the path-loss
distance of :class:`commfield.ChannelModel`: ``antenna_height + base_height`` above the
ground.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validation import as_points, as_xy, positive
from .channel import MAX_HEIGHT, check_base_height
from .grid import Grid

__all__ = [
    "EdgeMethod",
    "ObstacleGeometry",
    "Obstacles",
    "RasterFileError",
    "knife_edge_loss_db",
]

EdgeMethod = Literal["single", "deygout"]
_METHODS: dict[str, Any] = {
    "single": _core.EdgeMethod.single,
    "deygout": _core.EdgeMethod.deygout,
}
#: Variable names a raster's heights are looked up by, in order, when none is given.
RASTER_VARIABLES = ("obstacle_height", "height", "heights")
_NETCDF_SUFFIXES = (".nc", ".nc4", ".cdf", ".netcdf", ".h5")
_GEOTIFF_SUFFIXES = (".tif", ".tiff")
_SHAPE_KEYS = ("rect", "polygon", "height")
_COORD_RTOL = 1e-6  # coordinates must match the grid's cell centres to this fraction of a cell


class RasterFileError(ValueError, OSError):
    """An obstacle raster that does not exist or cannot be read (a truncated or corrupt file).

    A ValueError, so that callers and the command line report it in one line naming the
    file, like any other bad input; and an OSError, as the readers' own errors were before.
    """


@dataclass(frozen=True)
class ObstacleGeometry:
    """The geometry of the paths from the base antenna to robots' antennas.

    Arrays have the grid's shape ``(nx, ny)`` (from :meth:`Obstacles.geometry`) or one entry
    per point (from :meth:`Obstacles.geometry_at`).

    Attributes
    ----------
    los : ndarray of bool
        No obstacle top above the 3-D segment between the antennas.
    obstructed_length : ndarray of float
        Horizontal length (m) of the path below an obstacle top.
    crossings : ndarray of int
        Number of separate obstructed stretches along the path (obstacles crossed).
    diffraction_db : ndarray of float
        Knife-edge diffraction loss (dB, >= 0).
    """

    los: NDArray[np.bool_]
    obstructed_length: NDArray[np.float64]
    crossings: NDArray[np.int64]
    diffraction_db: NDArray[np.float64]


def knife_edge_loss_db(nu: Any) -> NDArray[np.float64]:
    """J(nu) of ITU-R P.526 Eq. (31) in dB, 0 at and below its zero nu = -0.78062."""
    nu = np.asarray(nu, dtype=np.float64)
    return np.asarray(_core.knife_edge_loss_db(nu), dtype=np.float64)


class Obstacles:
    """Obstacle tops on the workspace grid.

    Parameters
    ----------
    grid : Grid
        The workspace.
    heights : array_like, shape (nx, ny)
        Height (m) of the obstacle top above the ground in each cell, ``[i, j]`` with ``i``
        along x; 0 for a free cell. Finite and >= 0.
    antenna_height : float
        The robots' antenna height above the ground (m), > 0.

    Raises
    ------
    ValueError
        For a non-numeric array, a wrong shape, a NaN/infinite or negative height or one
        above ``MAX_HEIGHT`` (1e150 m, whose square must stay finite; naming the first such
        cell), or a non-positive or absurd antenna height.
    """

    def __init__(self, grid: Grid, heights: Any, antenna_height: float = 1.5) -> None:
        if not isinstance(grid, Grid):
            raise ValueError(f"grid must be a commfield.Grid, got {type(grid).__name__}")
        self.grid = grid
        self.antenna_height = positive(antenna_height, "antenna_height")
        check_base_height(self.antenna_height, "antenna_height")
        h = _as_heights(heights, grid.shape)
        h.flags.writeable = False
        self._heights = h
        self._core = _core.Obstacles(grid._core, h, self.antenna_height)

    # --- pickling: the compiled map is rebuilt from the grid, the heights and the antenna --

    def __reduce__(self) -> tuple[Any, ...]:
        return (Obstacles, (self.grid, np.array(self._heights), self.antenna_height))

    # --- construction -------------------------------------------------------------------

    @classmethod
    def from_raster(
        cls,
        path: str | Path,
        grid: Grid | None = None,
        *,
        variable: str | None = None,
        antenna_height: float = 1.5,
    ) -> Obstacles:
        """Read the heights from a NetCDF (xarray) or GeoTIFF (rioxarray) raster.

        Parameters
        ----------
        path : str or Path
            ``.nc``/``.nc4``/``.cdf``/``.netcdf``/``.h5`` (NetCDF) or ``.tif``/``.tiff``.
        grid : Grid, optional
            The workspace; the raster's coordinates must be its cell centres (to 1e-6 of a
            cell). Without it the grid is the raster's: square cells, equally spaced centres.
        variable : str, optional
            The NetCDF variable; by default the first of ``obstacle_height``, ``height``,
            ``heights`` present, else the only variable on ``x`` and ``y``.
        antenna_height : float
            The robots' antenna height (m).

        The raster has coordinates ``x`` and ``y`` (cell centres, metres, ascending or
        descending), in either dimension order. A GeoTIFF's nodata cells read as NaN and are
        refused like any NaN.

        Raises
        ------
        RasterFileError
            (a ValueError and an OSError) when the file does not exist or cannot be read as
            its suffix says (truncated, corrupt), in one line naming the file.
        ValueError
            For an unknown suffix, a missing variable or coordinate, or bad heights.
        """
        p = Path(path)
        suffix = p.suffix.lower()
        allowed = ", ".join(_NETCDF_SUFFIXES + _GEOTIFF_SUFFIXES)
        if suffix not in _NETCDF_SUFFIXES + _GEOTIFF_SUFFIXES:
            raise ValueError(f"raster {p} has an unknown suffix {suffix!r}; allowed: {allowed}")
        kind = "GeoTIFF" if suffix in _GEOTIFF_SUFFIXES else "NetCDF"
        if kind == "GeoTIFF":
            _rioxarray(p)  # a missing optional reader is named first
        if not p.is_file():
            what = "is a directory, not a file" if p.is_dir() else "does not exist"
            raise RasterFileError(
                f"obstacle raster {str(p)!r} {what} ({str(p.resolve())!r}); allowed: the path "
                f"of an existing NetCDF or GeoTIFF file ({allowed})"
            )
        try:
            da = _read_geotiff(p) if kind == "GeoTIFF" else _read_netcdf(p, variable)
            x, y, values = _raster_xy(da, p)  # reads a GeoTIFF's values (lazy until here)
        except (ValueError, ImportError):
            raise
        except (OSError, RuntimeError, KeyError, IndexError, TypeError) as err:
            # The readers' (h5py, netCDF4, rasterio) errors for a truncated or corrupt file.
            raise RasterFileError(
                f"obstacle raster {str(p)!r} is not a readable {kind} file: "
                f"{' '.join(str(err).split()) or type(err).__name__}"
            ) from None
        if grid is None:
            grid = _grid_from_centres(x, y, p)
        else:
            _check_centres(grid, x, y, p)
        return cls(grid, values, antenna_height)

    @classmethod
    def from_shapes(
        cls, grid: Grid, shapes: Sequence[Mapping[str, Any]], antenna_height: float = 1.5
    ) -> Obstacles:
        """Rasterise rectangles and polygons with heights (e.g. a scenario's TOML tables).

        Parameters
        ----------
        grid : Grid
            The workspace.
        shapes : sequence of mappings
            Each ``{"rect": [x0, y0, x1, y1], "height": h}`` or
            ``{"polygon": [[x, y], ...], "height": h}`` (metres, h > 0). A cell belongs to a
            shape when its centre lies inside it (on a rectangle's edge counts; on a
            polygon's edge may go either way); where shapes overlap the higher top wins.
            A polygon must be simple: a positive area, no edge crossing or touching
            another except its neighbours at their common vertex (repeated vertices, and a
            last vertex repeating the first, are dropped).

        Raises
        ------
        ValueError
            Naming the shape (by index) and the bad key or value; also for a shape that
            covers no cell centre, a polygon of zero area and a self-intersecting one.
        """
        if isinstance(shapes, Mapping) or not isinstance(shapes, Sequence):
            raise ValueError(
                f"shapes must be a list of tables (rect or polygon, height), got {shapes!r}"
            )
        centres = grid.centers().reshape(-1, 2)
        heights = np.zeros(grid.n_cells)
        for k, shape in enumerate(shapes):
            inside, h = _shape_cells(shape, k, centres)
            if not inside.any():
                raise ValueError(f"obstacle shape {k} covers no cell centre of {grid}")
            heights[inside] = np.maximum(heights[inside], h)
        return cls(grid, heights.reshape(grid.shape), antenna_height)

    # --- the map ------------------------------------------------------------------------

    @property
    def heights(self) -> NDArray[np.float64]:
        """Obstacle tops (m), shape ``(nx, ny)``, read-only."""
        return self._heights

    @property
    def free(self) -> NDArray[np.bool_]:
        """Cells without an obstacle (height 0), shape ``(nx, ny)``."""
        return np.asarray(self._heights == 0.0, dtype=bool)

    def blocks_robot(self, robot_height: float = 0.0) -> NDArray[np.bool_]:
        """Cells a robot travelling ``robot_height`` above the ground cannot pass.

        A cell blocks when its top is above that height: every obstacle for a ground robot
        (0), only the taller ones for a robot flying higher.
        """
        return self._heights > positive(robot_height, "robot_height", allow_zero=True)

    # --- path geometry --------------------------------------------------------------------

    def check_base(self, base: Any) -> tuple[float, float]:
        """Return the base position, checking it does not stand over an obstacle cell.

        The base may lie outside the workspace. Raises ValueError naming the cell and its
        height otherwise.
        """
        bx, by = as_xy(base, "base")
        if self.grid.contains([[bx, by]])[0]:
            i, j = (int(v) for v in self.grid.cell_of([[bx, by]])[0])
            h = float(self._heights[i, j])
            if h > 0.0:
                raise ValueError(
                    f"the base at ({bx:g}, {by:g}) stands over obstacle cell ({i}, {j}) of "
                    f"height {h:g} m; place it over a free cell (height 0)"
                )
        return bx, by

    def geometry(
        self,
        base: Any,
        base_height: float = 0.0,
        frequency: float = 2.4e9,
        method: EdgeMethod = "deygout",
    ) -> ObstacleGeometry:
        """The geometry of the path from the base antenna to every cell centre.

        Parameters
        ----------
        base : (float, float)
            The base's position (m); not over an obstacle cell.
        base_height : float
            Height (m) of the base antenna above the robots' antenna plane, >= 0.
        frequency : float
            Carrier frequency (Hz) of the diffraction loss.
        method : {"deygout", "single"}
            Deygout's three edges, or the principal edge alone.

        Returns
        -------
        ObstacleGeometry
            Maps of shape ``(nx, ny)``.
        """
        args = self._path_args(base, base_height, frequency, method)
        out = self._core.geometry_map(*args)
        return _geometry(out, self.grid.shape)

    def geometry_at(
        self,
        points: Any,
        base: Any,
        base_height: float = 0.0,
        frequency: float = 2.4e9,
        method: EdgeMethod = "deygout",
    ) -> ObstacleGeometry:
        """:meth:`geometry` at arbitrary points of the workspace, shape ``(n, 2)``."""
        q = self._points(points)
        args = self._path_args(base, base_height, frequency, method)
        out = self._core.geometry_at(q, *args)
        return _geometry(out, (q.shape[0],))

    def profile(self, base: Any, point: Any, base_height: float = 0.0) -> NDArray[np.float64]:
        """The diffraction profile of one path: rows ``(s, top height)`` in metres.

        ``s`` is the horizontal distance from the base; heights are the bilinear surface of
        the cell-centre tops where the path crosses the half-cell lattice, scaled down within
        one cell of either antenna; a row of height 0 marks bare ground between obstacles.
        """
        bx, by = self.check_base(base)
        px, py = self._points([as_xy(point, "point")])[0]
        bh = positive(base_height, "base_height", allow_zero=True)
        return np.asarray(self._core.profile(bx, by, bh, px, py))

    def _path_args(
        self, base: Any, base_height: float, frequency: float, method: str
    ) -> tuple[float, float, float, float, Any]:
        bx, by = self.check_base(base)
        bh = positive(base_height, "base_height", allow_zero=True)
        f = positive(frequency, "frequency")
        if method not in _METHODS:
            raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
        return bx, by, bh, f, _METHODS[method]

    def _points(self, points: Any) -> NDArray[np.float64]:
        q = as_points(points, "points")
        outside = ~self.grid.contains(q)
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise ValueError(
                f"points must lie in the workspace {self.grid.extent}; row {k} is {q[k].tolist()}"
            )
        return q

    def __repr__(self) -> str:
        n = int((~self.free).sum())
        return (
            f"Obstacles({self.grid!r}, {n} obstacle cells, top {self._heights.max():g} m, "
            f"antenna_height={self.antenna_height:g})"
        )


# --- validation and readers ------------------------------------------------------------------


def _as_heights(heights: Any, shape: tuple[int, int]) -> NDArray[np.float64]:
    """A C-ordered float64 copy of ``heights``, checked: numeric, of ``shape``, finite, >= 0."""
    raw = np.asarray(heights)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"obstacle heights must be an array of numbers (m), got dtype {raw.dtype}")
    if raw.shape != shape:
        raise ValueError(f"obstacle heights must have the grid's shape {shape}, got {raw.shape}")
    h = np.array(raw, dtype=np.float64, order="C")
    checks = (
        (~np.isfinite(h), "finite"),
        (h < 0.0, ">= 0 m"),
        (h > MAX_HEIGHT, f"at most {MAX_HEIGHT:g} m (the path geometry squares them)"),
    )
    for bad, what in checks:
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise ValueError(
                f"obstacle heights must be {what}; cell ({i}, {j}) is {float(h[i, j])} "
                f"({int(bad.sum())} such cell{'s' if bad.sum() > 1 else ''})"
            )
    return h


def _read_netcdf(path: Path, variable: str | None) -> Any:
    import xarray as xr

    try:
        ds = xr.load_dataset(path)
    except ValueError as err:  # no engine recognises the file (xarray's multi-line message)
        raise RasterFileError(
            f"obstacle raster {str(path)!r} is not a readable NetCDF file: "
            f"{' '.join(str(err).split())}"
        ) from None
    if variable is not None:
        if variable not in ds.data_vars:
            raise ValueError(
                f"{path} has no variable {variable!r}; it has {sorted(map(str, ds.data_vars))}"
            )
        return ds[variable]
    for name in RASTER_VARIABLES:
        if name in ds.data_vars:
            return ds[name]
    on_xy = [str(v) for v in ds.data_vars if set(map(str, ds[v].dims)) == {"x", "y"}]
    if len(on_xy) == 1:
        return ds[on_xy[0]]
    raise ValueError(
        f"{path}: say which variable holds the heights (variable=...); looked for "
        f"{list(RASTER_VARIABLES)}, found {sorted(map(str, ds.data_vars))}"
    )


def _rioxarray(path: Path) -> Any:
    """The rioxarray module, or an ImportError saying how to install it."""
    try:
        import rioxarray
    except ImportError:
        raise ImportError(
            f"reading the GeoTIFF {path} needs the optional package rioxarray "
            "(pip install 'commfield[gis]'); or save the raster as NetCDF with coordinates x, y"
        ) from None
    return rioxarray


def _read_geotiff(path: Path) -> Any:
    da: Any = _rioxarray(path).open_rasterio(path, masked=True)  # one raster: a DataArray
    if "band" in da.dims:
        if da.sizes["band"] != 1:
            raise ValueError(f"{path} has {da.sizes['band']} bands; the heights need one")
        da = da.squeeze("band", drop=True)
    return da


def _raster_xy(
    da: Any, path: Path
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Cell-centre coordinates, ascending, and the values as an ``(nx, ny)`` array."""
    dims = {str(d) for d in da.dims}
    if dims != {"x", "y"}:
        raise ValueError(
            f"{path}: the heights must be on coordinates x and y (cell centres, m); "
            f"got dimensions {tuple(map(str, da.dims))}"
        )
    da = da.transpose("x", "y")
    if da.dtype.kind not in "iuf":
        raise ValueError(f"{path}: obstacle heights must be numbers (m), got dtype {da.dtype}")
    values = np.asarray(da.values, dtype=np.float64)
    coords = []
    for axis, name in enumerate(("x", "y")):
        if name not in da.coords:
            raise ValueError(f"{path}: dimension {name} has no coordinate values")
        c = np.asarray(da[name].values, dtype=np.float64)
        if c.size > 1 and c[1] < c[0]:
            c = c[::-1]
            values = np.flip(values, axis=axis)
        if not np.isfinite(c).all() or (c.size > 1 and not (np.diff(c) > 0).all()):
            raise ValueError(f"{path}: coordinate {name} must be finite and strictly monotone")
        coords.append(c)
    return coords[0], coords[1], np.ascontiguousarray(values)


def _grid_from_centres(x: NDArray[np.float64], y: NDArray[np.float64], path: Path) -> Grid:
    if x.size < 2 or y.size < 2:
        raise ValueError(f"{path}: a raster of {x.size} x {y.size} cells needs grid=... given")
    cell = float(x[1] - x[0])
    for name, c in (("x", x), ("y", y)):
        gaps = np.diff(c)
        k = int(np.argmax(np.abs(gaps - cell)))
        if abs(gaps[k] - cell) > _COORD_RTOL * cell:
            raise ValueError(
                f"{path}: cells must be square and equally spaced ({cell:g} m); {name}[{k + 1}] "
                f"- {name}[{k}] = {gaps[k]:g} m"
            )
    origin = (float(x[0]) - cell / 2, float(y[0]) - cell / 2)
    return Grid(size=(x.size * cell, y.size * cell), cell=cell, origin=origin)


def _check_centres(grid: Grid, x: NDArray[np.float64], y: NDArray[np.float64], path: Path) -> None:
    tol = _COORD_RTOL * grid.cell
    for name, c, want in (("x", x, grid.x()), ("y", y, grid.y())):
        if c.size != want.size:
            raise ValueError(
                f"{path}: {c.size} cells along {name} but the grid has {want.size} ({grid})"
            )
        off = np.abs(c - want)
        if (off > tol).any():
            k = int(np.flatnonzero(off > tol)[0])
            raise ValueError(
                f"{path}: coordinate {name}[{k}] = {float(c[k])} does not match the grid's cell "
                f"centre {float(want[k])} (off by {float(off[k]):g} m, allowed {tol:g}) ({grid})"
            )


def _shape_cells(
    shape: Mapping[str, Any], k: int, centres: NDArray[np.float64]
) -> tuple[NDArray[np.bool_], float]:
    """Which centres lie in shape k, and its height."""
    if not isinstance(shape, Mapping):
        raise ValueError(f"obstacle shape {k} must be a table, got {shape!r}")
    unknown = [str(key) for key in shape if key not in _SHAPE_KEYS]
    if unknown:
        raise ValueError(
            f"obstacle shape {k} has unknown key {unknown[0]!r}; allowed: {list(_SHAPE_KEYS)}"
        )
    kinds = [key for key in ("rect", "polygon") if key in shape]
    if len(kinds) != 1:
        raise ValueError(f"obstacle shape {k} needs exactly one of 'rect' or 'polygon'")
    if "height" not in shape:
        raise ValueError(f"obstacle shape {k} needs a 'height' (m)")
    h = positive(shape["height"], f"obstacle shape {k} height")
    if kinds[0] == "rect":
        return _in_rect(shape["rect"], k, centres), h
    return _in_polygon(shape["polygon"], k, centres), h


def _in_rect(rect: Any, k: int, centres: NDArray[np.float64]) -> NDArray[np.bool_]:
    try:
        r = np.asarray(rect, dtype=np.float64)
    except (TypeError, ValueError):
        r = np.empty(0)
    if r.shape != (4,) or not np.isfinite(r).all() or not (r[0] < r[2] and r[1] < r[3]):
        raise ValueError(
            f"obstacle shape {k}: rect must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1 "
            f"(finite, m), got {rect!r}"
        )
    x, y = centres[:, 0], centres[:, 1]
    return np.asarray((x >= r[0]) & (x <= r[2]) & (y >= r[1]) & (y <= r[3]), dtype=bool)


def _in_polygon(polygon: Any, k: int, centres: NDArray[np.float64]) -> NDArray[np.bool_]:
    from matplotlib.path import Path as MplPath

    try:
        v = np.asarray(polygon, dtype=np.float64)
    except (TypeError, ValueError):
        v = np.empty(0)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.isfinite(v).all():
        raise ValueError(
            f"obstacle shape {k}: polygon must be at least 3 finite [x, y] vertices (m), "
            f"got {polygon!r}"
        )
    v = _simple_polygon(v, k)
    return np.asarray(MplPath(v).contains_points(centres), dtype=bool)


def _simple_polygon(v: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """The vertices of polygon k without repeats (consecutive ones, and a last one equal to
    the first), checked: at least 3 not on one line (a positive area), no two edges crossing
    or touching other than neighbours at their common vertex (a ValueError names what is
    wrong)."""
    keep = np.r_[True, np.any(v[1:] != v[:-1], axis=1)]
    v = v[keep]
    if v.shape[0] > 1 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    n = v.shape[0]
    # Collinear vertices: none off the line from the first to the farthest (to rounding).
    d = v - v[0]
    far = d[int(np.argmax(np.hypot(d[:, 0], d[:, 1])))]
    off = np.abs(far[0] * d[:, 1] - far[1] * d[:, 0])
    if n < 3 or not (off > 1e-12 * float(far @ far)).any():
        raise ValueError(
            f"obstacle shape {k}: polygon has zero area ({n} distinct vertices "
            f"{v.tolist()}): its vertices lie on one line; give at least 3 vertices that "
            "enclose the obstacle"
        )
    a, b = v, np.roll(v, -1, axis=0)  # edge e runs from a[e] to b[e]
    i, j = np.triu_indices(n, 2)
    nonadjacent = ~((i == 0) & (j == n - 1))
    i, j = i[nonadjacent], j[nonadjacent]
    if i.size:
        p1, p2, q1, q2 = a[i], b[i], a[j], b[j]
        o1, o2 = _orient(p1, p2, q1), _orient(p1, p2, q2)
        o3, o4 = _orient(q1, q2, p1), _orient(q1, q2, p2)
        crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
        touching = (
            ((o1 == 0) & _on_segment(p1, p2, q1))
            | ((o2 == 0) & _on_segment(p1, p2, q2))
            | ((o3 == 0) & _on_segment(q1, q2, p1))
            | ((o4 == 0) & _on_segment(q1, q2, p2))
        )
        hit = crossing | touching
        if hit.any():
            e = int(np.flatnonzero(hit)[0])
            raise ValueError(
                f"obstacle shape {k}: polygon is self-intersecting: edge {int(i[e])} "
                f"{a[i[e]].tolist()} -> {b[i[e]].tolist()} meets edge {int(j[e])} "
                f"{a[j[e]].tolist()} -> {b[j[e]].tolist()}; which cells it covers would be "
                "a guess (even-odd): give a simple polygon, or several shapes"
            )
    return v


def _orient(p: NDArray[np.float64], q: NDArray[np.float64], r: NDArray[np.float64]) -> Any:
    """Sign of the turn p -> q -> r, row by row: 1 left, -1 right, 0 collinear."""
    cross = (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    return np.sign(cross)


def _on_segment(p: NDArray[np.float64], q: NDArray[np.float64], r: NDArray[np.float64]) -> Any:
    """Whether r lies in the bounding box of p-q, row by row (on the segment when collinear)."""
    return (np.minimum(p, q) <= r).all(axis=1) & (r <= np.maximum(p, q)).all(axis=1)


def _geometry(out: Any, shape: tuple[int, ...]) -> ObstacleGeometry:
    los, length, crossings, loss = out
    return ObstacleGeometry(
        los=np.asarray(los, dtype=bool).reshape(shape),
        obstructed_length=np.asarray(length, dtype=np.float64).reshape(shape),
        crossings=np.asarray(crossings, dtype=np.int64).reshape(shape),
        diffraction_db=np.asarray(loss, dtype=np.float64).reshape(shape),
    )
