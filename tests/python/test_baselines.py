"""Baseline strategies: lane spacing, boustrophedon routes, valid runs, coverage, the
connected lawnmower's region, random waypoints from the seed, and the oracle's maps and
its connectivity against the learned-channel strategy."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate

import commfield as cf
from commfield import _core
from commfield.baselines import (
    ConnectedLawnmower,
    Lawnmower,
    Oracle,
    RandomWaypoint,
    boustrophedon,
    pass_width,
    true_connectivity,
)
from commfield.scenario import Scenario
from commfield.simulation import build_world, run
from commfield.strategies import Mode, available_strategies, get_strategy

needs_kernel = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)

BASELINES = ("lawnmower", "lawnmower_connected", "random_waypoint", "oracle")

# A small scenario with a partly connected workspace (C is about 40-80 % of W).
SMALL = {
    "workspace.size": [50.0, 50.0],
    "channel.beta": 15.0,
    "channel.threshold": 30.0,
    "learning.sample_fraction": 0.01,
    "robots.start": [[12.0, 12.0], [45.0, 45.0]],
    "run.T": 150.0,
}


def test_registered():
    names = available_strategies()
    for name in (*BASELINES, "aware", "oblivious"):
        assert name in names
    assert isinstance(get_strategy("lawnmower"), Lawnmower)
    assert isinstance(get_strategy("lawnmower_connected"), ConnectedLawnmower)
    assert isinstance(get_strategy("random_waypoint"), RandomWaypoint)
    assert isinstance(get_strategy("oracle"), Oracle)
    assert Scenario.paper().replace(strategy="oracle").strategy == "oracle"


@pytest.mark.parametrize(
    ("alpha", "dmax", "P0", "Pbar", "v"), [(0.04, 5.0, 1.0, 0.05, 0.5), (0.1, 3.0, 2.0, 0.1, 1.0)]
)
def test_pass_width_explores_exactly_to_its_edge(alpha, dmax, P0, Pbar, v):
    """A cell at offset y* from a straight pass at speed v gets exactly 1/Pbar - 1/P0."""
    w = pass_width(alpha, dmax, P0, Pbar, v)
    assert w is not None and 0 < w < 2 * dmax
    y = w / 2
    a = math.sqrt(dmax**2 - y**2)
    info, _ = integrate.quad(lambda x: alpha * (x * x + y * y - dmax * dmax) ** 2 / v, -a, a)
    assert info == pytest.approx(1 / Pbar - 1 / P0, rel=1e-10)
    # Nearer cells get more.
    a2 = math.sqrt(dmax**2 - (0.9 * y) ** 2)
    assert (
        integrate.quad(lambda x: alpha * (x * x + (0.9 * y) ** 2 - dmax * dmax) ** 2 / v, -a2, a2)[
            0
        ]
        > info
    )


def test_pass_width_limits():
    assert pass_width(0.04, 5.0, 1.0, 2.0, 0.5) == 10.0  # nothing to learn
    assert pass_width(1e-6, 5.0, 1.0, 0.05, 0.5) is None  # not even the line itself
    with pytest.raises(ValueError, match="speed"):
        pass_width(0.04, 5.0, 1.0, 0.05, 0.0)


def test_boustrophedon_route():
    grid = cf.Grid(size=(40.0, 20.0), cell=1.0)
    r = boustrophedon(grid, (0.0, 20.0), 6.0, start=(1.0, 1.0))
    lanes = np.unique(r[:, 0])
    assert len(lanes) == 4 and np.allclose(np.diff(lanes), 5.0) and lanes[0] == 2.5
    assert np.all(grid.contains(r))
    # Each lane is swept end to end, alternating, starting at the corner nearest the start.
    assert tuple(r[0]) == (2.5, 0.5) and tuple(r[1]) == (2.5, 19.5)
    assert tuple(r[2]) == (7.5, 19.5) and tuple(r[3]) == (7.5, 0.5)
    # From the other side, the lanes are taken the other way.
    r2 = boustrophedon(grid, (0.0, 20.0), 6.0, start=(19.0, 19.0))
    assert r2[0, 0] == 17.5 and r2[0, 1] == 19.5


def test_boustrophedon_clips_lanes_to_the_region():
    grid = cf.Grid(size=(20.0, 20.0), cell=1.0)
    x, y = np.meshgrid(grid.x(), grid.y(), indexing="ij")
    region = (y < 6.0) | (y > 14.0)  # two bands, a gap in the middle
    region[x > 7.0] = False  # nothing right of x = 7 m
    r = boustrophedon(grid, (0.0, 20.0), 4.0, start=(0.0, 0.0), region=region)
    # Lanes at x = 2, 6, 10, 14, 18 m with 4 m bands: those right of 8 m hold no region cell.
    assert sorted(np.unique(r[:, 0])) == [2.0, 6.0], (
        "lanes whose band holds no region cell are skipped"
    )
    ij = grid.cell_of(r)
    assert np.all(region[ij[:, 0], ij[:, 1]]), "every waypoint is in the region"
    # Each lane: two stretches (0.5..5.5 and 14.5..19.5), the gap crossed, not swept.
    for lx in np.unique(r[:, 0]):
        ys = sorted(r[r[:, 0] == lx, 1])
        assert ys == [0.5, 5.5, 14.5, 19.5]


def test_true_connectivity_maps():
    grid = cf.Grid(size=(10.0, 6.0), cell=0.5)
    x, _ = np.meshgrid(grid.x(), grid.y(), indexing="ij")
    snr = 20.0 + 2.0 * x  # a ramp of 2 dB/m along x
    lam, grad = true_connectivity(snr, 30.0, 0.5, 1.5)
    z = (snr - 30.0) / 1.5
    from scipy.stats import norm

    assert np.allclose(lam, norm.cdf(z), atol=1e-15)
    assert np.array_equal(lam >= 0.5, snr >= 30.0)
    assert np.allclose(grad[..., 0], norm.pdf(z) / 1.5 * 2.0, rtol=1e-12)
    assert np.all(grad[..., 1] == 0.0)
    with pytest.raises(ValueError, match="sigma0"):
        Oracle(sigma0=0.0)


@pytest.fixture(scope="module")
def small_runs():
    """Every baseline on one small scenario (and a second seed for random waypoints)."""
    sc = Scenario.paper().replace(**SMALL, seed=3)
    world = build_world(sc)
    runs = {name: run(sc.replace(strategy=name), world=world) for name in BASELINES}
    runs["random_waypoint_again"] = run(sc.replace(strategy="random_waypoint"))
    runs["random_waypoint_seed4"] = run(sc.replace(strategy="random_waypoint", seed=4))
    return sc, world, runs


@needs_kernel
@pytest.mark.parametrize("name", BASELINES)
def test_baseline_runs_are_valid(small_runs, name):
    sc, world, runs = small_runs
    r = runs[name]
    ds = r.dataset
    assert ds.attrs["strategy"] == name
    pos = ds["position"].values
    assert np.all(np.isfinite(pos))
    x0, x1, y0, y1 = world.grid.extent
    assert np.all(
        (pos[..., 0] >= x0) & (pos[..., 0] <= x1) & (pos[..., 1] >= y0) & (pos[..., 1] <= y1)
    )
    assert np.all(np.isin(ds["mode"].values, [0, 1, 2, 3]))
    m = r.metrics()
    for k in ("explored_share_C", "mean_P_T", "rmse_C", "Pi_T"):
        assert math.isfinite(m[k]), k
    mean_P = ds["mean_P"].values
    assert np.all(np.diff(mean_P) <= 1e-15), "Pi(t) never grows"
    assert mean_P[-1] < mean_P[0], "the robots learnt something"
    if name != "oracle":
        # Waypoint planners: mode 2 throughout, at the mode-1 speed.
        assert np.all(ds["mode"].values == int(Mode.GOTO))
        step = np.linalg.norm(np.diff(pos, axis=0), axis=-1)
        assert step.max() <= sc.controller.kappa1 * sc.run.dt * (1 + 1e-9)
        assert step.mean() > 0.5 * sc.controller.kappa1 * sc.run.dt


@needs_kernel
def test_random_waypoint_follows_the_seed(small_runs):
    _, _, runs = small_runs
    a = runs["random_waypoint"].dataset["position"].values
    b = runs["random_waypoint_again"].dataset["position"].values
    c = runs["random_waypoint_seed4"].dataset["position"].values
    assert np.array_equal(a, b), "same scenario, same trajectory, bit for bit"
    assert not np.allclose(a[-1], c[-1]), "another seed, other waypoints"


@needs_kernel
def test_lawnmower_covers_the_workspace():
    """Everywhere connected: one pass of the lanes explores every cell (P < Pbar).

    30 m x 30 m, two robots, 15 m strips of three 5 m lanes: about 100 m of route each,
    200 s at 0.5 m/s. Measured: at T = 220 s the largest P is 0.0096 (Pbar = 0.05); at
    T = 100 s, 62 % of W is explored.
    """
    sc = Scenario.paper().replace(
        **{
            "workspace.size": [30.0, 30.0],
            "channel.beta": 10.0,
            "channel.threshold": -100.0,
            "learning.sample_fraction": 0.02,
            "links.kind": "never",
            "robots.start": [[2.0, 2.0], [28.0, 28.0]],
            "run.T": 220.0,
            "strategy": "lawnmower",
        }
    )
    world = build_world(sc)
    full = run(sc, world=world)
    assert full.metrics()["explored_share_W"] == 1.0
    assert float(full.dataset["P"].max()) < 0.5 * sc.controller.Pbar
    half = run(sc.replace(**{"run.T": 100.0}), world=world)
    assert half.metrics()["explored_share_W"] < 0.8


@pytest.fixture(scope="module")
def paper_worlds():
    """The paper's scenario on seeds 0-5 (T = 600 s): worlds for several strategies each."""
    return {seed: build_world(Scenario.paper().replace(seed=seed)) for seed in range(6)}


def _share_in(region, world, r):
    ij = world.grid.cell_of(r.dataset["position"].values.reshape(-1, 2))
    return float(region[ij[:, 0], ij[:, 1]].mean())


@needs_kernel
def test_connected_lawnmower_keeps_to_the_predicted_region(paper_worlds):
    """On the paper's scenario the connected lawnmower spends more of its time where
    lambda-bar >= 0.5 than the plain one, on every seed (measured on seeds 0-5: 0.64-0.86
    against 0.19-0.79, by 0.07 or more; mean 0.71 against 0.45) and is connected more."""
    inside, plain, conn_c, conn_p = [], [], [], []
    for world in paper_worlds.values():
        sc = world.scenario
        region = world.lambda_bar >= 0.5
        st = ConnectedLawnmower()
        rc = run(sc, strategy=st, world=world)
        rp = run(sc, strategy=Lawnmower(), world=world)
        # Its lanes start and end inside the region's bands.
        for route in st.routes:
            ij = world.grid.cell_of(route)
            half = max(1, round(st.spacing / 2 / world.grid.cell))
            for i, j in ij:
                assert region[max(0, i - half) : i + half + 1, j].any()
        inside.append(_share_in(region, world, rc))
        plain.append(_share_in(region, world, rp))
        conn_c.append(np.mean(rc.metrics()["connected_share"]))
        conn_p.append(np.mean(rp.metrics()["connected_share"]))
    assert all(a > b for a, b in zip(inside, plain)), (inside, plain)
    assert np.mean(inside) > np.mean(plain) + 0.1
    assert np.mean(conn_c) > np.mean(conn_p) + 0.1


@needs_kernel
def test_oracle_is_connected_at_least_as_much_as_aware(paper_worlds):
    """The true channel instead of the learned one: on seeds 0-5 of the paper's scenario
    the mean share of time connected was 0.907 for the oracle against 0.895 for the
    learned-channel strategy (never lower by more than 0.003 on a seed)."""
    oracle, aware = [], []
    for world in paper_worlds.values():
        sc = world.scenario
        oracle.append(np.mean(run(sc, strategy="oracle", world=world).metrics()["connected_share"]))
        aware.append(np.mean(run(sc, strategy="aware", world=world).metrics()["connected_share"]))
    assert np.mean(oracle) >= np.mean(aware), (oracle, aware)
    assert min(o - a for o, a in zip(oracle, aware)) > -0.02, (oracle, aware)


def test_random_waypoint_without_obstacles_draws_plain_uniform_points(small_runs):
    """Without obstacles the waypoints are the uniform draws of the strategy's seed child,
    x then y, in the order the robots need them (as before obstacles existed)."""
    sc, world, _ = small_runs
    planner = RandomWaypoint()
    run(sc.replace(strategy="random_waypoint"), strategy=planner, world=world)
    assert planner.cells is None
    rng = np.random.default_rng(np.random.SeedSequence(sc.seed, spawn_key=(4,)))
    x0, x1, y0, y1 = world.grid.extent
    first = [(rng.uniform(x0, x1), rng.uniform(y0, y1)) for _ in range(2)]
    assert [planner.waypoints[k][0] for k in range(2)] == first
    assert sum(len(w) for w in planner.waypoints) > 2


# A maze of 5 m walls 1 m thick on 40 m x 30 m: three walls across x with a gap alternately
# at the top and the bottom, and a closed courtyard whose inside no robot can reach.
MAZE_WALLS = [
    [8.0, 0.0, 9.0, 24.0],
    [16.0, 6.0, 17.0, 30.0],
    [24.0, 0.0, 25.0, 24.0],
    [30.0, 10.0, 38.0, 11.0],
    [30.0, 19.0, 38.0, 20.0],
    [30.0, 10.0, 31.0, 20.0],
    [37.0, 10.0, 38.0, 20.0],
]


@needs_kernel
def test_random_waypoint_among_buildings_keeps_to_reachable_free_cells():
    """On a maze: every waypoint lies in a free cell its robot can reach (4-connected
    components of the free cells by scipy.ndimage, which the kernel's 8-connected moves
    without corner cutting equal), none in the closed courtyard, no position ever in a
    blocked cell, the robots go around walls to their waypoints, and the draws are uniform
    over the reachable free cells."""
    from scipy import ndimage
    from scipy.stats import chisquare

    from commfield import paths

    footprint = 0.3
    sc = Scenario.paper().replace(
        **{
            "workspace.size": [40.0, 30.0],
            "channel.base": [3.0, 3.0],
            "channel.beta": 15.0,
            "obstacles.shapes": [{"rect": r, "height": 5.0} for r in MAZE_WALLS],
            "learning.obstacle_aware": False,
            "learning.sample_fraction": 0.01,
            "robots.start": [[2.0, 27.0], [20.0, 15.0]],
            "robots.footprint": footprint,
            "controller.kappa1": 1.0,
            "run.T": 200.0,
            "strategy": "random_waypoint",
        }
    )
    planner = RandomWaypoint()
    r = run(sc, strategy=planner)
    grid = cf.Grid(size=sc.workspace.size, cell=sc.workspace.cell)
    heights = np.asarray(r.dataset["obstacle_height"].values)
    # The blocked cells, independently: walls dilated by the footprint (0.3 m reaches the
    # four side neighbours' squares, 0.25 m away, not the diagonal ones, 0.35 m away).
    blocked = ndimage.binary_dilation(
        heights > 0, structure=ndimage.generate_binary_structure(2, 1)
    )
    assert np.array_equal(blocked, paths.free_space_mask(grid, heights, 0.0, footprint))
    labels, _ = ndimage.label(~blocked)  # 4-connected
    starts = grid.cell_of(np.asarray(sc.robots.start))
    courtyard = grid.cell_of(np.array([[34.0, 15.0]]))[0]
    assert not blocked[courtyard[0], courtyard[1]]
    for k in range(2):
        reach = labels == labels[starts[k, 0], starts[k, 1]]
        assert not reach[courtyard[0], courtyard[1]]
        assert np.array_equal(np.flatnonzero(reach), planner.cells[k])
        w = np.asarray(planner.waypoints[k])
        assert len(w) >= 4 and planner.n_arrivals[k] >= 3, (len(w), planner.n_arrivals[k])
        ij = grid.cell_of(w)
        assert reach[ij[:, 0], ij[:, 1]].all()
        assert grid.contains(w).all()
    pos = np.asarray(r.dataset["position"].values)
    ij = grid.cell_of(pos.reshape(-1, 2))
    assert not blocked[ij[:, 0], ij[:, 1]].any()
    # Around the walls: some leg's shortest free path is much longer than the straight line,
    # and the robot took about that long to drive it (speed limit kappa1).
    detours = []
    for k in range(2):
        w = np.asarray(planner.waypoints[k])
        for a, b in itertools.pairwise(w):
            ca, cb = grid.cell_of(np.array([a, b]))
            _, length = paths.shortest_path(grid, blocked, tuple(ca), tuple(cb))
            detours.append(length / max(np.hypot(*(b - a)), 1e-9))
    assert max(detours) > 1.5, detours
    # Uniform over the reachable free cells: counts per 4 m band of x (robot 1's draws, many
    # more of them, from the same generator) against the bands' shares of reachable cells.
    k = 1
    reach = labels == labels[starts[k, 0], starts[k, 1]]
    for _ in range(20000):
        planner._draw(_Ctx(grid), k)
    w = np.asarray(planner.waypoints[k])
    band = np.minimum((w[:, 0] // 4.0).astype(int), 9)
    counts = np.bincount(band, minlength=10)
    cells_per_band = np.bincount(
        np.minimum((grid.centers()[..., 0][reach] // 4.0).astype(int), 9), minlength=10
    )
    present = cells_per_band > 0
    assert (counts[~present] == 0).all()
    expect = cells_per_band[present] / cells_per_band.sum() * counts.sum()
    assert chisquare(counts[present], expect).pvalue > 1e-3


class _Ctx:
    """What RandomWaypoint._draw reads of a context: the grid."""

    def __init__(self, grid):
        self.grid = grid
