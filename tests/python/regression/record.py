"""Records today's results so that a change can be checked against them bit for bit.

    python tests/python/regression/record.py --machine     # this machine's records
    python tests/python/regression/record.py --reference   # the reference (see Machines)

Three records, each computed with one BLAS/OpenMP thread (results with more than 500
samples depend in their last bits on the thread count):

- ``paper_run.nc``: the Dataset of the paper's run (``commfield run``, seed 0), every
  variable and attribute except wall-clock times;
- ``sweep.json``: the rows of a sweep of 2 strategies x 3 channel realisations of a
  small variant of the paper's scenario (every metric column, wall times left out);
- ``fits.json``: the fitted parameters, log-likelihood and standard errors of the MLE at
  M = 200 and M = 2 000 samples of the paper's channel.

``test_regression.py`` recomputes each and compares them exactly. Rerun this script only
when a change is *meant* to move a result, and say so in the commit.

Machines. The compiled core is built for the machine's CPU (``-march=native``) and OpenBLAS
picks its kernels at run time, so the last bits of a result depend on the CPU: the same code
gives the same bits on one machine, not across machines. The records in this directory are the
*reference* (written on the first machine; a CPU whose record is not here compares with them
to the tolerances of ``test_regression.py``). ``python record.py --machine`` writes this
machine's own records under ``machines/<key>/`` (``key`` from :func:`machine`: the CPU model,
its vector extensions and the BLAS kernel set), against which the test then compares bit for
bit. Re-record every machine's records when a change is meant to move a result.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent

SWEEP = """
name = "regression"
root_seed = 5
curve_points = 11

[base]
[base.workspace]
size = [50.0, 50.0]
[base.channel]
beta = 15.0
[base.learning]
sample_fraction = 0.01
[base.robots]
start = [[12.0, 12.0], [45.0, 45.0]]

[set]
"run.T" = 100.0

[axes]
seeds = 3
strategies = ["aware", "oblivious"]
"""

# Columns that measure wall-clock time (or depend on the machine) rather than results.
_TIMING = ("seconds", "commfield_version")


def _timing(name: str) -> bool:
    return any(t in name for t in _TIMING)


def paper_dataset() -> Any:
    """The paper run's Dataset without wall-clock attributes."""
    from threadpoolctl import threadpool_limits

    import commfield as cf

    with threadpool_limits(limits=1):
        ds = cf.run(cf.Scenario.paper()).dataset
    for k in [k for k in ds.attrs if _timing(k)]:
        del ds.attrs[k]
    for name in list(ds.variables):
        if _timing(str(name)):
            ds = ds.drop_vars(name)
    return ds


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating, float)):
        f = float(v)
        return repr(f) if not math.isfinite(f) else f
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_plain(x) for x in v]
    return v


def sweep_rows() -> list[dict[str, Any]]:
    """The sweep's rows (run order), timing columns left out; floats as JSON numbers."""
    from commfield.sweep import run_sweep

    with tempfile.TemporaryDirectory() as out:
        table = run_sweep(SWEEP, out, workers=1, progress=False, summary=False, log=None)
        df = table.to_pandas().sort_values("index")
    rows = []
    for rec in df.to_dict(orient="records"):
        rows.append({k: _plain(v) for k, v in rec.items() if not _timing(k)})
    return rows


def fits() -> dict[str, Any]:
    """MLE fits at M = 200 and 2 000 of the paper's channel (seed 1, samples seed 2)."""
    import warnings

    from threadpoolctl import threadpool_limits

    import commfield as cf

    grid = cf.Grid(size=(100.0, 100.0), cell=0.5)
    truth = cf.simulate_channel(
        grid, cf.ChannelParams.paper(), base=(10.0, 10.0), base_height=0.5, seed=1
    )
    out: dict[str, Any] = {}
    for m in (200, 2000):
        X, y = truth.sample(n=m, seed=2)
        with threadpool_limits(limits=1), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = cf.ChannelModel(base=(10.0, 10.0), base_height=0.5, method="mle").fit(X, y)
        rep = model.report_
        p = model.params_
        out[str(m)] = {
            "params": {
                k: float(getattr(p, k)) for k in ("K_PL", "n_PL", "zeta2", "beta", "omega2")
            },
            "log_likelihood": float(rep.log_likelihood),
            "n_evaluations": int(rep.n_evaluations),
            "stderr": {k: _plain(v) for k, v in rep.stderr.items()},
        }
    return out


_ISA = ("avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl", "neon", "asimd", "sve")


def machine() -> dict[str, Any]:
    """What decides the last bits: the CPU model, its vector extensions, the BLAS kernels."""
    import scipy.linalg  # noqa: F401  (loads every BLAS the records use, so that the
    from threadpoolctl import threadpool_info  # key does not depend on what ran before)

    import commfield  # noqa: F401

    model, flags = "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            key, _, value = line.partition(":")
            key = key.strip().lower()
            if key in ("model name", "cpu model") and model == "unknown":
                model = value.strip()
            elif key in ("flags", "features") and not flags:
                flags = set(value.split())
    except OSError:
        pass
    blas = sorted(
        {
            f"{i.get('internal_api')}:{i.get('architecture')}"
            for i in threadpool_info()
            if i.get("user_api") == "blas"
        }
    )
    return {"cpu": model, "isa": sorted(flags.intersection(_ISA)), "blas": blas}


def machine_key(info: dict[str, Any] | None = None) -> str:
    text = json.dumps(machine() if info is None else info, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def machine_dir() -> Path:
    """Where this machine's own records are (they may not exist)."""
    return HERE / "machines" / machine_key()


def write(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    ds = paper_dataset()
    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars if ds[v].dtype.kind in "fiub"}
    ds.to_netcdf(out / "paper_run.nc", engine="h5netcdf", encoding=enc)
    (out / "sweep.json").write_text(json.dumps(sweep_rows(), indent=0) + "\n", encoding="utf-8")
    (out / "fits.json").write_text(json.dumps(fits(), indent=1) + "\n", encoding="utf-8")
    names = ["paper_run.nc", "sweep.json", "fits.json"]
    if out != HERE:
        (out / "machine.json").write_text(json.dumps(machine(), indent=1) + "\n", encoding="utf-8")
        names.append("machine.json")
    print("wrote", *(out / n for n in names), file=sys.stderr)


def main() -> None:
    if sys.argv[1:] == ["--machine"]:
        write(machine_dir())
    elif sys.argv[1:] == ["--reference"]:
        write(HERE)
    else:
        sys.exit("usage: record.py [--reference | --machine]")


if __name__ == "__main__":
    main()
