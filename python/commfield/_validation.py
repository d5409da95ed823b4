"""Input checking shared by the public API: every failure is a ValueError naming the value."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: The largest integer the compiled core takes (a C++ ``int``).
INT_MAX = 2**31 - 1


def _not_a_number(v: Any) -> bool:
    """True for values that ``float()`` would accept but that are not real numbers here:
    strings, bytes, booleans and complex numbers."""
    return isinstance(v, (str, bytes, bool, np.bool_, complex, np.complexfloating)) or not (
        isinstance(v, (numbers.Real, np.generic)) or hasattr(v, "__float__")
    )


def _numeric_array(x: Any, name: str, what: str) -> NDArray[np.float64]:
    """``x`` as a float64 array, refusing complex, boolean and string entries (which numpy
    would cast silently) with a ValueError that names ``name``."""
    if isinstance(x, (str, bytes)):
        raise ValueError(f"{name} must be {what}, got the string {x!r}")
    if type(x).__module__.startswith("scipy.sparse"):
        raise ValueError(
            f"{name} is a scipy sparse matrix: sparse input is not supported, pass {what} "
            "as a dense array"
        )
    raw = x if isinstance(x, np.ndarray) else None
    if raw is None:
        try:
            raw = np.asarray(x)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{name} must be {what}: {err}") from None
    kind = raw.dtype.kind
    if kind == "O" and raw.ndim and raw.size:
        bad = [v for v in raw.ravel() if _not_a_number(v)]
        if bad:
            raise ValueError(
                f"{name} must be {what}; it holds {bad[0]!r} ({type(bad[0]).__name__})"
            )
    elif kind == "c":
        raise ValueError(f"{name} must be {what} (real numbers): Complex data not supported")
    elif kind in "bUSVMm":
        kinds = {
            "b": "boolean",
            "U": "string",
            "S": "bytes",
            "V": "structured",
            "M": "datetime",
            "m": "timedelta",
        }
        raise ValueError(f"{name} must be {what} (real numbers), got a {kinds[kind]} array")
    try:
        return np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be {what}: {err}") from None


def _check_list_entries(x: Any, name: str, what: str) -> None:
    """Refuse booleans and strings hidden in a (nested) list or tuple, which numpy would
    turn into numbers along with the rest."""
    if isinstance(x, (list, tuple)):
        try:
            obj = np.asarray(x, dtype=object)
        except (TypeError, ValueError):
            return
        bad = [v for v in obj.ravel() if _not_a_number(v)]
        if bad:
            raise ValueError(
                f"{name} must be {what}; it holds {bad[0]!r} ({type(bad[0]).__name__})"
            )


def as_points(x: Any, name: str = "X") -> NDArray[np.float64]:
    """Return ``x`` as a C-ordered float64 ``(n, 2)`` array of finite positions in metres."""
    what = "an array of (x, y) positions in metres"
    _check_list_entries(x, name, what)
    a = _numeric_array(x, name, what)
    # Finiteness first for any 2-D array, whatever its width (as scikit-learn's callers
    # expect); other shapes get the shape message.
    if a.ndim == 2 and a.shape[0] and a.shape[1]:
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{name} must be finite; row {i} is {a[i].tolist()} (NaN and inf are not allowed)"
            )
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2) (one x, y row per point), got {a.shape}")
    a = np.ascontiguousarray(a)
    if a.strides != (16, 8):
        # NumPy calls a one-row view of any strides contiguous; the compiled core wants the
        # plain layout.
        a = a.copy(order="C")
    return a


def as_values(y: Any, n: int | None = None, name: str = "y") -> NDArray[np.float64]:
    """Return ``y`` as a C-ordered float64 1-D array of finite values (of length ``n``)."""
    _check_list_entries(y, name, "an array of numbers")
    a = _numeric_array(y, name, "an array of numbers")
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} has {a.shape[0]} values but {n} positions were given")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} must be finite; entry {i} is {a[i]} (NaN and inf are not allowed)"
        )
    return np.ascontiguousarray(a)


def as_xy(v: Any, name: str) -> tuple[float, float]:
    """Return a finite (x, y) pair (booleans, strings and complex numbers refused)."""
    what = "an (x, y) pair of numbers"
    _check_list_entries(v, name, what)
    try:
        a = _numeric_array(v, name, what).reshape(-1)
    except ValueError:
        raise ValueError(f"{name} must be {what}, got {v!r}") from None
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be a finite (x, y) pair, got {v!r}")
    return float(a[0]), float(a[1])


def positive(v: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``v`` as a float, checking it is finite and positive (or non-negative).
    Strings, booleans and complex numbers are refused."""
    f = real(v, name)
    ok = np.isfinite(f) and (f >= 0 if allow_zero else f > 0)
    if not ok:
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a finite {kind} number, got {v!r}")
    return f


def finite(v: Any, name: str) -> float:
    """Return ``v`` as a finite float (strings, booleans and complex numbers refused)."""
    f = real(v, name)
    if not np.isfinite(f):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return f


def real(v: Any, name: str) -> float:
    """Return ``v`` as a float; a string (even ``"25"``), a boolean, a complex number or
    anything ``float()`` refuses is a ValueError naming ``name``."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if _not_a_number(v):
        raise ValueError(f"{name} must be a number, got {v!r} ({type(v).__name__})")
    try:
        return float(v)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None


def integer(v: Any, name: str, minimum: int = 1, maximum: int = INT_MAX) -> int:
    """Return ``v`` as an int in ``[minimum, maximum]`` (default: what a C++ ``int`` holds).

    Booleans and non-integral numbers are refused; so are integers too big for the compiled
    core, before they reach it.
    """
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"{name} must be an integer in [{minimum}, {maximum}], got {v!r}")
    if not minimum <= v <= maximum:
        raise ValueError(f"{name} must be an integer in [{minimum}, {maximum}], got {v!r}")
    return int(v)
