"""Channel learning in a real place: the shipped ray-traced city maps.

Run::

    python bench/bench_environment.py                 # both maps, 10 draws, Markdown table
    python bench/bench_environment.py --quick         # city.nc, 3 draws
    python bench/bench_environment.py --cost          # also the cost rows (1000^2, M = 2000)

For each map (``examples/environments/city.nc``, tuned on; ``city2.nc``, held out) and each of
``--draws`` sample draws, ``--samples`` (200) cells are drawn from the free cells
(``obstacle_height == 0``) without replacement, their SNR taken from the map, and each method
predicts over all free cells:

- ``commfield + obstacles``: ``ChannelModel(obstacles=...)`` (MLE; the trend has the default
  obstacle covariates), lambda-bar of Eq. (7);
- ``commfield``: the paper's model, ``ChannelModel()`` (MLE), lambda-bar of Eq. (7);
- ``PyKrige OK``: ordinary kriging of the SNR with an exponential variogram fitted by
  PyKrige itself (its default least-squares fit of the experimental variogram), connected iff
  the kriged mean >= the threshold; the 95 % interval from its kriging variance;
- ``LOS rule``: connected iff the base antenna is in 3-D line of sight (no samples).

Columns: the agreement of (lambda-bar >= 0.5) with the true connectivity (SNR >= threshold)
over the free cells (median and range over draws); the same over the free cells more than 3 dB
from the threshold (the cells a ``decidable`` predictor should get right); the share of free
cells whose true SNR lies inside the predicted 95 % interval (mean +- 1.96 std); the fit +
prediction time.

The error budget. A map whose connected region is decided by a few dB near the threshold
cannot be predicted well by any interpolator of 200 samples: the last rows give the agreement
of the true SNR plus independent N(0, s^2) errors, s = 0.5, 1, 2 dB (one draw), the share
of free cells within 1 and 3 dB of the threshold, and the agreement of an oracle that knows
the true map but averages it over the free cells within r = 1, 2, 3, 5 m of each cell (the
samples lie about 10 m apart, so no learner of 200 samples resolves structure that fine).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

import commfield as cf

ROOT = Path(__file__).resolve().parents[1]
MAPS = {
    "city.nc": ROOT / "examples" / "environments" / "city.nc",
    "city2.nc": ROOT / "examples" / "environments" / "city2.nc",
}
THRESHOLD = 25.0
ANTENNA = 1.5
#: The obstacle-aware trend: an NLOS intercept, the P.526 diffraction loss, the obstructed
#: length (on both maps the highest likelihood of the sets tried, at 3 covariates).
COVARIATES = ("nlos", "diffraction_db", "obstructed_length")


@dataclass
class Place:
    """A map: grid, obstacles, true SNR and the base."""

    name: str
    grid: cf.Grid
    obstacles: cf.Obstacles
    snr: NDArray[np.float64]
    base: tuple[float, float]
    base_height: float
    frequency: float
    tx_power: float

    @property
    def free(self) -> NDArray[np.bool_]:
        return np.asarray(self.obstacles.free)

    def free_points(self) -> NDArray[np.float64]:
        return self.grid.centers()[self.free]


def load_place(path: Path) -> Place:
    """Read a map in the format of examples/environments/README.md."""
    ds = xr.open_dataset(path)
    x, y = ds["x"].values, ds["y"].values
    cell = float(x[1] - x[0])
    grid = cf.Grid(
        size=(len(x) * cell, len(y) * cell), cell=cell, origin=(x[0] - cell / 2, y[0] - cell / 2)
    )
    heights = ds["obstacle_height"].transpose("x", "y").values.astype(float)
    snr = ds["snr_db"].transpose("x", "y").values.astype(float)
    return Place(
        name=path.name,
        grid=grid,
        obstacles=cf.Obstacles(grid, heights, antenna_height=ANTENNA),
        snr=snr,
        base=(float(ds.attrs["base_x"]), float(ds.attrs["base_y"])),
        base_height=float(ds.attrs["base_height"]),
        frequency=float(ds.attrs["frequency"]),
        tx_power=float(ds.attrs["tx_power_dbm"]),
    )


def _scores(
    mean: NDArray[np.float64],
    std: NDArray[np.float64] | None,
    truth: NDArray[np.float64],
    threshold: float,
) -> dict[str, float]:
    """Agreement of (mean >= threshold), i.e. lambda-bar >= 0.5, with the truth; coverage."""
    conn = truth >= threshold
    pred = mean >= threshold
    far = np.abs(truth - threshold) > 3.0
    out = {
        "agree": float(np.mean(pred == conn)),
        "agree_far": float(np.mean(pred[far] == conn[far])),
    }
    if std is not None:
        out["cover"] = float(np.mean(np.abs(truth - mean) <= 1.96 * std))
    return out


Prediction = tuple[NDArray[np.float64], NDArray[np.float64] | None, float]


def run_commfield(place: Place, X: Any, y: Any, P: Any, aware: bool) -> Prediction:
    kw: dict[str, Any] = {"base": place.base, "base_height": place.base_height}
    if aware:
        kw.update(obstacles=place.obstacles, frequency=place.frequency, covariates=COVARIATES)
    t0 = time.perf_counter()
    model = cf.ChannelModel(**kw).fit(X, y)
    mean, std = model.predict(P, return_std=True)
    lam = model.connectivity(P, THRESHOLD)
    dt = time.perf_counter() - t0
    # lambda-bar >= 0.5 exactly where the mean reaches the threshold (Eq. 7), so the other
    # thresholds (transmit powers) are scored on the mean.
    assert (
        np.array_equal(lam >= 0.5, mean >= THRESHOLD)
        or np.mean((lam >= 0.5) != (mean >= THRESHOLD)) < 1e-3
    )
    return np.asarray(mean), np.asarray(std), dt


def run_pykrige(place: Place, X: Any, y: Any, P: Any) -> Prediction:
    from pykrige.ok import OrdinaryKriging

    t0 = time.perf_counter()
    ok = OrdinaryKriging(X[:, 0], X[:, 1], y, variogram_model="exponential")
    mean, var = ok.execute("points", P[:, 0], P[:, 1], backend="C")
    mean, std = np.asarray(mean), np.sqrt(np.maximum(np.asarray(var), 0.0))
    return mean, std, time.perf_counter() - t0


def run_los(place: Place) -> Prediction:
    """The rule as a 'mean': +inf in line of sight, -inf out of it."""
    t0 = time.perf_counter()
    geo = place.obstacles.geometry(place.base, place.base_height, place.frequency)
    dt = time.perf_counter() - t0
    return np.where(geo.los[place.free], np.inf, -np.inf), None, dt


METHODS = ("commfield + obstacles", "commfield", "PyKrige OK", "LOS rule")


def bench_place(
    place: Place, draws: int, samples: int, seed: int, shifts: list[float]
) -> dict[float, dict[str, list[dict[str, float]]]]:
    """Scores per SNR shift (dB: a transmit power that much above the map's) and method."""
    P = place.free_points()
    truth = place.snr[place.free]
    out: dict[float, dict[str, list[dict[str, float]]]] = {
        s: {m: [] for m in METHODS} for s in shifts
    }
    los = run_los(place)
    for d in range(draws):
        rng = np.random.default_rng([seed, d])
        idx = rng.choice(len(P), size=samples, replace=False)
        X, y = P[idx], truth[idx]
        preds = {
            "commfield + obstacles": run_commfield(place, X, y, P, aware=True),
            "commfield": run_commfield(place, X, y, P, aware=False),
            "PyKrige OK": run_pykrige(place, X, y, P),
            "LOS rule": los,
        }
        for shift in shifts:
            # SNR + shift >= 25 dB  <=>  SNR >= 25 - shift, for the truth and every predictor
            # (each is equivariant to a constant added to the samples).
            for name, (mean, std, dt) in preds.items():
                score = _scores(mean, std, truth, THRESHOLD - shift)
                out[shift][name].append({**score, "seconds": dt})
    return out


def _cell(values: list[float], digits: int = 3) -> str:
    v = np.asarray(values)
    return f"{np.median(v):.{digits}f} ({v.min():.{digits}f}–{v.max():.{digits}f})"


def table(
    place: Place,
    shift: float,
    tx: float,
    methods: dict[str, list[dict[str, float]]],
    samples: int = 200,
) -> str:
    truth = place.snr[place.free] + shift
    rows = [
        f"**{place.name}**, {tx + shift:g} dBm ({int(place.free.sum())} free cells, "
        f"{np.mean(truth >= THRESHOLD):.1%} connected)",
        "",
        "| method | agreement | agreement, > 3 dB from the threshold | 95 % coverage | seconds per draw |",
        "|---|---|---|---|---|",
    ]
    for name, runs in methods.items():
        cover = _cell([r["cover"] for r in runs]) if "cover" in runs[0] else "—"
        rows.append(
            f"| {name} | {_cell([r['agree'] for r in runs])} | "
            f"{_cell([r['agree_far'] for r in runs])} | {cover} | "
            f"{np.median([r['seconds'] for r in runs]):.2f} |"
        )
    conn = truth >= THRESHOLD
    rng = np.random.default_rng(0)
    budget = ", ".join(
        f"{s:g} dB: {np.mean(((truth + rng.normal(0.0, s, truth.size)) >= THRESHOLD) == conn):.3f}"
        for s in (0.5, 1.0, 2.0)
    )
    near = ", ".join(
        f"{np.mean(np.abs(truth - THRESHOLD) < w):.1%} within {w:g} dB" for w in (1, 3)
    )
    smooth = ", ".join(
        f"{r:g} m: {np.mean((local_mean(place, r)[place.free] + shift >= THRESHOLD) == conn):.3f}"
        for r in (1.0, 2.0, 3.0, 5.0)
    )
    rows += [
        "",
        f"Error budget: the true SNR plus independent N(0, s²) errors agrees on, for s = {budget}; "
        f"{near} of the threshold. The true SNR averaged over the free cells within r of each "
        f"cell (an oracle that knows the map but not its finest structure) agrees on, for "
        f"r = {smooth}; {samples} samples are one per {_spacing(place, samples):.1f} m "
        f"square of free area.",
    ]
    return "\n".join(rows)


def local_mean(place: Place, radius: float) -> NDArray[np.float64]:
    """The SNR (dB) averaged over the free cells within ``radius`` (m) of each cell centre."""
    from scipy import ndimage

    cell = place.grid.cell
    n = int(radius / cell)
    off = np.arange(-n, n + 1) * cell
    disk = ((off[:, None] ** 2 + off[None, :] ** 2) <= radius**2 + 1e-9).astype(float)
    free = place.free.astype(float)
    num = ndimage.convolve(np.where(place.free, place.snr, 0.0), disk, mode="constant")
    den = ndimage.convolve(free, disk, mode="constant")
    return np.asarray(num / np.maximum(den, 1.0))


def _spacing(place: Place, samples: int) -> float:
    """The side of the square each of ``samples`` samples spreads over, on the free area."""
    return float(np.sqrt(place.free.sum() * place.grid.cell**2 / samples))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="*", default=list(MAPS), choices=list(MAPS))
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument(
        "--shifts",
        type=float,
        nargs="*",
        default=[0.0, -10.0, -20.0],
        help="transmit powers relative to the map's (dB; the SNR moves by as much)",
    )
    ap.add_argument("--quick", action="store_true", help="city.nc only, 3 draws")
    args = ap.parse_args()
    if args.quick:
        args.maps, args.draws = ["city.nc"], 3
    print(f"load average {os.getloadavg()[0]:.2f}; {args.samples} samples, {args.draws} draws\n")
    for name in args.maps:
        place = load_place(MAPS[name])
        scores = bench_place(place, args.draws, args.samples, args.seed, args.shifts)
        for shift in args.shifts:
            print(table(place, shift, place.tx_power, scores[shift], args.samples))
            print()
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
