"""Motion among obstacles: the kernel's robot-steps/s with and without a blocked mask, and
the cost of one shortest-path distance field (8-connected Dijkstra), in one run. The maze
runs once with sensing occlusion off and once on (the default with walls: each placement
of a sensing disk near a wall walks a segment to every cell of the disk).

    python bench/bench_motion.py [--robots 4] [--steps 3000]

The robots alternate between mode 1 (Eq. 8, sliding along walls) and mode 2 (Eq. 13,
along shortest free paths when there are walls) under a minimal switching loop; the same
seed, maps and loop run with and without the walls. Ratios are printed against the
free-space run of the same invocation.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import commfield as cf
from commfield import _core, paths


def maze(nx: int, ny: int, every: int) -> np.ndarray:
    b = np.zeros((nx, ny), dtype=bool)
    for k, i in enumerate(range(every, nx - 4, every)):
        b[i : i + 2, :] = True
        gap = slice(ny - ny // 6, ny) if k % 2 == 0 else slice(0, ny // 6)
        b[i : i + 2, gap] = False
    return b


def run(
    n_robots: int, n_steps: int, blocked: np.ndarray | None, occlusion: bool = True
) -> tuple[float, int, int]:
    nx, ny = 200, 200
    c = _core.MissionConfig()
    for k, v in dict(
        n_robots=n_robots,
        n_steps=n_steps,
        dt=0.1,
        Pbar=0.05,
        eps1=1.0,
        rho=1e4,
        varsigma=0.05,
        kappa2=2.0,
        arrive_tol=0.2,
        link_kind="always",
        seed=1,
    ).items():
        setattr(c, k, v)
    if blocked is not None:
        c.blocked = blocked
    c.sensing.occlusion = occlusion
    m = _core.Mission(_core.Grid(0.0, 0.0, 0.5, nx, ny), c)
    rng = np.random.default_rng(0)
    free = np.argwhere(~blocked) if blocked is not None else np.argwhere(np.ones((nx, ny), bool))
    start = free[rng.choice(len(free), n_robots, replace=False)] * 0.5 + 0.25
    m.set_robots(start, np.ones(n_robots, np.int32), start)
    n_events = 0
    t0 = time.perf_counter()
    while True:
        ev = m.advance(10**9)
        if any(kind == "end" for _, kind in ev):
            break
        n_events += len(ev)
        for k, kind in ev:
            if kind == "stalled":
                t, f = m.destinations([k])
                if bool(np.asarray(f)[0]):
                    m.set_robot(k, 2, np.asarray(t)[0])
                else:
                    m.set_robot(k, 0, np.asarray(m.positions())[k])
            elif kind == "arrived":
                m.set_robot(k, 1, np.asarray(m.positions())[k])
    return time.perf_counter() - t0, n_events, int(m.step())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--steps", type=int, default=3000)
    a = ap.parse_args()
    walls = maze(200, 200, 20)
    base_s, base_ev, steps = run(a.robots, a.steps, None)
    base = a.robots * steps / base_s
    print(f"free space        : {base:12.0f} robot-steps/s ({base_ev} events)")
    for name, mask, occ in (
        ("empty mask", np.zeros((200, 200), bool), True),
        ("maze, no occlusion", walls, False),
        ("maze", walls, True),
    ):
        s, ev, steps = run(a.robots, a.steps, mask, occ)
        rate = a.robots * steps / s
        print(
            f"{name:18s}: {rate:12.0f} robot-steps/s ({ev} events), x{rate / base:.2f} of free space"
        )
    for n in (200, 1000):
        g = cf.Grid(size=(n * 0.5, n * 0.5), cell=0.5)
        b = maze(n, n, 20)
        t0 = time.perf_counter()
        reps = 5 if n == 200 else 1
        for _ in range(reps):
            paths.distance_field(g, b, (0, 0))
        print(f"distance field {n}x{n}: {(time.perf_counter() - t0) / reps * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()
