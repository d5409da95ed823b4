"""Free space and shortest free paths (commfield.paths), checked against SciPy's Dijkstra and
brute force, and the mission kernel among obstacles: robots never inside a blocked cell,
mode 2 along the shortest free path, Eq. (12) over path lengths, speed and acceleration
limits in every mode, and a mission that ends once the connected region is explored."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

import commfield as cf
from commfield import _core, paths

# ---------------------------------------------------------------------------------- helpers


def grid_graph(blocked: np.ndarray, h: float) -> Any:
    """The 8-connected free-cell graph, built independently: side edges h, diagonal edges
    sqrt(2) h only between two free side cells."""
    nx, ny = blocked.shape
    free = ~blocked
    rows: list[int] = []
    cols: list[int] = []
    w: list[float] = []
    for i in range(nx):
        for j in range(ny):
            if not free[i, j]:
                continue
            for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1), (-1, 0), (0, -1), (-1, -1), (-1, 1)):
                a, b = i + di, j + dj
                if not (0 <= a < nx and 0 <= b < ny) or not free[a, b]:
                    continue
                if di and dj and not (free[i + di, j] and free[i, j + dj]):
                    continue
                rows.append(i * ny + j)
                cols.append(a * ny + b)
                w.append(h * (np.sqrt(2.0) if di and dj else 1.0))
    return coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()


def random_blocked(rng: np.random.Generator, shape: tuple[int, int], density: float) -> np.ndarray:
    return rng.random(shape) < density


def maze(nx: int, ny: int) -> np.ndarray:
    """Walls every 8 cells along x, with a gap alternately at the top and the bottom."""
    b = np.zeros((nx, ny), dtype=bool)
    for k, i in enumerate(range(8, nx - 4, 8)):
        b[i : i + 2, :] = True
        if k % 2 == 0:
            b[i : i + 2, ny - 6 :] = False
        else:
            b[i : i + 2, :6] = False
    return b


def cell_of(g: cf.Grid, p: np.ndarray) -> np.ndarray:
    return np.asarray(g.cell_of(np.asarray(p, dtype=np.float64).reshape(-1, 2)))


# ---------------------------------------------------------------------------------- paths


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("density", [0.0, 0.15, 0.35])
def test_distances_equal_scipy_dijkstra(seed: int, density: float) -> None:
    rng = np.random.default_rng(seed)
    g = cf.Grid(size=(12.0, 9.0), cell=0.5)
    blocked = random_blocked(rng, g.shape, density)
    free = np.argwhere(~blocked)
    src = tuple(free[rng.integers(len(free))])
    d, nxt = paths.distance_field(g, blocked, src)
    ref = dijkstra(grid_graph(blocked, g.cell), indices=src[0] * g.shape[1] + src[1])
    ref = ref.reshape(g.shape)
    ref[blocked] = np.inf
    assert np.array_equal(np.isinf(d), np.isinf(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(d[fin], ref[fin], rtol=1e-12, atol=0.0)
    # next points one edge nearer: d(c) = d(next) + edge length.
    for i, j in free[rng.integers(len(free), size=30)]:
        n = int(nxt[i, j])
        if n < 0:
            assert (i, j) == src or not np.isfinite(d[i, j])
            continue
        a, b = divmod(n, g.shape[1])
        step = g.cell * np.hypot(a - i, b - j)
        assert d[i, j] == pytest.approx(d[a, b] + step, rel=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_shortest_path_is_free_connected_and_as_long_as_the_distance(seed: int) -> None:
    rng = np.random.default_rng(seed)
    g = cf.Grid(size=(15.0, 15.0), cell=0.5)
    blocked = random_blocked(rng, g.shape, 0.25)
    free = np.argwhere(~blocked)
    src = tuple(free[0])
    d, _ = paths.distance_field(g, blocked, src)
    reach = np.argwhere(np.isfinite(d))
    goal = tuple(reach[-1])
    pts, length = paths.shortest_path(g, blocked, src, goal)
    assert length == d[goal]
    cells = cell_of(g, pts)
    assert not blocked[cells[:, 0], cells[:, 1]].any()
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max() == 1 and (steps.sum(axis=1) >= 1).all()
    seg = np.hypot(*np.diff(pts, axis=0).T)
    assert seg.sum() == pytest.approx(length, rel=1e-12)
    for a, b in itertools.pairwise(pts):
        assert paths.segment_free(g, blocked, a, b)
    # An unreachable goal: no path.
    walled = np.zeros(g.shape, dtype=bool)
    walled[10, :] = True
    p2, l2 = paths.shortest_path(g, walled, (0, 0), (20, 0))
    assert p2.shape == (0, 2) and l2 == np.inf


def test_inflation_matches_brute_force() -> None:
    rng = np.random.default_rng(5)
    g = cf.Grid(size=(8.0, 6.0), cell=0.5)
    heights = np.where(rng.random(g.shape) < 0.05, rng.uniform(0.2, 3.0, g.shape), 0.0)
    x, y = g.x(), g.y()
    h = g.cell
    for robot_height in (0.0, 1.0):
        tall = heights > robot_height
        for r in (0.0, 0.3, 0.6, 1.2):
            got = paths.free_space_mask(g, heights, robot_height, r)
            ref = tall.copy()
            for a, b in np.argwhere(tall):
                lx, ly = x[a] - h / 2, y[b] - h / 2
                ex = np.maximum.reduce([lx - x, np.zeros_like(x), x - (lx + h)])
                ey = np.maximum.reduce([ly - y, np.zeros_like(y), y - (ly + h)])
                ref |= ex[:, None] ** 2 + ey[None, :] ** 2 < r * r
            assert np.array_equal(got, ref), (robot_height, r)
    assert np.array_equal(paths.inflate(g, heights > 0, 0.0), heights > 0)


def test_bad_inputs_raise_value_errors() -> None:
    g = cf.Grid(size=(4.0, 4.0), cell=0.5)
    b = np.zeros(g.shape, dtype=bool)
    b[2, 2] = True
    with pytest.raises(ValueError, match=r"source cell \(2, 2\) is blocked"):
        paths.distance_field(g, b, (2, 2))
    with pytest.raises(ValueError, match="source = \\(8, 0\\) must lie in the grid"):
        paths.distance_field(g, b, (8, 0))
    with pytest.raises(ValueError, match="grid's shape"):
        paths.distance_field(g, b[:-1], (0, 0))
    with pytest.raises(ValueError, match="boolean"):
        paths.distance_field(g, b.astype(float), (0, 0))
    with pytest.raises(ValueError, match="radius"):
        paths.inflate(g, b, -1.0)
    with pytest.raises(ValueError, match="footprint"):
        paths.free_space_mask(g, np.zeros(g.shape), 0.0, float("nan"))
    with pytest.raises(ValueError, match="NaN"):
        paths.free_space_mask(g, np.full(g.shape, np.nan))
    with pytest.raises(ValueError, match="offset"):
        paths.distance_field(g, b, (0, 0), offset=-1.0)
    with pytest.raises(ValueError, match="cell \\(i, j\\)"):
        paths.shortest_path(g, b, "ab", (0, 0))
    with pytest.raises(ValueError, match="inside the workspace"):
        paths.segment_free(g, b, (0.1, 0.1), (9.0, 0.1))


# ---------------------------------------------------------------------------------- mission

NX, NY, H = 64, 40, 0.5


def kernel_config(**over: Any) -> Any:
    c = _core.MissionConfig()
    values: dict[str, Any] = dict(
        n_robots=2,
        dt=0.1,
        n_steps=1500,
        P0=1.0,
        psi_alpha=0.04,
        psi_dmax=3.0,
        Pbar=0.05,
        kappa1=0.5,
        kappa2=2.0,
        rho=50.0,
        eps1=0.5,
        varsigma=0.1,
        arrive_tol=0.3,
        wait_check_steps=10,
        link_kind="always",
        seed=3,
    )
    values.update(over)
    for k, v in values.items():
        setattr(c, k, v)
    return c


def kernel_grid() -> Any:
    return _core.Grid(0.0, 0.0, H, NX, NY)


def drive(m: Any, max_events: int = 10_000) -> list[tuple[int, str]]:
    """A simple switching loop: stalled / wait_check -> q* (mode 2), arrived -> mode 1;
    a done robot (found False) goes to its hold target and stops there."""
    seen: list[tuple[int, str]] = []
    holding: set[int] = set()
    for _ in range(max_events):
        ev = m.advance(10**9)
        seen += ev
        if any(kind == "end" for _, kind in ev):
            break
        for k, kind in ev:
            if kind in ("stalled", "wait_check"):
                targets, fnd = m.destinations([k])
                t = np.asarray(targets)[0]
                if bool(np.asarray(fnd)[0]):
                    m.set_robot(k, 2, t)
                elif np.hypot(*(t - np.asarray(m.positions())[k])) > 1e-12:
                    holding.add(k)
                    m.set_robot(k, 2, t)
                else:
                    m.set_robot(k, 0, t)
            elif kind == "arrived":
                m.set_robot(k, 0 if k in holding else 1, np.asarray(m.positions())[k])
    return seen


def in_blocked(blocked: np.ndarray, pos: np.ndarray) -> np.ndarray:
    p = pos.reshape(-1, 2)
    i = np.clip(np.floor(p[:, 0] / H).astype(int), 0, NX - 1)
    j = np.clip(np.floor(p[:, 1] / H).astype(int), 0, NY - 1)
    return np.asarray(blocked[i, j])


@pytest.mark.parametrize("occlusion", [False, True])
def test_maze_mission_never_enters_a_blocked_cell(occlusion: bool) -> None:
    blocked = maze(NX, NY)
    c = kernel_config(blocked=blocked, footprint=0.0, occlusion=occlusion)
    m = _core.Mission(kernel_grid(), c)
    m.set_robots(np.array([[1.0, 1.0], [2.0, 18.0]]), np.array([1, 1], np.int32), np.zeros((2, 2)))
    events = drive(m)
    pos = np.asarray(m.history()["position"])
    assert pos.shape[0] == 1501
    assert in_blocked(blocked, pos).sum() == 0
    # The robots got past the first wall (x = 4 m) into the next corridors.
    assert pos[:, :, 0].max() > 4.5
    assert any(kind == "arrived" for _, kind in events)
    # No jumps through walls: each step's segment stays free, or (a mode-1 step slid along
    # a wall) its two axis-parallel legs, in one order or the other.
    g = cf.Grid(size=(NX * H, NY * H), cell=H)
    n_slid = 0
    for k in range(2):
        for a, b in zip(pos[:-1, k], pos[1:, k]):
            if np.array_equal(a, b) or paths.segment_free(g, blocked, a, b):
                continue
            n_slid += 1
            corners = (np.array([a[0], b[1]]), np.array([b[0], a[1]]))
            assert any(
                paths.segment_free(g, blocked, a, c) and paths.segment_free(g, blocked, c, b)
                for c in corners
            ), (a, b)
    # Sensing through the walls, the gradient pulls the robots into them: they slide. With
    # occlusion the cells behind a wall do not pull (they are not sensed).
    if not occlusion:
        assert n_slid > 0


def test_mode_two_follows_the_shortest_free_path() -> None:
    blocked = maze(NX, NY)
    g = cf.Grid(size=(NX * H, NY * H), cell=H)
    start, goal = np.array([2.25, 2.25]), np.array([7.25, 2.25])  # either side of the wall at x=4
    c = kernel_config(n_robots=1, n_steps=2000, blocked=blocked, kappa2=0.05)
    m = _core.Mission(kernel_grid(), c)
    m.set_robots(start.reshape(1, 2), np.array([2], np.int32), goal.reshape(1, 2))
    ev = m.advance(10**9)
    assert ev == [(0, "arrived")]
    pos = np.asarray(m.history()["position"])[:, 0]
    assert not in_blocked(blocked, pos).any()
    travelled = np.hypot(*np.diff(pos, axis=0).T).sum()
    _, length = paths.shortest_path(
        g, blocked, tuple(cell_of(g, start)[0]), tuple(cell_of(g, goal)[0])
    )
    assert length > 3 * np.hypot(*(goal - start))  # around the wall's far end
    # The robot drove the path: no longer than it (between cells it heads for the next
    # cell's centre, which cuts a path corner inside free cells), no real shortcut, and
    # every step's segment free.
    assert 0.95 * length <= travelled <= length + 1e-9
    for a, b in itertools.pairwise(pos):
        assert paths.segment_free(g, blocked, a, b)
    # Eq. (13) along the path: the remaining length L shrinks by exp(-kappa2 dt) each step
    # (the first two steps stay on the path's first segment).
    step = np.hypot(*np.diff(pos[:3], axis=0).T)
    assert step[0] == pytest.approx(length * (1 - np.exp(-0.05 * 0.1)), rel=1e-12)
    assert step[1] / step[0] == pytest.approx(np.exp(-0.05 * 0.1), rel=1e-12)


def test_destinations_use_path_lengths_and_reachable_cells() -> None:
    rng = np.random.default_rng(7)
    blocked = maze(NX, NY)
    blocked[40:42, :] = True  # the third wall closed: cells beyond it are unreachable
    lam = rng.uniform(0.2, 1.0, (NX, NY))
    lam[50:, :] = 1.0  # the unreachable side is the most attractive
    c = kernel_config(n_robots=1, blocked=blocked)
    m = _core.Mission(kernel_grid(), c)
    m.set_connectivity(lam, np.zeros((NX, NY)), np.zeros((NX, NY)))
    xi = np.array([[3.1, 9.7]])
    m.set_robots(xi, np.array([0], np.int32), xi)
    targets, found = m.destinations([0])
    q = np.asarray(targets)[0]
    assert bool(np.asarray(found)[0])
    # Brute force with SciPy's path lengths from the robot's cell, plus the way to its centre.
    g = cf.Grid(size=(NX * H, NY * H), cell=H)
    ci, cj = cell_of(g, xi[0])[0]
    offset = np.hypot(xi[0, 0] - g.x()[ci], xi[0, 1] - g.y()[cj])
    d = dijkstra(grid_graph(blocked, H), indices=ci * NY + cj).reshape(NX, NY) + offset
    score = np.where(np.isfinite(d), lam * np.exp(-0.1 * d), -np.inf)
    best = np.unravel_index(np.argmax(score), score.shape)
    np.testing.assert_allclose(q, [g.x()[best[0]], g.y()[best[1]]], atol=1e-12)
    assert q[0] < 20.0  # never beyond the closed wall


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_speed_limit_holds_in_every_mode(with_obstacles: bool) -> None:
    v = 0.3
    extra: dict[str, Any] = {"blocked": maze(NX, NY)} if with_obstacles else {}
    c = kernel_config(speed_limit=v, kappa1=0.5, kappa2=5.0, **extra)
    m = _core.Mission(kernel_grid(), c)
    m.set_robots(
        np.array([[1.0, 1.0], [2.0, 18.0]]),
        np.array([1, 2], np.int32),
        np.array([[1.0, 1.0], [3.0, 15.0]]),
    )
    drive(m)
    hist = m.history()
    pos, mode = np.asarray(hist["position"]), np.asarray(hist["mode"])
    step = np.hypot(*np.moveaxis(np.diff(pos, axis=0), -1, 0))
    assert step.max() <= v * 0.1 * (1 + 1e-12)
    # Both modes moved, at the limit.
    for md in (1, 2):
        moving = step[mode[:-1] == md]
        assert moving.size > 0 and moving.max() == pytest.approx(v * 0.1, rel=1e-9)


@pytest.mark.parametrize(("mode", "a"), [(1, 2.0), (2, 0.5)])
def test_acceleration_limit(mode: int, a: float) -> None:
    c = kernel_config(n_robots=1, n_steps=100, accel_limit=a, kappa1=0.5, eps1=1e-9)
    m = _core.Mission(kernel_grid(), c)
    # Mode 1 starts by the workspace's edge (its clipped disk gives f != 0), mode 2 far from q*.
    start = np.array([[0.6, 10.0]]) if mode == 1 else np.array([[5.0, 10.0]])
    m.set_robots(start, np.array([mode], np.int32), np.array([[25.0, 10.0]]))
    while m.step() < 100:
        m.advance(100)
    pos = np.asarray(m.history()["position"])[:, 0]
    speed = np.hypot(*np.diff(pos, axis=0).T) / 0.1
    assert speed[0] == pytest.approx(a * 0.1, rel=1e-12)  # from rest
    assert np.diff(speed).max() <= a * 0.1 * (1 + 1e-9)
    # It does reach its mode's speed (kappa1 = 0.5 m/s, or Eq. 13's kappa2 |q* - xi|).
    assert speed.max() > 0.45


def test_bad_positions_and_targets_with_obstacles() -> None:
    blocked = maze(NX, NY)
    m = _core.Mission(kernel_grid(), kernel_config(n_robots=1, blocked=blocked))
    with pytest.raises(ValueError, match=r"robot 0 = \(4.2, 1\) lies in a blocked cell"):
        m.set_robots(np.array([[4.2, 1.0]]), np.array([1], np.int32), np.zeros((1, 2)))
    m.set_robots(np.array([[1.0, 1.0]]), np.array([1], np.int32), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="lies in a blocked cell"):
        m.set_robot(0, 2, np.array([4.2, 1.0]))
    closed = blocked.copy()
    closed[8:10, :] = True
    m2 = _core.Mission(kernel_grid(), kernel_config(n_robots=1, blocked=closed))
    m2.set_robots(np.array([[1.0, 1.0]]), np.array([1], np.int32), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="cannot be reached"):
        m2.set_robot(0, 2, np.array([6.0, 1.0]))
    assert np.asarray(m2.modes())[0] == 1  # unchanged by the refused decision
    with pytest.raises(ValueError, match="blocked must have the grid's shape"):
        _core.Mission(kernel_grid(), kernel_config(blocked=blocked[:-1]))
    with pytest.raises(ValueError, match="accel_limit"):
        _core.Mission(kernel_grid(), kernel_config(accel_limit=-1.0))
    with pytest.raises(ValueError, match="footprint"):
        _core.Mission(kernel_grid(), kernel_config(footprint=-1.0))


def test_stop_when_done_ends_the_run_early_in_connected_cells() -> None:
    lam = np.zeros((NX, NY))
    lam[:16, :16] = 1.0  # a small predicted connected region
    snr = np.where(lam >= 0.5, 30.0, 0.0)
    # arrive_tol < h / 2: a robot arriving at a cell centre is inside that cell.
    c = kernel_config(n_steps=20_000, stop_when_done=True, blocked=maze(NX, NY), arrive_tol=0.2)
    m = _core.Mission(kernel_grid(), c)
    m.set_connectivity(lam, np.zeros((NX, NY)), np.zeros((NX, NY)))
    m.set_snr(snr, 25.0)
    m.set_robots(np.array([[1.0, 1.0], [6.0, 6.0]]), np.array([1, 1], np.int32), np.zeros((2, 2)))
    drive(m)
    assert m.ended_early()
    assert m.step() < 20_000
    done_time = np.asarray(m.done_time())
    assert np.isfinite(done_time).all() and (done_time <= m.time()).all()
    assert np.asarray(m.done()).all()
    ij = cell_of(cf.Grid(size=(NX * H, NY * H), cell=H), np.asarray(m.positions()))
    assert (snr[ij[:, 0], ij[:, 1]] >= 25.0).all()  # both hold in connected cells
    assert (np.asarray(m.modes()) == 0).all()
    # Every free cell of the region is explored (P < Pbar for each robot's P_l).
    region = (lam >= 0.5) & ~maze(NX, NY)
    for k in range(2):
        assert (np.asarray(m.P_local(k))[region] < 0.05).all()
    hist = m.history()
    assert np.asarray(hist["time"])[-1] == pytest.approx(m.time())
    assert (np.asarray(hist["mode"])[-1] == 0).all()  # the last row is the final state
    # Without stop_when_done the same run goes on to n_steps.
    c2 = kernel_config(n_steps=3000, stop_when_done=False, blocked=maze(NX, NY), arrive_tol=0.2)
    m2 = _core.Mission(kernel_grid(), c2)
    m2.set_connectivity(lam, np.zeros((NX, NY)), np.zeros((NX, NY)))
    m2.set_snr(snr, 25.0)
    m2.set_robots(np.array([[1.0, 1.0], [6.0, 6.0]]), np.array([1, 1], np.int32), np.zeros((2, 2)))
    drive(m2)
    assert not m2.ended_early() and m2.step() == 3000


# ---------------------------------------------------------------------------------- a run


class _MazeAware(cf.CommunicationAware):
    """The aware planner on a kernel whose robots drive among the walls of ``heights``."""

    def __init__(self, heights: np.ndarray, footprint: float) -> None:
        super().__init__()
        self.heights = heights
        self.footprint = footprint

    def configure(self, config: Any, scenario: cf.Scenario) -> None:
        from commfield.world import set_motion_obstacles

        g = cf.Grid(size=scenario.workspace.size, cell=scenario.workspace.cell)
        set_motion_obstacles(config, g, self.heights, robot_height=0.3, footprint=self.footprint)


def test_a_run_among_walls_keeps_every_robot_in_free_cells() -> None:
    sc = cf.Scenario.paper().replace(
        **{
            "workspace.size": (40.0, 30.0),
            "channel.base": (5.0, 5.0),
            "robots.start": ((3.0, 3.0), (3.0, 25.0)),
            "run.T": 150.0,
        }
    )
    g = cf.Grid(size=(40.0, 30.0), cell=0.5)
    heights = np.where(maze(*g.shape), 2.5, 0.0)
    heights[30:34, 10:14] = 0.2  # lower than the robots' 0.3 m: passable
    footprint = 0.3
    blocked = paths.free_space_mask(g, heights, 0.3, footprint)
    run = cf.run(sc, strategy=_MazeAware(heights, footprint))
    pos = run.dataset["position"].values
    ij = cell_of(g, pos.reshape(-1, 2))
    assert blocked[ij[:, 0], ij[:, 1]].sum() == 0
    assert pos.shape[0] >= 2
    assert "end_time" in run.dataset.attrs and "done_time" in run.dataset.attrs
    # The inflated walls are wider than the walls themselves (footprint 0.3 m > h / 2).
    assert blocked.sum() > (heights > 0.3).sum()
    assert not blocked[30:34, 10:14].all()


def test_lawnmower_among_buildings_keeps_to_reachable_free_cells():
    """Among obstacles a waypoint planner's routes keep only free cells reachable from the
    robot's start, and its robots never stand in a blocked cell."""
    import commfield as cf
    from commfield.baselines import Lawnmower

    sc = cf.Scenario.city().replace(**{"run.T": 30.0, "strategy": "lawnmower"})
    planner = Lawnmower()
    r = cf.run(sc, strategy=planner)
    blocked = np.asarray(r.dataset.obstacle_height.values) > 0
    grid = cf.Grid(size=sc.workspace.size, cell=sc.workspace.cell, origin=sc.workspace.origin)
    for route in planner.routes:
        ij = grid.cell_of(route)
        assert not blocked[ij[:, 0], ij[:, 1]].any()
    pos = np.asarray(r.dataset.position.values).reshape(-1, 2)
    ij = grid.cell_of(pos)
    assert not blocked[ij[:, 0], ij[:, 1]].any()
