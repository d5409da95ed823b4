"""Strategies: the switching decisions of Sec. III-B, the wait guard, the progress guard,
the registry, and the chattering of the paper's literal rule against the default one.

The decision logic is tested against a scripted stand-in for the kernel (so each rule is
exercised exactly); the chattering comparison runs the real kernel on a constructed
two-patch channel.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import commfield as cf
from commfield import _core
from commfield.scenario import Scenario
from commfield.strategies import (
    CommunicationAware,
    Context,
    Decision,
    Mode,
    Oblivious,
    Strategy,
    available_strategies,
    get_strategy,
    register_strategy,
)

needs_kernel = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)


class ScriptedMission:
    """The parts of the kernel a strategy calls, with state set by the test."""

    def __init__(self, grid: cf.Grid, n: int) -> None:
        self.grid = grid
        self.t = 0.0
        self.pos = np.zeros((n, 2))
        self.mode = np.ones(n, dtype=np.int64)
        self.counts = np.zeros(n, dtype=np.int64)
        self.P = np.ones((n, *grid.shape))
        self.connectivity = None
        self.dmax = 5.0
        self.hidden: set[tuple[int, int]] = set()  # cells out of every robot's view

    def senses(self, k: int, x: float, y: float) -> bool:
        ((i, j),) = self.grid.cell_of(np.array([[x, y]]))
        cx, cy = self.grid.x()[i], self.grid.y()[j]
        near = np.hypot(cx - self.pos[k, 0], cy - self.pos[k, 1]) < self.dmax
        return bool(near) and (int(i), int(j)) not in self.hidden

    def time(self) -> float:
        return self.t

    def positions(self) -> np.ndarray:
        return self.pos.copy()

    def modes(self) -> np.ndarray:
        return self.mode.copy()

    def delivered_counts(self) -> np.ndarray:
        return self.counts.copy()

    def P_local(self, k: int) -> np.ndarray:
        return self.P[k].copy()

    def set_connectivity(self, lam, gx, gy) -> None:
        self.connectivity = (np.array(lam), np.array(gx), np.array(gy))

    def destinations(self, robots, exclude=None, min_distance=0.0):
        """Eq. (12) by brute force, as the kernel documents it."""
        x, y = self.grid.x(), self.grid.y()
        lam = self.connectivity[0]
        out, found = [], []
        for r, k in enumerate(robots):
            d = np.hypot(x[:, None] - self.pos[k, 0], y[None, :] - self.pos[k, 1])
            ok = (self.P[k] > self.Pbar) & (d >= min_distance)
            if exclude is not None and exclude[r] is not None:
                ok &= ~exclude[r]
            score = np.where(ok, lam * np.exp(-self.varsigma * d), -np.inf)
            f = bool(np.isfinite(score).any())
            i, j = divmod(int(np.argmax(score)), score.shape[1])
            out.append((x[i], y[j]) if f else tuple(self.pos[k]))
            found.append(f)
        return np.array(out), np.array(found)


@pytest.fixture
def setup():
    sc = Scenario.paper().replace(
        **{
            "workspace.size": (20.0, 10.0),
            "workspace.cell": 0.5,
            "robots.start": ((5.0, 5.0), (15.0, 5.0)),
            "controller.wait_distance": 2.5,
            "controller.max_wait": 3.0,
            "controller.varsigma": 0.1,
            "controller.stall_window": 2.0,
            "controller.stall_distance": 0.5,
            # The planner gets hand-made maps and no channel model: Eq. (9) reads the maps.
            "controller.lambda_eval": "interpolated",
        }
    )
    grid = cf.Grid(sc.workspace.size, sc.workspace.cell)
    m = ScriptedMission(grid, 2)
    m.Pbar, m.varsigma = sc.controller.Pbar, sc.controller.varsigma
    m.pos[:] = sc.robots.start
    lam = np.full(grid.shape, 0.5)
    snr = np.full(grid.shape, 40.0)
    ctx = Context(m, grid, sc, lam, np.zeros(grid.shape + (2,)), snr, 25.0)
    return sc, grid, m, ctx


def _explore_disk(m, k, centre, radius):
    x, y = m.grid.x(), m.grid.y()
    d = np.hypot(x[:, None] - centre[0], y[None, :] - centre[1])
    m.P[k][d < radius] = 0.01


def test_setup_sets_maps_and_starts_in_mode_1(setup):
    _sc, _grid, m, ctx = setup
    s = CommunicationAware()
    assert s.setup(ctx) == [Decision(0, Mode.GRADIENT), Decision(1, Mode.GRADIENT)]
    np.testing.assert_array_equal(m.connectivity[0], ctx.lambda_bar)
    o = Oblivious()
    o.setup(ctx)
    assert (
        (m.connectivity[0] == 1).all()
        and (m.connectivity[1] == 0).all()
        and (m.connectivity[2] == 0).all()
    )


def test_configure_selects_the_kernels_mode_2_exit():
    sc = Scenario.paper()
    cfg = SimpleNamespace(mode2_exit_on_gradient=None)
    CommunicationAware().configure(cfg, sc)
    assert cfg.mode2_exit_on_gradient is False
    CommunicationAware(switching="paper").configure(cfg, sc)
    assert cfg.mode2_exit_on_gradient is True
    CommunicationAware().configure(cfg, sc.replace(**{"controller.switching": "paper"}))
    assert cfg.mode2_exit_on_gradient is True
    with pytest.raises(ValueError, match="unknown switching rule 'x'; allowed: hysteresis, paper"):
        CommunicationAware(switching="x")


def test_stalled_robot_goes_waits_or_stops(setup):
    _sc, _grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    # Everything unexplored, lambda flat: q* is the robot's own cell -> wait (mode 3).
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.robot == 0 and d.mode == Mode.WAIT
    # Its neighbourhood explored: q* is >= wait_distance away -> go (mode 2) to q*.
    _explore_disk(m, 1, m.pos[1], 3.0)
    [d] = s.on_events(ctx, [(1, "stalled")])
    assert d.mode == Mode.GOTO
    assert np.hypot(d.target[0] - 15.0, d.target[1] - 5.0) == pytest.approx(3.0, abs=0.5)
    # Nothing left to explore: stop (mode 0).
    m.P[1][:] = 0.01
    [d] = s.on_events(ctx, [(1, "stalled")])
    assert d.mode == Mode.STOPPED


def test_arrival_connected_resumes_mode_1_disconnected_replans(setup):
    sc, grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    assert s.on_events(ctx, [(0, "arrived")]) == [Decision(0, Mode.GRADIENT)]
    assert s.on_events(ctx, [(0, "gradient"), (0, "arrived")]) == [Decision(0, Mode.GRADIENT)]
    # Arriving where packets do not get through: remember the spot, choose a new q*
    # outside wait_distance of it (so no waiting there).
    ij = grid.cell_of(m.pos[:1])[0]
    ctx.snr_db[ij[0], ij[1]] = 10.0
    [d] = s.on_events(ctx, [(0, "arrived")])
    assert d.mode == Mode.GOTO
    assert np.hypot(d.target[0] - 5.0, d.target[1] - 5.0) >= sc.controller.wait_distance
    assert s.no_signal_spots[0] == [(5.0, 5.0)]
    # Later destinations of that robot skip the spot's neighbourhood too.
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.GOTO and np.hypot(d.target[0] - 5.0, d.target[1] - 5.0) >= 2.5


def test_wait_check_and_the_guard_against_waiting_forever(setup):
    _sc, _grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.WAIT
    # Connected (packets arrive) and q* still close: keep waiting - no decision.
    m.t, m.counts[0] = 1.0, 10
    assert s.on_events(ctx, [(0, "wait_check")]) == []
    # Uncertainty dropped around it: q* moved away -> go.
    _explore_disk(m, 0, m.pos[0], 3.0)
    m.t, m.counts[0] = 2.0, 20
    [d] = s.on_events(ctx, [(0, "wait_check")])
    assert d.mode == Mode.GOTO
    # Disconnected: no packet since it began to wait -> do not wait on; leave for the best
    # cell at least wait_distance away and remember the spot.
    [d] = s.on_events(ctx, [(1, "stalled")])
    assert d.mode == Mode.WAIT
    m.t = 3.0
    [d] = s.on_events(ctx, [(1, "wait_check")])
    assert d.mode == Mode.GOTO and np.hypot(d.target[0] - 15.0, d.target[1] - 5.0) >= 2.5
    assert s.no_signal_spots[1] == [(15.0, 5.0)]
    # Connected but waited max_wait (3 s) with q* still close: leave too.
    m.pos[0] = (10.0, 5.0)
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.WAIT
    for t in (4.0, 5.0):
        m.t, m.counts[0] = t, m.counts[0] + 10
        assert s.on_events(ctx, [(0, "wait_check")]) == []
    m.t, m.counts[0] = 6.0, m.counts[0] + 10
    [d] = s.on_events(ctx, [(0, "wait_check")])
    assert d.mode == Mode.GOTO and np.hypot(d.target[0] - 10.0, d.target[1] - 5.0) >= 2.5
    assert 0 not in s.no_signal_spots  # it was connected: no no-signal spot


def test_a_close_destination_out_of_view_is_driven_to_not_waited_for(setup):
    # Mode 3 waits for P to drop inside the sensing disk; a close q* the robot cannot see
    # (behind a corner: Psi = 0 there) never would, so the robot drives to it.
    _sc, grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    _explore_disk(m, 0, m.pos[0], 1.2)  # q* now about 1.5 m away, inside wait_distance
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.WAIT
    targets, _ = m.destinations([0])
    q = targets[0]
    assert 0 < np.hypot(*(q - m.pos[0])) < s.wait_distance
    m.hidden.add(tuple(int(v) for v in grid.cell_of(targets[:1])[0]))
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.GOTO and d.target == (float(q[0]), float(q[1]))
    # The same at a waiting robot's re-check (it waited while q* was in view).
    m.hidden.clear()
    [d] = s.on_events(ctx, [(0, "stalled")])
    assert d.mode == Mode.WAIT
    m.t, m.counts[0] = 1.0, 10
    assert s.on_events(ctx, [(0, "wait_check")]) == []
    m.hidden.add(tuple(int(v) for v in grid.cell_of(targets[:1])[0]))
    m.t, m.counts[0] = 2.0, 20
    [d] = s.on_events(ctx, [(0, "wait_check")])
    assert d.mode == Mode.GOTO and d.target == (float(q[0]), float(q[1]))


def test_progress_guard_catches_a_dithering_mode_1_robot(setup):
    sc, _grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    assert s.tick_seconds == sc.controller.stall_window
    _explore_disk(m, 0, m.pos[0], 3.0)
    assert s.on_tick(ctx) == []  # first look: anchors only
    m.pos[0] += (0.05, 0.0)  # robot 0 stepped back and forth: net 5 cm
    m.pos[1] += (1.0, 0.0)  # robot 1 moved on
    [d] = s.on_tick(ctx)
    assert d.robot == 0 and d.mode == Mode.GOTO
    m.mode[1] = Mode.GOTO  # not in mode 1: not checked
    assert s.on_tick(ctx) == []


def test_restricted_destination_search_is_exact():
    """The kernel's search over allowed cells equals a brute-force argmax (Eq. 12 over
    U_l minus the no-signal zone and the cells nearer than min_distance)."""
    rng = np.random.default_rng(0)
    grid = cf.Grid((100.0, 60.0), 0.5)
    x, y = grid.x(), grid.y()
    Pbar = 0.05
    for _ in range(200):
        varsigma = float(rng.uniform(0.01, 0.3))
        lam = rng.uniform(0, 1, grid.shape) ** rng.uniform(0.5, 8)
        P = np.where(rng.uniform(size=grid.shape) < rng.uniform(0.001, 1), 1.0, 0.01)
        mask = rng.uniform(size=grid.shape) < 0.3
        xi = rng.uniform((0, 0), (100, 60))
        md = float(rng.choice([0.0, 2.5]))
        d = np.hypot(x[:, None] - xi[0], y[None, :] - xi[1])
        ok = (P > Pbar) & (d >= md) & ~mask
        want = None
        if ok.any():
            score = np.where(ok, lam * np.exp(-varsigma * d), -np.inf)
            i, j = divmod(int(np.argmax(score)), grid.shape[1])
            want = (x[i], y[j])
        q, found = _core.find_destination(grid._core, 1.0 / P, Pbar, lam, varsigma, xi, mask, md)
        assert (tuple(q) if found else None) == want


def test_strategy_searches_outside_its_no_signal_zone(setup):
    """A robot's destinations skip the cells of its no-signal zone, through the kernel's
    restricted search; another robot's are not restricted."""
    _sc, _grid, m, ctx = setup
    s = CommunicationAware()
    s.setup(ctx)
    free, found = s._destinations(ctx, [0, 1])
    assert found.all()
    s._mark_no_signal(0, ctx)
    limited, found = s._destinations(ctx, [0, 1])
    assert found.all()
    assert np.hypot(*(limited[0] - m.pos[0])) >= s.wait_distance
    assert np.array_equal(limited[1], free[1])
    alt = s._best_cell(ctx, 1, m.pos[1], min_distance=4.0)
    assert alt is not None and np.hypot(alt[0] - m.pos[1, 0], alt[1] - m.pos[1, 1]) >= 4.0


def test_registry():
    assert available_strategies()[:2] == ("aware", "oblivious")
    assert type(get_strategy()) is CommunicationAware
    assert type(get_strategy("oblivious")) is Oblivious
    assert get_strategy("aware", switching="paper")._switching_arg == "paper"
    with pytest.raises(ValueError, match="unknown strategy 'nope'; allowed: aware, oblivious"):
        get_strategy("nope")

    class Still(Strategy):
        name = "still"

        def setup(self, ctx):
            return [Decision(k, Mode.STOPPED) for k in range(ctx.n_robots)]

        def on_events(self, ctx, events):
            return []

    register_strategy("still-test", Still)
    try:
        assert "still-test" in available_strategies()
        assert Scenario.paper().replace(strategy="still-test").strategy == "still-test"
        assert isinstance(get_strategy("still-test"), Still)
    finally:
        from commfield import registry

        registry._REGISTRY.pop("still-test")
    with pytest.raises(ValueError, match="callable"):
        register_strategy("x", 3)  # type: ignore[arg-type]


# -- chattering: the paper's literal rule against the default, on a constructed case ------
def two_patch_mission(rule: str, T: float = 150.0):
    """One robot in a small explored-soon patch, a second patch 24 m away; mode 2 at 1 m/s.

    True channel: 30 dB inside two disks of radius 6 m centred at (8, 10) and (32, 10),
    10 dB elsewhere (threshold 25 dB); the planner's lambda-bar is a logistic of the
    distance to the nearer centre (width 1 m) with its exact gradient.
    """
    from commfield.simulation import drive, mission_config

    sc = Scenario.paper().replace(
        **{
            "workspace.size": (40.0, 20.0),
            "robots.start": ((8.0, 10.0),),
            "run.T": T,
            "controller.speed_limit": 1.0,
            "controller.switching": rule,
            "links.kind": "never",
            # lambda-bar is the constructed logistic map (no channel model): interpolated.
            "controller.lambda_eval": "interpolated",
        }
    )
    g = cf.Grid(sc.workspace.size, sc.workspace.cell)
    c = g.centers()
    centres = np.array([[8.0, 10.0], [32.0, 10.0]])
    R, w = 6.0, 1.0
    d = np.linalg.norm(c[:, :, None, :] - centres, axis=-1)
    near = np.argmin(d, axis=-1)
    dn = np.take_along_axis(d, near[..., None], -1)[..., 0]
    lam = 1.0 / (1.0 + np.exp(-(R - dn) / w))
    unit = (c - centres[near]) / np.maximum(dn, 1e-9)[..., None]
    grad = np.ascontiguousarray(-(lam * (1 - lam) / w)[..., None] * unit)
    snr = np.where(dn < R, 30.0, 10.0)
    cfg = mission_config(sc)
    strat = CommunicationAware()
    strat.configure(cfg, sc)
    m = _core.Mission(g._core, cfg)
    m.set_field(np.zeros(g.shape))
    m.set_snr(snr, 25.0)
    ctx = Context(m, g, sc, lam, grad, snr, 25.0)
    first = strat.setup(ctx)
    start = np.array(sc.robots.start)
    m.set_robots(start, np.array([int(x.mode) for x in first], dtype=np.int32), start)
    drive(ctx, strat)
    h = m.history()
    in_right = np.linalg.norm(h["position"][:, 0] - centres[1], axis=1) < R
    switches = int((h["mode"][1:, 0] != h["mode"][:-1, 0]).sum())
    return switches, bool(in_right.any()), h


@needs_kernel
def test_default_rule_does_not_chatter_where_the_papers_rule_does():
    """Once the first patch is explored, q* lies in the second one. Leaving the first,
    the robot meets unexplored cells at once, so ||f|| >= eps1 with the connectivity
    term pointing back: the paper's rule returns to mode 1 and is pulled back into the
    first patch, again and again; the default commits to q* and gets there."""
    sw_paper, reached_paper, _ = two_patch_mission("paper")
    sw_default, reached_default, h = two_patch_mission("hysteresis")
    assert reached_default and not reached_paper
    assert sw_paper > 10 * sw_default
    # The default's switches are few per minute (decisions, not oscillation).
    assert sw_default / (h["time"][-1] / 60.0) < 15
