"""Run a mission end to end: scenario -> world -> kernel loop -> record.

:func:`run` takes a :class:`~commfield.scenario.Scenario`, builds its world
(:func:`commfield.world.build_world`: the true channel, the learning samples, the
fitted model, lambda-bar and the field), the compiled kernel ``commfield._core.Mission``
configured by :func:`commfield.world.mission_config`, and the strategy, then drives the
kernel (:func:`drive`): ``advance`` until the kernel raises events, hand them to the
strategy, apply its decisions with ``set_robot``, repeat until ``"end"``. With
``learning.channel_learning = "online"`` an :class:`~commfield.online.OnlineLearner`
also updates each robot's channel model from its measurements on the scenario's
schedule. Only that loop is timed (``loop_seconds``). The finished mission becomes a
:class:`~commfield.record.Run` (:func:`commfield.record.make_dataset`). Every per-cell
computation happens in the core or in whole-array NumPy operations.

``World``, ``build_world``, ``world_key``, ``mission_config`` (from
:mod:`commfield.world`) and ``Run``, ``load_run`` (from :mod:`commfield.record`) stay
importable from here.
"""

from __future__ import annotations

import time as _time
from collections.abc import Iterable
from typing import Any

import numpy as np

from ._phases import checkpoint
from .online import OnlineLearner
from .record import LoopStats, Run, load_run, make_dataset
from .registry import get_strategy
from .scenario import Scenario
from .strategies import Context, Decision, Mode, Strategy
from .world import (
    World,
    build_world,
    check_world,
    mission_config,
    radio_frequency,
    set_link_obstacles,
    set_motion_obstacles,
    start_positions,
    world_key,
)
from .world import compiled_kernel as _kernel  # the hook bench/bench_mission.py swaps

__all__ = [
    "LoopStats",
    "Run",
    "World",
    "build_world",
    "drive",
    "load_run",
    "mission_config",
    "run",
    "world_key",
]


def drive(
    ctx: Context,
    strategy: Strategy,
    *,
    progress: bool = False,
    learner: OnlineLearner | None = None,
) -> LoopStats:
    """The event loop: ``advance`` -> strategy decisions -> ``set_robot`` until ``"end"``.

    The kernel runs until a step raises events (or, if the strategy has
    ``tick_seconds``, until the next tick, when ``on_tick`` is asked too; or until the
    online ``learner`` has an update to hand over or to start). At a step where several
    are due: the learner's updates first, then the events, then the tick. The robots
    must already be placed (``set_robots``). Returns the loop's wall time and counts.
    """
    mission = ctx.mission
    n_steps = ctx.scenario.n_steps
    tick_s = getattr(strategy, "tick_seconds", None)
    tick = max(1, int(round(tick_s / ctx.scenario.run.dt))) if tick_s else 0
    bar = _progress_bar(n_steps) if progress else None
    chunk = max(1, n_steps // 200) if bar is not None else n_steps + 1
    n_events = n_decisions = 0
    done = 0
    next_tick = tick
    first = True
    t0 = _time.perf_counter()
    try:
        while True:
            events = mission.advance(_steps_to_stop(chunk, done, tick, next_tick, learner))
            done = int(mission.step())
            if first:
                first = False
                _phase_checkpoints(mission, done)
            if bar is not None:
                bar.update(done - bar.n)
            if any(kind == "end" for _, kind in events):
                break
            if learner is not None:
                events, n = _learner_step(ctx, strategy, learner, done, events)
                n_decisions += n
            if events:
                n_events += len(events)
                n_decisions += _apply_all(ctx, strategy.on_events(ctx, events))
            elif done >= n_steps:
                break
            if tick and done >= next_tick:
                n_decisions += _apply_all(ctx, strategy.on_tick(ctx))
                next_tick = (done // tick + 1) * tick
    finally:
        if bar is not None:
            bar.close()
    return LoopStats(_time.perf_counter() - t0, n_events, n_decisions)


def _phase_checkpoints(mission: Any, done: int) -> None:
    """The mission loop's phases of the test hook (:mod:`commfield._phases`), after the
    kernel's first ``advance`` (``done`` steps): "kernel" once it runs again, "mission" now."""
    checkpoint("kernel", ready=lambda: int(mission.step()) > done)
    checkpoint("mission")


def _progress_bar(n_steps: int) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=n_steps, unit="step", desc="mission", leave=False)


def _steps_to_stop(
    chunk: int, done: int, tick: int, next_tick: int, learner: OnlineLearner | None
) -> int:
    """How many steps the kernel may run before the loop must look again (at least 1)."""
    limit = chunk
    if tick:
        limit = min(limit, max(1, next_tick - done))
    stop = learner.next_stop() if learner is not None else None
    if stop is not None:
        limit = min(limit, max(1, stop - done))
    return limit


def _learner_step(
    ctx: Context, strategy: Strategy, learner: OnlineLearner, done: int, events: Any
) -> tuple[Any, int]:
    """Hand the ``"samples"`` events to the learner and apply its decisions; returns the
    other events and how many decisions were applied."""
    sampled = [k for k, kind in events if kind == "samples"]
    if sampled:
        events = [e for e in events if e[1] != "samples"]
    return events, _apply_all(ctx, learner.at_step(ctx, strategy, done, sampled))


def _apply_all(ctx: Context, decisions: Iterable[Decision | tuple[Any, ...]]) -> int:
    """Apply decisions in order; returns how many."""
    n = 0
    for d in decisions:
        _apply(ctx, d)
        n += 1
    return n


def _apply(ctx: Context, d: Decision | tuple[Any, ...]) -> None:
    k, mode = int(d[0]), int(d[1])
    target = d[2] if len(d) > 2 else None
    if target is None:
        target = np.asarray(ctx.mission.positions())[k]
    ctx.mission.set_robot(k, mode, np.asarray(target, dtype=np.float64).reshape(2))


def run(
    scenario: Scenario | None = None,
    *,
    strategy: Strategy | str | None = None,
    progress: bool = False,
    field: Any = None,
    world: World | None = None,
) -> Run:
    """Run one mission.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: :meth:`Scenario.paper`.
    strategy : Strategy or str, optional
        A planner object, or a registered name; default: ``scenario.strategy``.
    progress : bool
        Show a tqdm progress bar of the mission steps.
    field : array or path, optional
        A user's field s(q) (shape ``grid.shape``) in place of the scenario's.
    world : World, optional
        A :func:`build_world` result to reuse (e.g. to run several strategies on one
        channel realisation); it must come from a scenario with the same seed and
        ``workspace``, ``channel``, ``learning`` and ``field`` sections.

    Returns
    -------
    Run
        ``Run.dataset`` holds the history, final maps and attributes.
    """
    sc = Scenario.paper() if scenario is None else scenario
    world = _world_for(sc, field, world)
    planner = _strategy_for(sc, strategy)
    mission = _build_mission(sc, world, planner)
    ctx = Context(
        mission,
        world.grid,
        sc,
        world.lambda_bar,
        world.lambda_grad,
        world.truth.snr_db,
        sc.channel.threshold,
        [world.model] * sc.n_robots,
        starts=start_positions(sc, world),
    )
    _place_robots(ctx, planner)
    learner = OnlineLearner(world, mission) if sc.learning.channel_learning == "online" else None
    try:
        stats = drive(ctx, planner, progress=progress, learner=learner)
        if learner is not None:
            learner.finish()
    finally:
        if learner is not None:
            learner.close()
    return Run(make_dataset(sc, world, mission, planner, stats, learner))


def _world_for(sc: Scenario, field: Any, world: World | None) -> World:
    """The given world (checked against ``sc``) or a new one."""
    if world is None:
        return build_world(sc, field)
    if field is not None:
        raise ValueError("give either field or world, not both (a world holds its field)")
    check_world(world, sc)
    return world


def _strategy_for(sc: Scenario, strategy: Strategy | str | None) -> Strategy:
    """A planner object, the registered one of that name, or the scenario's."""
    if strategy is None or isinstance(strategy, str):
        planner: Strategy = get_strategy(strategy or sc.strategy)
    else:
        planner = strategy
    if not (hasattr(planner, "setup") and hasattr(planner, "on_events")):
        raise ValueError(
            f"strategy must have setup(ctx) and on_events(ctx, events), got {planner!r}"
        )
    return planner


def _build_mission(sc: Scenario, world: World, strategy: Strategy) -> Any:
    """The kernel, configured by the scenario and the strategy, on the world's maps."""
    factory, mission_cls = _kernel()
    config = mission_config(sc, factory())
    if world.obstacles is not None:
        # Robots among the buildings: no robot enters a cell with an obstacle (or within its
        # footprint of one); mode 2 drives shortest free paths (mission.hpp).
        set_motion_obstacles(
            config, world.grid, world.obstacles.heights, footprint=sc.robots.footprint
        )
    if hasattr(strategy, "configure"):
        strategy.configure(config, sc)
    mission = mission_cls(world.grid._core, config)
    if world.obstacles is not None and sc.links.obstacles:
        # Robot-robot links over the buildings: line of sight or diffraction (links.hpp).
        set_link_obstacles(mission, world.obstacles, radio_frequency(sc))
    mission.set_field(world.field)
    mission.set_snr(world.truth.snr_db, sc.channel.threshold)
    if world.obstacles is not None:
        # Pi(t) over the free cells too (the history's mean_P_free; record.py keeps it).
        mission.set_free_cells(world.obstacles.free)
    return mission


def _place_robots(ctx: Context, strategy: Strategy) -> None:
    """The strategy's ``setup``; each robot starts at its start in the mode it gives
    (mode 1 if none)."""
    sc = ctx.scenario
    first = strategy.setup(ctx)
    starts = ctx.start_positions
    modes = np.full(sc.n_robots, int(Mode.GRADIENT), dtype=np.int64)
    targets = starts.copy()
    for d in first or []:
        modes[int(d[0])] = int(d[1])
        if len(d) > 2 and d[2] is not None:
            targets[int(d[0])] = d[2]
    ctx.mission.set_robots(starts, modes.astype(np.int32), targets)
