"""Robot-steps per second of the mission loop: the compiled kernel against NumPy.

Measured in one run, on this machine:

(a) ``commfield._core.Mission.advance`` alone on the paper's scenario (N = 2, 200 x 200
    cells, d_max = 5 m, h = 0.5 m): every robot in mode 1 (eps1 = 0, so a robot stalls only
    where f = 0; it is then sent to its Eq. (12) destination), one long ``advance``; only
    the time inside ``advance`` counts;
(b) the full Python-driven ``commfield.simulation.run`` on the paper's scenario: its
    ``loop_seconds`` attribute (the event loop alone) over ``n_steps * N``;
(c) the same loop driving ``NumpyMission`` (``bench/numpy_mission.py``), a straightforward
    NumPy version of the kernel, on a shorter run, beside the compiled kernel on that same
    short run;
(d) a 16-robot, 1000 x 1000-cell scenario (500 m x 500 m at h = 0.5 m) through the core,
    both the Python-driven loop and the kernel alone.

(a)-(d) and ``--robots`` run the interpolated lambda-bar (``controller.lambda_eval =
"interpolated"``; the NumPy kernel has no other), ``--matrix`` both.

``--lambda-eval`` measures instead how Eq. (9) gets lambda-bar at a robot
(``controller.lambda_eval``), on the paper's scenario (seed 36): the interpolated maps'
error against the exact channel model along the paper run's robot positions (lambda-bar,
its gradient and f of Eq. 9 with each step's P_l, and how often a component of f changes
sign), then robot-steps/s with "exact" and with "interpolated", in the Python-driven loop
and in the kernel alone (all mode 1), in the same run.

``--matrix [N ...]`` measures robot-steps/s of the kernel alone (all mode 1) and of the
Python-driven loop, with obstacles (an 8 x 8 lattice of blocks, obstacle-aware channel
model, occluded sensing) and in free space, exact and interpolated lambda-bar, for 1, 2, 4,
..., 128 robots on 200^2 and 1000^2 cells, with the ratios obstacles / free and exact /
interpolated measured in the same run (interleaved, short runs of ``--steps`` robot-steps).

Usage: ``python bench/bench_mission.py [--quick] [--lambda-eval] [--matrix [N ...]]``. A benchmark, not a
test: it asserts nothing about time.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import commfield._core as core

if not hasattr(core, "Mission"):
    sys.exit("commfield._core has no Mission kernel in this build; run `make setup` first")

from numpy_mission import NumpyMission

import commfield.simulation as sim
from commfield.scenario import Scenario
from commfield.strategies import CommunicationAware


def kernel_alone(
    world: Any, n_steps: int, repeat: int, exact: bool = False, model: Any = None
) -> dict[str, Any]:
    """Rate of Mission.advance with every robot in mode 1 (best of ``repeat``); ``exact``:
    Eq. (9) evaluates the channel model (default the world's) at the robots' positions."""
    sc = world.scenario
    best = np.inf
    steps = 0
    for _ in range(repeat):
        m = _mission_for(world, n_steps)
        m.set_connectivity(
            world.lambda_bar, world.lambda_grad[..., 0].copy(), world.lambda_grad[..., 1].copy()
        )
        if exact:
            m.set_connectivity_model(model or world.model, sc.channel.threshold)
        starts = np.array(sc.robots.start, dtype=np.float64)
        m.set_robots(starts, np.ones(len(starts), dtype=np.int32), starts)
        inside = 0.0
        while True:
            t0 = time.perf_counter()
            events = m.advance(n_steps)
            inside += time.perf_counter() - t0
            if any(kind == "end" for _, kind in events) or m.step() >= n_steps:
                break
            # Keep every robot busy: a stalled robot goes to its destination, then mode 1 again.
            for r, kind in events:
                if kind == "stalled":
                    q, found = m.destinations([r])
                    if bool(np.asarray(found)[0]):
                        m.set_robot(r, 2, np.asarray(q)[0])
                    else:
                        m.set_robot(r, 0, np.asarray(m.positions())[r])
                elif kind in ("arrived", "gradient", "wait_check"):
                    m.set_robot(r, 1, np.asarray(m.positions())[r])
        best = min(best, inside)
        steps = m.step()
        modes = np.asarray(m.history()["mode"])
    return dict(
        seconds=best, robot_steps=steps * sc.n_robots, mode1_share=float((modes == 1).mean())
    )


def _mission_for(world: Any, n_steps: int) -> Any:
    """The kernel as ``commfield.simulation.run`` builds it for ``world.scenario`` (field,
    true SNR and, with obstacles, the motion, occlusion, links and free cells), running
    ``n_steps`` steps with eps1 = 0 (a mode-1 robot stalls only where f = 0)."""
    base = sim.mission_config

    def config(sc: Scenario, c: Any = None) -> Any:
        c = base(sc, c)
        c.n_steps = n_steps
        c.eps1 = 0.0
        c.record_every = max(1, n_steps // 10_000)
        return c

    saved = sim._kernel
    sim.mission_config = config
    sim._kernel = lambda: (core.MissionConfig, core.Mission)
    try:
        return sim._build_mission(world.scenario, world, CommunicationAware())
    finally:
        sim.mission_config = base
        sim._kernel = saved


class TimedMission(core.Mission):  # type: ignore[misc]
    """The compiled kernel, with the wall time spent inside ``advance`` added up."""

    seconds = 0.0

    def advance(self, max_steps: int) -> Any:
        t0 = time.perf_counter()
        try:
            return super().advance(max_steps)
        finally:
            TimedMission.seconds += time.perf_counter() - t0


def loop_rate(
    sc: Scenario, repeat: int, mission_cls: Any = None, world: Any = None
) -> dict[str, Any]:
    """Rate of the Python-driven loop of commfield.simulation.run (best of ``repeat``).

    ``mission_cls`` replaces the compiled kernel in the loop (default: the compiled kernel,
    timed inside ``advance`` as well); ``world`` (from ``build_world``) saves rebuilding the
    channel, its fit and the maps on every run (they lie outside the timed loop either way).
    """
    if not hasattr(sim, "_kernel"):
        raise RuntimeError("commfield.simulation has no _kernel hook to swap the kernel")
    patches: dict[str, Any] = {}
    if mission_cls is not None:
        patches["_kernel"] = lambda: (core.MissionConfig, mission_cls)
    else:
        patches["_kernel"] = lambda: (core.MissionConfig, TimedMission)
    if world is not None:
        patches["build_world"] = lambda s, field=None: dataclasses.replace(world, scenario=s)
    saved = {k: getattr(sim, k) for k in patches}
    for k, v in patches.items():
        setattr(sim, k, v)
    try:
        best: dict[str, Any] | None = None
        for _ in range(repeat):
            TimedMission.seconds = 0.0
            t0 = time.perf_counter()
            ds = sim.run(sc).dataset
            total = time.perf_counter() - t0
            res = dict(
                seconds=float(ds.attrs["loop_seconds"]),
                robot_steps=int(ds.attrs["n_steps"]) * int(ds.attrs["n_robots"]),
                total_seconds=total,
                n_events=int(ds.attrs.get("n_events", -1)),
                advance_seconds=TimedMission.seconds if mission_cls is None else np.nan,
                final_mean_P=float(ds["mean_P"].values[-1]),
            )
            if best is None or res["seconds"] < best["seconds"]:
                best = res
    finally:
        for k, v in saved.items():
            setattr(sim, k, v)
    assert best is not None
    return best


class TermsMission(core.Mission):  # type: ignore[misc]
    """The compiled kernel advanced one step at a time (the same run: it stops at the same
    events), keeping the disk sums (A, B) of Eq. (9) at each mode-1 robot after each step."""

    rows: ClassVar[list[tuple[float, ...]]] = []

    def advance(self, max_steps: int) -> Any:
        for _ in range(max_steps):
            events = super().advance(1)
            pos = np.asarray(self.positions())
            for k in np.flatnonzero(np.asarray(self.modes()) == 1):
                A, B = self.controller_terms(int(k), pos[k])
                TermsMission.rows.append((float(k), pos[k, 0], pos[k, 1], A, B[0], B[1]))
            if events:
                return events
        return []


def _quantiles(v: Any) -> str:
    v = np.asarray(v)
    return (
        f"median {np.median(v):.3g}, 95th percentile {np.quantile(v, 0.95):.3g}, max {v.max():.3g}"
    )


def lambda_eval_error(world: Any) -> dict[str, Any]:
    """The interpolated lambda-bar, gradient and f of Eq. (9) against the exact ones at the
    positions of the paper run's mode-1 robots (each step's P_l), the run itself interpolated."""
    sc = world.scenario.replace(**{"controller.lambda_eval": "interpolated"})
    saved = sim._kernel
    sim._kernel = lambda: (core.MissionConfig, TermsMission)
    TermsMission.rows = []
    try:
        sim.run(sc, world=world)
    finally:
        sim._kernel = saved
    R = np.array(TermsMission.rows)
    P, A, B = R[:, 1:3], R[:, 3], R[:, 4:6]
    th, rho = sc.channel.threshold, sc.controller.rho
    le, ge = world.model.connectivity(P, th, return_grad=True)
    m = core.Mission(world.grid._core, sim.mission_config(sc))
    m.set_connectivity(
        world.lambda_bar, world.lambda_grad[..., 0].copy(), world.lambda_grad[..., 1].copy()
    )
    li, gi = (np.asarray(a) for a in m.lambda_at(P))
    fe = rho * ge * A[:, None] + le[:, None] * B
    fi = rho * gi * A[:, None] + li[:, None] * B
    gn = np.linalg.norm(ge, axis=1)
    sig = gn > 1e-6  # where the connectivity term can matter (rho |grad| A above eps1 ~ 1)
    g_rel = np.linalg.norm(gi - ge, axis=1)[sig] / gn[sig]
    fn, fin = np.linalg.norm(fe, axis=1), np.linalg.norm(fi, axis=1)
    # Where the controller acts on f (Eq. 8: ||f|| >= eps1 under either evaluation).
    acts = np.maximum(fn, fin) >= sc.controller.eps1
    f_rel = np.linalg.norm(fi - fe, axis=1)[acts & (fn > 0)] / fn[acts & (fn > 0)]
    flips = (np.sign(fi) != np.sign(fe)) & acts[:, None]
    worst = int(
        np.argmax(np.where(acts, np.linalg.norm(fi - fe, axis=1) / np.maximum(fn, 1e-300), 0))
    )
    return dict(
        n=len(R),
        lam_abs=np.abs(li - le),
        n_sig=int(sig.sum()),
        g_rel=g_rel,
        n_acts=int(acts.sum()),
        f_rel=f_rel,
        flips_x=int(flips[:, 0].sum()),
        flips_y=int(flips[:, 1].sum()),
        flips_any=int(flips.any(axis=1).sum()),
        reversed=int((acts & (np.sum(fi * fe, axis=1) < 0)).sum()),
        stall_differs=int(((fn < sc.controller.eps1) != (fin < sc.controller.eps1)).sum()),
        worst=(int(R[worst, 0]), P[worst], fi[worst], fe[worst]),
    )


def lambda_eval_main(quick: bool) -> int:
    """``--lambda-eval``: the interpolated lambda-bar's error and exact vs interpolated rates."""
    repeat = 1 if quick else 3
    paper = Scenario.paper()
    if quick:
        paper = paper.replace(**{"run.T": 120.0})
    print(
        f"paper scenario, seed {paper.seed}, T = {paper.run.T:g} s, N = {paper.n_robots}",
        flush=True,
    )
    world = sim.build_world(paper)
    print(f"channel model: {world.model.solver_} kriging on {world.model.X_.shape[0]} samples")
    e = lambda_eval_error(world)
    print(f"interpolated vs exact at {e['n']} mode-1 robot positions of the interpolated run:")
    print(f"  |lambda_bar error|: {_quantiles(e['lam_abs'])}")
    print(
        f"  gradient, relative error (|grad| > 1e-6 1/m, {e['n_sig']} positions): {_quantiles(e['g_rel'])}"
    )
    print(
        f"  where the controller acts (||f|| >= eps1 either way, {e['n_acts']} positions):\n"
        f"  f of Eq. (9), relative error: {_quantiles(e['f_rel'])}"
    )
    print(
        f"  sign flips of f: x {e['flips_x']}, y {e['flips_y']}, either {e['flips_any']} of "
        f"{e['n_acts']}; f reversed (f_interp . f_exact < 0): {e['reversed']}; "
        f"stall decision (||f|| < eps1) differs at {e['stall_differs']} of {e['n']}"
    )
    k, q, fi, fe = e["worst"]
    print(
        f"  largest relative difference: robot {k} at ({q[0]:.2f}, {q[1]:.2f}): f interpolated "
        f"[{fi[0]:.3g}, {fi[1]:.3g}], exact [{fe[0]:.3g}, {fe[1]:.3g}]"
    )
    rows = {}
    for mode in ("interpolated", "exact"):
        sc = paper.replace(**{"controller.lambda_eval": mode})
        w = dataclasses.replace(world, scenario=sc)
        b = loop_rate(sc, repeat, world=w)
        a = kernel_alone(w, 5_000 if quick else 20_000, repeat, exact=mode == "exact")
        rows[mode] = (b, a)
        for name, res in (
            (f"Python loop + core, paper run, {mode}", b),
            (f"core advance alone, mode 1, {mode}", a),
        ):
            rate = res["robot_steps"] / res["seconds"]
            res["rate"] = rate
            print(
                f"  {name}: {res['robot_steps']} robot-steps in {res['seconds']:.4g} s = {rate:,.0f} /s"
            )
    from commfield.model import ChannelModel

    ch = paper.channel
    local = ChannelModel.from_params(
        world.model.params_,
        world.samples,
        world.sample_snr_db,
        ch.base,
        ch.base_height,
        solver="local",
    )
    al = kernel_alone(world, 5_000 if quick else 20_000, repeat, exact=True, model=local)
    al["rate"] = al["robot_steps"] / al["seconds"]
    print(
        f"  core advance alone, mode 1, exact with local kriging (k = {local.k_neighbors}): "
        f"{al['robot_steps']} robot-steps in {al['seconds']:.4g} s = {al['rate']:,.0f} /s"
    )
    bi, ai = rows["interpolated"]
    be, ae = rows["exact"]
    print(
        f"exact (local kriging) / interpolated, core advance alone: {al['rate'] / ai['rate']:.3f}"
    )
    print(f"exact / interpolated, Python-driven paper run: {be['rate'] / bi['rate']:.3f}")
    print(f"exact / interpolated, core advance alone (all mode 1): {ae['rate'] / ai['rate']:.3f}")
    return 0


def big_scenario(T: float, n_robots: int = 16) -> Scenario:
    """``n_robots`` robots (16 by default) on 500 m x 500 m at 0.5 m cells (10^6 cells), base
    in the middle; the robots start on the centres of a k x k lattice (k = ceil(sqrt(n))),
    the first n of them row by row."""
    k = int(np.ceil(np.sqrt(n_robots)))
    g = (np.arange(k) + 0.5) * (500.0 / k)
    starts = [[float(x), float(y)] for x in g for y in g][:n_robots]
    return Scenario.paper().replace(
        **{
            "controller.lambda_eval": "interpolated",  # as (a)-(c); --matrix measures exact
            "workspace.size": [500.0, 500.0],
            "channel.base": [250.0, 250.0],
            "channel.K_PL": 75.0,
            # Kriging 0.5 % of 10^6 cells (5000 samples) is a study of its own; this measures the loop.
            "learning.method": "truth",
            "learning.sample_fraction": 0.0005,
            "robots.start": starts,
            "run.T": T,
        }
    )


def loop_vs_kernel(world: Any, n_robots: int, T: float) -> dict[str, Any]:
    """The Python-driven loop of ``commfield.simulation.run`` against ``Mission.advance``
    alone (every robot in mode 1) on :func:`big_scenario` with ``n_robots`` robots and the
    1000 x 1000-cell ``world`` of any robot count (its maps do not depend on the robots):
    seconds per robot-step of each, and loop rate / kernel rate."""
    sc = big_scenario(T, n_robots)
    w = dataclasses.replace(world, scenario=sc)
    loop = loop_rate(sc, 1, world=w)
    kern = kernel_alone(w, sc.n_steps, 1)
    t_loop = loop["seconds"] / loop["robot_steps"]
    t_kern = kern["seconds"] / kern["robot_steps"]
    return dict(
        loop=t_loop,
        kernel=t_kern,
        inside_advance=loop["advance_seconds"] / loop["robot_steps"],
        ratio=t_kern / t_loop,
        n_events=loop["n_events"],
    )


def robots_main(counts: list[int], T: float) -> int:
    """``--robots``: kernel time per robot-step and loop rate / kernel rate by team size."""
    import os

    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at start", flush=True)
    world = sim.build_world(big_scenario(T))
    print("| robots | kernel µs/robot-step | loop µs/robot-step | loop / kernel rate | events |")
    print("|---|---|---|---|---|")
    for n in counts:
        r = loop_vs_kernel(world, n, T)
        print(
            f"| {n} | {r['kernel'] * 1e6:.2f} | {r['loop'] * 1e6:.2f} | {r['ratio']:.2f} "
            f"| {r['n_events']} |",
            flush=True,
        )
    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at the end")
    return 0


MATRIX_COUNTS = (1, 2, 4, 8, 16, 32, 64, 128)


def matrix_scenario(cells: int, obstacles: bool) -> Scenario:
    """The paper's scenario on ``cells`` x ``cells`` cells of 0.5 m (200: the paper's own
    W and base; else W = cells / 2 m square, the base in its middle, K_PL = 75 dB as in
    :func:`big_scenario`), the channel learnt (MLE, dense kriging) from 200 samples on
    either grid, so that an exact evaluation costs the same M on both. ``obstacles``: an
    8 x 8 lattice of 10 m high square blocks, 0.4 of the pitch wide (16 % of W), the base in
    a street; the channel model is then obstacle-aware (NLOS, diffraction and obstructed
    length as trend covariates), sensing occluded, robots of 0.3 m footprint radius."""
    size = cells * 0.5
    over: dict[str, Any] = {"workspace.size": [size, size], "learning.n_samples": 200}
    if cells != 200:
        over.update({"channel.base": [size / 2, size / 2], "channel.K_PL": 75.0})
    if obstacles:
        pitch = size / 8
        lo, hi = 0.3 * pitch, 0.7 * pitch
        over["obstacles.shapes"] = [
            {
                "rect": [i * pitch + lo, j * pitch + lo, i * pitch + hi, j * pitch + hi],
                "height": 10.0,
            }
            for i in range(8)
            for j in range(8)
        ]
        over["robots.footprint"] = 0.3
        # In the streets (the runs move them: lattice_starts).
        over["robots.start"] = [[pitch, pitch], [size - pitch, size - pitch]]
    return Scenario.paper().replace(**over)


def lattice_starts(world: Any, n_robots: int) -> list[list[float]]:
    """``n_robots`` start positions on the centres of a k x k lattice over W (k =
    ceil(sqrt(n))), row by row; with obstacles each moves to the nearest cell centre free
    for the robot's footprint."""
    sc = world.scenario
    k = int(np.ceil(np.sqrt(n_robots)))
    (x0, y0), (w, h) = sc.workspace.origin, sc.workspace.size
    pts = np.array(
        [[x0 + (i + 0.5) * w / k, y0 + (j + 0.5) * h / k] for i in range(k) for j in range(k)]
    )[:n_robots]
    if world.obstacles is None:
        return pts.tolist()
    from commfield.paths import free_space_mask

    blocked = free_space_mask(world.grid, world.obstacles.heights, 0.0, sc.robots.footprint)
    free = world.grid.centers().reshape(-1, 2)[~np.asarray(blocked).reshape(-1)]
    near = np.argmin(((pts[:, None, :] - free[None, :, :]) ** 2).sum(axis=2), axis=1)
    return free[near].tolist()


def matrix_main(
    counts: list[int], steps: int, repeat: int, loop: bool, grids: tuple[int, ...] = (200, 1000)
) -> int:
    """``--matrix``: robot-steps/s of the kernel alone (and of the Python-driven loop) with
    obstacles and in free space, exact and interpolated lambda-bar, for ``counts`` robots on
    200^2 and 1000^2 cells; each case runs ``max(20, steps // N)`` steps; the four variants
    of one (grid, N) are measured interleaved, best of ``repeat``."""
    import os

    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at start", flush=True)
    head = "| grid | robots | steps | lambda-bar | free /s | obstacles /s | obstacles / free |"
    rows: list[str] = []
    ratio_rows: list[str] = []
    for cells in grids:
        worlds = {}
        for obst in (False, True):
            t0 = time.perf_counter()
            worlds[obst] = sim.build_world(matrix_scenario(cells, obst))
            print(
                f"# {cells}^2 {'obstacles' if obst else 'free space'}: world built in "
                f"{time.perf_counter() - t0:.1f} s",
                flush=True,
            )
        for n in counts:
            n_steps = max(20, steps // n)
            rate: dict[tuple[str, bool, str], float] = {}
            for _ in range(repeat):
                for obst in (False, True):
                    w0 = worlds[obst]
                    for mode in ("interpolated", "exact"):
                        sc = w0.scenario.replace(
                            **{
                                "robots.start": lattice_starts(w0, n),
                                "controller.lambda_eval": mode,
                                "run.T": n_steps * w0.scenario.run.dt,
                            }
                        )
                        w = dataclasses.replace(w0, scenario=sc)
                        res = {"kernel": kernel_alone(w, n_steps, 1, exact=mode == "exact")}
                        if loop:
                            res["loop"] = loop_rate(sc, 1, world=w)
                        for what, r in res.items():
                            v = r["robot_steps"] / r["seconds"]
                            key = (what, obst, mode)
                            rate[key] = max(rate.get(key, 0.0), v)
            for what in ("kernel", "loop") if loop else ("kernel",):
                for mode in ("interpolated", "exact"):
                    f, o = rate[(what, False, mode)], rate[(what, True, mode)]
                    rows.append(
                        f"| {cells}² | {n} | {n_steps} | {what}, {mode} | {f:,.0f} | {o:,.0f} "
                        f"| {o / f:.2f} |"
                    )
                ratio_rows.append(
                    f"| {cells}² | {n} | {what} | "
                    + " | ".join(
                        f"{rate[(what, obst, 'exact')] / rate[(what, obst, 'interpolated')]:.3f}"
                        for obst in (False, True)
                    )
                    + " |"
                )
            print("\n".join(rows[-(4 if loop else 2) :]), flush=True)
    print()
    print("robot-steps/s (best of the repeats), obstacles / free measured in the same run:")
    print(head)
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print()
    print("exact / interpolated, the same run:")
    print("| grid | robots | rate of | free space | obstacles |")
    print("|---|---|---|---|---|")
    print("\n".join(ratio_rows))
    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at the end")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, one repetition")
    ap.add_argument(
        "--lambda-eval",
        action="store_true",
        help="measure the interpolated lambda-bar's error and exact vs interpolated rates only",
    )
    ap.add_argument(
        "--robots",
        nargs="*",
        type=int,
        metavar="N",
        help="only the loop against the kernel on 1000 x 1000 cells for these robot counts "
        "(default 1 2 4 8 16 32 64 128)",
    )
    ap.add_argument("--T", type=float, default=30.0, help="--robots: mission length (s)")
    ap.add_argument(
        "--matrix",
        nargs="*",
        type=int,
        metavar="N",
        help="only robot-steps/s with obstacles vs free space and exact vs interpolated "
        "lambda-bar on 200^2 and 1000^2 cells, for these robot counts (default 1 2 4 ... 128)",
    )
    ap.add_argument(
        "--steps",
        type=int,
        default=4000,
        help="--matrix: robot-steps per case (max(20, steps // N) steps)",
    )
    ap.add_argument("--no-loop", action="store_true", help="--matrix: the kernel alone")
    ap.add_argument(
        "--cells",
        nargs="+",
        type=int,
        default=[200, 1000],
        help="--matrix: grids of this many cells a side (default 200 1000)",
    )
    args = ap.parse_args(argv)
    quick = args.quick
    if args.matrix is not None:
        return matrix_main(
            args.matrix or list(MATRIX_COUNTS),
            args.steps,
            1 if quick else 2,
            not args.no_loop,
            tuple(args.cells),
        )
    if args.lambda_eval:
        return lambda_eval_main(quick)
    if args.robots is not None:
        return robots_main(args.robots or [1, 2, 4, 8, 16, 32, 64, 128], args.T)
    repeat = 1 if quick else 3
    # NumpyMission evaluates Eq. (9) from the maps only (no set_connectivity_model): the
    # core runs the interpolated option too, so that (a)-(d) compare the same work.
    paper = Scenario.paper().replace(**{"controller.lambda_eval": "interpolated"})
    rows: list[tuple[str, dict[str, Any]]] = []

    def report(name: str, res: dict[str, Any]) -> None:
        res["rate"] = res["robot_steps"] / res["seconds"]
        rows.append((name, res))
        print(
            f"  {name}: {res['robot_steps']} robot-steps in {res['seconds']:.4g} s "
            f"= {res['rate']:,.0f} /s",
            flush=True,
        )

    print(
        f"paper scenario: N = {paper.n_robots}, grid {round(paper.workspace.size[0] / paper.workspace.cell)}"
        f" x {round(paper.workspace.size[1] / paper.workspace.cell)}, dmax = {paper.sensing.dmax} m, "
        f"T = {paper.run.T} s ({paper.n_steps} steps)",
        flush=True,
    )
    world = sim.build_world(paper)
    a = kernel_alone(world, 20_000 if quick else 100_000, repeat)
    report("(a) core advance alone, paper, mode 1", a)
    b = loop_rate(paper, repeat, world=world)
    report(f"(b) Python loop + core, paper run ({b['n_events']} events)", b)
    b_in = dict(seconds=b["advance_seconds"], robot_steps=b["robot_steps"])
    report("(b) of which inside Mission.advance", b_in)
    # The NumPy kernel on the whole paper run takes seconds; --quick shortens it.
    short = paper.replace(**{"run.T": 60.0}) if quick else paper
    c_core = b if not quick else loop_rate(short, repeat, world=world)
    if quick:
        report(f"(c) Python loop + core, paper T = {short.run.T:g} s", c_core)
    c_np = loop_rate(short, 1, NumpyMission, world=world)
    report(f"(c) Python loop + NumPy, paper T = {short.run.T:g} s", c_np)

    T_big = 5.0 if quick else 60.0
    big = big_scenario(T_big)
    t0 = time.perf_counter()
    big_world = sim.build_world(big)
    t_build = time.perf_counter() - t0
    d = loop_rate(big, 1, world=big_world)
    report(
        f"(d) Python loop + core, 16 robots, 1000 x 1000, T = {T_big:g} s ({d['n_events']} events)",
        d,
    )
    d_in = dict(seconds=d["advance_seconds"], robot_steps=d["robot_steps"])
    report("(d) of which inside Mission.advance", d_in)
    d_alone = kernel_alone(big_world, big.n_steps, 1)
    report("(d) core advance alone, 16 robots, 1000 x 1000, mode 1", d_alone)
    print(
        f"  (d) building the world (channel, kriging of lambda_bar on 10^6 cells): {t_build:.1f} s",
        flush=True,
    )

    print()
    width = max(len(n) for n, _ in rows)
    print(f"{'case':<{width}}  {'robot-steps':>12}  {'seconds':>9}  {'robot-steps/s':>14}")
    for name, res in rows:
        print(
            f"{name:<{width}}  {res['robot_steps']:>12}  {res['seconds']:>9.4g}  {res['rate']:>14,.0f}"
        )
    print()
    print(
        f"core / NumPy, same loop, same run (T = {short.run.T:g} s): {c_core['rate'] / c_np['rate']:8.1f} x"
    )
    print(
        f"Python-driven loop / core advance alone, all mode 1 (paper):          {b['rate'] / a['rate']:6.2f}"
    )
    print(
        f"Python-driven loop / its own time inside advance (paper):            {b['rate'] / b_in['rate']:6.2f}"
    )
    print(
        f"Python-driven loop / core advance alone, all mode 1 (16, 10^6 cells): {d['rate'] / d_alone['rate']:6.2f}"
    )
    print(
        f"Python-driven loop / its own time inside advance (16, 10^6 cells):   {d['rate'] / d_in['rate']:6.2f}"
    )
    print("(a mode-1 step costs more than a mode-2/3 one, and a step outside C skips the filters:")
    print(" 'its own time inside advance' compares the loop with the kernel on the same steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
