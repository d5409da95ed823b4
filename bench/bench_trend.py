"""The obstacle-aware trend on a ray-traced city map: connectivity agreement and fit time.

On ``examples/environments/city.nc`` (or ``--map``): M samples from the free cells
(obstacle_height == 0), ``--draws`` draws; for each covariate set, the MLE (dense) and the
agreement of (lambda-bar >= 0.5) with the true connectivity (snr_db >= threshold) over the
free cells, the 95 % interval coverage of the true SNR over the free cells, and the RMSE of
the mean. Then the fit time at ``--time-m`` samples with and without covariates.

    python bench/bench_trend.py                      # city.nc, 200 samples, 10 draws
    python bench/bench_trend.py --map examples/environments/city2.nc
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

import commfield as cf

ROOT = Path(__file__).resolve().parents[1]
SETS: dict[str, tuple[str, ...] | None] = {
    "none (paper trend)": None,
    "nlos": ("nlos",),
    "nlos, nlos_log_distance": ("nlos", "nlos_log_distance"),
    "nlos, nlos_log_distance, diffraction_db": ("nlos", "nlos_log_distance", "diffraction_db"),
    "nlos, diffraction_db": ("nlos", "diffraction_db"),
    "diffraction_db, obstructed_length": ("diffraction_db", "obstructed_length"),
}


def load(path: Path) -> tuple[cf.Obstacles, np.ndarray, tuple[float, float], float, float]:
    obs = cf.Obstacles.from_raster(path, antenna_height=1.5)
    with xr.open_dataset(path) as ds:
        snr = np.asarray(ds["snr_db"].transpose("x", "y").values, dtype=np.float64)
        base = (float(ds.attrs["base_x"]), float(ds.attrs["base_y"]))
        bh = float(ds.attrs["base_height"])
        freq = float(ds.attrs.get("frequency", 3.5e9))
    return obs, snr, base, bh, freq


def model(obs, base, bh, freq, kinds, **kw) -> cf.ChannelModel:
    extra = {} if kinds is None else dict(obstacles=obs, covariates=kinds, frequency=freq)
    return cf.ChannelModel(base=base, base_height=bh, solver="dense", **extra, **kw)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", type=Path, default=ROOT / "examples/environments/city.nc")
    ap.add_argument("--m", type=int, default=200)
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--threshold", type=float, default=25.0)
    ap.add_argument("--time-m", type=int, default=2000, help="0: no timing")
    args = ap.parse_args()

    obs, snr, base, bh, freq = load(args.map)
    grid = obs.grid
    free = obs.free.reshape(-1)
    centres = grid.centers().reshape(-1, 2)
    truth = snr.reshape(-1)
    connected = truth >= args.threshold
    idx_free = np.flatnonzero(free)
    print(
        f"{args.map.name}: {grid.shape} cells, {free.mean():.1%} free, base {base} "
        f"at {bh} m, {freq / 1e9:g} GHz; {args.m} samples x {args.draws} draws"
    )
    print(
        f"{'covariates':<42}{'agree med':>10}{'min':>7}{'max':>7}{'cover95':>9}"
        f"{'rmse dB':>9}{'fit s':>7}"
    )
    for name, kinds in SETS.items() if args.draws > 0 else ():
        agree, cover, rmse, secs = [], [], [], []
        for draw in range(args.draws):
            rng = np.random.default_rng(1000 + draw)
            pick = np.sort(rng.choice(idx_free, size=args.m, replace=False))
            X, y = centres[pick], truth[pick]
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m = model(obs, base, bh, freq, kinds).fit(X, y)
            secs.append(time.perf_counter() - t0)
            mean, std = m.predict(centres[free], return_std=True)
            lam = m.connectivity(centres[free], args.threshold)
            agree.append(np.mean((lam >= 0.5) == connected[free]))
            cover.append(np.mean(np.abs(truth[free] - mean) <= 1.959964 * std))
            rmse.append(np.sqrt(np.mean((truth[free] - mean) ** 2)))
        print(
            f"{name:<42}{np.median(agree):10.4f}{min(agree):7.3f}{max(agree):7.3f}"
            f"{np.median(cover):9.3f}{np.median(rmse):9.2f}{np.median(secs):7.2f}"
        )

    if args.time_m <= 0:
        return
    # Fit time at M = time_m (one draw, the best of 2 runs).
    rng = np.random.default_rng(7)
    pick = np.sort(rng.choice(idx_free, size=args.time_m, replace=False))
    X, y = centres[pick], truth[pick]
    print(f"fit time at M = {args.time_m} (dense MLE, best of 2):")
    base_time = None
    for name in ("none (paper trend)", "nlos, nlos_log_distance, diffraction_db"):
        best = np.inf
        for _ in range(2):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model(obs, base, bh, freq, SETS[name]).fit(X, y)
            best = min(best, time.perf_counter() - t0)
        base_time = base_time or best
        print(f"  {name:<42}{best:8.2f} s  ({best / base_time:.2f} x)")


if __name__ == "__main__":
    main()
