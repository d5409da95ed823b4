"""The world a mission starts from: everything a scenario fixes before the robots move.

:func:`build_world` turns a :class:`~commfield.scenario.Scenario` into:

1. the grid and the true channel: simulated (:func:`commfield.simulate_channel`, seed
   child ``"channel"``) or, with ``channel.kind = "map"``, a radio map's SNR
   (:class:`commfield.radiomap.MapChannel`; the map's grid is the workspace);
2. the obstacles (:class:`commfield.Obstacles`, or None): from the map, a raster file or
   the scenario's shapes (``[obstacles]``); the base must not stand over one, nor a robot
   start in one, and the line of sight from the base antenna to every cell;
3. the learning samples (``learning.sample_fraction`` or ``learning.n_samples`` of the
   cells, of the free cells only when there are obstacles; child ``"samples"``) and the
   fitted :class:`~commfield.ChannelModel` (``learning.method``; a warning of the
   fit, e.g. :class:`~commfield.BoundWarning` with the paper's omega2 = 0, is recorded in
   the ``fit_warnings`` attribute instead of being raised);
4. the predicted lambda-bar and its gradient at every cell (Eq. 7);
5. the field s(q) (:func:`commfield.fields.make_field`, child ``"field"``).

:func:`start_positions` gives the robots' starts of a run: ``robots.start``, or cells drawn
per seed near the base (``robots.start_draw = "random"``).
:func:`mission_config` maps the scenario onto the compiled kernel's ``MissionConfig``
(child ``"mission"`` seeds its noise and links). Runs whose scenarios have equal
:func:`world_key` can share one world (:func:`check_world` says whether they may).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._phases import checkpoint
from .channel import ChannelParams, ChannelTruth, simulate_channel
from .fields import make_field
from .grid import Grid
from .model import DEFAULT_COVARIATES, ChannelModel
from .obstacles import Obstacles
from .radiomap import MapChannel, read_map, resample_map, resolve_map_path, sample_cells
from .scenario import Scenario

__all__ = [
    "World",
    "build_world",
    "check_world",
    "compiled_kernel",
    "mission_config",
    "radio_frequency",
    "set_link_obstacles",
    "set_motion_obstacles",
    "start_positions",
    "world_key",
]

#: The child of the root seed that draws random start cells (``robots.start_draw``):
#: ``SeedSequence(seed, spawn_key=(5,))``, after the four of :meth:`Scenario.seeds` and the
#: strategies' (4, :data:`commfield.baselines.STRATEGY_SEED_CHILD`).
START_SEED_CHILD = 5


@dataclass
class World:
    """Everything a mission needs before it starts (built by :func:`build_world`)."""

    scenario: Scenario
    grid: Grid
    truth: ChannelTruth | MapChannel
    samples: NDArray[np.float64]
    sample_snr_db: NDArray[np.float64]
    model: ChannelModel
    lambda_bar: NDArray[np.float64]
    lambda_grad: NDArray[np.float64]
    field: NDArray[np.float64]
    fit_warnings: list[str]
    field_source: str
    #: The obstacles (None without): heights on the grid and the robots' antenna height.
    obstacles: Obstacles | None = None
    #: Line of sight from the base antenna to each cell's antenna (None without obstacles).
    line_of_sight: NDArray[np.bool_] | None = None
    #: Where the obstacles came from: "none", "map", "file" or "shapes".
    obstacles_source: str = "none"


def build_world(scenario: Scenario, field: Any = None) -> World:
    """Grid, true channel, samples, fitted model, lambda-bar maps and the field.

    ``field`` (an ``(nx, ny)`` array or a ``.npy`` path) replaces the scenario's field.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a commfield.Scenario, got {type(scenario).__name__}")
    checkpoint("world")
    sc = scenario
    seeds = sc.seeds()
    grid = Grid(size=sc.workspace.size, cell=sc.workspace.cell, origin=sc.workspace.origin)
    ch = sc.channel
    params = ChannelParams(ch.K_PL, ch.n_PL, ch.zeta2, ch.beta, ch.omega2)
    heights: Any = None
    truth: ChannelTruth | MapChannel
    if ch.kind == "map":
        truth, heights = _map_truth(sc, grid)
    else:
        truth = simulate_channel(
            grid, params, ch.base, ch.base_height, seed=np.random.default_rng(seeds["channel"])
        )
    source = sc.obstacles_source()
    obstacles = _obstacles(sc, grid, source, heights)
    los = None
    if obstacles is not None:
        _check_free(sc, obstacles)
        los = obstacles.geometry(ch.base, ch.base_height, radio_frequency(sc)).los
    X, y = _samples(sc, truth, obstacles, np.random.default_rng(seeds["samples"]))
    model, fit_warnings = _fit(sc, params, X, y, obstacles)
    lam, grad = model.connectivity_grid(grid, ch.threshold, return_grad=True)
    lam = np.ascontiguousarray(np.clip(lam, 0.0, 1.0))
    spec = sc.field if field is None else field
    s = make_field(grid, spec, seed=np.random.default_rng(seeds["field"]))
    return World(
        scenario=sc,
        grid=grid,
        truth=truth,
        samples=X,
        sample_snr_db=y,
        model=model,
        lambda_bar=lam,
        lambda_grad=np.ascontiguousarray(grad),
        field=s,
        fit_warnings=fit_warnings,
        field_source="scenario" if field is None else "array",
        obstacles=obstacles,
        line_of_sight=los,
        obstacles_source=source,
    )


def _map_truth(sc: Scenario, grid: Grid) -> tuple[MapChannel, Any]:
    """The map's SNR as the true channel, and its obstacle heights (None if it has none)."""
    ch = sc.channel
    path = resolve_map_path(ch.map)
    rmap = read_map(path, ch.map_floor)
    if ch.map_resample != "none":
        rmap = resample_map(rmap, grid, ch.map_resample)
    elif rmap.header.grid != grid:  # the scenario took the map's grid; a changed file differs
        raise ValueError(
            f"the channel map {ch.map!r} is on {rmap.header.grid}, the scenario's workspace "
            f"is {grid}; rebuild the scenario from the file"
        )
    truth = MapChannel(
        grid,
        rmap.snr_db,
        ch.base,
        ch.base_height,
        ch.map,
        path,
        rmap.floored,
        rmap.floor_db,
    )
    return truth, rmap.obstacle_height


def _obstacles(sc: Scenario, grid: Grid, source: str, heights: Any) -> Obstacles | None:
    """The scenario's obstacles (``obstacles_source``), checked, or None."""
    ob = sc.obstacles
    h = ob.antenna_height
    if source == "none":
        return None
    if source == "map":
        try:
            return Obstacles(grid, heights, h)
        except ValueError as err:
            raise ValueError(f"channel map {sc.channel.map!r}: obstacle_height: {err}") from None
    if source == "file":
        path = resolve_map_path(ob.file, key="obstacles.file")
        return Obstacles.from_raster(path, grid, variable=ob.variable or None, antenna_height=h)
    try:
        return Obstacles.from_shapes(grid, list(ob.shapes), h)
    except ValueError as err:
        raise ValueError(f"scenario key 'obstacles.shapes': {err}") from None


def _check_free(sc: Scenario, obstacles: Obstacles) -> None:
    """The base over a free cell (or outside W), every robot starting in a free cell
    (fixed starts; random ones are drawn among free cells, :func:`start_positions`)."""
    try:
        obstacles.check_base(sc.channel.base)
    except ValueError as err:
        raise ValueError(f"scenario key 'channel.base': {err}") from None
    if sc.robots.start_draw != "fixed":
        return
    starts = np.array(sc.robots.start, dtype=np.float64).reshape(-1, 2)
    ij = obstacles.grid.cell_of(starts)
    tops = obstacles.heights[ij[:, 0], ij[:, 1]]
    for k in np.flatnonzero(tops > 0.0):
        i, j = (int(v) for v in ij[k])
        raise ValueError(
            f"scenario key 'robots.start': robot {k} at ({starts[k, 0]:g}, {starts[k, 1]:g}) "
            f"starts in obstacle cell ({i}, {j}) of height {float(tops[k]):g} m; allowed: a "
            "free cell (height 0)"
        )


def start_positions(scenario: Scenario, world: World) -> NDArray[np.float64]:
    """The robots' start positions ``(N, 2)`` (m) of a run of ``scenario`` in ``world``.

    ``robots.start_draw = "fixed"``: ``robots.start``. ``"random"``: N distinct cells drawn
    uniformly, without replacement, by ``numpy.random.default_rng(SeedSequence(seed,
    spawn_key=(5,)))`` (:data:`START_SEED_CHILD`) among the cells where a robot may start:

    - free for the robot's body: not blocked by an obstacle inflated by ``robots.footprint``
      (:func:`commfield.paths.free_space_mask`, the kernel's ``blocked`` mask);
    - truly connected: the true SNR at the cell >= ``channel.threshold`` (a team is set
      down where its packets get through);
    - reachable along a free path of at most ``robots.start_radius`` from the free cell
      nearest the base's (x, y) (:func:`commfield.paths.distance_field`), so that every
      robot starts near the fusion center and in the free space the others can reach.

    A robot starts at its cell's centre. The draw depends on the seed, the true channel and
    the obstacles only, so the strategies of one seed start at the same cells. Raises
    ValueError (naming ``robots.start_radius``) when fewer than N cells qualify.
    """
    sc = scenario
    n = sc.n_robots
    if sc.robots.start_draw == "fixed":
        return np.array(sc.robots.start, dtype=np.float64).reshape(n, 2)
    from .paths import distance_field, free_space_mask

    grid = world.grid
    if world.obstacles is not None:
        blocked = free_space_mask(grid, world.obstacles.heights, 0.0, sc.robots.footprint)
    else:
        blocked = np.zeros(grid.shape, dtype=bool)
    centres = grid.centers().reshape(grid.shape + (2,))
    base = np.asarray(sc.channel.base, dtype=np.float64)
    gap = np.where(blocked, np.inf, np.hypot(*(centres - base).transpose(2, 0, 1)))
    if not np.isfinite(gap).any():
        raise ValueError("scenario key 'robots.start_draw' = 'random': every cell is blocked")
    source = np.unravel_index(int(np.argmin(gap)), grid.shape)
    dist, _ = distance_field(grid, blocked, (int(source[0]), int(source[1])))
    ok = (dist <= sc.robots.start_radius) & (world.truth.snr_db >= sc.channel.threshold)
    cells = np.flatnonzero(ok)
    if cells.size < n:
        raise ValueError(
            f"scenario key 'robots.start_radius' = {sc.robots.start_radius!r}: only "
            f"{cells.size} free, connected cells lie within it of the base along free paths, "
            f"{n} robots need as many; allowed: a larger radius"
        )
    seq = np.random.SeedSequence(sc.seed, spawn_key=(START_SEED_CHILD,))
    pick = np.random.default_rng(seq).choice(cells, size=n, replace=False)
    return np.ascontiguousarray(centres.reshape(-1, 2)[pick])


def _samples(
    sc: Scenario,
    truth: ChannelTruth | MapChannel,
    obstacles: Obstacles | None,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The learning samples: ``n_samples`` or ``sample_fraction`` of the (free) cells."""
    ln = sc.learning
    n = ln.n_samples if ln.n_samples > 0 else None
    fraction = None if n is not None else ln.sample_fraction
    if obstacles is None and isinstance(truth, ChannelTruth):
        # The paper's path, unchanged draw for draw.
        return truth.sample(fraction, n=n, seed=rng)
    allowed = np.ones(truth.grid.shape, dtype=bool) if obstacles is None else obstacles.free
    try:
        return sample_cells(truth.grid, truth.snr_db, allowed, fraction=fraction, n=n, seed=rng)
    except ValueError as err:
        key = f"'learning.n_samples' = {ln.n_samples}" if n is not None else "'obstacles'"
        raise ValueError(f"scenario key {key}: {err}") from None


def _fit(
    sc: Scenario,
    params: ChannelParams,
    X: NDArray[np.float64],
    y: NDArray[np.float64],
    obstacles: Obstacles | None = None,
) -> tuple[ChannelModel, list[str]]:
    """The channel model of ``learning.method`` on the samples, and the fit's warnings."""
    checkpoint("fit")
    ch = sc.channel
    aware = model_options(sc, obstacles)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if sc.learning.method == "truth":
            model = ChannelModel.from_params(params, X, y, ch.base, ch.base_height)
        else:
            method: Any = sc.learning.method
            model = _fit_learnable(ChannelModel(ch.base, ch.base_height, method, **aware), X, y)
    return model, [f"{w.category.__name__}: {w.message}" for w in caught]


def _fit_learnable(model: ChannelModel, X: Any, y: Any) -> ChannelModel:
    """``model.fit(X, y)``; with obstacles, a trend covariate the samples cannot identify
    (e.g. ``nlos`` with every sample in line of sight; the fit's ValueError names it) is
    left out, with a :class:`CovariateWarning` that the run records in ``fit_warnings``;
    with none left, the model is the paper's (no obstacles)."""
    names = list(model.covariates or DEFAULT_COVARIATES) if model.obstacles is not None else []
    while True:
        try:
            return model.fit(X, y)
        except ValueError as err:
            text = str(err)
            dropped = next((n for n in names if text.startswith(f"trend covariate {n!r}")), None)
            if dropped is None:
                raise
            names.remove(dropped)
            warnings.warn(
                f"covariate {dropped!r} left out of the trend: {text}", CovariateWarning, 2
            )
            if names:
                model.set_params(covariates=tuple(names))
            else:  # none is learnable: the paper's trend
                model.set_params(obstacles=None, covariates=None)


class CovariateWarning(UserWarning):
    """A trend covariate was left out of an obstacle-aware fit: the samples cannot learn it."""


def model_options(sc: Scenario, obstacles: Obstacles | None) -> dict[str, Any]:
    """The obstacle-aware keywords of :class:`ChannelModel` for the scenario (``{}`` without
    obstacles or with ``learning.obstacle_aware = false``)."""
    if obstacles is None or not sc.learning.obstacle_aware:
        return {}
    return {"obstacles": obstacles, "frequency": radio_frequency(sc)}


def radio_frequency(sc: Scenario) -> float:
    """The carrier frequency (Hz) of the diffraction losses: the radio map's when the true
    channel is one that states it, else 2.4 GHz."""
    frequency = sc.map_header().frequency if sc.channel.kind == "map" else None
    return float(frequency or 2.4e9)


_WORLD_KEYS = ("seed", "workspace", "channel", "obstacles", "learning", "field")
# Learning keys that act during the mission, not on the world it starts from.
_MISSION_LEARNING_KEYS = (
    "channel_learning",
    "online_every",
    "online_samples",
    "online_refit",
    "online_latency",
    "online_neighbors",
)


def world_key(scenario: Scenario) -> dict[str, Any]:
    """What a :class:`World` depends on: runs with equal keys can share one world."""
    key: dict[str, Any] = {"seed": int(scenario.seed)}
    for name in _WORLD_KEYS[1:]:
        d = getattr(scenario, name).to_dict()
        if name == "learning":
            d = {k: v for k, v in d.items() if k not in _MISSION_LEARNING_KEYS}
        key[name] = d
    return key


def check_world(world: World, scenario: Scenario) -> None:
    """Raise ValueError unless ``world`` can be the world of ``scenario`` (equal keys)."""
    mine, theirs = world_key(world.scenario), world_key(scenario)
    for key in _WORLD_KEYS:
        if mine[key] != theirs[key]:
            raise ValueError(
                f"world was built for a scenario with a different '{key}'; the world's "
                f"{', '.join(_WORLD_KEYS)} must match the scenario's"
            )


def compiled_kernel() -> tuple[Any, Any]:
    """``(MissionConfig factory, Mission class)`` of the compiled kernel."""
    return _kernel()


def _kernel() -> tuple[Any, Any]:
    """``(config factory, Mission class)`` of the compiled kernel."""
    if not hasattr(_core, "Mission"):
        raise RuntimeError(
            "this build of commfield._core has no Mission kernel; rebuild it (make setup)"
        )
    # getattr: the type stubs of _core may predate the kernel.
    return getattr(_core, "MissionConfig"), getattr(_core, "Mission")  # noqa: B009


def mission_config(scenario: Scenario, config: Any = None) -> Any:
    """The kernel's ``MissionConfig`` for a scenario (fills ``config`` if given).

    Each kernel section (``run``, ``sensing``, ``controller``, ``links``, ``learning``) takes
    the values of the scenario section of the same name whose keys it shares; the rest is
    set below, derived from the scenario.
    """
    sc = scenario
    if config is None:
        factory, _ = _kernel()
        config = factory()
    c, r, ln = sc.controller, sc.run, sc.learning
    for name in ("run", "sensing", "controller", "links"):
        _copy_shared(getattr(config, name), getattr(sc, name))
    config.n_robots = sc.n_robots
    config.seed = sc.mission_seed()
    config.run.n_steps = sc.n_steps
    config.controller.mode2_exit_on_gradient = c.switching == "paper"
    config.controller.wait_check_steps = max(1, int(round(c.wait_check / r.dt)))
    online = ln.channel_learning == "online"
    config.learning.measure_snr = online
    config.learning.sample_event_count = ln.online_samples if online else 0
    return config


def _copy_shared(section: Any, values: Any) -> None:
    """Set each field of a kernel config section that the scenario section also has."""
    for name in type(section).fields:
        if hasattr(values, name):
            setattr(section, name, getattr(values, name))


def set_motion_obstacles(
    config: Any, grid: Grid, heights: Any, *, robot_height: float = 0.0, footprint: float = 0.0
) -> Any:
    """Robots among obstacles: sets ``config.blocked`` and ``config.footprint`` of a kernel
    ``MissionConfig`` (returned) from an obstacle height map.

    A cell is blocked when its top is above ``robot_height`` (m) or when the robot's disk
    of radius ``footprint`` (m) about the cell centre overlaps such a cell
    (:func:`commfield.paths.free_space_mask`). The kernel then keeps every robot out of the
    blocked cells, drives mode 2 along shortest free paths and takes their lengths in
    Eq. (12) (``cpp/include/commfield/mission.hpp``). With ``config.sensing.occlusion``
    (the scenario's ``sensing.occlusion``, default true) the blocked cells also occlude
    sensing: a robot senses no blocked cell and no cell whose centre the segment from the
    robot enters a blocked cell to reach.
    """
    from .paths import free_space_mask

    config.blocked = free_space_mask(grid, heights, robot_height, footprint)
    config.footprint = float(footprint)
    return config


def set_link_obstacles(mission: Any, obstacles: Obstacles, frequency: float = 2.4e9) -> Any:
    """Robot-robot links among obstacles: from the next step on, the kernel ``Mission``
    (returned) links two robots with the obstacles on the straight path between their
    antennas in view (``cpp/include/commfield/links.hpp``): a ``"disk"`` link needs 3-D line
    of sight, a ``"fading"`` link loses the ITU-R P.526 knife-edge diffraction loss at
    ``frequency`` (Hz; the loss of :meth:`commfield.Obstacles.geometry_at` with one robot as
    a base of height 0); ``"always"`` and ``"never"`` are unchanged."""
    from .obstacles import _METHODS

    mission.set_link_obstacles(obstacles._core, float(frequency), _METHODS["deygout"])
    return mission
