"""Reading SNR measurements and writing prediction maps."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

REQUIRED_COLUMNS = ("x", "y", "snr_db")


def read_measurements(path: str | Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read SNR measurements from a CSV file with a header naming x, y, snr_db.

    Columns may come in any order and extra columns are ignored. Positions are in metres,
    the SNR in dB. Returns ``(X, y)``: an ``(M, 2)`` array and an ``(M,)`` array.
    Raises ValueError naming the line of the first malformed row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as err:
        raise ValueError(f"cannot read measurements {path}: {err.strerror}") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise ValueError(f"{path}: empty file; expected a header line with {', '.join(REQUIRED_COLUMNS)}")
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ValueError(
            f"{path}, line 1: header {rows[0]} lacks column(s) {', '.join(missing)}; "
            f"required: {', '.join(REQUIRED_COLUMNS)}"
        )
    idx = [header.index(c) for c in REQUIRED_COLUMNS]
    values: list[tuple[float, float, float]] = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not f.strip() for f in row):
            continue  # blank line
        if len(row) != len(header):
            raise ValueError(f"{path}, line {lineno}: expected {len(header)} fields, got {len(row)}")
        parsed = []
        for c, i in zip(REQUIRED_COLUMNS, idx):
            try:
                v = float(row[i])
            except ValueError:
                raise ValueError(f"{path}, line {lineno}: {c} = {row[i]!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}, line {lineno}: {c} = {row[i]!r} is not finite")
            parsed.append(v)
        values.append((parsed[0], parsed[1], parsed[2]))
    if not values:
        raise ValueError(f"{path}: no measurements after the header")
    a = np.array(values, dtype=np.float64)
    return np.ascontiguousarray(a[:, :2]), np.ascontiguousarray(a[:, 2])


def write_measurements(path: str | Path, X: Any, y: Any) -> None:
    """Write measurements as CSV with the header x, y, snr_db."""
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(REQUIRED_COLUMNS)
        for (px, py), v in zip(X, y):
            w.writerow([repr(float(px)), repr(float(py)), repr(float(v))])
