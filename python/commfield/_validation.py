"""Input checking shared by the public API: every failure is a ValueError naming the value."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def as_points(x: Any, name: str = "X") -> NDArray[np.float64]:
    """Return ``x`` as a C-ordered float64 ``(n, 2)`` array of finite positions in metres."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an array of (x, y) positions in metres: {err}") from None
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2) (one x, y row per point), got {a.shape}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite; row {i} is {a[i].tolist()}")
    return np.ascontiguousarray(a)


def as_values(y: Any, n: int | None = None, name: str = "y") -> NDArray[np.float64]:
    """Return ``y`` as a C-ordered float64 1-D array of finite values (of length ``n``)."""
    try:
        a = np.asarray(y, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an array of numbers: {err}") from None
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} has {a.shape[0]} values but {n} positions were given")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite; entry {i} is {a[i]}")
    return np.ascontiguousarray(a)


def as_xy(v: Any, name: str) -> tuple[float, float]:
    """Return a finite (x, y) pair."""
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair of numbers, got {v!r}") from None
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite (x, y) pair, got {v!r}")
    return float(a[0]), float(a[1])


def positive(v: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``v`` as a float, checking it is finite and positive (or non-negative)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    ok = np.isfinite(f) and (f >= 0 if allow_zero else f > 0)
    if not ok:
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a finite {kind} number, got {v!r}")
    return f


def finite(v: Any, name: str) -> float:
    """Return ``v`` as a finite float."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not np.isfinite(f):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return f
