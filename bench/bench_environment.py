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
of the true SNR plus independent N(0, s^2) errors, s = 0.5, 1, 2 dB (one draw), and the share
of free cells within 1 and 3 dB of the threshold.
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
    )


def _scores(
    lam: NDArray[np.float64],
    mean: NDArray[np.float64] | None,
    std: NDArray[np.float64] | None,
    truth: NDArray[np.float64],
) -> dict[str, float]:
    conn = truth >= THRESHOLD
    pred = lam >= 0.5
    far = np.abs(truth - THRESHOLD) > 3.0
    out = {
        "agree": float(np.mean(pred == conn)),
        "agree_far": float(np.mean(pred[far] == conn[far])),
    }
    if mean is not None and std is not None:
        out["cover"] = float(np.mean(np.abs(truth - mean) <= 1.96 * std))
    return out


def obstacle_aware_available() -> bool:
    return "obstacles" in cf.ChannelModel._get_param_names()


def run_commfield(place: Place, X: Any, y: Any, P: Any, aware: bool) -> dict[str, float]:
    kw: dict[str, Any] = {"base": place.base, "base_height": place.base_height}
    if aware:
        kw.update(obstacles=place.obstacles, frequency=place.frequency)
    t0 = time.perf_counter()
    model = cf.ChannelModel(**kw).fit(X, y)
    mean, std = model.predict(P, return_std=True)
    lam = model.connectivity(P, THRESHOLD)
    dt = time.perf_counter() - t0
    return {**_scores(lam, mean, std, place.snr[place.free]), "seconds": dt}


def run_pykrige(place: Place, X: Any, y: Any, P: Any) -> dict[str, float]:
    from pykrige.ok import OrdinaryKriging

    t0 = time.perf_counter()
    ok = OrdinaryKriging(X[:, 0], X[:, 1], y, variogram_model="exponential")
    mean, var = ok.execute("points", P[:, 0], P[:, 1], backend="C")
    mean, std = np.asarray(mean), np.sqrt(np.maximum(np.asarray(var), 0.0))
    dt = time.perf_counter() - t0
    lam = (mean >= THRESHOLD).astype(float)
    return {**_scores(lam, mean, std, place.snr[place.free]), "seconds": dt}


def run_los(place: Place) -> dict[str, float]:
    t0 = time.perf_counter()
    geo = place.obstacles.geometry(place.base, place.base_height, place.frequency)
    dt = time.perf_counter() - t0
    lam = geo.los[place.free].astype(float)
    return {**_scores(lam, None, None, place.snr[place.free]), "seconds": dt}


def bench_place(
    place: Place, draws: int, samples: int, seed: int
) -> dict[str, list[dict[str, float]]]:
    P = place.free_points()
    truth = place.snr[place.free]
    methods: dict[str, list[dict[str, float]]] = {}
    if obstacle_aware_available():
        methods["commfield + obstacles"] = []
    methods.update({"commfield": [], "PyKrige OK": [], "LOS rule": []})
    los = run_los(place)
    for d in range(draws):
        rng = np.random.default_rng([seed, d])
        idx = rng.choice(len(P), size=samples, replace=False)
        X, y = P[idx], truth[idx]
        if "commfield + obstacles" in methods:
            methods["commfield + obstacles"].append(run_commfield(place, X, y, P, aware=True))
        methods["commfield"].append(run_commfield(place, X, y, P, aware=False))
        methods["PyKrige OK"].append(run_pykrige(place, X, y, P))
        methods["LOS rule"].append(los)
    return methods


def _cell(values: list[float], digits: int = 3) -> str:
    v = np.asarray(values)
    return f"{np.median(v):.{digits}f} ({v.min():.{digits}f}–{v.max():.{digits}f})"


def table(place: Place, methods: dict[str, list[dict[str, float]]]) -> str:
    rows = [
        f"**{place.name}** ({int(place.free.sum())} free cells, "
        f"{np.mean(place.snr[place.free] >= THRESHOLD):.1%} connected)",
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
    truth = place.snr[place.free]
    conn = truth >= THRESHOLD
    rng = np.random.default_rng(0)
    budget = ", ".join(
        f"s = {s:g} dB: {np.mean(((truth + rng.normal(0.0, s, truth.size)) >= THRESHOLD) == conn):.3f}"
        for s in (0.5, 1.0, 2.0)
    )
    near = ", ".join(
        f"{np.mean(np.abs(truth - THRESHOLD) < w):.1%} within {w:g} dB" for w in (1, 3)
    )
    rows += ["", f"Error budget: truth + N(0, s²) agrees on {budget}; {near} of the threshold."]
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="*", default=list(MAPS), choices=list(MAPS))
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--quick", action="store_true", help="city.nc only, 3 draws")
    args = ap.parse_args()
    if args.quick:
        args.maps, args.draws = ["city.nc"], 3
    print(f"load average {os.getloadavg()[0]:.2f}; {args.samples} samples, {args.draws} draws\n")
    for name in args.maps:
        place = load_place(MAPS[name])
        print(table(place, bench_place(place, args.draws, args.samples, args.seed)))
        print()
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
