"""Robot-robot links among obstacles: a pair across a wall against the same distance in free
space, the knife-edge loss of the pair against an independent NumPy/SciPy profile, line of
sight for disk links, and the scenario key ``links.obstacles`` reaching the kernel.

The reference profile: the straight path between the two antennas (both at the robots'
antenna height) crosses the half-cell lattice (cell boundaries and cell-centre lines) at
points whose tops are the bilinear interpolation of the cell-centre tops
(``scipy.interpolate.RegularGridInterpolator``); within one cell of either antenna a top
is scaled down linearly to 0. Over one building every secondary edge of Deygout's
construction lies on the principal's own obstacle and counts for nothing, so the loss is
the single knife edge of ITU-R P.526, J(nu) of Eq. (31) at the largest
nu = (h - z) sqrt(2 / lambda (1/d1 + 1/d2)) (Eq. 26).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import commfield as cf
import commfield.simulation as sim
from commfield import _core

H = 0.5  # cell (m)
ANTENNA = 1.5
FREQ = 2.4e9
K, N_PL = 60.0, 2.0

GRID = cf.Grid(size=(20.0, 20.0), cell=H)
HEIGHTS = np.zeros(GRID.shape)
HEIGHTS[20:22, 0:20] = 8.0  # a wall: x in [10, 11), y in [0, 10), 8 m tall
OBS = cf.Obstacles(GRID, HEIGHTS, antenna_height=ANTENNA)

# Robots 0-1 across the wall on a slanted path; 2-3 the same vector apart, beside the wall.
ACROSS = np.array([[7.1, 3.2], [13.3, 5.9]])
BESIDE = ACROSS + [0.0, 10.4]
D = float(np.hypot(*(ACROSS[1] - ACROSS[0])))


def reference_loss_db(a: np.ndarray, b: np.ndarray) -> float:
    """The knife-edge loss of the path a -> b over HEIGHTS, computed independently."""
    d = b - a
    dist = float(np.hypot(*d))
    t = []
    for k in range(2):  # lattice lines x = m h / 2 (k = 0) and y = m h / 2 (k = 1)
        if d[k] != 0.0:
            lo, hi = sorted((a[k], b[k]))
            m = np.arange(np.ceil(lo / (H / 2)), np.floor(hi / (H / 2)) + 1)
            t.append((m * H / 2 - a[k]) / d[k])
    ts = np.unique(np.concatenate(t))
    ts = ts[(ts > 0.0) & (ts < 1.0)]
    centres = (GRID.x(), GRID.y())
    top = RegularGridInterpolator(centres, HEIGHTS, method="linear")
    p = a + ts[:, None] * d
    p = np.column_stack([np.clip(p[:, k], centres[k][0], centres[k][-1]) for k in range(2)])
    s = ts * dist
    h = top(p) * np.minimum(1.0, np.minimum(s, dist - s) / H)
    keep = h >= 0.1  # no fade: the edge is well above it
    s, h = s[keep], h[keep]
    if len(s) == 0:
        return 0.0
    lam = 299792458.0 / FREQ
    nu = (h - ANTENNA) * np.sqrt(2.0 / lam * (1.0 / s + 1.0 / (dist - s)))
    u = nu.max() - 0.1
    return float(6.9 + 20.0 * np.log10(np.sqrt(u * u + 1.0) + u)) if nu.max() > -0.78 else 0.0


def test_the_reference_sees_the_wall() -> None:
    loss = reference_loss_db(*ACROSS)
    assert 30.0 < loss < 50.0, loss
    assert reference_loss_db(*BESIDE) == 0.0
    # The core's loss of that path (one robot as a base of height 0), both ways.
    for a, b in (ACROSS, ACROSS[::-1]):
        g = OBS.geometry_at(b[None, :], a, 0.0, FREQ)
        assert not g.los[0]
        assert g.diffraction_db[0] == pytest.approx(loss, rel=1e-12)
    g = OBS.geometry_at(BESIDE[1:], BESIDE[0], 0.0, FREQ)
    assert g.los[0] and g.diffraction_db[0] == 0.0


def kernel(kind: str, n_steps: int = 100, **links: Any) -> Any:
    c = _core.MissionConfig(n_robots=4, dt=0.1, n_steps=n_steps, link_kind=kind, **links)
    return _core.Mission(GRID._core, c)


def links_at(m: Any, positions: np.ndarray) -> np.ndarray:
    m.set_robots(positions, np.zeros(len(positions), np.int32), positions)
    m.advance(1)
    return np.asarray(m.links())


@pytest.mark.parametrize("margin", [-0.01, 0.01])
def test_a_fading_link_across_a_wall_loses_the_knife_edge_loss(margin: float) -> None:
    """Without spread the link is the gain's sign: the free-space gain at the pair's distance
    less the reference loss, against thresholds 0.01 dB either side of it."""
    loss = reference_loss_db(*ACROSS)
    gain = K - 10.0 * N_PL * np.log10(D)
    th = gain - loss + margin
    pos = np.vstack([ACROSS, BESIDE])
    m = kernel("fading", link_K=K, link_n=N_PL, link_sigma=0.0, link_threshold=th)
    free = kernel("fading", link_K=K, link_n=N_PL, link_sigma=0.0, link_threshold=th)
    cf.world.set_link_obstacles(m, OBS, FREQ)
    walls, open_space = links_at(m, pos), links_at(free, pos)
    assert open_space[0, 1] and open_space[2, 3]  # free space: the same distance links
    assert walls[2, 3]  # beside the wall: no loss
    assert walls[0, 1] == (margin < 0), (margin, gain, loss)
    assert np.array_equal(walls, walls.T) and walls.diagonal().all()


def test_fading_links_over_steps_keep_the_draws() -> None:
    """With spread: the same draws as in free space, and across the wall the link holds on
    the share of steps the loss leaves (binomial check against the normal CDF)."""
    from scipy.stats import binomtest, norm

    loss = reference_loss_db(*ACROSS)
    gain = K - 10.0 * N_PL * np.log10(D)
    sigma = 4.0
    th = gain - loss + 2.0  # P(link) = Phi(-0.5) across, ~1 beside
    pos = np.vstack([ACROSS, BESIDE])
    n, hits = 2000, 0
    fading = {"link_K": K, "link_n": N_PL, "link_sigma": sigma, "link_threshold": th}
    m, free = kernel("fading", n + 1, **fading), kernel("fading", n + 1, **fading)
    cf.world.set_link_obstacles(m, OBS, FREQ)
    for mm in (m, free):
        mm.set_robots(pos, np.zeros(4, np.int32), pos)
    for _ in range(n):
        m.advance(1)
        free.advance(1)
        lw, lf = np.asarray(m.links()), np.asarray(free.links())
        hits += int(lw[0, 1])
        # The pairs without an obstacle between them link exactly as in free space.
        assert lw[2, 3] == lf[2, 3] and lw[0, 2] == lf[0, 2] and lw[1, 3] == lf[1, 3]
        assert lf[0, 1] or not lw[0, 1]  # a wall only ever removes a link
    assert m.step() == n
    p = float(norm.cdf((gain - loss - th) / sigma))
    assert binomtest(hits, n, p).pvalue > 1e-3, (hits, n, p)


def test_a_disk_link_needs_line_of_sight() -> None:
    m = kernel("disk", link_radius=8.0)
    free = kernel("disk", link_radius=8.0)
    cf.world.set_link_obstacles(m, OBS, FREQ)
    pos = np.vstack([ACROSS, BESIDE])
    walls, open_space = links_at(m, pos), links_at(free, pos)
    assert open_space[0, 1] and open_space[2, 3]
    assert not walls[0, 1] and walls[2, 3]
    # Line of sight, independently: the segment (at the antennas' height, below the wall's
    # top) passes through a wall cell's interior.
    t = np.linspace(0.0, 1.0, 20001)[1:-1, None]
    for (a, b), linked in (((0, 1), walls[0, 1]), ((2, 3), walls[2, 3]), ((0, 2), walls[0, 2])):
        q = pos[a] + t * (pos[b] - pos[a])
        ij = GRID.cell_of(q)
        blocked = bool((HEIGHTS[ij[:, 0], ij[:, 1]] > ANTENNA).any())
        within = np.hypot(*(pos[b] - pos[a])) <= 8.0
        assert linked == (within and not blocked), (a, b)


def test_always_and_never_ignore_the_obstacles() -> None:
    pos = np.vstack([ACROSS, BESIDE])
    for kind, want in (("always", True), ("never", False)):
        m = kernel(kind)
        cf.world.set_link_obstacles(m, OBS, FREQ)
        assert bool(links_at(m, pos)[0, 1]) == want


def test_bad_input_names_the_value() -> None:
    m = kernel("fading")
    other = cf.Obstacles(cf.Grid(size=(10.0, 10.0), cell=H), np.zeros((20, 20)))
    with pytest.raises(ValueError, match="set_link_obstacles: the obstacle map's grid"):
        m.set_link_obstacles(other._core)
    with pytest.raises(ValueError, match="frequency"):
        m.set_link_obstacles(OBS._core, -1.0)


class _Spy(_core.Mission):  # type: ignore[misc]
    """The kernel, remembering set_link_obstacles calls."""

    last: Any = None

    def __init__(self, *a: Any, **k: Any) -> None:
        super().__init__(*a, **k)
        self.link_calls: list[float] = []
        _Spy.last = self

    def set_link_obstacles(self, obstacles: Any, frequency: float = 2.4e9, *a: Any) -> None:
        self.link_calls.append(frequency)
        super().set_link_obstacles(obstacles, frequency, *a)


@pytest.mark.parametrize("key", [True, False])
def test_the_scenario_key_reaches_the_kernel(monkeypatch: pytest.MonkeyPatch, key: bool) -> None:
    sc = cf.Scenario.paper().replace(
        **{
            "workspace.size": [20.0, 20.0],
            "channel.base": [3.0, 3.0],
            "obstacles.shapes": [{"rect": [10.0, 0.0, 11.0, 10.0], "height": 8.0}],
            "robots.start": [[7.0, 3.0], [13.0, 6.0]],
            "learning.obstacle_aware": False,
            "learning.sample_fraction": 0.05,
            "run.T": 2.0,
            "links.obstacles": key,
        }
    )
    monkeypatch.setattr(sim, "_kernel", lambda: (_core.MissionConfig, _Spy))
    sim.run(sc, strategy="oblivious")
    assert _Spy.last is not None
    assert _Spy.last.link_calls == ([FREQ] if key else [])
    # At its default the key is not written; without obstacles nothing is set.
    assert ("obstacles = false" in sc.to_toml(comments=False)) == (not key)
    sim.run(sc.replace(**{"obstacles.shapes": []}), strategy="oblivious")
    assert _Spy.last.link_calls == []
