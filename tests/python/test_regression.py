"""Today's results: the paper's run, a small sweep and two MLE fits, against their records.

The records were written by ``tests/python/regression/record.py`` (see its docstring);
this recomputes each the same way and compares. A change that is meant to move a result
reruns the script and says so in its commit; any other difference is a regression.

Two comparisons, since the last bits depend on the CPU and the BLAS kernels (record.py,
"Machines"):

- with this machine's own records (``regression/machines/<key>/``, the key naming the CPU
  and the BLAS kernel family), when there are any: exactly, every bit. A seed fixes a run
  bit for bit on one machine with one thread (record.py runs single-threaded).
- with the reference records, always, to tolerances per variable that say what another CPU
  may change (and ``make test`` runs this again with OpenBLAS forced to another kernel
  family, scripts/blas_kernel.py):

  * the channel and its samples (``s``, ``snr_db``, ``sample_snr_db``): ``CHANNEL_RTOL`` of
    their scale; an FFT of the circulant embedding rounds to a few units of 1e-16 per
    level, measured 2e-14 between kernel families;
  * the learned connectivity map ``lambda_bar``: ``LAMBDA_ATOL``; kriging solves with a
    covariance whose nugget sits at its lower bound (omega2 ~ 5e-6 of zeta2), condition
    numbers up to ~1e7, so rounding of u = 1.1e-16 grows to ~1e-9; measured 1e-8;
  * the MLE (``fits.json``, the run's ``fit_*``): the log-likelihood to ``kSameOptimum`` =
    1e-9 of it, within which the optimiser takes two optima as one; each parameter to
    ``SE * sqrt(2 * 1e-9 |ll|)``, how far a parameter may move along its own direction of
    the surface for that change of the log-likelihood (quadratic near the optimum); a
    parameter at a bound (no SE) and the standard errors to ``PARAM_RTOL``. Measured
    between kernel families: parameters 6e-12, log-likelihood 4e-15 relative;
  * the mission: the robots' controller switches (modes, Eq. 12's argmax), and a decision
    whose margin is within the rounding of its inputs goes either way on another CPU;
    from that step on the two runs are different sample paths (the paper's claims,
    test_paper_claims.py, hold on either). So the time series (positions, modes, links,
    mean P) are compared over the first ``MISSION_PREFIX_S`` seconds, positions and mean P
    to ``MISSION_RTOL`` of their scale; the final maps, packet counts and event counts
    only on this machine. Measured with Sandybridge kernels against the AVX-512
    reference: positions within 1e-9 m for 3 s, 1e-7 m for 134 s, 1e-5 m for 263 s, then
    a destination chosen differently at 272.5 s. The sweep's runs last 100 s and its
    metrics are compared to ``RTOL``.

  ``n_evaluations`` (where NLopt stops) differs and is not compared.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("threadpoolctl")

HERE = Path(__file__).resolve().parent / "regression"
_spec = importlib.util.spec_from_file_location("regression_record", HERE / "record.py")
assert _spec is not None and _spec.loader is not None
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

#: Floats of the sweep's reference rows agree to this fraction of their variable's scale.
RTOL = 1e-5
#: The channel and its samples, relative to their scale (module docstring).
CHANNEL_RTOL = 1e-12
#: The learned connectivity map, absolute (a probability).
LAMBDA_ATOL = 1e-6
#: Fit parameters at a bound, and standard errors, relative.
PARAM_RTOL = 1e-6
#: The mission's time series agree over this many seconds, to MISSION_RTOL of their scale.
MISSION_PREFIX_S = 100.0
MISSION_RTOL = 1e-6
_CHANNEL = ("s", "snr_db", "sample_snr_db", "samples")
_SERIES = ("position", "mode", "connected", "mean_P", "mean_P_connected")
#: Where the optimiser stops: it may differ between machines.
_PATH_DEPENDENT = ("n_evaluations",)


def _records() -> list[tuple[Path, bool]]:
    """(directory, exact) pairs: this machine's records if any, and the reference."""
    own = record.machine_dir()
    out = [(own, True)] if (own / "paper_run.nc").exists() else []
    return [*out, (HERE, False)]


def _close(a: Any, b: Any, scale: float | None = None) -> bool:
    """Equal to RTOL of ``scale`` (default |b|) for floats; exactly otherwise."""
    if isinstance(a, str) and a in ("nan", "inf", "-inf"):
        a = float(a)
    if isinstance(b, str) and b in ("nan", "inf", "-inf"):
        b = float(b)
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b) or math.isinf(b):
            return _same(a, b)
        return abs(a - b) <= RTOL * (abs(b) if scale is None else scale) + 1e-300
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, scale) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(
            k.endswith(_PATH_DEPENDENT) or _close(a[k], b[k], scale) for k in a
        )
    return bool(a == b)


def _match(a: Any, b: Any, exact: bool) -> bool:
    return _same(a, b) if exact else _close(a, b)


def _same(a: Any, b: Any) -> bool:
    """Equal, with NaN equal to NaN (recorded as the string 'nan')."""
    if isinstance(a, str) and a in ("nan", "inf", "-inf"):
        a = float(a)
    if isinstance(b, str) and b in ("nan", "inf", "-inf"):
        b = float(b)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return bool(a == b)


def _floats_match(a: Any, b: Any, exact: bool) -> bool:
    if exact:
        return bool(np.array_equal(a, b, equal_nan=True))
    return _scaled_close(a, b, RTOL)


def _ll_tolerance(ll: float) -> float:
    """The optimiser's own resolution in log-likelihood (learning.cpp's kSameOptimum)."""
    return 1e-9 * max(1.0, abs(ll))


def _fit_matches(new: dict[str, Any], old: dict[str, Any]) -> list[str]:
    """The reference fit's tolerances (module docstring); the names of what differs."""
    bad = []
    ll = old["log_likelihood"]
    if abs(new["log_likelihood"] - ll) > _ll_tolerance(ll):
        bad.append(f"log_likelihood {new['log_likelihood']!r} != {ll!r}")
    for k, v in old["params"].items():
        se = old["stderr"].get(k)
        if isinstance(se, float) and math.isfinite(se):
            tol = se * math.sqrt(2 * _ll_tolerance(ll))
        else:
            tol = PARAM_RTOL * abs(v)
        if abs(new["params"][k] - v) > tol:
            bad.append(f"{k} {new['params'][k]!r} != {v!r} (tolerance {tol:.3g})")
    for k, v in old["stderr"].items():
        if not _close_rel(new["stderr"][k], v, PARAM_RTOL):
            bad.append(f"stderr {k} {new['stderr'][k]!r} != {v!r}")
    return bad


def _close_rel(a: Any, b: Any, rtol: float) -> bool:
    """Floats to rtol of |b| (NaN equal to NaN, recorded as 'nan'); others exactly."""
    a = float(a) if a in ("nan", "inf", "-inf") else a
    b = float(b) if b in ("nan", "inf", "-inf") else b
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b) or math.isinf(b):
            return _same(a, b)
        return abs(a - b) <= rtol * abs(b)
    return bool(a == b)


def _scaled_close(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    """a and b to rtol of b's largest magnitude, NaN where b is NaN."""
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return False
    scale = float(np.nanmax(np.abs(b))) if np.isfinite(b).any() else 0.0
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    return bool(np.all((d <= rtol * scale) | (a == b) | np.isnan(b)))


def _paper_run_against_reference(new: xr.Dataset, old: xr.Dataset) -> None:
    """The reference comparison of the paper run (module docstring)."""
    for name in _CHANNEL:
        a, b = np.asarray(new[name].values), np.asarray(old[name].values)
        assert a.shape == b.shape and _scaled_close(a, b, CHANNEL_RTOL), (
            f"{name}: largest difference {np.nanmax(np.abs(a - b))}"
        )
    lam_new, lam_old = new["lambda_bar"].values, old["lambda_bar"].values
    assert np.nanmax(np.abs(lam_new - lam_old)) <= LAMBDA_ATOL, "lambda_bar"
    steps = int(np.searchsorted(old["time"].values, MISSION_PREFIX_S, side="right"))
    assert steps > 100 and new.sizes["time"] >= steps
    for name in _SERIES:
        a = np.asarray(new[name].values[:steps])
        b = np.asarray(old[name].values[:steps])
        if b.dtype.kind == "f":
            assert _scaled_close(a, b, MISSION_RTOL), (
                f"{name} over the first {MISSION_PREFIX_S} s: largest difference "
                f"{np.nanmax(np.abs(a - b))}"
            )
        else:
            first = np.argwhere(a != b)
            assert not first.size, f"{name} differs first at step {first[0][0]}"
    fit_new = {
        "log_likelihood": float(new.attrs["fit_log_likelihood"]),
        "params": {
            k: float(new.attrs[f"fit_{k}"]) for k in ("K_PL", "n_PL", "zeta2", "beta", "omega2")
        },
        "stderr": {},
    }
    fit_old = {
        "log_likelihood": float(old.attrs["fit_log_likelihood"]),
        "params": {
            k: float(old.attrs[f"fit_{k}"]) for k in ("K_PL", "n_PL", "zeta2", "beta", "omega2")
        },
        "stderr": {},
    }
    assert not _fit_matches(fit_new, fit_old)
    path_dependent = ("n_events", "n_decisions", "end_time", "ended_early", "done_time")
    for k, v in old.attrs.items():
        if k.startswith("fit_") and k not in (
            "fit_converged",
            "fit_bounds_binding",
            "fit_warnings",
        ):
            continue
        if k in path_dependent:
            continue
        assert k in new.attrs, k
        assert _same(record._plain(new.attrs[k]), record._plain(v)), (
            f"{k}: {new.attrs[k]!r} != {v!r}"
        )


@pytest.mark.parametrize("exact", [True, False], ids=["this machine", "reference"])
def test_paper_run_is_unchanged(exact: bool) -> None:
    base = [d for d, e in _records() if e == exact]
    if not base:
        pytest.skip(f"no records of this machine ({record.machine_key()}): record.py --machine")
    new = record.paper_dataset()
    with xr.open_dataset(base[0] / "paper_run.nc", engine="h5netcdf") as old:
        old = old.load()
    assert set(new.variables) == set(old.variables)
    for name in old.variables:
        assert new[name].shape == old[name].shape or not exact, name
        assert new[name].dims == old[name].dims, name
    if not exact:
        _paper_run_against_reference(new, old)
        return
    for name in old.variables:
        a, b = np.asarray(new[name].values), np.asarray(old[name].values)
        if a.dtype.kind == "f":
            assert _floats_match(a, b, exact), (
                f"{name}: largest difference {np.nanmax(np.abs(a - b))}"
            )
        else:
            assert np.array_equal(a.astype(b.dtype), b), name
    for k, v in old.attrs.items():
        assert k in new.attrs, k
        nv = new.attrs[k]
        if isinstance(v, np.ndarray) or isinstance(nv, np.ndarray):
            assert (
                _floats_match(np.asarray(nv), np.asarray(v), exact)
                if np.asarray(v).dtype.kind == "f"
                else np.array_equal(np.asarray(nv), np.asarray(v))
            ), k
        else:
            assert _match(record._plain(nv), record._plain(v), exact), f"{k}: {nv!r} != {v!r}"


@pytest.mark.slow
def test_sweep_rows_are_unchanged():
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    new = record.sweep_rows()
    for base, exact in _records():
        old = json.loads((base / "sweep.json").read_text(encoding="utf-8"))
        assert len(new) == len(old) == 6
        for a, b in zip(new, old):
            assert set(a) == set(b), set(a) ^ set(b)
            for k in b:
                assert _match(a[k], b[k], exact), (
                    f"{base.name}: run {b['index']} ({b['strategy']}), {k}: {a[k]!r} != {b[k]!r}"
                )


@pytest.mark.slow
def test_fits_are_unchanged():
    new = json.loads(json.dumps(record.fits()))
    for base, exact in _records():
        old = json.loads((base / "fits.json").read_text(encoding="utf-8"))
        for m in old:
            if exact:
                assert _same(new[m], old[m]), f"{base.name}: M = {m}: {new[m]} != {old[m]}"
            else:
                bad = _fit_matches(new[m], old[m])
                assert not bad, f"reference, M = {m}: {bad}"
