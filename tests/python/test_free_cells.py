"""Robots in a real place over many realisations: start cells drawn per seed
(``robots.start_draw = "random"``, :func:`commfield.world.start_positions`) and the
metrics over the free cells (:func:`commfield.metrics.free_metrics`, the kernel's
``mean_P_free``), each checked against a direct computation."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.integrate import trapezoid

import commfield as cf
from commfield import paths
from commfield.metrics import compute, free_metrics
from commfield.sweep.rows import FREE_CURVE_COLUMN, run_record
from commfield.world import build_world, start_positions

BUILDINGS = [
    {"rect": [8.0, 8.0, 16.0, 14.0], "height": 6.0},
    {"rect": [20.0, 2.0, 23.0, 26.0], "height": 9.0},
    {"polygon": [[2.0, 20.0], [9.0, 20.0], [5.0, 27.0]], "height": 3.0},
]


def place(**changes: Any) -> cf.Scenario:
    """A 30 m x 30 m block at 1 m cells with three buildings, the base in a street."""
    kw: dict[str, Any] = {
        "seed": 11,
        "workspace.size": [30.0, 30.0],
        "workspace.cell": 1.0,
        "channel.base": [4.5, 4.5],
        "channel.threshold": 20.0,
        "learning.n_samples": 40,
        "robots.start": [[1.5, 1.5], [3.5, 1.5]],
        "robots.footprint": 0.6,
        "obstacles.shapes": BUILDINGS,
        "controller.speed_limit": 2.0,
        "run.T": 20.0,
    }
    kw.update(changes)
    return cf.Scenario.paper().replace(**kw)


# ------------------------------------------------------------------------- random starts
def test_random_starts_are_free_connected_and_near_the_base() -> None:
    sc = place(**{"robots.start_draw": "random", "robots.start_radius": 8.0})
    w = build_world(sc)
    assert w.obstacles is not None
    blocked = paths.free_space_mask(w.grid, w.obstacles.heights, 0.0, 0.6)
    # The footprint blocks free cells next to the buildings too.
    assert (blocked & w.obstacles.free).any()
    base_cell = w.grid.cell_of(np.array([sc.channel.base]))[0]
    assert not blocked[base_cell[0], base_cell[1]]
    dist, _ = paths.distance_field(w.grid, blocked, (int(base_cell[0]), int(base_cell[1])))
    seen = set()
    for seed in range(12):
        s = sc.replace(seed=seed)
        wk = build_world(s)
        starts = start_positions(s, wk)
        assert starts.shape == (2, 2)
        ij = wk.grid.cell_of(starts)
        assert len({tuple(c) for c in ij.tolist()}) == 2  # distinct cells
        np.testing.assert_array_equal(starts, wk.grid.centers()[ij[:, 0], ij[:, 1]])
        assert not blocked[ij[:, 0], ij[:, 1]].any()
        assert (wk.truth.snr_db[ij[:, 0], ij[:, 1]] >= s.channel.threshold).all()
        assert (dist[ij[:, 0], ij[:, 1]] <= 8.0).all()
        assert (np.hypot(*(starts - np.array(sc.channel.base)).T) <= 8.0 + 1e-9).all()
        np.testing.assert_array_equal(starts, start_positions(s, wk))  # a seed fixes them
        seen.add(tuple(starts.ravel().tolist()))
    assert len(seen) >= 10  # they vary with the realisation


def test_random_starts_draw_from_every_candidate() -> None:
    """With a radius that leaves few candidates, the draws over seeds cover all of them (and
    only them): the candidates computed here from the rule, cell by cell."""
    sc = place(**{"robots.start_draw": "random", "robots.start_radius": 2.0})
    w = build_world(sc)
    blocked = paths.free_space_mask(w.grid, w.obstacles.heights, 0.0, 0.6)  # type: ignore[union-attr]
    bi, bj = w.grid.cell_of(np.array([sc.channel.base]))[0]
    want = set()
    for i in range(w.grid.shape[0]):
        for j in range(w.grid.shape[1]):
            # Within 2 m of the base's cell along free 8-connected steps (all free here).
            if (
                not blocked[i, j]
                and np.hypot(i - bi, j - bj) <= 2.0 + 1e-12
                and w.truth.snr_db[i, j] >= sc.channel.threshold
            ):
                want.add((i, j))
    got = set()
    for seed in range(40):
        s = sc.replace(seed=seed)
        got |= {
            tuple(c)
            for c in build_world(s).grid.cell_of(start_positions(s, build_world(s))).tolist()
        }
    assert got == want and len(want) >= 3


def test_fixed_starts_and_errors() -> None:
    sc = place()
    w = build_world(sc)
    np.testing.assert_array_equal(start_positions(sc, w), np.array(sc.robots.start))
    few = place(**{"robots.start_draw": "random", "robots.start_radius": 0.1})
    with pytest.raises(ValueError, match="robots.start_radius"):
        start_positions(few, build_world(few))
    with pytest.raises(ValueError, match="robots.start_draw"):
        place(**{"robots.start_draw": "anywhere"})
    with pytest.raises(ValueError, match="robots.start_radius"):
        place(**{"robots.start_radius": 0.0})
    # A listed start inside a building is refused with fixed starts, unused with random ones.
    inside = {"robots.start": [[12.0, 11.0], [3.5, 1.5]]}
    with pytest.raises(ValueError, match="starts in obstacle cell"):
        build_world(place(**inside))
    build_world(place(**inside, **{"robots.start_draw": "random"}))


def test_the_new_keys_are_hidden_at_their_defaults() -> None:
    text = cf.Scenario.paper().to_toml()
    assert "start_draw" not in text and "start_radius" not in text
    sc = place(**{"robots.start_draw": "random"})
    assert 'start_draw = "random"' in sc.to_toml()
    assert cf.Scenario.from_toml(sc.to_toml()) == sc


@pytest.mark.parametrize("strategy", ["aware", "oblivious", "lawnmower"])
def test_a_run_starts_at_the_drawn_cells(strategy: str) -> None:
    sc = place(**{"robots.start_draw": "random", "robots.start_radius": 8.0}, strategy=strategy)
    r = cf.run(sc)
    first = r.dataset["position"].isel(time=0).values
    np.testing.assert_array_equal(first, start_positions(sc, build_world(sc)))
    assert (r.dataset["connected"].isel(time=0).values).all()


# --------------------------------------------------------------------- free-cell metrics
@pytest.fixture(scope="module")
def city_run() -> Any:
    sc = place(**{"robots.start_draw": "random", "robots.start_radius": 8.0, "run.T": 60.0})
    return cf.run(sc)


def test_mean_P_free_is_the_mean_over_the_free_cells(city_run: Any) -> None:
    ds = city_run.dataset
    free = ds["obstacle_height"].values == 0
    assert 0 < free.sum() < free.size
    P = ds["P"].values
    # The kernel's running sum at the end against the final map, summed here.
    assert ds["mean_P_free"].values[-1] == pytest.approx(P[free].mean(), rel=1e-12)
    assert ds["mean_P_free"].values[0] == 1.0
    assert np.all(np.diff(ds["mean_P_free"].values) <= 0)
    m = compute(ds)
    assert m["mean_P_free_T"] == pytest.approx(P[free].sum() / free.sum(), rel=1e-12)
    assert m["mean_P_free_T"] < 1.0
    # Over the free cells, less of W is left unexplored than over W (the buildings stay P0).
    assert m["mean_P_free_T"] < m["mean_P_T"]
    assert m["free_share"] == free.sum() / free.size
    t, v = ds["time"].values, ds["mean_P_free"].values
    T = float(ds.attrs["T"])
    if t[-1] < T:
        t, v = np.append(t, T), np.append(v, v[-1])
    assert m["mean_P_free_avg"] == pytest.approx(trapezoid(v, t) / T, rel=1e-12)
    assert m["mean_P_free_T"] < m["mean_P_free_avg"] < 1.0


def test_other_free_metrics_against_a_cell_loop(city_run: Any) -> None:
    ds = city_run.dataset
    m = free_metrics(ds)
    h, P = ds["obstacle_height"].values, ds["P"].values
    snr, err = ds["snr_db"].values, ds["s_hat"].values - ds["s"].values
    th, pbar = float(ds.attrs["threshold"]), float(ds.attrs["Pbar"])
    n_free = n_c = explored = explored_c = 0
    sum_c = sq_c = 0.0
    for i in range(h.shape[0]):
        for j in range(h.shape[1]):
            if h[i, j] != 0:
                continue
            n_free += 1
            explored += P[i, j] < pbar
            if snr[i, j] >= th:
                n_c += 1
                explored_c += P[i, j] < pbar
                sum_c += P[i, j]
                sq_c += err[i, j] ** 2
    assert m["C_share_free"] == pytest.approx(n_c / n_free, rel=1e-12)
    assert m["explored_share_free"] == pytest.approx(explored / n_free, rel=1e-12)
    assert m["explored_share_C_free"] == pytest.approx(explored_c / n_c, rel=1e-12)
    assert m["mean_P_connected_free_T"] == pytest.approx(sum_c / n_c, rel=1e-12)
    assert m["rmse_C_free"] == pytest.approx(np.sqrt(sq_c / n_c), rel=1e-12)
    assert explored > 0
    lam = ds["lambda_bar"].values
    agree = np.mean([(lam[i, j] >= 0.5) == (snr[i, j] >= th) for i, j in zip(*np.nonzero(h == 0))])
    assert m["lambda_agreement_free"] == [pytest.approx(agree, rel=1e-12)] * 2


def test_positions_in_obstacles_counts_them(city_run: Any) -> None:
    ds = city_run.dataset
    assert free_metrics(ds)["positions_in_obstacles"] == 0
    grid = cf.Grid(size=(30.0, 30.0), cell=1.0)
    pos = ds["position"].values.reshape(-1, 2)
    ij = grid.cell_of(pos)
    assert int((ds["obstacle_height"].values[ij[:, 0], ij[:, 1]] > 0).sum()) == 0
    # Two positions planted in the buildings are counted.
    bad = ds.copy(deep=True)
    bad["position"][5, 0] = [12.0, 11.0]
    bad["position"][7, 1] = [21.5, 20.0]
    assert free_metrics(bad)["positions_in_obstacles"] == 2


def test_sweep_rows_have_free_columns_only_among_obstacles(city_run: Any) -> None:
    row = run_record(city_run, curve_points=11)
    for key in ("mean_P_free_T", "mean_P_free_avg", "positions_in_obstacles", FREE_CURVE_COLUMN):
        assert key in row
    assert len(row[FREE_CURVE_COLUMN]) == len(row["curve_time"]) == 11
    assert row[FREE_CURVE_COLUMN][-1] == pytest.approx(row["mean_P_free_T"], rel=1e-12)
    assert row["lambda_agreement_free.mean"] == pytest.approx(
        np.mean(compute(city_run.dataset)["lambda_agreement_free"])
    )
    plain = cf.run(cf.Scenario.paper().replace(**{"run.T": 2.0}))
    prow = run_record(plain, curve_points=11)
    assert "mean_P_free" not in plain.dataset
    assert not [k for k in prow if "free" in k or "obstacles" in k]


def test_kernel_mean_P_free_without_and_with_the_mask() -> None:
    """NaN rows until set_free_cells; after, the mean over the mask from the next row."""
    from commfield.world import compiled_kernel, mission_config

    sc = cf.Scenario.paper().replace(
        **{"workspace.size": [20.0, 20.0], "robots.start": [[5.0, 5.0]]}
    )
    factory, mission_cls = compiled_kernel()
    grid = cf.Grid(size=(20.0, 20.0), cell=0.5)
    m = mission_cls(grid._core, mission_config(sc, factory()))
    m.set_robots(np.array([[5.0, 5.0]]), np.array([0], dtype=np.int32), np.array([[5.0, 5.0]]))
    m.advance(3)
    free = np.ones(grid.shape, dtype=bool)
    free[8:12, :] = False  # the disk about (5, 5) covers cells 0..19: some are masked out
    m.set_free_cells(free)
    m.advance(5)
    h = m.history()
    assert np.isnan(h["mean_P_free"][:4]).all() and np.isfinite(h["mean_P_free"][4:]).all()
    P = np.asarray(m.P())
    assert h["mean_P_free"][-1] == pytest.approx(P[free].mean(), rel=1e-12)
    assert h["mean_P_free"][-1] != pytest.approx(h["mean_P"][-1], rel=1e-9)
    with pytest.raises(ValueError, match="free"):
        m.set_free_cells(np.ones((3, 3), dtype=bool))
