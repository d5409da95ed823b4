"""Figures of merit of a run, from its Dataset (``Run.dataset`` or a loaded run file).

Time shares are shares of the recorded history rows (every ``run.record_every`` steps,
the initial state included); a row's ``mode`` and ``connected`` describe the step that
ended at its time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["compute", "format_table", "free_metrics", "mode_switches"]


def _per_robot(a: np.ndarray) -> list[float]:
    return [float(v) for v in a]


def mode_switches(mode: np.ndarray) -> np.ndarray:
    """Number of mode changes of each robot in a ``(time, robot)`` mode history."""
    m = np.asarray(mode)
    return (m[1:] != m[:-1]).sum(axis=0) if m.shape[0] > 1 else np.zeros(m.shape[1], dtype=np.int64)


def _planner_maps(ds: Any, n: int) -> list[Any]:
    if "lambda_bar_learned" in ds:
        maps = np.asarray(ds["lambda_bar_learned"].transpose("robot", "x", "y").values)
        return [maps[k] for k in range(n)]
    return [np.asarray(ds["lambda_bar"].transpose("x", "y").values)] * n


def compute(ds: Any) -> dict[str, Any]:
    """Metrics of a run.

    Returns a dict; per-robot entries are lists indexed by robot:

    - ``connected_share``: share of time each robot's packets reach the fusion center;
    - ``connected_share_mode1``: the same over the time it spends in mode 1 (NaN if never);
    - ``starts_connected``: whether each robot starts inside C;
    - ``time_to_connect`` (s): first time each robot is connected (0 for one starting
      inside C, NaN if never) - for a robot starting outside C, the time until it first
      connects;
    - ``mode_share``: per robot, the share of time in modes 0, 1, 2, 3;
    - ``mode_switches``: number of mode changes per robot;
    - ``packets``: packets delivered per robot;
    - ``explored_share_C``: share of the true connected region C with P < Pbar at T;
    - ``explored_share_W``: the same over the whole workspace;
    - ``rmse_C``: RMSE of s_hat against s over C at T;
    - ``Pi_T``: Pi(T) = integral of P over W at T (field units^2 m^2);
    - ``mean_P_T`` (Pi(T)/|W|) and ``mean_P_connected_T`` (mean of P over C) at T;
    - ``T`` (s), ``C_share`` (|C| / |W|);
    - ``lambda_agreement``: per robot, the share of cells where its channel model's
      lambda-bar at T (its last online update, else the initial map) predicts the true
      connectivity (lambda-bar >= 0.5 iff in C).

    A run with obstacles (``obstacle_height`` in the Dataset) adds the per-cell metrics over
    the free cells W_free (``obstacle_height == 0``; :func:`free_metrics`).
    """
    conn = np.asarray(ds["connected"].transpose("time", "robot").values).astype(bool)
    mode = np.asarray(ds["mode"].transpose("time", "robot").values).astype(np.int64)
    t = np.asarray(ds["time"].values, dtype=np.float64)
    n = conn.shape[1]
    th = float(ds.attrs["threshold"])
    pbar = float(ds.attrs["Pbar"])
    snr = np.asarray(ds["snr_db"].transpose("x", "y").values)
    P = np.asarray(ds["P"].transpose("x", "y").values)
    C = snr >= th
    x = np.asarray(ds["x"].values)
    y = np.asarray(ds["y"].values)
    hx = float(x[1] - x[0]) if x.size > 1 else float(ds.attrs.get("cell", 1.0))
    hy = float(y[1] - y[0]) if y.size > 1 else hx

    in1 = mode == 1
    with np.errstate(invalid="ignore", divide="ignore"):
        share1 = np.where(in1.sum(0) > 0, (conn & in1).sum(0) / np.maximum(in1.sum(0), 1), np.nan)
    first = [float(t[np.argmax(conn[:, k])]) if conn[:, k].any() else math.nan for k in range(n)]
    mode_share = [[float(np.mean(mode[:, k] == m)) for m in range(4)] for k in range(n)]
    err = np.asarray(ds["s_hat"].transpose("x", "y").values) - np.asarray(
        ds["s"].transpose("x", "y").values
    )
    out: dict[str, Any] = {
        "T": float(t[-1]),
        "connected_share": _per_robot(conn.mean(axis=0)),
        "connected_share_mode1": _per_robot(share1),
        "starts_connected": [bool(v) for v in conn[0]],
        "time_to_connect": first,
        "mode_share": mode_share,
        "mode_switches": [int(v) for v in mode_switches(mode)],
        "packets": [int(v) for v in np.asarray(ds["packets"].values)],
        "C_share": float(C.mean()),
        "explored_share_C": float(np.mean(P[C] < pbar)) if C.any() else math.nan,
        "explored_share_W": float(np.mean(P < pbar)),
        "rmse_C": float(np.sqrt(np.mean(err[C] ** 2))) if C.any() else math.nan,
        "Pi_T": float(P.sum() * hx * hy),
        "mean_P_T": float(np.asarray(ds["mean_P"].values)[-1]),
        "mean_P_connected_T": float(np.asarray(ds["mean_P_connected"].values)[-1]),
        "lambda_agreement": [float(np.mean((lam >= 0.5) == C)) for lam in _planner_maps(ds, n)],
    }
    if "obstacle_height" in ds:
        out.update(free_metrics(ds))
    return out


def free_metrics(ds: Any) -> dict[str, Any]:
    """The per-cell metrics over the free cells W_free (``obstacle_height == 0``) of a run
    among obstacles (``{}`` without ``obstacle_height``):

    - ``free_share``: |W_free| / |W|;
    - ``mean_P_free_T``: Pi(T) / |W_free|, the mean of the final P over W_free;
    - ``mean_P_free_avg``: the time average over [0, T] of Pi(t) / |W_free| (the recorded
      ``mean_P_free``, trapezoids between the recorded rows, held at its last value from
      an early end to T): the area under the curve over T, lower when the estimate improves
      sooner (NaN without ``mean_P_free``);
    - ``C_share_free``: |C n W_free| / |W_free|;
    - ``explored_share_free``, ``explored_share_C_free``: share of W_free, of C n W_free,
      with P < Pbar at T;
    - ``mean_P_connected_free_T``, ``rmse_C_free``: mean P and RMSE of s_hat over C n W_free;
    - ``lambda_agreement_free``: per robot, ``lambda_agreement`` over W_free;
    - ``positions_in_obstacles``: recorded robot positions (rows x robots) in a cell with an
      obstacle (should be 0: the robots move around them).
    """
    if "obstacle_height" not in ds:
        return {}
    free = np.asarray(ds["obstacle_height"].transpose("x", "y").values) == 0.0
    n = int(ds.sizes["robot"])
    th = float(ds.attrs["threshold"])
    pbar = float(ds.attrs["Pbar"])
    P = np.asarray(ds["P"].transpose("x", "y").values)[free]
    C = (np.asarray(ds["snr_db"].transpose("x", "y").values) >= th)[free]
    err = (
        np.asarray(ds["s_hat"].transpose("x", "y").values)
        - np.asarray(ds["s"].transpose("x", "y").values)
    )[free]
    any_c = bool(C.any())
    return {
        "free_share": float(free.mean()),
        "mean_P_free_T": float(P.mean()) if P.size else math.nan,
        "mean_P_free_avg": _time_average(ds, "mean_P_free"),
        "C_share_free": float(C.mean()) if P.size else math.nan,
        "explored_share_free": float(np.mean(P < pbar)) if P.size else math.nan,
        "explored_share_C_free": float(np.mean(P[C] < pbar)) if any_c else math.nan,
        "mean_P_connected_free_T": float(P[C].mean()) if any_c else math.nan,
        "rmse_C_free": float(np.sqrt(np.mean(err[C] ** 2))) if any_c else math.nan,
        "lambda_agreement_free": [
            float(np.mean((lam[free] >= 0.5) == C)) for lam in _planner_maps(ds, n)
        ],
        "positions_in_obstacles": _positions_in_obstacles(ds, free),
    }


def _time_average(ds: Any, name: str) -> float:
    """The mean over [0, T] of a recorded series (trapezoids; its last value held to T)."""
    if name not in ds:
        return math.nan
    v = np.asarray(ds[name].values, dtype=np.float64)
    t = np.asarray(ds["time"].values, dtype=np.float64)
    T = float(ds.attrs.get("T", t[-1]))
    if T <= 0.0 or not np.isfinite(v).all():
        return math.nan
    if t[-1] < T:
        t, v = np.append(t, T), np.append(v, v[-1])
    return float(np.trapezoid(v, t) / T)


def _positions_in_obstacles(ds: Any, free: np.ndarray) -> int:
    """How many recorded (row, robot) positions lie in a cell that is not free."""
    x = np.asarray(ds["x"].values, dtype=np.float64)
    y = np.asarray(ds["y"].values, dtype=np.float64)
    h = float(x[1] - x[0]) if x.size > 1 else float(ds.attrs.get("cell", 1.0))
    pos = np.asarray(ds["position"].transpose("time", "robot", "xy").values).reshape(-1, 2)
    i = np.clip(np.floor((pos[:, 0] - (x[0] - h / 2)) / h).astype(np.int64), 0, x.size - 1)
    j = np.clip(np.floor((pos[:, 1] - (y[0] - h / 2)) / h).astype(np.int64), 0, y.size - 1)
    return int(np.count_nonzero(~free[i, j]))


_LABELS = {
    "T": ("operation time T", "s"),
    "connected_share": ("share of time connected", ""),
    "connected_share_mode1": ("share of mode-1 time connected", ""),
    "starts_connected": ("starts inside C", ""),
    "time_to_connect": ("time to first connection", "s"),
    "mode_share": ("time share in modes 0/1/2/3", ""),
    "mode_switches": ("mode switches", ""),
    "packets": ("packets delivered", ""),
    "C_share": ("connected region |C| / |W|", ""),
    "explored_share_C": ("share of C explored (P < Pbar)", ""),
    "explored_share_W": ("share of W explored (P < Pbar)", ""),
    "rmse_C": ("RMSE of s_hat over C", ""),
    "Pi_T": ("Pi(T) = integral of P over W", "m^2"),
    "mean_P_T": ("Pi(T) / |W|", ""),
    "mean_P_connected_T": ("mean P over C at T", ""),
    "lambda_agreement": ("lambda-bar >= 0.5 agrees with C at T", ""),
    "free_share": ("free cells |W_free| / |W|", ""),
    "mean_P_free_T": ("Pi(T) / |W_free|", ""),
    "mean_P_free_avg": ("time average of Pi(t) / |W_free| over [0, T]", ""),
    "C_share_free": ("|C n W_free| / |W_free|", ""),
    "explored_share_free": ("share of W_free explored (P < Pbar)", ""),
    "explored_share_C_free": ("share of C n W_free explored", ""),
    "mean_P_connected_free_T": ("mean P over C n W_free at T", ""),
    "rmse_C_free": ("RMSE of s_hat over C n W_free", ""),
    "lambda_agreement_free": ("lambda-bar >= 0.5 agrees with C over W_free", ""),
    "positions_in_obstacles": ("recorded robot positions in obstacles", ""),
}


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "-" if math.isnan(v) else f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "/".join(_fmt(x) for x in v)
    return str(v)


def format_table(metrics: dict[str, Any]) -> str:
    """A plain-text table: scalars in one column, per-robot values one column per robot."""
    n = max((len(v) for v in metrics.values() if isinstance(v, list)), default=0)
    rows = [("metric", "unit", "run" if n == 0 else "all", *[f"robot {k + 1}" for k in range(n)])]
    for key, v in metrics.items():
        label, unit = _LABELS.get(key, (key, ""))
        if isinstance(v, list):
            rows.append((label, unit, "", *[_fmt(x) for x in v]))
        else:
            rows.append((label, unit, _fmt(v), *([""] * n)))
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = []
    for i, r in enumerate(rows):
        lines.append(
            "  ".join(
                cell.ljust(w) if c < 2 else cell.rjust(w)
                for c, (cell, w) in enumerate(zip(r, widths))
            ).rstrip()
        )
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
