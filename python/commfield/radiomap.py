"""A radio map as the true channel: reading a channel-map NetCDF file.

The format is that of ``examples/environments/README.md`` (the files ray-traced by
``examples/environments/make_city.py`` follow it; so can a drive test gridded to cells or
another ray tracer's output):

- coordinates ``x``, ``y``: 1-D cell centres in metres, evenly spaced by one step (square
  cells), ascending or descending; 2-D variables on ``(x, y)`` or ``(y, x)``;
- the channel: ``snr_db`` (dB), or ``path_gain_db`` (dB) with the global attributes
  ``tx_power_dbm`` and ``noise_dbm`` (``snr_db = tx_power_dbm + path_gain_db - noise_dbm``);
  ``snr_db`` rules when both are present;
- optionally ``obstacle_height`` (m, >= 0, 0 = free), ``traced`` (0 where the ray tracer
  reached no ray), and the global attributes ``base_x``, ``base_y``, ``base_height`` (the
  base antenna above the robots' antenna plane), ``rx_height`` (the robots' antenna above
  the ground), ``floor_db`` (the path-gain floor written where no ray arrived) and
  ``frequency`` (Hz).

**The floor.** A cell the ray tracer never reached has no finite path gain. With
``floor="file"`` (the scenario's default ``channel.map_floor = "file"``) the values the
file holds are kept where they are finite (the shipped maps already hold their floor
there, ``floor_db``); a non-finite value (NaN, -inf) takes the file's floor, ``floor_db``
(a path gain, turned into an SNR with ``tx_power_dbm`` and ``noise_dbm``), and is an error
when the file has none. With a number, every cell with ``traced == 0`` or a non-finite
value takes that SNR (dB). Either way the result is finite everywhere.

**Resampling.** By default the map's grid is the workspace. :func:`resample_map` puts a
map on another grid inside the map's extent (``channel.map_resample``): ``"nearest"``
takes, for each workspace cell, the map cell that contains its centre (a centre on a
boundary between two map cells takes the cell above or to the right); ``"linear"`` is
bilinear between the map's cell centres (:meth:`xarray.DataArray.interp`, that is
:func:`scipy.interpolate.interpn`), constant beyond the outermost centres. Obstacle heights
and the floored cells are always taken by ``"nearest"``: a building keeps its sharp edge.

Shipped maps are named ``commfield:NAME`` (``commfield:city.nc``, ``commfield:city2.nc``):
they live in the package's ``data`` directory, so an installed commfield finds them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import as_points, finite, positive
from .grid import Grid

__all__ = [
    "SHIPPED_PREFIX",
    "MapChannel",
    "MapHeader",
    "RadioMap",
    "data_dir",
    "map_header",
    "read_map",
    "resample_map",
    "resolve_map_path",
    "sample_cells",
    "shipped_maps",
]

#: A ``channel.map`` that starts with this names a map shipped with commfield.
SHIPPED_PREFIX = "commfield:"
_COORD_RTOL = 1e-6  # spacing of the coordinates: equal to this fraction of a cell


def data_dir() -> Path:
    """The directory of the data files shipped with commfield."""
    return Path(__file__).resolve().parent / "data"


def shipped_maps() -> tuple[str, ...]:
    """The names of the shipped maps (``commfield:NAME``)."""
    return tuple(sorted(p.name for p in data_dir().glob("*.nc")))


def resolve_map_path(text: str | os.PathLike[str], key: str = "channel.map") -> Path:
    """The file a map reference names: ``commfield:NAME`` (shipped) or a path.

    A relative path is taken relative to the working directory here (a scenario read from
    a file has already made it relative to that file's directory). Raises ValueError when
    the file does not exist, naming ``key``.
    """
    s = os.fspath(text)
    if s.startswith(SHIPPED_PREFIX):
        name = s[len(SHIPPED_PREFIX) :]
        p = data_dir() / name
        if not p.is_file():
            raise ValueError(
                f"scenario key '{key}' = {s!r}: commfield ships no map {name!r}; allowed: "
                + ", ".join(SHIPPED_PREFIX + n for n in shipped_maps())
                + ", or the path of a NetCDF channel map"
            )
        return p
    p = Path(s)
    if not p.is_file():
        raise ValueError(
            f"scenario key '{key}' = {s!r}: no such file ({str(p.resolve())!r}); allowed: the "
            "path of an existing file, or a map shipped with commfield ("
            + ", ".join(SHIPPED_PREFIX + n for n in shipped_maps())
            + ")"
        )
    return p


@dataclass(frozen=True)
class MapHeader:
    """What a map file says about the world, without its values (cheap to read).

    Attributes
    ----------
    path : Path
        The file.
    grid : Grid
        The workspace its coordinates define.
    channel : str
        ``"snr_db"`` or ``"path_gain_db"``: where the SNR comes from.
    base : (float, float) or None
        ``base_x``, ``base_y``.
    base_height : float or None
        The base antenna above the robots' antenna plane (m).
    rx_height : float or None
        The robots' antenna above the ground (m).
    frequency : float or None
        Carrier frequency (Hz).
    has_obstacles : bool
        Whether the file has ``obstacle_height``.
    """

    path: Path
    grid: Grid
    channel: str
    base: tuple[float, float] | None
    base_height: float | None
    rx_height: float | None
    frequency: float | None
    has_obstacles: bool


@dataclass(frozen=True)
class RadioMap:
    """A map file read whole (:func:`read_map`): SNR, obstacles and the floor applied.

    Attributes
    ----------
    header : MapHeader
    snr_db : ndarray, shape ``grid.shape``
        The SNR (dB) in every cell, finite.
    obstacle_height : ndarray or None
        Obstacle tops (m), shape ``grid.shape``, when the file has them (unchecked here:
        :class:`commfield.Obstacles` checks them).
    floored : ndarray of bool
        The cells that took the floor (untraced or non-finite).
    floor_db : float or None
        The SNR floor written into them (None when no cell took one).
    """

    header: MapHeader
    snr_db: NDArray[np.float64]
    obstacle_height: NDArray[np.float64] | None
    floored: NDArray[np.bool_]
    floor_db: float | None


class MapChannel:
    """The true channel of a mission read from a radio map (``channel.kind = "map"``).

    It offers what the mission reads of :class:`commfield.ChannelTruth`: ``grid``,
    ``snr_db``, ``base``, ``base_height``, :meth:`connected` and :meth:`at`.
    """

    def __init__(
        self,
        grid: Grid,
        snr_db: NDArray[np.float64],
        base: tuple[float, float],
        base_height: float,
        source: str,
        path: Path,
        floored: NDArray[np.bool_],
        floor_db: float | None,
    ) -> None:
        self.grid = grid
        self.snr_db = snr_db
        self.base = base
        self.base_height = base_height
        self.source = source
        self.path = path
        self.floored = floored
        self.floor_db = floor_db

    def connected(self, threshold: float) -> NDArray[np.bool_]:
        """Cells where a packet gets through: SNR >= threshold (Eq. 2)."""
        return self.snr_db >= finite(threshold, "threshold")

    def at(self, points: Any) -> NDArray[np.float64]:
        """True SNR (dB) at positions: the value of the cell containing each."""
        ij = self.grid.cell_of(as_points(points, "points"))
        return self.snr_db[ij[:, 0], ij[:, 1]]

    def __repr__(self) -> str:
        return f"MapChannel({str(self.path)!r}, {self.grid!r}, base={self.base})"


def sample_cells(
    grid: Grid,
    snr_db: NDArray[np.float64],
    allowed: NDArray[np.bool_],
    *,
    fraction: float | None = None,
    n: int | None = None,
    seed: int | np.random.Generator | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SNR samples at distinct random cells among ``allowed`` (e.g. the free cells).

    Give ``fraction`` (of the allowed cells; at least one cell) or ``n``. The cells are
    drawn without replacement, in flat ``(i, j)`` order, and sampled at their centres.
    """
    ok = np.flatnonzero(np.asarray(allowed, dtype=bool).reshape(-1))
    total = ok.size
    if total == 0:
        raise ValueError("no cell to sample from: every cell of the workspace is an obstacle")
    if (fraction is None) == (n is None):
        raise ValueError("give exactly one of fraction or n")
    if fraction is not None:
        count = max(1, int(round(positive(fraction, "fraction") * total)))
    else:
        if not isinstance(n, (int, np.integer)) or not 1 <= n <= total:
            raise ValueError(
                f"n must be an integer in [1, {total}] (the cells that may be sampled), got {n!r}"
            )
        count = int(n)
    rng = np.random.default_rng(seed)
    flat = ok[np.sort(rng.choice(total, size=count, replace=False))]
    X = grid.centers().reshape(-1, 2)[flat]
    return X, np.asarray(snr_db, dtype=np.float64).reshape(-1)[flat].copy()


# ------------------------------------------------------------------------------ reading
_HEADERS: dict[tuple[str, int, int], MapHeader] = {}


def map_header(path: str | os.PathLike[str]) -> MapHeader:
    """The header of a map file (cached by path, size and modification time).

    Raises
    ------
    ValueError
        The file does not exist or is not NetCDF; it has no ``snr_db`` and no
        ``path_gain_db`` with ``tx_power_dbm`` and ``noise_dbm``; its coordinates ``x``,
        ``y`` are missing, not finite and monotone, not evenly spaced, or not square cells.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"channel map {str(p)!r} does not exist")
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _HEADERS:
        _HEADERS[key] = _open(p, _header_of)
    return _HEADERS[key]


def read_map(path: str | os.PathLike[str], floor: float | str = "file") -> RadioMap:
    """Read a map file whole: the SNR in every cell (the floor applied) and the heights.

    Parameters
    ----------
    path : path
        The NetCDF file.
    floor : "file" or float
        ``"file"``: keep the file's finite values, give non-finite ones the file's
        ``floor_db``; a number: the SNR (dB) of every untraced (``traced == 0``) or
        non-finite cell. See the module docstring.

    Raises
    ------
    ValueError
        As :func:`map_header`; for non-numeric channel values; for non-finite values with
        ``floor="file"`` and no usable ``floor_db``.
    """
    if not (floor == "file" or (isinstance(floor, (int, float)) and math.isfinite(floor))):
        raise ValueError(f"floor must be 'file' or a finite SNR in dB, got {floor!r}")
    header = map_header(path)
    out: RadioMap = _open(Path(path), lambda ds, p: _read_values(ds, p, header, floor))
    return out


def check_inside(header: MapHeader, grid: Grid) -> None:
    """Raise ValueError unless ``grid`` lies inside the map's extent (for resampling)."""
    gx0, gx1, gy0, gy1 = grid.extent
    mx0, mx1, my0, my1 = header.grid.extent
    tol = 1e-9 * max(1.0, abs(mx0), abs(mx1), abs(my0), abs(my1))
    if gx0 < mx0 - tol or gx1 > mx1 + tol or gy0 < my0 - tol or gy1 > my1 + tol:
        raise ValueError(
            f"the workspace x {gx0:g}..{gx1:g}, y {gy0:g}..{gy1:g} m does not lie inside the "
            f"channel map {str(header.path)!r} (x {mx0:g}..{mx1:g}, y {my0:g}..{my1:g} m); "
            "allowed: a workspace (size, cell, origin) within the map's extent"
        )


def resample_map(rmap: RadioMap, grid: Grid, method: str) -> RadioMap:
    """The map on ``grid`` (inside the map's extent) by ``"nearest"`` or ``"linear"``.

    See the module docstring. The header keeps the file's grid; the arrays have
    ``grid.shape``.
    """
    import xarray as xr

    if method not in ("nearest", "linear"):
        raise ValueError(f"method must be 'nearest' or 'linear', got {method!r}")
    src = rmap.header.grid
    check_inside(rmap.header, grid)
    ix = np.clip(
        np.floor((grid.x() - src.origin[0]) / src.cell).astype(np.int64), 0, src.shape[0] - 1
    )
    iy = np.clip(
        np.floor((grid.y() - src.origin[1]) / src.cell).astype(np.int64), 0, src.shape[1] - 1
    )

    def nearest(a: NDArray[Any]) -> NDArray[Any]:
        return np.ascontiguousarray(a[np.ix_(ix, iy)])

    if method == "nearest":
        snr = nearest(rmap.snr_db)
    else:
        xs, ys = src.x(), src.y()
        da = xr.DataArray(rmap.snr_db, coords={"x": xs, "y": ys}, dims=("x", "y"))
        xq = np.clip(grid.x(), xs[0], xs[-1])
        yq = np.clip(grid.y(), ys[0], ys[-1])
        snr = np.ascontiguousarray(da.interp(x=xq, y=yq, method="linear").values, dtype=np.float64)
    heights = None if rmap.obstacle_height is None else nearest(rmap.obstacle_height)
    return RadioMap(rmap.header, snr, heights, nearest(rmap.floored), rmap.floor_db)


def _open(p: Path, fn: Callable[[Any, Path], Any]) -> Any:
    import xarray as xr

    try:
        ds = xr.open_dataset(p, decode_times=False)
    except (OSError, ValueError) as err:
        raise ValueError(f"channel map {str(p)!r} is not a readable NetCDF file: {err}") from None
    with ds:
        return fn(ds, p)


def _attr_float(ds: Any, name: str, p: Path) -> float | None:
    if name not in ds.attrs:
        return None
    try:
        v = float(np.asarray(ds.attrs[name]).reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        v = math.nan
    if not math.isfinite(v):
        raise ValueError(
            f"channel map {str(p)!r}: attribute {name} = {ds.attrs[name]!r} is not a finite number"
        )
    return v


def _channel_of(ds: Any, p: Path) -> str:
    names = sorted(map(str, ds.data_vars))
    if "snr_db" in ds.data_vars:
        return "snr_db"
    if "path_gain_db" in ds.data_vars:
        missing = [a for a in ("tx_power_dbm", "noise_dbm") if a not in ds.attrs]
        if not missing:
            return "path_gain_db"
        raise ValueError(
            f"channel map {str(p)!r} has path_gain_db but no {' and no '.join(missing)} "
            "attribute: the SNR needs tx_power_dbm + path_gain_db - noise_dbm; allowed: "
            "a variable snr_db, or path_gain_db with the attributes tx_power_dbm and noise_dbm"
        )
    raise ValueError(
        f"channel map {str(p)!r} has no variable snr_db (it has {', '.join(names) or 'none'}); allowed: "
        "a variable snr_db (dB), or path_gain_db (dB) with the attributes tx_power_dbm and "
        "noise_dbm"
    )


def _axis(ds: Any, name: str, p: Path) -> tuple[NDArray[np.float64], bool]:
    """The ascending cell centres along ``name`` and whether the file's are descending."""
    if name not in ds.coords or ds[name].ndim != 1:
        raise ValueError(
            f"channel map {str(p)!r} has no 1-D coordinate {name!r} (cell centres, m); it has "
            f"coordinates {sorted(map(str, ds.coords)) or 'none'}"
        )
    c = np.asarray(ds[name].values, dtype=np.float64)
    if c.size < 2:
        raise ValueError(
            f"channel map {str(p)!r}: coordinate {name} has {c.size} value(s); need 2 or more"
        )
    flip = bool(c[1] < c[0])
    c = c[::-1] if flip else c
    if not np.isfinite(c).all() or not (np.diff(c) > 0).all():
        raise ValueError(
            f"channel map {str(p)!r}: coordinate {name} must be finite and strictly monotone"
        )
    return c, flip


def _grid_of(x: NDArray[np.float64], y: NDArray[np.float64], p: Path) -> Grid:
    steps = []
    for name, c in (("x", x), ("y", y)):
        step = float(c[1] - c[0])
        gaps = np.diff(c)
        k = int(np.argmax(np.abs(gaps - step)))
        if abs(gaps[k] - step) > _COORD_RTOL * step:
            raise ValueError(
                f"channel map {str(p)!r}: coordinate {name} must be evenly spaced cell centres; "
                f"{name}[1] - {name}[0] = {step:g} m but {name}[{k + 1}] - {name}[{k}] = "
                f"{gaps[k]:g} m"
            )
        steps.append(step)
    cell = steps[0]
    if abs(steps[1] - cell) > _COORD_RTOL * cell:
        raise ValueError(
            f"channel map {str(p)!r}: cells must be square; x steps by {cell:g} m, y by "
            f"{steps[1]:g} m"
        )
    origin = (float(x[0]) - cell / 2, float(y[0]) - cell / 2)
    return Grid(size=(x.size * cell, y.size * cell), cell=cell, origin=origin)


def _header_of(ds: Any, p: Path) -> MapHeader:
    channel = _channel_of(ds, p)
    x, _ = _axis(ds, "x", p)
    y, _ = _axis(ds, "y", p)
    grid = _grid_of(x, y, p)
    bx, by = _attr_float(ds, "base_x", p), _attr_float(ds, "base_y", p)
    base = (bx, by) if bx is not None and by is not None else None
    return MapHeader(
        path=p,
        grid=grid,
        channel=channel,
        base=base,
        base_height=_attr_float(ds, "base_height", p),
        rx_height=_attr_float(ds, "rx_height", p),
        frequency=_attr_float(ds, "frequency", p),
        has_obstacles="obstacle_height" in ds.data_vars,
    )


def _values(ds: Any, name: str, p: Path) -> NDArray[np.float64]:
    """Variable ``name`` as an ``(nx, ny)`` float64 array on ascending coordinates."""
    da = ds[name]
    if {str(d) for d in da.dims} != {"x", "y"} or da.ndim != 2:
        raise ValueError(
            f"channel map {str(p)!r}: {name} must be on dimensions (x, y) or (y, x), got "
            f"{tuple(map(str, da.dims))}"
        )
    if da.dtype.kind not in "iuf":
        raise ValueError(f"channel map {str(p)!r}: {name} must be numbers, got dtype {da.dtype}")
    v = np.asarray(da.transpose("x", "y").values, dtype=np.float64)
    for axis, c in enumerate(("x", "y")):
        if _axis(ds, c, p)[1]:
            v = np.flip(v, axis=axis)
    return np.ascontiguousarray(v)


def _read_values(ds: Any, p: Path, header: MapHeader, floor: float | str) -> RadioMap:
    snr = _values(ds, header.channel, p)
    if header.channel == "path_gain_db":
        tx, noise = _attr_float(ds, "tx_power_dbm", p), _attr_float(ds, "noise_dbm", p)
        assert tx is not None and noise is not None  # checked by _channel_of
        snr = tx + snr - noise
    bad = ~np.isfinite(snr)
    if floor == "file":
        floored = bad
        value = _file_floor(ds, p, int(bad.sum())) if bad.any() else None
    else:
        traced = _values(ds, "traced", p) if "traced" in ds.data_vars else None
        floored = bad | (traced == 0) if traced is not None else bad
        value = float(floor) if floored.any() else None
    if value is not None:
        snr = np.where(floored, value, snr)
    heights = _values(ds, "obstacle_height", p) if header.has_obstacles else None
    return RadioMap(header, np.ascontiguousarray(snr), heights, floored, value)


def _file_floor(ds: Any, p: Path, n_bad: int) -> float:
    """The file's floor as an SNR: ``tx_power_dbm + floor_db - noise_dbm``."""
    floor = _attr_float(ds, "floor_db", p)
    tx, noise = _attr_float(ds, "tx_power_dbm", p), _attr_float(ds, "noise_dbm", p)
    if floor is None or tx is None or noise is None:
        raise ValueError(
            f"channel map {str(p)!r} has {n_bad} cell(s) without a finite SNR (NaN or -inf) and "
            "no floor for them (the attributes floor_db, tx_power_dbm and noise_dbm); allowed: "
            "set channel.map_floor to the SNR (dB) of the cells no ray reached"
        )
    return tx + floor - noise
