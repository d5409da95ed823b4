"""Robot-steps per second of the compiled mission kernel ``commfield._core.Mission.advance``.

A timing script, not a test. Two sizes:

* the paper's: N = 2 robots, 100 m x 100 m at 0.5 m cells (200 x 200), d_max = 5 m;
* a large one: N = 16 robots, 1000 x 1000 cells at 0.5 m (500 m x 500 m), d_max = 5 m.

All robots in mode 1 (the gradient controller of Eq. 8), robot-robot links "always" (and
"never" for comparison), a smooth lambda_bar with its gradient, the paper's P0 = 1,
alpha = 0.04, kappa1 = 0.5, rho = 1e4, and eps1 = 0, Pbar = 1e-12 so that nobody stalls.
Reported: robot-steps per second of ``advance(n)`` over the whole run (the kernel alone:
one call, the GIL released), by wall time and by this process's CPU time (the machine may be
shared), and of a Python loop calling ``advance(1)`` once per step (the per-call overhead).

Run from the repository with the module built, e.g.::

    PYTHONPATH=build/dev python bench/time_mission_kernel.py
"""

from __future__ import annotations

import argparse
import time

import numpy as np

try:  # a development build on PYTHONPATH first, else the installed package's
    import _core  # type: ignore[import-not-found]
except ImportError:
    from commfield import _core  # type: ignore[no-redef]


def make_mission(
    nx: int, n_robots: int, n_steps: int, seed: int = 0, link: str = "always"
) -> _core.Mission:
    h = 0.5
    grid = _core.Grid(0.0, 0.0, h, nx, nx)
    cfg = _core.MissionConfig(
        n_robots=n_robots,
        dt=0.1,
        n_steps=n_steps,
        P0=1.0,
        psi_alpha=0.04,
        psi_dmax=5.0,
        Pbar=1e-12,
        kappa1=0.5,
        rho=1e4,
        eps1=0.0,
        link_kind=link,
        record_every=1,
        seed=seed,
    )
    m = _core.Mission(grid, cfg)
    side = nx * h
    c = (np.arange(nx) + 0.5) * h
    x, y = np.meshgrid(c, c, indexing="ij")
    # A logistic "connected disk" around a base in the corner, with its exact gradient.
    r = np.hypot(x - 0.1 * side, y - 0.1 * side)
    e = np.exp((r - 0.6 * side) / (0.03 * side))
    lam = 1.0 / (1.0 + e)
    dl = -e / (1.0 + e) ** 2 / (0.03 * side)
    rs = np.where(r > 0, r, 1.0)
    m.set_connectivity(lam, dl * (x - 0.1 * side) / rs, dl * (y - 0.1 * side) / rs)
    m.set_field(np.sin(x / 7.0) * np.cos(y / 11.0))
    snr = 60.0 - 20.0 * np.log10(r + 0.5)
    m.set_snr(snr, float(np.quantile(snr, 0.3)))  # about 70 % of the cells connected
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.05 * side, 0.6 * side, size=(n_robots, 2))
    m.set_robots(start, np.ones(n_robots, dtype=int), start)
    return m


def run_kernel(m: _core.Mission) -> tuple[float, float]:
    """Wall and CPU seconds of advance() until the end."""
    t0, c0 = time.perf_counter(), time.process_time()
    while True:
        ev = m.advance(1 << 62)
        if any(kind == "end" for _, kind in ev):
            break
        for k, _kind in ev:  # only an exact f = 0 stalls here: keep going
            m.set_robot(k, 1, m.positions()[k])
    return time.perf_counter() - t0, time.process_time() - c0


def run_per_step(m: _core.Mission) -> float:
    t0 = time.perf_counter()
    while True:
        ev = m.advance(1)
        if any(kind == "end" for _, kind in ev):
            break
        for k, _kind in ev:
            m.set_robot(k, 1, m.positions()[k])
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--paper-steps", type=int, default=50000)
    ap.add_argument("--large-steps", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'case':<50}{'wall rate':>12}{'CPU rate':>12}  (robot-steps/s)")
    for label, nx, n, steps, link in (
        ("paper: N=2, 200x200, always", 200, 2, args.paper_steps, "always"),
        ("paper: N=2, 200x200, never", 200, 2, args.paper_steps, "never"),
        ("large: N=16, 1000x1000, always", 1000, 16, args.large_steps, "always"),
        ("large: N=16, 1000x1000, never", 1000, 16, args.large_steps, "never"),
    ):
        wall = cpu = float("inf")
        for rep in range(args.repeat):
            m = make_mission(nx, n, steps, seed=rep, link=link)
            w, c = run_kernel(m)
            wall, cpu = min(wall, w), min(cpu, c)
            assert m.history()["mean_P"][-1] < 1.0
        print(f"{label + ', advance(n)':<50}{n * steps / wall:>12,.0f}{n * steps / cpu:>12,.0f}")
        if link == "always":
            m = make_mission(nx, n, steps // 5, seed=0, link=link)
            w = run_per_step(m)
            print(f"{label + ', advance(1) per step':<50}{n * (steps // 5) / w:>12,.0f}")


if __name__ == "__main__":
    main()
