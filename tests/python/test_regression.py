"""Today's results, bit for bit: the paper's run, a small sweep and two MLE fits.

The records were written by ``tests/python/regression/record.py`` (see its docstring);
this recomputes each the same way and compares. A change that is meant to move a result
reruns the script and says so in its commit; any other difference is a regression.

Two comparisons, since the last bits depend on the CPU (record.py, "Machines"):

- with this machine's own records (``regression/machines/<key>/``), when there are any:
  exactly, every bit;
- with the reference records, always: every integer, string and flag exactly, every float
  to ``RTOL`` of its variable's largest magnitude. Between an Intel AVX-512 machine and an AMD
  Zen 3 one the largest difference is 2.2e-7 of a variable's scale (s_hat; the robots'
  positions 7.6e-8), the MLE's parameters differ by 5e-8 relative and its log-likelihood by
  4e-12 relative; ``n_evaluations`` (where NLopt stops) differs and is not compared.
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

#: Floats of the reference records agree to this fraction of their variable's scale.
RTOL = 1e-5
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
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return False
    scale = float(np.nanmax(np.abs(b))) if np.isfinite(b).any() else 0.0
    with np.errstate(invalid="ignore"):
        d = np.abs(a - b)
    return bool(np.all((d <= RTOL * scale) | (a == b) | np.isnan(b)))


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
        a, b = np.asarray(new[name].values), np.asarray(old[name].values)
        assert a.shape == b.shape, name
        assert new[name].dims == old[name].dims, name
        if a.dtype.kind == "f":
            assert _floats_match(a, b, exact), (
                f"{name}: largest difference {np.nanmax(np.abs(a - b))}"
            )
        else:
            assert np.array_equal(a.astype(b.dtype), b), name
    for k, v in old.attrs.items():
        assert k in new.attrs, k
        nv = new.attrs[k]
        if not exact and k.endswith(_PATH_DEPENDENT):
            continue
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
            assert _match(new[m], old[m], exact), f"{base.name}: M = {m}: {new[m]} != {old[m]}"
