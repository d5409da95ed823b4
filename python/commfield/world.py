"""The world a mission starts from: everything a scenario fixes before the robots move.

:func:`build_world` turns a :class:`~commfield.scenario.Scenario` into:

1. the grid and the true channel (:func:`commfield.simulate_channel`, seed child
   ``"channel"``);
2. the learning samples (``learning.sample_fraction`` of the cells, child ``"samples"``)
   and the fitted :class:`~commfield.ChannelModel` (``learning.method``; a warning of the
   fit, e.g. :class:`~commfield.BoundWarning` with the paper's omega2 = 0, is recorded in
   the ``fit_warnings`` attribute instead of being raised);
3. the predicted lambda-bar and its gradient at every cell (Eq. 7);
4. the field s(q) (:func:`commfield.fields.make_field`, child ``"field"``).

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
from .channel import ChannelParams, ChannelTruth, simulate_channel
from .fields import make_field
from .grid import Grid
from .model import ChannelModel
from .scenario import Scenario

__all__ = [
    "World",
    "build_world",
    "check_world",
    "compiled_kernel",
    "mission_config",
    "set_motion_obstacles",
    "world_key",
]


@dataclass
class World:
    """Everything a mission needs before it starts (built by :func:`build_world`)."""

    scenario: Scenario
    grid: Grid
    truth: ChannelTruth
    samples: NDArray[np.float64]
    sample_snr_db: NDArray[np.float64]
    model: ChannelModel
    lambda_bar: NDArray[np.float64]
    lambda_grad: NDArray[np.float64]
    field: NDArray[np.float64]
    fit_warnings: list[str]
    field_source: str


def build_world(scenario: Scenario, field: Any = None) -> World:
    """Grid, true channel, samples, fitted model, lambda-bar maps and the field.

    ``field`` (an ``(nx, ny)`` array or a ``.npy`` path) replaces the scenario's field.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a commfield.Scenario, got {type(scenario).__name__}")
    sc = scenario
    seeds = sc.seeds()
    grid = Grid(size=sc.workspace.size, cell=sc.workspace.cell, origin=sc.workspace.origin)
    ch = sc.channel
    params = ChannelParams(ch.K_PL, ch.n_PL, ch.zeta2, ch.beta, ch.omega2)
    truth = simulate_channel(
        grid, params, ch.base, ch.base_height, seed=np.random.default_rng(seeds["channel"])
    )
    X, y = truth.sample(sc.learning.sample_fraction, seed=np.random.default_rng(seeds["samples"]))
    model, fit_warnings = _fit(sc, params, X, y)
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
    )


def _fit(
    sc: Scenario, params: ChannelParams, X: NDArray[np.float64], y: NDArray[np.float64]
) -> tuple[ChannelModel, list[str]]:
    """The channel model of ``learning.method`` on the samples, and the fit's warnings."""
    ch = sc.channel
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if sc.learning.method == "truth":
            model = ChannelModel.from_params(params, X, y, ch.base, ch.base_height)
        else:
            method: Any = sc.learning.method
            model = ChannelModel(ch.base, ch.base_height, method).fit(X, y)
    return model, [f"{w.category.__name__}: {w.message}" for w in caught]


_WORLD_KEYS = ("seed", "workspace", "channel", "learning", "field")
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
    Eq. (12) (``cpp/include/commfield/mission.hpp``).
    """
    from .paths import free_space_mask

    config.blocked = free_space_mask(grid, heights, robot_height, footprint)
    config.footprint = float(footprint)
    return config
