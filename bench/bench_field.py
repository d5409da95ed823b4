"""Exact shadowing fields on up to 10^6 cells: time and peak memory against GSTools RandMeth.

Not a test. Every case runs in its own subprocess and reports its peak resident memory
(``getrusage(RUSAGE_SELF).ru_maxrss`` at its end, so the numbers include what NumPy,
SciPy and GSTools allocate outside Python's tracing).

    python bench/bench_field.py            # the hard case and the paper grid
    python bench/bench_field.py --quick    # a smoke run (500 x 500 cells)
    python bench/bench_field.py --no-before  # skip the pre-cut-off code (15 s, 3.6 GB)

Cases, covariance ``zeta2 exp(-h / beta)`` with zeta2 = 20 dB^2, beta = 50 m, on
100 m x 100 m:

* "hard": 1000 x 1000 cells of 0.1 m (the paper's channel at 0.1 m cells, beta = half the
  side); "paper": the paper's 200 x 200 grid of 0.5 m.
* commfield ``shadowing_field`` (method "auto": the cut-off embedding on the hard case, the
  classic one -- today's draws -- on the paper grid): the first draw (with the embedding's
  eigenvalues) and cached draws (median of 5), and ``shadowing_fields(n=4)`` per field.
* "before": the code this module replaced, verbatim (classic embedding, padding doubled
  from 2 until non-negative, eigenvalues recomputed each call, one thread).
* GSTools ``SRF(Exponential(dim=2, var=20, len_scale=50))``, its default RandMeth with the
  default ``mode_no`` (1000), ``srf.structured([x, y])`` on the same cell centres: the first
  call and a second one with a new seed (the ratios use the faster of the two).

Ratios are printed from the same run: GSTools / commfield (first to first, best GSTools
call to commfield's cached draw), and before / commfield. FFT threads: commfield uses all
cores (``workers=-1``); GSTools its OpenMP default (all cores).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

ZETA2 = 20.0
BETA = 50.0
CASES = {"hard": (100.0, 0.1), "paper": (100.0, 0.5), "quick": (100.0, 0.2)}


def _peak_rss_mb() -> float:
    # VmHWM: this process's own peak. getrusage's ru_maxrss keeps the parent's resident set
    # at the fork, so a case launched from a large process would report the parent's size.
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


# -- the cases, each run as `python bench_field.py --case NAME --kwargs JSON` ----------------
def case_baseline() -> dict:
    import numpy as np  # noqa: F401
    import scipy.fft  # noqa: F401

    import commfield  # noqa: F401

    return {}


def case_commfield(side: float, cell: float) -> dict:
    import numpy as np

    import commfield as cf
    from commfield import shadowing

    grid = cf.Grid(size=(side, side), cell=cell)
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    f = cf.shadowing_field(grid, ZETA2, BETA, rng)
    first = time.perf_counter() - t0
    cached = []
    for _ in range(5):
        t0 = time.perf_counter()
        f = cf.shadowing_field(grid, ZETA2, BETA, rng)
        cached.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    cf.shadowing_fields(grid, ZETA2, BETA, rng, 4)
    per_field = (time.perf_counter() - t0) / 4
    emb = shadowing._embedding(grid.shape, grid.cell, ZETA2, BETA)
    return {
        "first_s": first,
        "cached_s": sorted(cached)[2],
        "fields4_per_field_s": per_field,
        "method": emb.method,
        "torus": list(emb.torus),
        "exponent": emb.exponent,
        "min_eig_ratio": emb.min_ratio,
        "var": float(f.var()),
    }


def _before_field(grid, zeta2, beta, rng, max_padding=16):  # type: ignore[no-untyped-def]
    """The pre-cut-off ``commfield.channel.shadowing_field``, verbatim (minus validation)."""
    import numpy as np
    import scipy.fft

    def eig(shape, cell, zeta2, beta, pad):  # type: ignore[no-untyped-def]
        m = [scipy.fft.next_fast_len(pad * n) for n in shape]
        lag = [cell * np.minimum(np.arange(k), k - np.arange(k)) for k in m]
        h = np.hypot(lag[0][:, None], lag[1][None, :])
        return np.asarray(scipy.fft.fft2(zeta2 * np.exp(-h / beta)).real)

    pad = 2
    while True:
        lam = eig(grid.shape, grid.cell, zeta2, beta, pad)
        if lam.min() >= -1e-10 * lam.max():
            break
        if pad * 2 > max_padding:
            raise ValueError("not non-negative definite")
        pad *= 2
    lam = np.clip(lam, 0.0, None)
    noise = rng.standard_normal(lam.shape) + 1j * rng.standard_normal(lam.shape)
    field = scipy.fft.fft2(np.sqrt(lam / lam.size) * noise)
    nx, ny = grid.shape
    return np.ascontiguousarray(field.real[:nx, :ny]), pad


def case_before(side: float, cell: float) -> dict:
    import numpy as np

    import commfield as cf

    grid = cf.Grid(size=(side, side), cell=cell)
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    f, pad = _before_field(grid, ZETA2, BETA, rng)
    first = time.perf_counter() - t0
    # Bit for bit what "auto" draws wherever it keeps the classic embedding:
    same = bool(np.array_equal(f, cf.shadowing_field(grid, ZETA2, BETA, np.random.default_rng(1))))
    return {"first_s": first, "padding": pad, "same_as_auto": same}


def case_gstools(side: float, cell: float) -> dict:
    import gstools as gs
    import numpy as np

    n = round(side / cell)
    x = (np.arange(n) + 0.5) * cell
    model = gs.Exponential(dim=2, var=ZETA2, len_scale=BETA)
    srf = gs.SRF(model, seed=1)
    t0 = time.perf_counter()
    f = srf.structured([x, x])
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    srf.structured([x, x], seed=2)
    second = time.perf_counter() - t0
    return {
        "first_s": first,
        "second_s": second,
        "best_s": min(first, second),
        "mode_no": srf.generator.mode_no,
        "var": float(np.var(f)),
        "gstools": gs.__version__,
    }


def _child_main(name: str, kwargs: dict) -> None:
    t0 = time.perf_counter()
    try:
        out = {"ok": True, **globals()[f"case_{name}"](**kwargs)}
    except Exception as err:
        out = {"ok": False, "error": f"{type(err).__name__}: {err}"}
    out["wall_s"] = time.perf_counter() - t0
    out["peak_rss_mb"] = _peak_rss_mb()
    print("RESULT " + json.dumps(out), flush=True)


def run_case(name: str, **kwargs: float) -> dict:
    env = dict(os.environ)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    cmd = [sys.executable, __file__, "--case", name, "--kwargs", json.dumps(kwargs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])  # type: ignore[no-any-return]
    return {"ok": False, "error": f"exit {proc.returncode}: {proc.stderr.strip()[-300:]}"}


# -- the table ------------------------------------------------------------------------------
def _row(task: str, r: dict, t: str, note: str = "") -> str:
    if not r.get("ok"):
        return f"| {task} | failed: {r.get('error', '?')} | | | |"
    return f"| {task} | {r[t]:.3f} | {r['peak_rss_mb']:.0f} | {note} |"


def table(cases: list[str], before: bool) -> None:
    print(f"# bench_field: load average {os.getloadavg()[0]:.2f} at start, {os.cpu_count()} cores")
    base = run_case("baseline")
    print(f"# baseline (numpy + scipy + commfield imported): {base.get('peak_rss_mb', 0):.0f} MB")
    for name in cases:
        side, cell = CASES[name]
        n = round(side / cell)
        print(f"\n## {name}: {n} x {n} cells of {cell} m, beta = {BETA} m, zeta2 = {ZETA2}")
        print("| task | time (s) | peak RSS (MB) | note |\n|---|---|---|---|")
        cf = run_case("commfield", side=side, cell=cell)
        gs = run_case("gstools", side=side, cell=cell)
        bf = run_case("before", side=side, cell=cell) if before else {"ok": False}
        emb = f"{cf.get('method')} {cf.get('torus')} a={cf.get('exponent')}" if cf["ok"] else ""
        print(_row("commfield first draw (with eigenvalues)", cf, "first_s", emb))
        print(_row("commfield cached draw (median of 5)", cf, "cached_s"))
        print(_row("commfield shadowing_fields(n=4), per field", cf, "fields4_per_field_s"))
        if before:
            note = f"padding {bf.get('padding')}x; auto == before: {bf.get('same_as_auto')}"
            print(_row("before (classic, eigenvalues per call)", bf, "first_s", note))
        print(_row("GSTools RandMeth first call", gs, "first_s", f"mode_no {gs.get('mode_no')}"))
        print(_row("GSTools RandMeth second call (new seed)", gs, "second_s"))
        if cf["ok"] and gs["ok"]:
            print(
                f"\nratios: GSTools / commfield first {gs['first_s'] / cf['first_s']:.1f}x, "
                f"GSTools best / commfield cached {gs['best_s'] / cf['cached_s']:.1f}x, "
                f"GSTools best / commfield per field of 4 "
                f"{gs['best_s'] / cf['fields4_per_field_s']:.1f}x; peak memory "
                f"{cf['peak_rss_mb']:.0f} MB vs {gs['peak_rss_mb']:.0f} MB"
            )
        if before and cf["ok"] and bf.get("ok"):
            print(
                f"before / commfield: first {bf['first_s'] / cf['first_s']:.1f}x, "
                f"cached {bf['first_s'] / cf['cached_s']:.1f}x; peak memory "
                f"{bf['peak_rss_mb']:.0f} MB -> {cf['peak_rss_mb']:.0f} MB"
            )
    print(f"\n# load average {os.getloadavg()[0]:.2f} at the end")


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="a smoke run: 500 x 500 cells")
    ap.add_argument("--no-before", action="store_true", help="skip the pre-cut-off code")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    ap.add_argument("--kwargs", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.case:
        _child_main(a.case, json.loads(a.kwargs or "{}"))
    else:
        table(["quick"] if a.quick else ["hard", "paper"], before=not a.no_before)


if __name__ == "__main__":
    main()
