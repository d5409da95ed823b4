"""Per robot-step cost of the mission kernel with fading links, from 1 to 128 robots.

Run::

    python bench/bench_robots.py                       # this build
    python bench/bench_robots.py --before DIR          # and an older build, interleaved
    python bench/bench_robots.py --quick

The scenario is ``time_mission_kernel.make_mission`` on 1000 x 1000 cells of 0.5 m (500 m x
500 m, d_max = 5 m), every robot in mode 1, links "fading" (K = 60 dB, n = 2, sigma = 4 dB,
threshold 25 dB: linked within about 56 m at the median). Each measurement runs in its own
process (``--before DIR``: a directory holding another build's ``_core`` extension, e.g.
the one before a change, imported instead of this one); builds and robot counts are
interleaved, repeated, and the medians printed with the cost per robot-step relative to
8 robots. A benchmark, not a test: nothing about time is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
COUNTS = (1, 2, 4, 8, 16, 32, 64, 128)


def _child(n_robots: int, steps: int, seed: int) -> None:
    sys.path.insert(0, str(HERE))
    import time_mission_kernel

    m = time_mission_kernel.make_mission(1000, n_robots, steps, seed=seed, link="fading")
    wall, cpu = time_mission_kernel.run_kernel(m)
    print(
        "RESULT "
        + json.dumps({"wall": wall, "cpu": cpu, "core": time_mission_kernel._core.__file__})
    )


def measure(n_robots: int, steps: int, seed: int, module_dir: str | None) -> dict[str, float]:
    env = dict(os.environ)
    # What `import commfield` sets; a bare `_core` of another build would not set it.
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if module_dir:  # time_mission_kernel imports a bare `_core` first
        env["PYTHONPATH"] = module_dir + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, __file__, "--child", json.dumps([n_robots, steps, seed])]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])  # type: ignore[no-any-return]
    raise RuntimeError(out.stderr[-500:])


def sweep(
    counts: tuple[int, ...], steps: int, repeat: int, builds: dict[str, str | None], clock: str
) -> dict[str, dict[int, float]]:
    """Median seconds (clock "wall" or "cpu") per robot-step, per build and robot count
    (interleaved)."""
    times: dict[str, dict[int, list[float]]] = {b: {r: [] for r in counts} for b in builds}
    for rep in range(repeat):
        for r in counts:
            for name, d in builds.items():
                res = measure(r, steps, rep, d)
                times[name][r].append(res[clock] / (r * steps))
    return {b: {r: statistics.median(v) for r, v in t.items()} for b, t in times.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--before", help="directory of another build's _core extension")
    ap.add_argument("--quick", action="store_true", help="fewer steps and robot counts")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="wall time, or this process's CPU time (steadier on a shared machine)",
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        _child(*json.loads(a.child))
        return 0
    counts = (1, 8, 32, 128) if a.quick else COUNTS
    steps = 100 if a.quick else a.steps
    builds: dict[str, str | None] = {"this build": None}
    if a.before:
        builds = {"before": a.before, "this build": None}
    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at start")
    res = sweep(counts, steps, 1 if a.quick else a.repeat, builds, a.clock)
    print(f"# {a.clock} time per robot-step, {steps} steps, median of {1 if a.quick else a.repeat}")
    head = "| robots | " + " | ".join(f"{b} µs/robot-step | ÷ 8 robots" for b in builds)
    if a.before:
        head += " | before / this build"
    print(head + " |")
    print("|---" * (1 + 2 * len(builds) + (1 if a.before else 0)) + "|")
    for r in counts:
        cells = []
        for b in builds:
            cells += [f"{res[b][r] * 1e6:.2f}", f"{res[b][r] / res[b][8]:.2f}"]
        if a.before:
            cells.append(f"{res['before'][r] / res['this build'][r]:.2f}×")
        print(f"| {r} | " + " | ".join(cells) + " |")
    print(f"# load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
