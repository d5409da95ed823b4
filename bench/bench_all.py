"""The benchmark table: every work item, commfield against its alternative, in one run.

Run::

    python bench/bench_all.py            # the full table (about 10-15 minutes on 2 cores)
    python bench/bench_all.py --quick    # smaller sizes, a smoke run (a few minutes)

``make bench`` runs the full table. It prints one table -- the work, commfield's time, the
alternative's, the ratio (alternative / commfield: above 1, commfield is faster) and the
fraction of the machine's limit commfield reaches where one applies -- and writes it as
Markdown (``--out``, by default ``bench/RESULTS.md``; ``--quick`` writes
``out/bench/RESULTS-quick.md`` so that a smoke run never replaces the committed table),
headed by the machine: CPU model, cores, the load average before and after, the date and
the git commit.

Every row reuses the functions of the single-area scripts beside this one (imported, not
copied): ``bench_channel`` (kriging and MLE against scikit-learn and SciPy),
``bench_field`` (exact shadowing fields against GSTools, each case in its own process),
``bench_mission`` and ``time_mission_kernel`` (the mission loop against a NumPy kernel, and
the fading-link kernel from 8 to 128 robots), ``bench_obstacles`` (line of sight and
diffraction against a NumPy ray march), ``bench_large`` (large-M fit and map against
PyKrige, each case in its own process), ``bench_multistart`` (how often MLE starts beyond
the first pay) and the C++ ``commfield_bench`` (``bench_core.cpp``: DGEMM, the kriging
set-up and prediction, fit_mle).

Ratios come from the same run: commfield and its alternative are run in turn (interleaved
repeats) and the medians compared. The machine may be shared: the load is recorded with
the table and the numbers are only as good as the machine was quiet.

Machine limits: kriging's GFLOP/s against the DGEMM rate of the same BLAS measured in the
same run (``commfield_bench``); the Cholesky of the set-up likewise; the fits' CPU time
over wall time and cores (the share of the cores used); a field draw against one complex
FFT of its embedding torus (the least a circulant-embedding draw does).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import bench_channel
import bench_field
import bench_large
import bench_mission
import bench_multistart
import bench_obstacles
import numpy as np
import time_mission_kernel

import commfield as cf


@dataclass
class Row:
    work: str
    commfield: str  # time (or rate) as shown
    alternative: str  # what it is, and its time
    ratio: float | None  # alternative / commfield (above 1: commfield is faster)
    limit: str  # the machine-limit fraction, or "-"
    note: str = ""


# -- timing ---------------------------------------------------------------------------------
def interleaved(
    fns: dict[str, Callable[[], Any]], repeat: int
) -> tuple[dict[str, float], dict[str, float], dict[str, Any]]:
    """Runs each function in turn, ``repeat`` rounds; median wall and CPU seconds, last result."""
    walls: dict[str, list[float]] = {k: [] for k in fns}
    cpus: dict[str, list[float]] = {k: [] for k in fns}
    out: dict[str, Any] = {}
    for _ in range(repeat):
        for name, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            out[name] = fn()
            walls[name].append(time.perf_counter() - w0)
            cpus[name].append(time.process_time() - c0)
    return (
        {k: statistics.median(v) for k, v in walls.items()},
        {k: statistics.median(v) for k, v in cpus.items()},
        out,
    )


def fmt_s(t: float) -> str:
    if not np.isfinite(t):
        return "n/a"
    if t >= 100:
        return f"{t:.0f} s"
    if t >= 1:
        return f"{t:.2f} s"
    if t >= 1e-3:
        return f"{t * 1e3:.1f} ms"
    return f"{t * 1e6:.1f} µs"


def ratio_of(alt: float, ours: float) -> float | None:
    if not (np.isfinite(alt) and np.isfinite(ours)) or ours <= 0:
        return None
    return alt / ours


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# -- the machine ------------------------------------------------------------------------------
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit() -> str:
    def git(*a: str) -> str:
        return subprocess.run(
            ["git", *a], cwd=ROOT, capture_output=True, text=True, check=False
        ).stdout.strip()

    head = git("rev-parse", "--short=12", "HEAD") or "unknown"
    # Changed tracked files other than the bench's own tables (a rerun overwrites them).
    dirty = [
        line
        for line in git("status", "--porcelain", "--untracked-files=no").splitlines()
        if not line[3:].startswith("bench/RESULTS")
    ]
    return head + (" (with uncommitted changes)" if dirty else "")


def loadavg() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


# -- C++ rows: DGEMM, the kriging set-up and prediction (commfield_bench) -------------------
def cpp_rows(binary: Path, quick: bool) -> tuple[list[Row], float]:
    """Kriging at M = 2000 against DGEMM of the same BLAS, interleaved repetitions."""
    if not binary.exists():
        log(f"{binary} missing: `make cpp-tests` builds it; C++ rows skipped")
        return [Row("C++ core (commfield_bench)", "not built", "-", None, "-")], float("nan")
    m = 500 if quick else 2000
    reps = 3 if quick else 5
    filt = f"BM_(Dgemm/2000|KrigingSetup/{m}|Predict/{m})/real_time$"
    cmd = [
        str(binary),
        f"--benchmark_filter={filt}",
        f"--benchmark_repetitions={reps}",
        "--benchmark_enable_random_interleaving=true",
        "--benchmark_report_aggregates_only=true",
        "--benchmark_format=json",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        return [Row("C++ core", f"failed: {proc.stderr[-200:]}", "-", None, "-")], float("nan")
    res = {
        b["run_name"]: b
        for b in json.loads(proc.stdout)["benchmarks"]
        if b["aggregate_name"] == "median"
    }

    def get(name: str) -> dict[str, Any]:
        return res.get(name, {})

    dg = get("BM_Dgemm/2000/real_time")
    # The counters are in GFLOP/s already, the times in milliseconds.
    dgemm = float(dg.get("GFLOP/s", float("nan"))) if dg else float("nan")
    rows = [
        Row(
            "DGEMM 2000 x 2000 (OpenBLAS via Eigen, the yardstick)",
            f"{dgemm:.1f} GFLOP/s",
            "-",
            None,
            "1.00 (by definition)",
            f"median of {reps}",
        )
    ]
    pr = get(f"BM_Predict/{m}/real_time")
    if pr:
        g = float(pr["GFLOP/s"])
        rows.append(
            Row(
                f"C++ Kriging::predict mean+std, 200², M = {m} (no set-up)",
                f"{fmt_s(pr['real_time'] / 1e3)}, {g:.1f} GFLOP/s",
                "-",
                None,
                f"{g / dgemm:.2f} of DGEMM",
                "flops M² n + 2 M n",
            )
        )
    ks = get(f"BM_KrigingSetup/{m}/real_time")
    if ks:
        g = float(ks["GFLOP/s"])
        rows.append(
            Row(
                f"C++ Kriging set-up (Cholesky + inverse), M = {m}",
                f"{fmt_s(ks['real_time'] / 1e3)}, {g:.1f} GFLOP/s (M³/3)",
                "-",
                None,
                f"{g / dgemm:.2f} of DGEMM",
            )
        )
    return rows, dgemm


# -- kriging and MLE (bench_channel) --------------------------------------------------------
def channel_rows(quick: bool, dgemm: float) -> list[Row]:
    cell = 1.0 if quick else 0.5
    grid = cf.Grid(size=(100.0, 100.0), cell=cell)
    truth = cf.simulate_channel(
        grid,
        bench_channel.PARAMS,
        base=bench_channel.BASE,
        base_height=bench_channel.BASE_HEIGHT,
        seed=1,
    )
    Q = np.ascontiguousarray(grid.centers().reshape(-1, 2))
    n = len(Q)
    nx, ny = grid.shape
    rows: list[Row] = []
    M = 500 if quick else 2000
    X, y = truth.sample(n=M, seed=100 + M)
    p = bench_channel.PARAMS
    log(f"kriging M = {M} on {nx} x {ny}")
    wall, _, out = interleaved(
        {
            "cf": lambda: bench_channel.predict_commfield(X, y, Q, p),
            "sk": lambda: bench_channel.predict_sklearn(X, y, Q, p),
        },
        3,
    )
    flops = M * M * n + 2 * M * n + M**3 / 3
    g = flops / wall["cf"] / 1e9
    diff = float(np.abs(out["cf"][1] - out["sk"][1]).max())
    rows.append(
        Row(
            f"kriging mean+std, {nx}x{ny}, M = {M} (with set-up)",
            fmt_s(wall["cf"]),
            f"scikit-learn GPR {fmt_s(wall['sk'])}",
            ratio_of(wall["sk"], wall["cf"]),
            f"{g / dgemm:.2f} of DGEMM ({g:.0f} GFLOP/s)"
            if np.isfinite(dgemm)
            else f"{g:.0f} GFLOP/s",
            f"max |std diff| {diff:.1e} dB; median of 3",
        )
    )
    ncores = os.cpu_count() or 1
    for M, reps in ((100, 3), (200, 3)) if quick else ((200, 5), (2000, 2)):
        X, y = truth.sample(n=M, seed=200 + M)
        log(f"MLE fit M = {M}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            wall, cpu, out = interleaved(
                {
                    "cf": lambda: bench_channel.fit_commfield(X, y),
                    "sp": lambda: bench_channel.fit_scipy(X, y),
                    **(
                        {"sk": lambda: bench_channel.fit_sklearn(X, y)}
                        if M <= 200 or not quick
                        else {}
                    ),
                },
                reps,
            )
        ref = cf.ChannelModel.from_params(
            out["cf"].params, X, y, base=bench_channel.BASE, base_height=bench_channel.BASE_HEIGHT
        )
        ll = {k: ref.log_likelihood(f.params) for k, f in out.items()}
        used = cpu["cf"] / wall["cf"] / ncores
        rows.append(
            Row(
                f"MLE fit, M = {M}",
                fmt_s(wall["cf"]),
                f"SciPy L-BFGS-B (profile likelihood) {fmt_s(wall['sp'])}",
                ratio_of(wall["sp"], wall["cf"]),
                f"{used:.2f} of {ncores} cores",
                f"log-lik commfield - SciPy {ll['cf'] - ll['sp']:+.2e}; median of {reps}",
            )
        )
        if "sk" in wall:
            rows.append(
                Row(
                    f"MLE fit, M = {M}",
                    fmt_s(wall["cf"]),
                    f"scikit-learn GPR fit {fmt_s(wall['sk'])}",
                    ratio_of(wall["sk"], wall["cf"]),
                    "-",
                    f"log-lik commfield - sklearn {ll['cf'] - ll['sk']:+.2e} (OLS trend)",
                )
            )
    return rows


def multistart_rows(quick: bool) -> list[Row]:
    m, seeds = (200, 3) if quick else (200, 8)
    log(f"multistart M = {m}, {seeds} seeds")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bench_multistart.main(m, seeds)
    parts, first, missed, total = [], 0, 0, 0
    for line in buf.getvalue().splitlines():
        r = json.loads(line)
        parts.append(
            f"{r['channel']}: {r['better4_1e3']}/{r['seeds']} (max gain {r['max_gain']:.2g})"
        )
        first, missed, total = first + r["first_only"], missed + r["missed"], total + r["seeds"]
    return [
        Row(
            f"MLE starts beyond the first (M = {m})",
            "4 starts better than 1 in: " + "; ".join(parts),
            "-",
            None,
            "-",
            "log-likelihood gain > 1e-3 counted; the screen ran only the first start in "
            f"{first}/{total} fits and lost > 1e-3 against all 4 in {missed}",
        )
    ]


# -- exact shadowing fields (bench_field) -----------------------------------------------------
def fft_seconds(shape: list[int], repeat: int = 3) -> float:
    import scipy.fft

    a = np.zeros(shape, dtype=np.complex128)
    a.real = np.random.default_rng(0).standard_normal(shape)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        scipy.fft.fft2(a, workers=-1, overwrite_x=False)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def field_rows(quick: bool) -> list[Row]:
    rows: list[Row] = []
    for case in ["paper"] if quick else ["hard", "paper"]:
        side, cell = bench_field.CASES[case]
        n = round(side / cell)
        log(f"shadowing field {n} x {n}")
        cfr, gsr = [], []
        for _ in range(1 if case == "hard" or quick else 2):  # interleaved, one process each
            cfr.append(bench_field.run_case("commfield", side=side, cell=cell))
            gsr.append(bench_field.run_case("gstools", side=side, cell=cell))
        if not (all(r.get("ok") for r in cfr) and all(r.get("ok") for r in gsr)):
            err = next((r.get("error") for r in cfr + gsr if not r.get("ok")), "?")
            rows.append(Row(f"shadowing field {n}²", f"failed: {err}", "-", None, "-"))
            continue
        t_cf = statistics.median(r["cached_s"] for r in cfr)
        t_first = statistics.median(r["first_s"] for r in cfr)
        t_gs = statistics.median(r["best_s"] for r in gsr)
        mem_cf = max(r["peak_rss_mb"] for r in cfr)
        mem_gs = max(r["peak_rss_mb"] for r in gsr)
        torus = cfr[0]["torus"]
        t_fft = fft_seconds(torus)
        rows.append(
            Row(
                f"exact shadowing field, {n}² cells of {cell} m, β = {bench_field.BETA} m",
                f"{fmt_s(t_cf)} cached ({fmt_s(t_first)} first), {mem_cf:.0f} MB",
                f"GSTools RandMeth {fmt_s(t_gs)}, {mem_gs:.0f} MB",
                ratio_of(t_gs, t_cf),
                f"{t_fft / t_cf:.2f} of one FFT {torus[0]}x{torus[1]}",
                f"{cfr[0]['method']} embedding; ratio = GSTools best call / cached draw",
            )
        )
    return rows


# -- mission kernel (bench_mission, time_mission_kernel) --------------------------------------
def mission_rows(quick: bool) -> list[Row]:
    from numpy_mission import NumpyMission

    import commfield.simulation as sim
    from commfield.scenario import Scenario

    rows: list[Row] = []
    # The NumPy kernel has the interpolated lambda-bar only: the core runs it too.
    paper = Scenario.paper().replace(**{"controller.lambda_eval": "interpolated"})
    T = 20.0 if quick else 60.0
    short = paper.replace(**{"run.T": T})
    log(f"mission loop, paper T = {T:g} s: core vs NumPy")
    world = sim.build_world(paper)
    reps = 1 if quick else 3
    t_core, t_np = [], []
    for _ in range(reps):  # interleaved
        c = bench_mission.loop_rate(short, 1, world=world)
        t_core.append(c["seconds"] / c["robot_steps"])
        if not t_np or not quick:
            nm = bench_mission.loop_rate(short, 1, NumpyMission, world=world)
            t_np.append(nm["seconds"] / nm["robot_steps"])
    a, b = statistics.median(t_core), statistics.median(t_np)
    rows.append(
        Row(
            f"mission loop, paper (N = {paper.n_robots}, 200², T = {T:g} s), per robot-step",
            f"{fmt_s(a)} ({1 / a:,.0f} robot-steps/s)",
            f"same loop on a NumPy kernel {fmt_s(b)}",
            ratio_of(b, a),
            "-",
            f"median of {reps}",
        )
    )
    # Fading links, 1000 x 1000 cells: per robot-step cost at R robots against R = 8.
    steps = 100 if quick else 300
    counts = [1, 8, 32] if quick else [1, 8, 32, 128]
    per: dict[int, list[float]] = {r: [] for r in counts}
    log(f"mission kernel, fading links, 1000², R = {counts}")
    for rep in range(1 if quick else 5):  # the 8-robot runs are short: more repeats
        for r in counts:
            m = time_mission_kernel.make_mission(1000, r, steps, seed=rep, link="fading")
            # CPU time of the process (steadier than wall time on a shared machine).
            _, c = time_mission_kernel.run_kernel(m)
            per[r].append(c / (r * steps))
    base = statistics.median(per[8])
    for r in (c for c in counts if c != 8):
        t = statistics.median(per[r])
        rows.append(
            Row(
                f"mission kernel, fading links, 1000², {r} robots, per robot-step",
                fmt_s(t),
                f"8 robots {fmt_s(base)}",
                ratio_of(base, t),
                "-",
                ("target: ≤ 2× the 8-robot cost (ratio ≥ 0.5); " if r == 128 else "")
                + f"CPU time, {steps} steps, median of {len(per[r])}",
            )
        )
    # The Python-driven loop against the kernel alone, 1000 x 1000 cells (bench_mission).
    T_loop = 10.0 if quick else 30.0
    teams = [1, 8, 32] if quick else [1, 2, 4, 8, 16, 32, 64, 128]
    log(f"mission loop vs kernel, 1000², T = {T_loop:g} s, R = {teams}")
    big_world = sim.build_world(bench_mission.big_scenario(T_loop))
    for r in teams:
        res = bench_mission.loop_vs_kernel(big_world, r, T_loop)
        rows.append(
            Row(
                f"mission loop, {r} robots, 1000², loop vs kernel",
                f"loop {fmt_s(res['loop'])} per robot-step ({res['n_events']} events)",
                f"kernel alone {fmt_s(res['kernel'])} per robot-step",
                res["ratio"],
                "-",
                ("target: loop ≥ ½ the kernel's rate; " if r == 32 else "")
                + f"T = {T_loop:g} s, one run; ratio = loop rate / kernel rate",
            )
        )
    return rows


# -- obstacles (bench_obstacles) --------------------------------------------------------------
def obstacle_rows(quick: bool) -> list[Row]:
    n = 250 if quick else 1000
    log(f"obstacles {n} x {n}")
    rng = np.random.default_rng(1)
    grid = cf.Grid((float(n), float(n)), 1.0)
    h = bench_obstacles.city_heights(n, rng)
    i, j = bench_obstacles.free_cell_near_centre(h)
    base = (float(grid.x()[i]), float(grid.y()[j]))
    obs = cf.Obstacles(grid, h, antenna_height=bench_obstacles.ANTENNA)
    k = rng.choice(n * n, size=min(1000, n * n), replace=False)
    pts = grid.centers().reshape(-1, 2)[k]
    wall, _, _ = interleaved(
        {
            "cf": lambda: obs.geometry(
                base, bench_obstacles.BASE_HEIGHT, bench_obstacles.FREQUENCY, method="single"
            ),
            "np": lambda: bench_obstacles.march_los(obs, base, pts),
        },
        2,
    )
    t_np = wall["np"] / len(k) * n * n
    return [
        Row(
            f"line of sight + diffraction, {n}² cells (city map)",
            fmt_s(wall["cf"]),
            f"NumPy ray march, LOS + length only {fmt_s(t_np)} (from {len(k)} cells)",
            ratio_of(t_np, wall["cf"]),
            "-",
            "median of 2",
        )
    ]


# -- large M (bench_large) --------------------------------------------------------------------
def large_rows(quick: bool) -> list[Row]:
    m, cell, n_map, k = (5000, 0.5, 100, 64) if quick else (10_000, 0.5, 200, 64)
    log(f"large M = {m}, map {n_map}²")
    with tempfile.TemporaryDirectory() as tmp:
        data = str(Path(tmp) / "data.npz")
        made = bench_large.run_case("make_data", out=data, m=m, cell=cell, seed=1)
        if not made.get("ok"):
            return [Row(f"fit + map, M = {m}", f"failed: {made.get('error')}", "-", None, "-")]
        fit = bench_large.run_case("commfield_fit_map", data=data, n=n_map, k=k, solver="auto")
        if not fit.get("ok"):
            return [Row(f"fit + map, M = {m}", f"failed: {fit.get('error')}", "-", None, "-")]
        pk = bench_large.run_case(
            "pykrige", limit=True, data=data, n=n_map, k=k, params=fit["params"], backend="C"
        )
    mine = fit["cond_s"] + fit["map_s"]
    alt = pk["map_s"] + pk.get("setup_s", 0.0) if pk.get("ok") else float("nan")
    return [
        Row(
            f"local kriging map mean+std, {n_map}², M = {m}, k = {k}",
            f"{fmt_s(mine)} ({fmt_s(fit['fit_s'])} fit besides)",
            f"PyKrige OK, C backend (window) {fmt_s(alt)}"
            if pk.get("ok")
            else f"PyKrige failed: {pk.get('error')}",
            ratio_of(alt, mine),
            "-",
            f"one run each; peak {fit['peak_rss_mb']:.0f} MB vs {pk.get('peak_rss_mb', float('nan')):.0f} MB",
        )
    ]


# -- the table ----------------------------------------------------------------------------------
def markdown(rows: list[Row], header: list[str]) -> str:
    out = list(header)
    out.append("")
    out.append("| work | commfield | alternative | ratio | machine limit | note |")
    out.append("|---|---|---|---|---|---|")
    for r in rows:
        ratio = f"**{r.ratio:.2f}×**" if r.ratio is not None else "-"
        out.append(
            f"| {r.work} | {r.commfield} | {r.alternative} | {ratio} | {r.limit} | {r.note} |"
        )
    out.append("")
    out.append(
        "ratio = the alternative's time / commfield's (above 1: commfield is faster), from the "
        "same run (interleaved repeats, medians)."
    )
    return "\n".join(out) + "\n"


SECTIONS: dict[str, Callable[[bool], list[Row]]] = {
    "multistart": multistart_rows,
    "field": field_rows,
    "mission": mission_rows,
    "obstacles": obstacle_rows,
    "large": large_rows,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, a smoke run")
    ap.add_argument("--out", type=Path, help="Markdown file (default: see the docstring)")
    ap.add_argument(
        "--bench-binary",
        type=Path,
        default=ROOT / "build" / "py" / "commfield_bench",
        help="the C++ benchmark (make cpp-tests builds it)",
    )
    ap.add_argument(
        "--only",
        help="comma-separated sections: cpp,channel," + ",".join(SECTIONS),
    )
    args = ap.parse_args(argv)
    out = args.out or (
        ROOT / "out" / "bench" / "RESULTS-quick.md" if args.quick else HERE / "RESULTS.md"
    )
    only = set(args.only.split(",")) if args.only else None
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # for the subprocess cases

    load_before = loadavg()
    started = datetime.datetime.now(datetime.UTC)
    t0 = time.perf_counter()
    rows: list[Row] = []
    dgemm = float("nan")
    if only is None or "cpp" in only or "channel" in only:
        cpp, dgemm = cpp_rows(args.bench_binary, args.quick)
        if only is None or "cpp" in only:
            rows += cpp
    if only is None or "channel" in only:
        rows += channel_rows(args.quick, dgemm)
    for name, fn in SECTIONS.items():
        if only is None or name in only:
            rows += fn(args.quick)
    elapsed = time.perf_counter() - t0
    load_after = loadavg()

    header = [
        f"# commfield benchmarks{' (quick)' if args.quick else ''}",
        "",
        f"Written by `python bench/bench_all.py{' --quick' if args.quick else ''}` "
        "(`make bench`); do not edit by hand.",
        "",
        f"- date: {started:%Y-%m-%d %H:%M} UTC; git commit {git_commit()}",
        f"- machine: {cpu_model()}, {os.cpu_count()} cores; python {platform.python_version()}, "
        f"numpy {np.__version__}, commfield {cf.__version__}",
        f"- load average (1, 5, 15 min): {load_before} before, {load_after} after; "
        f"the run took {elapsed / 60:.1f} min",
        "- a loaded machine slows both sides of a ratio, but not equally (threads): take the "
        "numbers on a quiet machine",
    ]
    text = markdown(rows, header)
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    log(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
