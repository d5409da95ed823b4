"""A run's row in a sweep's table: its ids, axis values, record, metrics, timings and curves.

:func:`run_record` turns a finished :class:`commfield.simulation.Run` into the metric,
timing and curve columns (on the worker); :func:`table_row` adds the columns the driver
knows from the :class:`~commfield.sweep.spec.RunSpec` (ids, axis values, the scenario).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .spec import RunSpec, axis_column

__all__ = [
    "CURVE_COLUMNS",
    "FREE_CURVE_COLUMN",
    "ID_COLUMNS",
    "RECORD_COLUMNS",
    "flatten_metrics",
    "run_record",
    "table_row",
]

#: Columns of a row that are not metrics: the run's ids, its record, its Pi(t) curve.
ID_COLUMNS = ("run_id", "index", "seed_index", "seed", "strategy")
RECORD_COLUMNS = ("overrides", "scenario", "commfield_version")
CURVE_COLUMNS = ("curve_time", "curve_mean_P", "curve_mean_P_connected")
#: The curve column of a run among obstacles: Pi(t)/|W_free| at the same times.
FREE_CURVE_COLUMN = "curve_mean_P_free"


def _scalar(x: Any) -> Any:
    """A numpy or Python scalar as a plain bool, int, float or (otherwise) str."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return str(x)


def _nanmean(v: Sequence[float]) -> float:
    """The mean of the finite values (NaN when there are none)."""
    a = np.asarray(v, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def _per_robot_nested(key: str, v: Sequence[Sequence[Any]]) -> dict[str, Any]:
    """A per-robot list of lists: ``key.m<j>.r<k>`` and ``key.m<j>.mean``."""
    out: dict[str, Any] = {}
    n_inner = max(len(x) for x in v)
    for j in range(n_inner):
        col = [float(x[j]) if j < len(x) else math.nan for x in v]
        for k, c in enumerate(col):
            out[f"{key}.m{j}.r{k}"] = c
        out[f"{key}.m{j}.mean"] = _nanmean(col)
    return out


def _per_robot(key: str, v: Sequence[Any]) -> dict[str, Any]:
    """A per-robot list: ``key.r<k>`` and the aggregate ``.count``, ``.total`` or ``.mean``."""
    out: dict[str, Any] = {f"{key}.r{k}": _scalar(x) for k, x in enumerate(v)}
    if all(isinstance(x, (bool, np.bool_)) for x in v):
        out[f"{key}.count"] = int(sum(bool(x) for x in v))
    elif all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in v):
        out[f"{key}.total"] = int(sum(int(x) for x in v))
    else:
        out[f"{key}.mean"] = _nanmean([float(x) for x in v])
    return out


def _time_to_connect_outside(metrics: dict[str, Any]) -> dict[str, float]:
    """``time_to_connect.outside``: over the robots starting outside C, never counting as T."""
    starts = metrics.get("starts_connected")
    ttc = metrics.get("time_to_connect")
    if starts is None or ttc is None:
        return {}
    T = float(metrics.get("T", math.nan))
    outside = [T if math.isnan(float(t)) else float(t) for s, t in zip(starts, ttc) if not s]
    return {"time_to_connect.outside": float(np.mean(outside)) if outside else math.nan}


def flatten_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Flat columns from :func:`commfield.metrics.compute`.

    A scalar keeps its name. A per-robot list ``key`` gives ``key.r0``, ``key.r1``, ...
    and an aggregate: ``key.mean`` (NaN-ignoring mean) for numbers, ``key.total`` for
    integer counts, ``key.count`` for flags. A per-robot list of lists (``mode_share``)
    gives ``key.m<j>.r<k>`` and ``key.m<j>.mean``. Added: ``time_to_connect.outside``,
    the mean time to first connection of the robots that start outside C, a robot that
    never connects counting as T (NaN when all start inside).
    """
    out: dict[str, Any] = {}
    for key, v in metrics.items():
        if not isinstance(v, (list, tuple)):
            out[key] = _scalar(v)
        elif v and all(isinstance(x, (list, tuple)) for x in v):
            out.update(_per_robot_nested(key, v))
        else:
            out.update(_per_robot(key, v))
    out.update(_time_to_connect_outside(metrics))
    return out


def _curve(ds: Any, points: int) -> dict[str, list[float]]:
    """Pi(t)/|W| and the mean P over C at about ``points`` evenly spaced recorded times (and,
    among obstacles, Pi(t)/|W_free|: :data:`FREE_CURVE_COLUMN`)."""
    t = np.asarray(ds["time"].values, dtype=np.float64)
    idx = np.unique(np.linspace(0, len(t) - 1, min(points, len(t))).round().astype(np.int64))
    out = {
        "curve_time": t[idx].tolist(),
        "curve_mean_P": np.asarray(ds["mean_P"].values, dtype=np.float64)[idx].tolist(),
        "curve_mean_P_connected": np.asarray(ds["mean_P_connected"].values, dtype=np.float64)[
            idx
        ].tolist(),
    }
    if "mean_P_free" in ds:
        out[FREE_CURVE_COLUMN] = np.asarray(ds["mean_P_free"].values, dtype=np.float64)[
            idx
        ].tolist()
    return out


def run_record(run: Any, curve_points: int = 101) -> dict[str, Any]:
    """The metric, timing and curve columns of a finished run's row."""
    row = flatten_metrics(run.metrics())
    a = run.dataset.attrs
    row["loop_seconds"] = float(a.get("loop_seconds", math.nan))
    row["online_updates"] = int(a.get("online_updates", 0))
    row["online_compute_seconds"] = float(a.get("online_compute_seconds", math.nan))
    row["online_wait_seconds"] = float(a.get("online_wait_seconds", math.nan))
    row.update(_curve(run.dataset, curve_points))
    return row


def table_row(spec_run: RunSpec, result: dict[str, Any]) -> dict[str, Any]:
    """The whole row of a run: ids, axis values, overrides and scenario, then its results."""
    row: dict[str, Any] = {
        "run_id": spec_run.run_id,
        "index": spec_run.index,
        "seed_index": spec_run.seed_index,
        "seed": spec_run.seed,
        "strategy": spec_run.strategy,
    }
    for k, v in spec_run.values.items():
        row[k] = axis_column(v)
    row["overrides"] = json.dumps(list(spec_run.overrides))
    row["scenario"] = spec_run.scenario.to_toml(comments=False)
    for k, v in result.items():
        if k != "run_id":
            row[k] = v
    return row
