"""Mission scenarios: every parameter of a run, its unit and its default, in one place.

A :class:`Scenario` is a frozen tree of dataclasses, one per TOML section::

    seed = 7                 # the root seed of every random draw
    strategy = "aware"       # planner: "aware" or "oblivious" (or a registered one)

    [workspace]  size, cell, origin
    [channel]    kind, map, map_floor, map_resample, K_PL, n_PL, zeta2, beta, omega2, base,
                 base_height, threshold
    [obstacles]  kind, file, variable, shapes, antenna_height
    [learning]   method, sample_fraction, n_samples, channel_learning, online_*
    [sensing]    alpha, dmax, P0
    [controller] kappa1, kappa2, rho, eps1, Pbar, varsigma, speed_limit, arrive_tol,
                 switching, wait_distance, wait_check, stall_window, stall_distance,
                 max_wait, lambda_eval, accel_limit
    [robots]     start, footprint, start_draw, start_radius
    [field]      kind, seed, n_bumps, amplitude, width_min, width_max, mean, variance,
                 length, path
    [links]      kind, radius, K, n, sigma, threshold
    [run]        T, dt, record_every, stop_when_done

The field docstrings below (``_param(..., doc=..., unit=...)``) are the reference for
each key; :meth:`Scenario.parameters` lists them and :func:`docs_table` renders them
as a Markdown table (``commfield scenario docs``).

The defaults are the paper's Sec. IV (N = 2 robots, 100 m x 100 m, fusion center at
(10 m, 10 m) at 0.5 m height, K_PL = 60 dB, n_PL = 2, zeta^2 = 20 dB^2, beta = 50 m,
no multipath, threshold 25 dB, Psi(d) = 0.04 (d^2 - 25)^2, kappa1 = 0.5, kappa2 = 5,
rho = 10^4, P(q, 0) = 1, 0.5 % of the cells sampled) plus our choices for what the
paper leaves open (cell size, dt, T, eps1, Pbar, varsigma, the wait rule, start
positions, the field s, the robot-robot links, the seed). Those choices, and why:

- h = 0.5 m, dt = 0.1 s: a robot moves kappa1 dt = 5 cm per step, a tenth of a cell;
  the filter is exact for any dt.
- T = 600 s: two robots sweeping ~8 m wide swaths at 0.5 m/s explore most of a
  connected region of 30-60 % of W in that time (measured: see the tests).
- Pbar = 0.05 (P reduced 20-fold counts as explored), eps1 = 1 (f of Eq. 9 is ~10^2
  over a fresh disk and falls below 1 once the cells around are nearly explored; where
  lambda-bar is flat, inside C or far outside it, the connectivity term is below 1 too,
  which is the paper's case for modes 2/3), varsigma = 0.05 1/m (a cell of certain
  connectivity 10 m farther beats one of 60 % connectivity), wait distance 2.5 m
  (dmax / 2), speed limit none (Eq. 13 as written).
- Robot-robot links: fading with the channel's own path loss and shadowing spread.
- seed = 36: a realisation like the paper's Fig. 4 (the fusion center's patch, a
  second patch far right, robot 2 starting outside C).

A real place as the true channel
--------------------------------
``channel.kind = "map"`` takes the true channel from a radio map file
(:mod:`commfield.radiomap`; the format is that of ``examples/environments/README.md``)
named by ``channel.map``: a path (relative to the scenario file's directory when the
scenario is read from a file, else to the working directory) or ``commfield:NAME`` for a
map shipped with commfield (``commfield:city.nc``, ``commfield:city2.nc``). The map is
then the truth of the mission: the SNR of each cell is the map's (the simulated channel's
``K_PL`` ... ``omega2`` are unused), the threshold is still ``channel.threshold``, and
cells no ray reached take the floor of ``channel.map_floor``. The map's grid is the
workspace, unless ``channel.map_resample`` is ``"nearest"`` or ``"linear"``: then the
workspace is the scenario's, inside the map's extent, and the map is put on its cells
(:func:`commfield.radiomap.resample_map` states the methods). What the map knows fills the
keys left at their defaults, and a key given a value of its own must agree with the map
(else a ValueError names both):

- ``workspace.size``, ``cell``, ``origin``: the map's grid (its cell centres ``x``, ``y``),
  without resampling;
- ``channel.base``, ``channel.base_height``: the attributes ``base_x``, ``base_y``,
  ``base_height`` when the map has them;
- ``obstacles.antenna_height``: the attribute ``rx_height`` when the map has it.

A key counts as given when its value differs from its default. :meth:`Scenario.replace`
(and ``--set``) resets those keys to their defaults when it changes ``channel.map`` or
``channel.kind`` without setting them, so that they follow the new map.

Obstacles (``[obstacles]``) are read from the map (``obstacle_height``), a raster file, or
rectangles and polygons with heights (:meth:`commfield.Obstacles.from_shapes`); with
obstacles, the learning samples come from free cells only, no robot may start in an
obstacle cell and the base may not stand over one. ``robots.footprint`` is stored for the
motion among obstacles. The keys of this layer are written by :meth:`Scenario.to_toml`
only when they differ from their defaults, so that a scenario that does not use them
reads as before.

Seeds
-----
One root ``seed`` fixes a run bit for bit. :meth:`Scenario.seeds` spawns it with
``numpy.random.SeedSequence(seed).spawn(4)``; the children are, in this order:

0. ``"channel"`` - the true channel (shadowing and multipath draws),
1. ``"samples"`` - which cells are sampled for channel learning,
2. ``"field"``   - the built-in field s(q) (unless ``field.seed >= 0`` fixes it apart),
3. ``"mission"`` - the mission kernel's generator: observation noise of the filter and
   the robot-robot link draws (its first 64-bit word is the kernel's seed).

Two more children are not spawned by :meth:`Scenario.seeds` (so that the four above stay
as they were): ``SeedSequence(seed, spawn_key=(4,))`` is the strategies' (random
waypoints, :mod:`commfield.baselines`) and ``SeedSequence(seed, spawn_key=(5,))`` draws
the start cells of ``robots.start_draw = "random"`` (:func:`commfield.world.start_positions`).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import MISSING, dataclass, fields
from dataclasses import field as _field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .limits import BUDGET_ENV, DEFAULT_BUDGET_GB, check_resources
from .registry import available_strategies
from .tomlio import read_toml, toml_value

__all__ = [
    "SEED_CHILDREN",
    "ChannelSection",
    "ControllerSection",
    "FieldSection",
    "LearningSection",
    "LinksSection",
    "ObstaclesSection",
    "RobotsSection",
    "RunSection",
    "Scenario",
    "SensingSection",
    "Workspace",
    "docs_table",
]

#: Names of the children of the root seed, in spawn order (see the module docstring).
SEED_CHILDREN = ("channel", "samples", "field", "mission")

_SEED_MAX = 2**63 - 1  # TOML integers are signed 64-bit


def _param(
    default: Any,
    doc: str,
    unit: str = "",
    *,
    kind: str = "float",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
    hidden: bool = False,
    toml_doc: str | None = None,
) -> Any:
    """A scenario parameter: default, one-line doc, unit and the allowed values.

    ``kind`` is one of ``float``, ``int``, ``str``, ``bool``, ``xy`` (an (x, y) pair of
    floats), ``xy_list`` (a non-empty list of pairs), ``float_or`` (a number or one of
    ``choices``) or ``shapes`` (a list of obstacle tables); the bounds apply to numbers
    and to each coordinate of pairs. A ``hidden`` key is written by
    :meth:`Scenario.to_toml` only when it differs from its default; ``toml_doc`` (if given) is the comment it writes
    in place of ``doc``: both keep the scenario texts of recorded runs unchanged.
    """
    meta = {
        "hidden": hidden,
        "doc": doc,
        "unit": unit,
        "kind": kind,
        "gt": gt,
        "ge": ge,
        "lt": lt,
        "le": le,
        "choices": choices,
        "toml_doc": toml_doc,
    }
    return _field(default=default, metadata=meta)


def _range_text(meta: dict[str, Any]) -> str:
    kind = meta["kind"]
    noun = {
        "float": "a number",
        "int": "an integer",
        "str": "a string",
        "bool": "true or false",
        "xy": "an [x, y] pair of numbers",
        "xy_list": "a list of [x, y] pairs",
        "float_or": "a number",
        "shapes": "a list of tables {rect = [x0, y0, x1, y1], height = h} or "
        "{polygon = [[x, y], ...], height = h} (m)",
    }[kind]
    if meta["choices"] is not None and kind != "float_or":
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    conds = []
    lo = (
        ("> ", meta["gt"])
        if meta["gt"] is not None
        else ((">= ", meta["ge"]) if meta["ge"] is not None else None)
    )
    hi = (
        ("< ", meta["lt"])
        if meta["lt"] is not None
        else (("<= ", meta["le"]) if meta["le"] is not None else None)
    )
    for b in (lo, hi):
        if b is not None:
            conds.append(f"{b[0]}{b[1]}" if kind == "int" else f"{b[0]}{b[1]:g}")
    each = " (each coordinate)" if kind in ("xy", "xy_list") and conds else ""
    text = noun + (" " + " and ".join(conds) + each if conds else "")
    if meta["unit"]:
        text += f", in {meta['unit']}"
    if kind == "float_or":
        text += ", or " + ", ".join(repr(c) for c in meta["choices"])
    return text


def _bad(path: str, value: Any, meta: dict[str, Any], why: str = "") -> ValueError:
    why = f" ({why})" if why else ""
    return ValueError(
        f"scenario key '{path}' = {value!r} is not allowed{why}; allowed: {_range_text(meta)}"
    )


def _check_number(path: str, raw: Any, x: float, meta: dict[str, Any]) -> None:
    if not math.isfinite(x):
        raise _bad(path, raw, meta, "not finite")
    if (
        (meta["gt"] is not None and not x > meta["gt"])
        or (meta["ge"] is not None and not x >= meta["ge"])
        or (meta["lt"] is not None and not x < meta["lt"])
        or (meta["le"] is not None and not x <= meta["le"])
    ):
        raise _bad(path, raw, meta, "out of range")


def _as_float(path: str, raw: Any, v: Any, meta: dict[str, Any]) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise _bad(path, raw, meta, "not a number")
    x = float(v)
    _check_number(path, raw, x, meta)
    return x


def _coerce(path: str, value: Any, meta: dict[str, Any]) -> Any:
    """Check ``value`` against a parameter's kind and bounds; return its canonical form.

    One branch per kind of parameter (float, int, bool, choice, pair, list ...): its
    complexity (about 17) is that list, each branch a few lines.
    """
    kind = meta["kind"]
    if kind == "float":
        return _as_float(path, value, value, meta)
    if kind == "int":
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise _bad(path, value, meta, "not an integer")
        i = int(value)
        _check_number(path, value, i, meta)
        return i
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise _bad(path, value, meta, "not a boolean")
        return bool(value)
    if kind == "str":
        if not isinstance(value, str):
            raise _bad(path, value, meta, "not a string")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise _bad(path, value, meta)
        return value
    if kind == "xy":
        return _as_pair(path, value, value, meta)
    if kind == "float_or":
        if isinstance(value, str):
            if value not in meta["choices"]:
                raise _bad(path, value, meta)
            return value
        return _as_float(path, value, value, meta)
    if kind == "shapes":
        return _as_shapes(path, value, meta)
    if kind == "xy_list":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
            raise _bad(path, value, meta, "not a non-empty list")
        return tuple(_as_pair(path, value, p, meta) for p in value)
    raise AssertionError(kind)  # pragma: no cover


def _as_shapes(path: str, value: Any, meta: dict[str, Any]) -> tuple[dict[str, Any], ...]:
    """Obstacle shapes: each table's keys and numbers checked (the cells they cover are
    checked against the grid when the world is built)."""
    from .obstacles import _shape_cells

    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise _bad(path, value, meta, "not a list of tables")
    out = []
    for k, shape in enumerate(value):
        try:
            _shape_cells(shape, k, np.zeros((0, 2)))
        except ValueError as err:
            raise ValueError(
                f"scenario key '{path}' = {_plain(value)!r} is not allowed ({err}); allowed: "
                f"{_range_text(meta)}"
            ) from None
        kind = "rect" if "rect" in shape else "polygon"
        out.append({kind: _plain(shape[kind]), "height": float(shape["height"])})
    return tuple(out)


def _as_pair(path: str, raw: Any, v: Any, meta: dict[str, Any]) -> tuple[float, float]:
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) != 2:
        raise _bad(path, raw, meta, "not an [x, y] pair")
    return (_as_float(path, raw, v[0], meta), _as_float(path, raw, v[1], meta))


@dataclass(frozen=True)
class _Section:
    """A TOML section: checks and canonicalises its values on construction."""

    _name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(
                self,
                f.name,
                _coerce(f"{self._name}.{f.name}", getattr(self, f.name), dict(f.metadata)),
            )

    @classmethod
    def _from_dict(cls, d: Any) -> Any:
        if not isinstance(d, dict):
            raise ValueError(
                f"scenario key '{cls._name}' must be a table ([{cls._name}] with keys "
                f"{', '.join(cls.keys())}), got {d!r}"
            )
        unknown = [k for k in d if k not in cls.keys()]
        if unknown:
            raise ValueError(
                f"unknown scenario key '{cls._name}.{unknown[0]}'; allowed keys in "
                f"[{cls._name}]: {', '.join(cls.keys())}"
            )
        return cls(**d)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def to_dict(self) -> dict[str, Any]:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}


def _plain(v: Any) -> Any:
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


@dataclass(frozen=True)
class Workspace(_Section):
    """The workspace W: a rectangle of square cells."""

    _name: ClassVar[str] = "workspace"
    size: tuple[float, float] = _param(
        (100.0, 100.0),
        "width and height of W (paper: 100 m x 100 m); whole numbers of cells",
        "m",
        kind="xy",
        gt=0,
    )
    cell: float = _param(0.5, "side h of a grid cell (not in the paper)", "m", gt=0)
    origin: tuple[float, float] = _param((0.0, 0.0), "lower-left corner of W", "m", kind="xy")


@dataclass(frozen=True)
class ChannelSection(_Section):
    """The true channel to the fusion center (paper Sec. II-A, IV) and the packet threshold."""

    _name: ClassVar[str] = "channel"
    kind: str = _param(
        "simulated",
        "'simulated' (path loss + shadowing + multipath, the keys below) or 'map' (the SNR of "
        "a radio map file, channel.map; its grid is the workspace)",
        kind="str",
        choices=("simulated", "map"),
        hidden=True,
    )
    map: str = _param(
        "",
        "map: a NetCDF channel map (snr_db, or path_gain_db with tx_power_dbm and noise_dbm; "
        "on cell centres x, y), relative to the TOML file, or commfield:NAME for a shipped "
        "one (commfield:city.nc)",
        kind="str",
        hidden=True,
    )
    map_floor: float | str = _param(
        "file",
        "map: SNR of the cells no ray reached; 'file': the values the map holds there, and "
        "its floor_db for NaN/-inf cells; a number: that SNR wherever traced = 0 or the "
        "value is not finite",
        "dB",
        kind="float_or",
        choices=("file",),
        hidden=True,
    )
    map_resample: str = _param(
        "none",
        "map: 'none' (the map's grid is the workspace) or 'nearest'/'linear' (the map put on "
        "the workspace's cells, which must lie inside the map; heights always nearest)",
        kind="str",
        choices=("none", "nearest", "linear"),
        hidden=True,
    )
    K_PL: float = _param(60.0, "path-loss intercept K_PL", "dB")
    n_PL: float = _param(2.0, "path-loss exponent n_PL", "", gt=0)
    zeta2: float = _param(20.0, "shadowing variance zeta^2", "dB^2", gt=0)
    beta: float = _param(50.0, "shadowing decorrelation distance beta", "m", gt=0)
    omega2: float = _param(0.0, "multipath variance omega^2 (paper: negligible)", "dB^2", ge=0)
    base: tuple[float, float] = _param((10.0, 10.0), "fusion-center position q_b", "m", kind="xy")
    base_height: float = _param(0.5, "fusion-center antenna height", "m", gt=0)
    threshold: float = _param(25.0, "packet-drop threshold Upsilon_TH (Eq. 2)", "dB")


@dataclass(frozen=True)
class ObstaclesSection(_Section):
    """Obstacles on the workspace: per-cell heights from the map, a raster or shapes."""

    _name: ClassVar[str] = "obstacles"
    kind: str = _param(
        "auto",
        "'auto': 'file' if obstacles.file is set, else 'shapes' if obstacles.shapes is, else "
        "'map' if channel.kind = 'map' and the map has obstacle_height, else 'none'; 'none', "
        "'map' (the map's obstacle_height), 'file' (a raster) or 'shapes'",
        kind="str",
        choices=("auto", "none", "map", "file", "shapes"),
        hidden=True,
    )
    file: str = _param(
        "",
        "file: a NetCDF or GeoTIFF raster of obstacle heights (m) on the workspace's cell "
        "centres x, y; relative to the TOML file",
        kind="str",
        hidden=True,
    )
    variable: str = _param(
        "",
        "file: the NetCDF variable of the heights; '' = obstacle_height, height or heights",
        kind="str",
        hidden=True,
    )
    shapes: tuple[dict[str, Any], ...] = _param(
        (),
        "shapes: [{rect = [x0, y0, x1, y1], height = h}, {polygon = [[x, y], ...], height = "
        "h}, ...]; a cell is in a shape when its centre is; the higher top wins",
        "m",
        kind="shapes",
        hidden=True,
    )
    antenna_height: float = _param(
        1.5,
        "the robots' antenna height above the ground (a map's rx_height when left default)",
        "m",
        gt=0,
        hidden=True,
    )


@dataclass(frozen=True)
class LearningSection(_Section):
    """Channel learning from SNR samples (Eq. 4): the robots' channel assessment."""

    _name: ClassVar[str] = "learning"
    method: str = _param(
        "mle",
        "'mle' (joint maximum likelihood), 'wls' (the authors' estimator) or 'truth' "
        "(the true parameters, kriging the same samples)",
        kind="str",
        choices=("mle", "wls", "truth"),
    )
    sample_fraction: float = _param(
        0.005, "share of the cells sampled before the mission (paper: 0.5 %)", "", gt=0, le=1
    )
    n_samples: int = _param(
        0,
        "number of cells sampled before the mission; 0: sample_fraction decides (with "
        "obstacles, both count free cells only: samples come from free cells)",
        kind="int",
        ge=0,
        hidden=True,
    )
    obstacle_aware: bool = _param(
        True,
        "with obstacles: learn the obstacle-aware channel (the trend of commfield.ChannelModel "
        "with obstacles: an NLOS intercept, the ITU-R P.526 diffraction loss and the obstructed "
        "length besides the path loss); false: the paper's model, blind to the buildings",
        kind="bool",
        hidden=True,
    )
    channel_learning: str = _param(
        "initial",
        "'initial': learn once from the samples before the mission (the paper); 'online': "
        "each robot also keeps the SNR of every cell it measures (every step) or receives "
        "over a robot-robot link, and updates its own channel model on the schedule below",
        kind="str",
        choices=("initial", "online"),
    )
    online_every: float = _param(
        20.0,
        "online: update each robot's model every this many seconds (0: not by time)",
        "s",
        ge=0,
    )
    online_samples: int = _param(
        0,
        "online: also update a robot's model once it holds this many new cells (0: not by count)",
        kind="int",
        ge=0,
    )
    online_refit: bool = _param(
        False,
        "online: refit the parameters at each update (learning.method on a subsample of 1 000 "
        "for many samples; the MLE from the robot's previous parameters); false: keep the "
        "initial parameters and update only the kriging",
        kind="bool",
    )
    online_latency: float = _param(
        2.0,
        "online: an update is computed while the mission runs and used this long after it "
        "starts (a fixed step, so a seed still fixes the run)",
        "s",
        gt=0,
    )
    online_neighbors: int = _param(
        64, "online: the k nearest samples each prediction conditions on", kind="int", ge=1
    )


@dataclass(frozen=True)
class SensingSection(_Section):
    """Sensing Psi(d) = alpha (d^2 - dmax^2)^2 for d < dmax (paper Sec. IV) and the prior."""

    _name: ClassVar[str] = "sensing"
    alpha: float = _param(0.04, "sensing gain alpha of Psi", "1/(m^4 s)", gt=0)
    dmax: float = _param(5.0, "sensing radius d_max", "m", gt=0)
    P0: float = _param(1.0, "initial error variance P(q, 0) everywhere", "field units^2", gt=0)
    occlusion: bool = _param(
        True,
        "with obstacles (robots among walls): a robot senses only the cells it can see; the "
        "segment to a cell's centre entering a blocked cell hides it (Psi = 0; blocked cells "
        "are not sensed). No effect without obstacles; false: sensing through walls",
        kind="bool",
        hidden=True,
    )


@dataclass(frozen=True)
class ControllerSection(_Section):
    """The switching controller (Eqs. 8-13, Fig. 2) and its switching rule."""

    _name: ClassVar[str] = "controller"
    kappa1: float = _param(0.5, "mode-1 speed kappa1 (Eq. 8)", "m/s", gt=0)
    kappa2: float = _param(5.0, "mode-2 gain kappa2 (Eq. 13)", "1/s", gt=0)
    rho: float = _param(10000.0, "weight rho of the connectivity term of Eq. (9)", "", ge=0)
    eps1: float = _param(
        1.0,
        "leave mode 1 when ||f|| < eps1 (Sec. III-B); f of Eq. (9) is ~10^2 over a fresh disk",
        "",
        ge=0,
    )
    Pbar: float = _param(
        0.05,
        "explored threshold P-bar of Phi and U_l (Eq. 11); a cell is explored when P < Pbar",
        "field units^2",
        gt=0,
    )
    varsigma: float = _param(
        0.05, "distance weight psi(d) = exp(-varsigma d) of Eq. (12)", "1/m", gt=0
    )
    speed_limit: float = _param(
        0.0,
        "speed limit in every mode (mode 1's step and mode 2's Eq. 13); 0 = none (the "
        "paper scenario: Eq. 13 literal, up to kappa2 |q* - xi|)",
        "m/s",
        ge=0,
        toml_doc="mode-2 speed limit; 0 = none (the paper's Eq. 13)",
    )
    accel_limit: float = _param(
        0.0,
        "acceleration limit: a robot's speed rises by at most this much per second, in every "
        "mode (braking and turning unlimited); 0 = none",
        "m/s^2",
        ge=0,
        hidden=True,
    )
    arrive_tol: float = _param(0.25, "mode 2 ends when the robot is this close to q*", "m", gt=0)
    switching: str = _param(
        "hysteresis",
        "'hysteresis': stay in mode 2 until q* is reached; 'paper': leave mode 2 as soon "
        "as ||f|| >= eps1 (literally Sec. III-B; can chatter)",
        kind="str",
        choices=("hysteresis", "paper"),
    )
    wait_distance: float = _param(
        2.5, "mode 3 (wait) instead of mode 2 when q* is closer than this", "m", ge=0
    )
    wait_check: float = _param(1.0, "a waiting robot re-computes q* this often", "s", gt=0)
    stall_window: float = _param(
        5.0,
        "progress guard: a mode-1 robot that moved less than stall_distance in this long is "
        "treated as stalled (the discrete normalised step of Eq. 8 dithers about a point "
        "where continuous time would reach ||f|| < eps1); 0 = off",
        "s",
        ge=0,
    )
    stall_distance: float = _param(0.5, "progress guard distance (see stall_window)", "m", gt=0)
    max_wait: float = _param(
        20.0,
        "wait guard: a robot that waited this long, or got no packet through since it "
        "began waiting, goes to the best unexplored cell at least wait_distance away",
        "s",
        gt=0,
    )
    # Written to every scenario's TOML (not hidden): the default was "interpolated" before,
    # so every TOML written then (no key) ran interpolated, and an exact run's run id (the
    # TOML's hash) never equals one of those: a sweep resumed on old rows reruns them.
    lambda_eval: str = _param(
        "exact",
        "how Eq. (9) gets lambda-bar and its gradient at a robot: 'exact' = the robot's "
        "channel model (its latest, with online learning) at its position each step; "
        "'interpolated' = bilinear interpolation of the cell-centre maps (the faster "
        "option, 6-10x more robot-steps/s; its error in README.md). Planners on the "
        "learned channel only (oblivious, oracle and the waypoint strategies use their "
        "own maps either way)",
        kind="str",
        choices=("exact", "interpolated"),
    )
    lambda_spread: float | str = _param(
        "posterior",
        "the spread of the planner's lambda-bar about the channel model's predicted mean: "
        "'posterior' = the prediction's std (kriging + multipath; Eq. 7, the paper); a "
        "number s: Phi((mean - threshold) / s), the predicted mean's connectivity with a "
        "margin of s dB (planning on the mean, the prediction's uncertainty left out). "
        "Planners on the learned channel only, for Eq. (9) and Eq. (12) alike",
        "dB",
        kind="float_or",
        choices=("posterior",),
        gt=0,
        hidden=True,
    )


@dataclass(frozen=True)
class RobotsSection(_Section):
    """The robots: N = number of start positions."""

    _name: ClassVar[str] = "robots"
    start: tuple[tuple[float, float], ...] = _param(
        ((15.0, 15.0), (95.0, 95.0)),
        "start positions [[x, y], ...], one per robot; N = their number (default: robot 1 "
        "beside the fusion center, inside C; robot 2 in the far corner, outside C on the "
        "default seed and on most others)",
        "m",
        kind="xy_list",
    )
    footprint: float = _param(
        0.0,
        "radius of a robot's body (stored with the scenario for the motion among obstacles)",
        "m",
        ge=0,
        hidden=True,
    )
    start_draw: str = _param(
        "fixed",
        "'fixed': the robots start at robots.start; 'random': each seed draws N = "
        "len(robots.start) distinct start cells (their centres; the listed positions only "
        "give N) uniformly among the cells a robot may start in: free for its footprint, "
        "truly connected to the fusion center (SNR >= channel.threshold) and at most "
        "robots.start_radius along a free path from the free cell nearest the base (seed "
        "child 5; commfield.world.start_positions)",
        kind="str",
        choices=("fixed", "random"),
        hidden=True,
    )
    start_radius: float = _param(
        25.0,
        "random starts: the longest free path from the free cell nearest the base (x, y) to "
        "a start cell",
        "m",
        gt=0,
        hidden=True,
    )


@dataclass(frozen=True)
class FieldSection(_Section):
    """The field s(q) the robots estimate (paper Fig. 3 is not given: built-ins or a file)."""

    _name: ClassVar[str] = "field"
    kind: str = _param(
        "bumps",
        "'bumps' (Gaussian bumps), 'gaussian_random' or 'file' (a .npy map)",
        kind="str",
        choices=("bumps", "gaussian_random", "file"),
    )
    seed: int = _param(
        -1,
        "seed of the built-in field; -1 = the root seed's 'field' child",
        kind="int",
        ge=-1,
        le=_SEED_MAX,
    )
    n_bumps: int = _param(6, "bumps: number of bumps", kind="int", ge=1)
    amplitude: float = _param(
        1.0,
        "bumps: largest bump height (heights are uniform in [amplitude/4, amplitude])",
        "field units",
        gt=0,
    )
    width_min: float = _param(8.0, "bumps: smallest bump standard deviation", "m", gt=0)
    width_max: float = _param(20.0, "bumps: largest bump standard deviation", "m", gt=0)
    mean: float = _param(0.0, "gaussian_random: mean", "field units")
    variance: float = _param(1.0, "gaussian_random: variance", "field units^2", gt=0)
    length: float = _param(
        20.0, "gaussian_random: correlation length (exponential covariance)", "m", gt=0
    )
    path: str = _param(
        "",
        "file: a .npy array of shape (nx, ny), [i, j] with i along x; relative to the TOML file",
        kind="str",
    )


@dataclass(frozen=True)
class LinksSection(_Section):
    """Robot-robot links for sharing observations (Eq. 10): symmetric, redrawn each step."""

    _name: ClassVar[str] = "links"
    kind: str = _param(
        "fading",
        "'fading' (path loss + a fresh Gaussian draw against a threshold), 'disk', 'always' or 'never'",
        kind="str",
        choices=("fading", "disk", "always", "never"),
    )
    radius: float = _param(30.0, "disk: link range", "m", gt=0)
    K: float = _param(60.0, "fading: path-loss intercept", "dB")
    n: float = _param(2.0, "fading: path-loss exponent", "", ge=0)
    sigma: float = _param(4.47, "fading: standard deviation of the per-step draw", "dB", ge=0)
    threshold: float = _param(
        25.0, "fading: linked iff K - 10 n log10(d) + draw >= threshold", "dB"
    )
    obstacles: bool = _param(
        True,
        "with obstacles: the links see the buildings on the straight path between the two "
        "robots' antennas, with the channel's geometry: 'disk' needs line of sight, 'fading' "
        "subtracts the ITU-R P.526 knife-edge diffraction loss ('always', 'never' unchanged). "
        "No effect without obstacles; false: links as in free space",
        kind="bool",
        hidden=True,
    )


@dataclass(frozen=True)
class RunSection(_Section):
    """Time: T = n_steps * dt."""

    _name: ClassVar[str] = "run"
    T: float = _param(600.0, "operation time T (a whole number of steps)", "s", gt=0)
    dt: float = _param(
        0.1, "time step; the filter is exact for any dt, robots are held during a step", "s", gt=0
    )
    record_every: int = _param(1, "record the history every this many steps", kind="int", ge=1)
    stop_when_done: bool = _param(
        True,
        "end the mission once every robot is done: its predicted connected region (lambda-bar "
        ">= 0.5) has no reachable unexplored cell left (P_l > Pbar); a done robot returns to "
        "where its packets last got through and stops (the run records when: done_time, "
        "end_time, ended_early); false: always run to T. The paper scenario's robots are "
        "not done before T = 600 s, so its run is the same either way",
        kind="bool",
        hidden=True,
    )


_SECTIONS: tuple[tuple[str, type[_Section]], ...] = (
    ("workspace", Workspace),
    ("channel", ChannelSection),
    ("obstacles", ObstaclesSection),
    ("learning", LearningSection),
    ("sensing", SensingSection),
    ("controller", ControllerSection),
    ("robots", RobotsSection),
    ("field", FieldSection),
    ("links", LinksSection),
    ("run", RunSection),
)
_SECTION_TYPES = dict(_SECTIONS)

_TOP_META: dict[str, dict[str, Any]] = {
    "seed": {
        "doc": "root seed: channel, samples, field and mission all follow from it",
        "unit": "",
        "kind": "int",
        "gt": None,
        "ge": 0,
        "lt": None,
        "le": _SEED_MAX,
        "choices": None,
    },
    "strategy": {
        "doc": "planner: 'aware' (the paper's), 'oblivious' (lambda-bar = 1, gradient 0), 'oracle' (aware on the true channel), 'lawnmower', 'lawnmower_connected' or 'random_waypoint'",
        "unit": "",
        "kind": "str",
        "gt": None,
        "ge": None,
        "lt": None,
        "le": None,
        "choices": None,
    },
}


def _strategy_names() -> tuple[str, ...]:
    # The registry, not the planners: importing commfield registers the built-in ones.
    return available_strategies()


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a mission run; see the module docstring for the layout.

    Build one with :meth:`paper` (the defaults), :meth:`from_toml`, :meth:`from_dict`,
    or change one with :meth:`replace` / :meth:`with_overrides`. Every value is checked
    on construction: an unknown key or a bad value is a ValueError naming the dotted key.
    """

    seed: int = 36
    strategy: str = "aware"
    workspace: Workspace = _field(default_factory=Workspace)
    channel: ChannelSection = _field(default_factory=ChannelSection)
    obstacles: ObstaclesSection = _field(default_factory=ObstaclesSection)
    learning: LearningSection = _field(default_factory=LearningSection)
    sensing: SensingSection = _field(default_factory=SensingSection)
    controller: ControllerSection = _field(default_factory=ControllerSection)
    robots: RobotsSection = _field(default_factory=RobotsSection)
    field: FieldSection = _field(default_factory=FieldSection)
    links: LinksSection = _field(default_factory=LinksSection)
    run: RunSection = _field(default_factory=RunSection)

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", _coerce("seed", self.seed, _TOP_META["seed"]))
        names = _strategy_names()
        meta = dict(_TOP_META["strategy"], choices=names)
        object.__setattr__(self, "strategy", _coerce("strategy", self.strategy, meta))
        for name, typ in _SECTIONS:
            sec = getattr(self, name)
            if isinstance(sec, dict):
                object.__setattr__(self, name, typ._from_dict(sec))
            elif not isinstance(sec, typ):
                raise ValueError(
                    f"scenario key '{name}' must be a {typ.__name__} or a table, got {sec!r}"
                )
        if self.channel.kind == "map":
            self._take_from_map()
        self._check_obstacles()
        self._check_consistency()

    def map_header(self) -> Any:
        """The :class:`commfield.radiomap.MapHeader` of ``channel.map`` (None when
        ``channel.kind`` is not ``"map"``)."""
        if self.channel.kind != "map":
            return None
        from .radiomap import map_header, resolve_map_path

        if not self.channel.map:
            raise ValueError(
                "scenario key 'channel.map' is empty; allowed: a NetCDF channel map path or "
                "commfield:NAME (needed by channel.kind = 'map')"
            )
        return map_header(resolve_map_path(self.channel.map))

    def _take_from_map(self) -> None:
        """Fill the keys the map knows (left at their defaults) and check the others."""
        h = self.map_header()
        g = h.grid
        if self.channel.map_resample == "none":
            self._fill(
                "workspace",
                {"size": tuple(g.size), "cell": g.cell, "origin": tuple(g.origin)},
                f"the map's grid ({self.channel.map})",
            )
        else:
            from .grid import Grid
            from .radiomap import check_inside

            ws = self.workspace
            try:
                check_inside(h, Grid(size=ws.size, cell=ws.cell, origin=ws.origin))
            except ValueError as err:
                raise ValueError(
                    f"scenario keys 'workspace.*' with channel.map_resample = "
                    f"{self.channel.map_resample!r}: {err}"
                ) from None
        known: dict[str, Any] = {}
        if h.base is not None:
            known["base"] = h.base
        if h.base_height is not None:
            known["base_height"] = h.base_height
        self._fill("channel", known, f"the map's attributes ({self.channel.map})")
        if h.rx_height is not None:
            self._fill(
                "obstacles",
                {"antenna_height": h.rx_height},
                f"the map's rx_height ({self.channel.map})",
            )
        if self.learning.method == "truth":
            raise ValueError(
                "scenario key 'learning.method' = 'truth' is not allowed with channel.kind = "
                "'map' (a map has no true channel parameters); allowed: 'mle', 'wls'"
            )

    def _fill(self, name: str, known: dict[str, Any], what: str) -> None:
        """Set section ``name``'s keys of ``known`` left at their defaults; a key given its
        own value must agree (to 1e-9, relative)."""
        import dataclasses

        sec = getattr(self, name)
        defaults = {f.name: f.default for f in fields(sec)}
        change = {}
        for key, want in known.items():
            have = getattr(sec, key)
            if have == defaults[key]:
                change[key] = want
            elif not np.allclose(have, want, rtol=1e-9, atol=1e-9):
                raise ValueError(
                    f"scenario key '{name}.{key}' = {_plain(have)!r} does not match {what}: "
                    f"{_plain(want)!r}; allowed: that value, or leave the key out (its "
                    "default) to take it from the map"
                )
        if change:
            object.__setattr__(self, name, dataclasses.replace(sec, **change))

    def obstacles_source(self) -> str:
        """Where the obstacles come from: ``"none"``, ``"map"``, ``"file"`` or ``"shapes"``
        (``obstacles.kind``, with ``"auto"`` resolved)."""
        ob = self.obstacles
        if ob.kind != "auto":
            return ob.kind
        if ob.file:
            return "file"
        if ob.shapes:
            return "shapes"
        if self.channel.kind == "map" and self.map_header().has_obstacles:
            return "map"
        return "none"

    def _check_obstacles(self) -> None:
        ob = self.obstacles
        if ob.kind == "auto" and ob.file and ob.shapes:
            raise ValueError(
                "scenario keys 'obstacles.file' and 'obstacles.shapes' are both set; allowed: "
                "one of them, or obstacles.kind naming the one to use"
            )
        if ob.kind == "file" and not ob.file:
            raise ValueError(
                "scenario key 'obstacles.file' is empty; allowed: a NetCDF or GeoTIFF raster "
                "path (needed by obstacles.kind = 'file')"
            )
        if ob.kind == "shapes" and not ob.shapes:
            raise ValueError(
                "scenario key 'obstacles.shapes' is empty; allowed: a list of rect/polygon "
                "tables with heights (needed by obstacles.kind = 'shapes')"
            )
        if ob.kind == "map":
            if self.channel.kind != "map":
                raise ValueError(
                    "scenario key 'obstacles.kind' = 'map' needs channel.kind = 'map'; allowed "
                    "with a simulated channel: 'auto', 'none', 'file', 'shapes'"
                )
            if not self.map_header().has_obstacles:
                raise ValueError(
                    f"scenario key 'obstacles.kind' = 'map': the map {self.channel.map!r} has "
                    "no obstacle_height; allowed: 'none', 'file', 'shapes'"
                )

    def _check_consistency(self) -> None:
        """The rules that tie keys together (whole cells, robots inside the workspace, T a
        whole number of steps, field widths ordered, an online schedule, a field file), then
        the memory guard. One ``if`` per rule: its complexity (about 16) is that list."""
        ws = self.workspace
        for k, extent in enumerate(ws.size):
            n = round(extent / ws.cell)
            if n < 1 or abs(n * ws.cell - extent) > 1e-9 * max(extent, 1.0):
                raise ValueError(
                    f"scenario key 'workspace.size' = {list(ws.size)!r}: the {'xy'[k]} extent "
                    f"{extent} m is not a whole number of workspace.cell = {ws.cell} m cells"
                )
        x0, y0 = ws.origin
        x1, y1 = x0 + ws.size[0], y0 + ws.size[1]
        for k, (x, y) in enumerate(self.robots.start):
            if not (x0 <= x <= x1 and y0 <= y <= y1):
                raise ValueError(
                    f"scenario key 'robots.start' = {[list(p) for p in self.robots.start]!r}: robot {k} "
                    f"at ({x}, {y}) is outside the workspace [{x0}, {x1}] x [{y0}, {y1}] m"
                )
        r = self.run
        n = round(r.T / r.dt)
        if n < 1 or abs(n * r.dt - r.T) > 1e-9 * r.T:
            raise ValueError(
                f"scenario key 'run.T' = {r.T!r} is not a whole number of run.dt = {r.dt!r} s steps"
            )
        f = self.field
        if f.width_min > f.width_max:
            raise ValueError(
                f"scenario key 'field.width_min' = {f.width_min!r} is not allowed; allowed: a "
                f"number <= field.width_max = {f.width_max!r}"
            )
        ln = self.learning
        if ln.channel_learning == "online" and ln.online_every == 0 and ln.online_samples == 0:
            raise ValueError(
                "scenario key 'learning.online_every' = 0 and 'learning.online_samples' = 0: online "
                "learning needs a schedule; allowed: online_every > 0 s or online_samples >= 1"
            )
        if f.kind == "file" and not f.path:
            raise ValueError(
                "scenario key 'field.path' is empty; allowed: a .npy file path (needed by field.kind = 'file')"
            )
        # Memory: the history, the maps and the robots' maps against the budget.
        check_resources(self)

    # -- construction ----------------------------------------------------------------
    @classmethod
    def paper(cls) -> Scenario:
        """The paper's Sec. IV scenario with this package's choices for what it leaves open."""
        return cls()

    @classmethod
    def from_dict(
        cls, d: dict[str, Any], *, base_dir: str | os.PathLike[str] | None = None
    ) -> Scenario:
        """A scenario from nested dicts (the TOML layout); missing keys take their defaults.

        ``base_dir`` resolves a relative ``field.path``.
        """
        if not isinstance(d, dict):
            raise ValueError(f"a scenario must be a table of keys, got {type(d).__name__}")
        allowed = cls.keys()
        for k in d:
            if k not in allowed:
                raise ValueError(f"unknown scenario key '{k}'; allowed: {', '.join(allowed)}")
        kw: dict[str, Any] = {}
        for k, v in d.items():
            if k in _SECTION_TYPES:
                v = dict(v) if isinstance(v, dict) else v
                if isinstance(v, dict) and base_dir is not None:
                    _resolve_relative(v, _RELATIVE_PATHS.get(k, ()), base_dir)
                kw[k] = _SECTION_TYPES[k]._from_dict(v)
            else:
                kw[k] = v
        return cls(**kw)

    @classmethod
    def city(cls) -> Scenario:
        """Two robots on the shipped ray-traced city block (``commfield:city.nc``).

        The map is the true channel (Sionna RT's Munich, 200 m x 200 m at 1 m cells, base
        10 m up in a street at (-50, 10)), its buildings are the obstacles, 200 learning
        samples come from the free cells and learn the obstacle-aware channel; robot 1 starts
        in the base's street, robot 2 in a shadowed street south-east of it, outside the
        connected region. The robots (0.3 m footprint radius, 2 m/s) move around the
        buildings, and their controllers evaluate Eq. (9) at their exact positions.

        The planner's lambda-bar is the predicted mean's connectivity with a 1 dB margin
        (``controller.lambda_spread = 1``, the oracle's spread), not Eq. (7)'s posterior
        lambda-bar, and the connectivity weight is rho = 10, not the paper's 10^4: both
        were selected together on 20 validation realisations of this map
        (``examples/sweeps/city-rho-select.toml`` and ``city-spread-select.toml``, root
        seed 7001, rho in {0, 10, 100, 1000, 10^4}) as the choice with the most pairs
        better than the oblivious planner (ties: the lower mean Pi(T)/|W_free|); the
        comparison sweeps run on other realisations (root seeds 9001 and 9004). With those,
        the robots also learn online from every SNR they measure
        (``learning.channel_learning = "online"``), chosen by the same rule on the same
        seeds (``city-learning-select.toml``).
        """
        return cls.from_dict(
            {
                "seed": 1,
                "channel": {"kind": "map", "map": "commfield:city.nc"},
                "obstacles": {"kind": "map"},
                "learning": {"n_samples": 200, "channel_learning": "online"},
                "robots": {"start": [[-45.5, 10.5], [-27.5, -37.5]], "footprint": 0.3},
                "controller": {"speed_limit": 2.0, "rho": 10.0, "lambda_spread": 1.0},
                "run": {"T": 300.0},
            }
        )

    @classmethod
    def from_toml(cls, source: str | os.PathLike[str]) -> Scenario:
        """A scenario from a TOML file path or TOML text.

        A ``Path`` (or a one-line string naming an existing file, or ending in
        ``.toml``) is read as a file; other strings are TOML text. A relative
        ``field.path`` in a file is taken relative to that file's directory.
        """
        src = read_toml(source, what="scenario", caller="from_toml")
        return cls.from_dict(src.data, base_dir=src.base_dir)

    # -- access and change -----------------------------------------------------------
    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """Top-level keys: the scalars then the sections."""
        return ("seed", "strategy") + tuple(n for n, _ in _SECTIONS)

    @classmethod
    def dotted_keys(cls) -> tuple[str, ...]:
        """Every settable key as a dotted path (``seed``, ``controller.Pbar``, ...)."""
        out = ["seed", "strategy"]
        for name, typ in _SECTIONS:
            out += [f"{name}.{k}" for k in typ.keys()]
        return tuple(out)

    def get(self, key: str) -> Any:
        """The value at a dotted key."""
        self._check_key(key)
        obj: Any = self
        for part in key.split("."):
            obj = getattr(obj, part)
        return obj

    @classmethod
    def _check_key(cls, key: str) -> None:
        if key not in cls.dotted_keys():
            sec = key.split(".")[0]
            if sec in _SECTION_TYPES and "." in key:
                allowed = ", ".join(f"{sec}.{k}" for k in _SECTION_TYPES[sec].keys())
            else:
                allowed = ", ".join(cls.dotted_keys())
            raise ValueError(f"unknown scenario key '{key}'; allowed: {allowed}")

    def replace(self, **changes: Any) -> Scenario:
        """A copy with values changed by dotted key: ``s.replace(**{"controller.Pbar": 0.1})``.

        A change of ``channel.map`` or ``channel.kind`` to a map resets the keys the map
        fills (the workspace, the base, the antenna height) to their defaults unless they
        are changed too, so that they follow the new map.
        """
        d = self.to_dict()
        new_kind = changes.get("channel.kind", self.channel.kind)
        resample = changes.get("channel.map_resample", self.channel.map_resample)
        if new_kind == "map" and ("channel.map" in changes or "channel.kind" in changes):
            for key in _MAP_FILLED:
                if key not in changes and not (resample != "none" and key.startswith("workspace")):
                    sec, name = key.split(".")
                    default = _SECTION_TYPES[sec].__dataclass_fields__[name].default
                    d[sec][name] = _plain(default)
        for key, value in changes.items():
            self._check_key(key)
            parts = key.split(".")
            target = d
            for p in parts[:-1]:
                target = target[p]
            target[parts[-1]] = _plain(value) if isinstance(value, tuple) else value
        return Scenario.from_dict(d)

    def with_overrides(self, assignments: list[str] | tuple[str, ...]) -> Scenario:
        """Apply CLI-style ``key=value`` strings (``--set``); values are TOML scalars or arrays.

        A value that is not valid TOML is taken as a bare string, so ``strategy=oblivious``
        works as well as ``strategy="oblivious"``.
        """
        changes: dict[str, Any] = {}
        for a in assignments:
            if "=" not in a:
                raise ValueError(f"--set needs key=value, got {a!r}")
            key, text = (s.strip() for s in a.split("=", 1))
            self._check_key(key)
            changes[key] = _parse_value(text)
        return self.replace(**changes)

    # -- output ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Nested plain dicts and lists (the TOML layout)."""
        d: dict[str, Any] = {"seed": self.seed, "strategy": self.strategy}
        for name, _ in _SECTIONS:
            d[name] = getattr(self, name).to_dict()
        return d

    def to_toml(self, *, comments: bool = True) -> str:
        """TOML text that :meth:`from_toml` reads back to an equal scenario.

        With ``comments`` each key is followed by its unit and description.
        """
        lines: list[str] = []

        def emit(key: str, value: Any, meta: dict[str, Any]) -> None:
            line = f"{key} = {toml_value(value)}"
            if comments:
                unit = f"[{meta['unit']}] " if meta["unit"] else ""
                line = f"{line:<40} # {unit}{meta.get('toml_doc') or meta['doc']}"
            lines.append(line)

        if comments:
            lines.append(
                "# commfield mission scenario (keys, units and defaults: `commfield scenario docs`)"
            )
        emit("seed", self.seed, _TOP_META["seed"])
        emit("strategy", self.strategy, _TOP_META["strategy"])
        for name, typ in _SECTIONS:
            sec = getattr(self, name)
            shown = [
                f
                for f in fields(typ)
                if not (f.metadata["hidden"] and getattr(sec, f.name) == f.default)
            ]
            if not shown:
                continue
            lines.append("")
            lines.append(f"[{name}]")
            for f in shown:
                emit(f.name, getattr(sec, f.name), dict(f.metadata))
        return "\n".join(lines) + "\n"

    # -- derived quantities --------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        return len(self.robots.start)

    @property
    def n_steps(self) -> int:
        """T / dt."""
        return int(round(self.run.T / self.run.dt))

    def seeds(self) -> dict[str, np.random.SeedSequence]:
        """The root seed's children by name (:data:`SEED_CHILDREN`); ``field`` honours ``field.seed``."""
        kids = np.random.SeedSequence(self.seed).spawn(len(SEED_CHILDREN))
        out = dict(zip(SEED_CHILDREN, kids))
        if self.field.seed >= 0:
            out["field"] = np.random.SeedSequence(self.field.seed)
        return out

    def mission_seed(self) -> int:
        """The kernel's 64-bit seed: the first word of the ``mission`` child."""
        return int(self.seeds()["mission"].generate_state(1, dtype=np.uint64)[0])

    @classmethod
    def parameters(cls) -> list[tuple[str, str, str, str]]:
        """``(dotted key, default as TOML, unit, description)`` for every parameter."""
        rows = [
            (
                "seed",
                toml_value(cls.__dataclass_fields__["seed"].default),
                "",
                _TOP_META["seed"]["doc"],
            ),
            (
                "strategy",
                toml_value(cls.__dataclass_fields__["strategy"].default),
                "",
                _TOP_META["strategy"]["doc"],
            ),
        ]
        for name, typ in _SECTIONS:
            for f in fields(typ):
                default = f.default if f.default is not MISSING else None
                rows.append(
                    (f"{name}.{f.name}", toml_value(default), f.metadata["unit"], f.metadata["doc"])
                )
        return rows


#: Keys a map fills when left at their defaults (see the module docstring).
_MAP_FILLED = (
    "workspace.size",
    "workspace.cell",
    "workspace.origin",
    "channel.base",
    "channel.base_height",
    "obstacles.antenna_height",
)
#: Path keys of each section that a scenario file resolves against its directory.
_RELATIVE_PATHS = {"field": ("path",), "channel": ("map",), "obstacles": ("file",)}


def _resolve_relative(
    section: dict[str, Any], keys: tuple[str, ...], base_dir: str | os.PathLike[str]
) -> None:
    """Make the relative paths among ``keys`` of a section's table relative to ``base_dir``
    (``commfield:NAME`` names a shipped map and stays as it is)."""
    from .radiomap import SHIPPED_PREFIX

    for key in keys:
        p = section.get(key)
        if isinstance(p, str) and p and not p.startswith(SHIPPED_PREFIX) and not os.path.isabs(p):
            section[key] = str(Path(base_dir) / p)


_BUDGET_NOTE = (
    "**Memory budget.** A scenario whose estimated memory (the history of "
    "`run.T / run.dt / run.record_every` rows, the maps of the workspace's cells, the robots' "
    "maps; `commfield.limits`) is over {budget:g} GB is refused when it is built, with the "
    "estimate and what to change in the message. The environment variable `{env}` sets "
    "another budget in gigabytes (`inf`: no limit); it describes the machine, so it is not a "
    "scenario key."
)


def docs_table() -> str:
    """The parameter reference: a Markdown table (key, default, unit, meaning), then the
    memory budget (:mod:`commfield.limits`)."""
    out = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for key, default, unit, doc in Scenario.parameters():
        out.append(f"| `{key}` | `{default}` | {unit} | {doc.replace('|', chr(92) + '|')} |")
    out += ["", _BUDGET_NOTE.format(budget=DEFAULT_BUDGET_GB, env=BUDGET_ENV)]
    return "\n".join(out) + "\n"


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
