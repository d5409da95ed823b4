"""Analytic gradients of the two continuous obstacle covariates, diffraction_db and
obstructed_length (one walk of each path on dual numbers, trend.hpp), against central
differences of their values, at random points of a random map (base inside and outside the
workspace), a maze and the shipped city map, for both edge methods.

The reference is the Richardson extrapolation R(h) = (4 D(h/2) - D(h)) / 3 of the central
difference D. The covariates are piecewise smooth (kinks where the walk gains or loses a
lattice crossing, the principal edge changes or a max/min switches); a point is skipped when
R(h) and R(h/2) disagree (a kink inside the stencil, or a third derivative so large that the
reference is not accurate), and at most a few percent are. Every other point must agree to
1e-7 relative (they do to 1e-8; rounding in the values, ~1e-14 relative, is what is left).
The central differences of 1e-5 cells these gradients replace fail this with Deygout's loss
(off by up to 4e-6 on the city map).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import commfield as cf
from commfield import _core
from commfield.radiomap import data_dir

KINDS = ["diffraction_db", "obstructed_length"]
H = 2e-4  # largest difference step (m); R(H) from H and H/2, R(H/2) from H/2 and H/4
TOL = 1e-7
N = 800


def _maze(n: int = 60, seed: int = 1) -> np.ndarray:
    """Walls of random heights every 8 cells with 3 x 3 doors knocked through."""
    rng = np.random.default_rng(seed)
    h = np.zeros((n, n))
    for k in range(3, n, 8):
        h[k, :] = rng.uniform(3.0, 15.0)
        h[:, k] = rng.uniform(3.0, 15.0)
    for _ in range(40):
        i, j = rng.integers(0, n, 2)
        h[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2] = 0.0
    h[28:33, 28:33] = 0.0  # the base's cell
    return h


def _random_map() -> cf.Obstacles:
    rng = np.random.default_rng(0)
    g = cf.Grid((40.0, 30.0), 0.5)
    h = np.where(rng.random(g.shape) < 0.3, 20.0 * rng.random(g.shape), 0.0)
    h[:4, :4] = 0.0
    return cf.Obstacles(g, h, 1.5)


CASES: dict[str, tuple[Any, tuple[float, float], float]] = {
    "random": (_random_map, (1.0, 1.0), 2.0),
    "random-base-outside": (_random_map, (-5.0, 12.0), 6.0),
    "maze": (lambda: cf.Obstacles(cf.Grid((60.0, 60.0), 1.0), _maze(), 1.5), (30.5, 30.5), 3.0),
    "city": (lambda: cf.Obstacles.from_raster(data_dir() / "city.nc"), (-50.0, 10.0), 8.5),
}


def _covariates(case: str, method: str, kinds: list[str] = KINDS) -> tuple[Any, np.ndarray]:
    """The compiled covariates of a case and N random points of its workspace (H/4 and more
    inside it, so every stencil is)."""
    make, base, bh = CASES[case]
    o = make()
    em = _core.EdgeMethod.deygout if method == "deygout" else _core.EdgeMethod.single
    cov = _core.ObstacleCovariates(o._core, _core.Base(base[0], base[1], bh), 2.4e9, em, kinds)
    x0, x1, y0, y1 = o.grid.extent
    rng = np.random.default_rng(7)
    p = rng.uniform([x0 + 1e-3, y0 + 1e-3], [x1 - 1e-3, y1 - 1e-3], size=(N, 2))
    return cov, p


def _reference(cov: Any, p: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """R(H/2) along axis k, and whether R(H) and R(H/2) agree (no kink), per point/column."""
    e = np.zeros(2)
    e[k] = 1.0

    def d(s: float) -> np.ndarray:
        return (cov.values(p + s * e) - cov.values(p - s * e)) / (2.0 * s)

    d1, d2, d3 = d(H), d(H / 2), d(H / 4)
    r1, r2 = (4.0 * d2 - d1) / 3.0, (4.0 * d3 - d2) / 3.0
    return r2, np.abs(r1 - r2) <= TOL * (1.0 + np.abs(r2))


@pytest.mark.parametrize("method", ["deygout", "single"])
@pytest.mark.parametrize("case", list(CASES))
def test_gradients_are_the_richardson_differences_away_from_kinks(case: str, method: str) -> None:
    cov, p = _covariates(case, method)
    gx, gy = cov.gradients(p)
    smooth = np.ones(len(p), bool)
    refs = []
    for k in range(2):
        r, agree = _reference(cov, p, k)
        smooth &= agree.all(axis=1)
        refs.append(r)
    skipped = int((~smooth).sum())
    # A few percent of the points have a kink in the stencil: of 800, Deygout skips 45 on
    # the random map of 20 m pillars (whose loss changes by up to 17 dB per mm), 36 with its
    # base outside, 12 on the maze, 21 on the city; the principal edge alone 16, 8, 1, 4.
    assert skipped <= 0.08 * len(p), skipped
    for g, r in zip((gx, gy), refs):
        scale = 1.0 + np.abs(r[smooth])
        err = np.abs(g[smooth] - r[smooth]) / scale
        assert err.max() < TOL, (case, method, err.max(), skipped)
        # The check bites: a gradient off by 1e-6 of itself fails it.
        assert (np.abs(1.000001 * g[smooth] - r[smooth]) / scale >= TOL).any()
    diffraction = np.abs(np.concatenate([gx[smooth, 0], gy[smooth, 0]]))
    length = np.abs(np.concatenate([gx[smooth, 1], gy[smooth, 1]]))
    assert (diffraction > 10.0).sum() >= 20 and (length > 0.5).sum() >= 20


def test_gradients_without_the_loss_are_the_same_columns() -> None:
    """obstructed_length alone (the walk without the diffraction profile) and next to the
    loss give the same gradient; nlos and crossings have none."""
    all_kinds = ["nlos", "nlos_log_distance", "diffraction_db", "obstructed_length", "crossings"]
    cov, p = _covariates("city", "deygout", all_kinds)
    alone, _ = _covariates("city", "deygout", ["obstructed_length"])
    gx, gy = cov.gradients(p)
    ax, ay = alone.gradients(p)
    np.testing.assert_array_equal(ax[:, 0], gx[:, 3])
    np.testing.assert_array_equal(ay[:, 0], gy[:, 3])
    assert not gx[:, [0, 4]].any() and not gy[:, [0, 4]].any()
    assert np.abs(gx[:, 3]).max() > 0.5
