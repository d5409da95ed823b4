"""Large-M channel learning and prediction: time and peak memory against PyKrige and GSTools.

Not a test. Every case runs in its own subprocess (its peak resident memory, read with
getrusage at its end, includes the C++ allocations that tracemalloc cannot see); the
data are made once, in another subprocess, and shared through a temporary .npz file.

    python bench/bench_large.py            # the scale table (about 15 minutes on 2 cores)
    python bench/bench_large.py --quick    # a smoke run (smaller M and grids)
    python bench/bench_large.py --accuracy # what the large-M approximations cost, measured
    python bench/bench_large.py --threshold  # dense vs local cost by M (solver="auto"'s switch)

Cases (the paper's channel, 100 m x 100 m, base at (10, 10) m, 0.5 m antenna):
  * commfield: fit (solver="auto": above 2 000 samples a dense MLE on a 1 000-sample
    subsample) + mean and std over a 200 x 200 map (k = 64 nearest samples), at M = 1e4 and
    1e5; lambda-bar and its gradient over a 1000 x 1000 map at M = 1e5; the tapered sparse
    fit (solver="sparse") at M = 1e4.
  * PyKrige OrdinaryKriging.execute(n_closest_points=k), backends "C" and "loop" (its only
    moving-window backends; UniversalKriging has no moving window), exponential variogram
    with the same parameters (PyKrige's range is 3 beta), on the path-loss residuals.
  * GSTools: Krige has no neighbourhood option (GSTools issue #50): global simple kriging of
    the residuals with the same exponential model (k = M), pseudo_inv=False. Its mean and
    variance cost O(M^2) per point in a plain loop (hours for a 200 x 200 map at M = 1e4), so
    a few hundred points are evaluated and the map's time extrapolated (said in the table).
Ratios are printed against the faster of PyKrige and GSTools at the same M and map. A case
that cannot run (memory) is run anyway under a 16 GB address-space limit and reported.
OMP_WAIT_POLICY=PASSIVE is set for every case (unless given): with the default active
waiting, OpenMP and OpenBLAS threads spin against other load on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from bench_field import _peak_rss_mb  # this process's own peak (VmHWM)

BASE = (10.0, 10.0)
HEIGHT = 0.5
THRESHOLD = 25.0
MEMORY_LIMIT = 16 * 2**30


# -- the cases, each run as `python bench_large.py --case NAME --data FILE ...` ---------------
def _load(path: str):
    import numpy as np

    d = np.load(path)
    return d["X"], d["y"]


def case_make_data(out: str, m: int, cell: float, seed: int) -> dict:
    import numpy as np

    import commfield as cf

    grid = cf.Grid(size=(100.0, 100.0), cell=cell)
    truth = cf.simulate_channel(
        grid, cf.ChannelParams.paper(), base=BASE, base_height=HEIGHT, seed=seed
    )
    X, y = truth.sample(n=m, seed=seed + 1)
    np.savez(out, X=X, y=y)
    return {"m": m}


def case_baseline(data: str) -> dict:
    # What every case imports and loads, to subtract from their peaks.
    import numpy as np

    import commfield as cf

    _load(data)
    return {"versions": [np.__version__, cf.__version__]}


def case_commfield_fit_map(data: str, n: int, k: int, solver: str) -> dict:
    import warnings

    import commfield as cf

    X, y = _load(data)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = cf.ChannelModel(BASE, HEIGHT, solver=solver, k_neighbors=k).fit(X, y)
    t1 = time.perf_counter()
    # Conditioning alone (k-d tree or dense factor), as the alternatives' set-up is timed.
    cf.ChannelModel.from_params(
        model.params_, X, y, BASE, HEIGHT, solver=model.solver_, k_neighbors=k
    )
    t2 = time.perf_counter()
    grid = cf.Grid(size=(100.0, 100.0), cell=100.0 / n)
    model.predict_grid(grid)
    t3 = time.perf_counter()
    p = model.params_
    return {
        "fit_s": t1 - t0,
        "cond_s": t2 - t1,
        "map_s": t3 - t2,
        "solver": model.solver_,
        "params": [p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2],
        "taper_range": model.taper_range_,
    }


def case_commfield_grad_map(data: str, n: int, k: int, params: list[float]) -> dict:
    import commfield as cf

    X, y = _load(data)
    model = cf.ChannelModel.from_params(
        cf.ChannelParams(*params), X, y, BASE, HEIGHT, solver="local", k_neighbors=k
    )
    grid = cf.Grid(size=(100.0, 100.0), cell=100.0 / n)
    t0 = time.perf_counter()
    lam, _ = model.connectivity_grid(grid, THRESHOLD, return_grad=True)
    t1 = time.perf_counter()
    return {"map_s": t1 - t0, "cells": lam.size}


def _residuals(X, y, params):
    import numpy as np

    d = np.sqrt((X[:, 0] - BASE[0]) ** 2 + (X[:, 1] - BASE[1]) ** 2 + HEIGHT**2)
    return y - (params[0] - 10.0 * params[1] * np.log10(d))


def case_pykrige(data: str, n: int, k: int, params: list[float], backend: str) -> dict:
    import numpy as np
    from pykrige.ok import OrdinaryKriging

    X, y = _load(data)
    r = _residuals(X, y, params)
    t0 = time.perf_counter()
    ok = OrdinaryKriging(
        X[:, 0],
        X[:, 1],
        r,
        variogram_model="exponential",
        variogram_parameters={
            "sill": params[2],
            "range": 3.0 * params[3],
            "nugget": max(params[4], 1e-10),
        },
    )
    t1 = time.perf_counter()
    xs = (np.arange(n) + 0.5) * (100.0 / n)
    ok.execute("grid", xs, xs, backend=backend, n_closest_points=k)
    t2 = time.perf_counter()
    return {"setup_s": t1 - t0, "map_s": t2 - t1}


def case_gstools(data: str, n: int, params: list[float], n_eval: int) -> dict:
    """Global simple kriging; its mean and variance cost O(M^2) per point (no BLAS), so only
    n_eval points of the map are evaluated and the map's time is extrapolated from them."""
    import gstools as gs
    import numpy as np

    X, y = _load(data)
    r = _residuals(X, y, params)
    t0 = time.perf_counter()
    model = gs.Exponential(dim=2, var=params[2], len_scale=params[3], nugget=params[4])
    krige = gs.krige.Simple(
        model, cond_pos=(X[:, 0], X[:, 1]), cond_val=r, mean=0.0, pseudo_inv=False, exact=True
    )
    krige(([50.0], [50.0]), return_var=True)  # builds and inverts the kriging matrix
    t1 = time.perf_counter()
    q = np.random.default_rng(0).uniform(0.0, 100.0, (n_eval, 2))
    krige((q[:, 0], q[:, 1]), return_var=True, chunk_size=500)
    t2 = time.perf_counter()
    return {"setup_s": t1 - t0, "map_s": (t2 - t1) * n * n / n_eval, "extrapolated_from": n_eval}


CASES = {
    "make_data": case_make_data,
    "baseline": case_baseline,
    "commfield_fit_map": case_commfield_fit_map,
    "commfield_grad_map": case_commfield_grad_map,
    "pykrige": case_pykrige,
    "gstools": case_gstools,
}


def _child_main(name: str, kwargs: dict, limit: bool) -> None:
    if limit:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    t0 = time.perf_counter()
    try:
        out = CASES[name](**kwargs)
        out["ok"] = True
    except MemoryError:
        out = {"ok": False, "error": "MemoryError"}
    except Exception as err:
        out = {"ok": False, "error": f"{type(err).__name__}: {err}"[:200]}
    out["wall_s"] = time.perf_counter() - t0
    out["peak_rss_mb"] = _peak_rss_mb()
    print("RESULT " + json.dumps(out))


def run_case(name: str, limit: bool = False, **kwargs) -> dict:
    env = dict(os.environ)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    cmd = [sys.executable, __file__, "--case", name, "--kwargs", json.dumps(kwargs)]
    if limit:
        cmd.append("--limit")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {
        "ok": False,
        "error": f"exit {proc.returncode}: {proc.stderr.strip()[-300:]}",
        "wall_s": float("nan"),
        "peak_rss_mb": float("nan"),
    }


# -- the scale table ----------------------------------------------------------------------------
def scale(quick: bool, k: int) -> None:
    sizes = [(5000, 0.5), (20000, 0.25)] if quick else [(10_000, 0.5), (100_000, 0.25)]
    n_map, n_big = (100, 300) if quick else (200, 1000)
    pykrige_backends = ["C"] if quick else ["C", "loop"]
    print(
        f"# bench_large: k = {k}, load average {os.getloadavg()[0]:.1f} at start, "
        f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'PASSIVE')}"
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for m, cell in sizes:
            data = str(Path(tmp) / f"data_{m}.npz")
            made = run_case("make_data", out=data, m=m, cell=cell, seed=1)
            if not made["ok"]:
                sys.exit(f"could not make the data: {made['error']}")
            base = run_case("baseline", data=data)["peak_rss_mb"]
            fit = run_case("commfield_fit_map", data=data, n=n_map, k=k, solver="auto")
            rows.append(("commfield fit+map", m, f"{n_map}^2", k, fit, base))
            params = fit["params"]
            if m == sizes[0][0]:
                sp = run_case("commfield_fit_map", data=data, n=n_map, k=k, solver="sparse")
                rows.append(("commfield sparse fit+map", m, f"{n_map}^2", k, sp, base))
            alts = []
            for be in pykrige_backends:
                r = run_case(
                    "pykrige", limit=True, data=data, n=n_map, k=k, params=params, backend=be
                )
                rows.append((f"PyKrige OK {be} (window)", m, f"{n_map}^2", k, r, base))
                alts.append(r)
            g = run_case(
                "gstools",
                limit=True,
                data=data,
                n=n_map,
                params=params,
                n_eval=200 if quick else 400,
            )
            rows.append(("GSTools Simple (global)", m, f"{n_map}^2", m, g, base))
            alts.append(g)
            best = min((a["map_s"] + a.get("setup_s", 0.0) for a in alts if a["ok"]), default=None)
            mine = fit["cond_s"] + fit["map_s"]
            rows.append(
                (
                    "  ratio: fastest alternative / commfield",
                    m,
                    "",
                    "",
                    {"ratio": None if best is None else best / mine},
                    None,
                )
            )
            if m == sizes[-1][0]:
                gm = run_case("commfield_grad_map", data=data, n=n_big, k=k, params=params)
                rows.append(("commfield lambda+grad map", m, f"{n_big}^2", k, gm, base))
                for be in pykrige_backends[:1]:
                    r = run_case(
                        "pykrige", limit=True, data=data, n=n_big, k=k, params=params, backend=be
                    )
                    rows.append((f"PyKrige OK {be} (window, no grad)", m, f"{n_big}^2", k, r, base))
    print(
        f"{'case':48s} {'M':>7s} {'map':>7s} {'k':>6s} {'fit s':>8s} {'map s':>8s} "
        f"{'total s':>8s} {'peak MB':>8s} {'+MB':>7s}  note"
    )
    for name, m, grid, k_, r, base in rows:
        if "ratio" in r:
            ratio = r["ratio"]
            print(
                f"{name:48s} {m:>7} {'':>7s} {'':>6s} "
                + (
                    f"{ratio:8.1f}x  (set-up + map: conditioning + map for commfield)"
                    if ratio
                    else "     n/a  (no alternative ran)"
                )
            )
            continue
        fit_s = r.get("fit_s", r.get("setup_s", float("nan")))
        note = "" if r["ok"] else r["error"]
        if r.get("extrapolated_from"):
            note = f"map time extrapolated from {r['extrapolated_from']} points"
        if r.get("solver"):
            note = f"solver {r['solver']}" + (
                f", taper {r['taper_range']:.2f} m" if r.get("taper_range") else ""
            )
        print(
            f"{name:48s} {m:>7} {grid:>7s} {k_!s:>6s} {fit_s:8.2f} "
            f"{r.get('map_s', float('nan')):8.2f} "
            f"{r['wall_s']:8.2f} {r['peak_rss_mb']:8.0f} {r['peak_rss_mb'] - base:7.0f}  {note}"
        )
    print(
        f"# load average {os.getloadavg()[0]:.1f} at the end; peak MB = the case's own peak "
        "resident set; +MB = above a process that only imported and loaded the data"
    )


# -- accuracy -------------------------------------------------------------------------------
def accuracy(quick: bool) -> None:
    import warnings

    import numpy as np

    import commfield as cf

    warnings.simplefilter("ignore")
    grid = cf.Grid(size=(100.0, 100.0), cell=0.5)
    Q = grid.centers().reshape(-1, 2)
    ks = (16, 32, 64) if quick else (16, 32, 48, 64, 96)
    seeds = (1,) if quick else (1, 2, 3)
    print(
        "# local vs dense kriging, same parameters, 200 x 200 map: max |dmean| / RMS |dmean| (dB)"
        " / max |dstd|/std (%) / max |dlambda|"
    )
    worst: dict[int, list[float]] = {k: [0.0, 0.0, 0.0, 0.0] for k in ks}
    for m in (500, 2000):
        for seed in seeds:
            truth = cf.simulate_channel(
                grid, cf.ChannelParams.paper(), base=BASE, base_height=HEIGHT, seed=seed
            )
            X, y = truth.sample(n=m, seed=seed + 100)
            fitted = cf.ChannelModel(BASE, HEIGHT, solver="dense").fit(X, y).params_
            for label, p in (("fitted", fitted), ("paper", cf.ChannelParams.paper())):
                dense = cf.ChannelModel.from_params(p, X, y, BASE, HEIGHT, solver="dense")
                m0, s0 = dense.predict(Q, return_std=True)
                l0 = dense.connectivity(Q, THRESHOLD)
                cells = []
                for k in ks:
                    local = cf.ChannelModel.from_params(
                        p, X, y, BASE, HEIGHT, solver="local", k_neighbors=k
                    )
                    m1, s1 = local.predict(Q, return_std=True)
                    dm = np.abs(m1 - m0)
                    away = s0 > 1e-3
                    rs = np.max(np.abs(s1[away] / s0[away] - 1)) * 100
                    dl = np.max(np.abs(local.connectivity(Q, THRESHOLD) - l0))
                    row = [dm.max(), np.sqrt(np.mean(dm**2)), rs, dl]
                    worst[k] = [max(a, b) for a, b in zip(worst[k], row)]
                    cells.append(f"k={k}: {row[0]:.3f}/{row[1]:.4f}/{row[2]:.2f}/{row[3]:.3f}")
                print(
                    f"M={m:5d} seed={seed} {label:6s} beta={p.beta:5.1f}  " + "  ".join(cells),
                    flush=True,
                )
    print(
        "worst over all: "
        + "  ".join(f"k={k}: {w[0]:.3f}/{w[1]:.4f}/{w[2]:.2f}/{w[3]:.3f}" for k, w in worst.items())
    )

    print(
        "\n# fits against the truth (paper's channel, seed 1, 200 x 200 map): RMSE of the mean"
        " (dB), 95 % interval coverage, connectivity agreement (lambda >= 0.5 vs truth), and the"
        " difference to the dense path"
    )
    m = 2000
    truth = cf.simulate_channel(
        grid, cf.ChannelParams.paper(), base=BASE, base_height=HEIGHT, seed=1
    )
    X, y = truth.sample(n=m, seed=101)
    t = truth.snr_db.reshape(-1)
    ref = None
    for label, kw in (
        ("dense (M = 2000)", dict(solver="dense")),
        ("local: fit on 1000 + k = 64", dict(solver="local")),
        ("local: fit on 500 + k = 64", dict(solver="local", fit_size=500)),
        ("sparse: tapered fit + k = 64", dict(solver="sparse")),
    ):
        t0 = time.perf_counter()
        model = cf.ChannelModel(BASE, HEIGHT, **kw).fit(X, y)
        dt = time.perf_counter() - t0
        mean, std = model.predict(Q, return_std=True)
        lam = model.connectivity(Q, THRESHOLD)
        if ref is None:
            ref = (mean, std)
        p = model.params_
        print(
            f"{label:30s} zeta2={p.zeta2:6.2f} beta={p.beta:8.1f} omega2={p.omega2:8.2g} "
            f"fit {dt:5.1f} s | RMSE {np.sqrt(np.mean((mean - t) ** 2)):.3f} "
            f"cover {np.mean(np.abs(t - mean) <= 1.96 * std):.3f} "
            f"agree {np.mean((lam >= 0.5) == (t >= THRESHOLD)):.4f} | vs dense: max |dmean| "
            f"{np.max(np.abs(mean - ref[0])):.3f} dB, median |dstd|/std "
            f"{np.median(np.abs(std / ref[1] - 1)) * 100:.1f} %"
            + (f", taper {model.taper_range_:.1f} m" if model.taper_range_ else ""),
            flush=True,
        )

    print("\n# tapered-fit bias against the dense fit (beta = 1.5 m, 40 m x 40 m, 1600 samples)")
    g2 = cf.Grid(size=(40.0, 40.0), cell=0.5)
    tr = cf.simulate_channel(
        g2, cf.ChannelParams(60.0, 2.0, 10.0, 1.5, 0.5), base=BASE, base_height=HEIGHT, seed=31
    )
    X2, y2 = tr.sample(n=1600, seed=32)
    dense = cf.ChannelModel(BASE, HEIGHT, solver="dense").fit(X2, y2)
    pd = dense.params_
    Q2 = g2.centers().reshape(-1, 2)
    m0, s0 = dense.predict(Q2, return_std=True)
    for mult in (5, 10) if quick else (3, 5, 8, 10, 13):
        theta = mult * pd.beta
        sp = cf.ChannelModel(BASE, HEIGHT, solver="sparse", taper_range=theta).fit(X2, y2)
        ps = sp.params_
        m1, s1 = sp.predict(Q2, return_std=True)
        print(
            f"theta = {mult:2d} beta ({theta:5.1f} m): "
            f"zeta2/beta {ps.zeta2 / ps.beta / (pd.zeta2 / pd.beta) - 1:+.0%}, "
            f"omega2 {ps.omega2 / pd.omega2 - 1:+.0%}, "
            f"mean RMS diff {np.sqrt(np.mean((m1 - m0) ** 2)):.3f} dB, "
            f"median std diff {np.median(np.abs(s1 / s0 - 1)):.1%}",
            flush=True,
        )


def threshold(quick: bool) -> None:
    code = textwrap.dedent(
        """
        import time, warnings, resource, json
        import commfield as cf
        warnings.simplefilter("ignore")
        grid = cf.Grid(size=(100.0, 100.0), cell=0.5)
        truth = cf.simulate_channel(
            grid, cf.ChannelParams.paper(), base=(10, 10), base_height=0.5, seed=1
        )
        X, y = truth.sample(n=M, seed=2)
        t0 = time.perf_counter(); c0 = time.process_time()
        model = cf.ChannelModel((10, 10), 0.5, solver=SOLVER).fit(X, y)
        t1 = time.perf_counter(); c1 = time.process_time()
        model.predict_grid(grid)
        t2 = time.perf_counter(); c2 = time.process_time()
        print(json.dumps([t1 - t0, c1 - c0, t2 - t1, c2 - c1,
                          resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024]))
        """
    )
    env = dict(os.environ)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    print("# fit + 200 x 200 map (mean, std), paper's channel: wall s (cpu s)")
    for m in (500, 1000) if quick else (1000, 2000, 3000, 4000):
        cells = []
        for solver in ("dense", "local"):
            out = subprocess.run(
                [sys.executable, "-c", f"M = {m}; SOLVER = {solver!r}\n" + code],
                capture_output=True,
                text=True,
                env=env,
                check=False,
            )
            try:
                fw, fc, pw, pc, rss = json.loads(out.stdout.strip().splitlines()[-1])
                cells.append(
                    f"{solver}: fit {fw:6.1f} ({fc:6.1f}) map {pw:5.1f} ({pc:5.1f}) "
                    f"rss {rss:5.0f} MB"
                )
            except (IndexError, ValueError):
                cells.append(f"{solver}: failed {out.stderr.strip()[-200:]}")
        print(f"M = {m:5d}  " + "   ".join(cells), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="a smoke run: smaller M and maps")
    ap.add_argument("--accuracy", action="store_true", help="measure the approximations' accuracy")
    ap.add_argument("--threshold", action="store_true", help="dense vs local cost by M")
    ap.add_argument(
        "--k", type=int, default=64, help="neighbours for the local methods (default 64)"
    )
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--kwargs", help=argparse.SUPPRESS)
    ap.add_argument("--limit", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.case:
        _child_main(a.case, json.loads(a.kwargs), a.limit)
    elif a.accuracy:
        accuracy(a.quick)
    elif a.threshold:
        threshold(a.quick)
    else:
        scale(a.quick, a.k)


if __name__ == "__main__":
    main()
