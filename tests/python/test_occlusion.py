"""Sensing among obstacles: a robot senses only the cells it can see (``sensing.occlusion``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import commfield as cf
from commfield import _core

H = 0.5


def sensing(dmax: float = 2.5, occlusion: bool = True) -> Any:
    s = _core.SensingConfig()
    s.alpha = 0.04
    s.dmax = dmax
    s.occlusion = occlusion
    return s


def free_cell_point(rng: np.random.Generator, blocked: np.ndarray) -> np.ndarray:
    nx, ny = blocked.shape
    while True:
        p = rng.random(2) * np.array([nx * H, ny * H])
        if not blocked[int(p[0] // H), int(p[1] // H)]:
            return np.asarray(p, dtype=np.float64)


def ray_march_visible(blocked: np.ndarray, xi: np.ndarray, n: int = 4000) -> np.ndarray:
    """Brute force: per cell, n + 1 points evenly spaced on the segment from xi to the cell
    centre; the cell is seen when none of them lies in a blocked cell."""
    nx, ny = blocked.shape
    cx = (np.arange(nx) + 0.5) * H
    cy = (np.arange(ny) + 0.5) * H
    tx, ty = np.meshgrid(cx, cy, indexing="ij")
    t = np.linspace(0.0, 1.0, n + 1)
    px = xi[0] + t[None, None, :] * (tx[..., None] - xi[0])
    py = xi[1] + t[None, None, :] * (ty[..., None] - xi[1])
    i = np.clip(np.floor(px / H).astype(int), 0, nx - 1)
    j = np.clip(np.floor(py / H).astype(int), 0, ny - 1)
    return np.asarray(~blocked[i, j].any(axis=-1))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_occluded_disk_equals_a_brute_force_ray_march(seed: int) -> None:
    rng = np.random.default_rng(seed)
    nx, ny = 14, 12
    g = _core.Grid(0.0, 0.0, H, nx, ny)
    mismatched = hidden = seen = 0
    for _ in range(6):
        blocked = rng.random((nx, ny)) < rng.uniform(0.05, 0.3)
        xi = free_cell_point(rng, blocked)
        free = np.asarray(_core.sensed_psi(g, sensing(), xi))
        occ = np.asarray(_core.sensed_psi(g, sensing(), xi, blocked))
        in_disk = free > 0
        visible = ray_march_visible(blocked, xi)
        # Inside the disk: Psi where the march sees the cell, 0 where it does not; outside: 0.
        assert (occ[~in_disk] == 0).all()
        want = np.where(visible, free, 0.0)
        # A march can only miss a blocked cell the segment crosses over less than one march
        # step (near a corner): then it sees a cell the exact walk hides, never the reverse.
        bad = in_disk & (occ != want)
        assert (occ[bad] == 0).all() and visible[bad].all()
        mismatched += int(bad.sum())
        hidden += int((in_disk & ~visible).sum())
        seen += int((in_disk & visible).sum())
        assert (occ[in_disk & blocked] == 0).all()  # blocked cells are never sensed
    assert mismatched <= 0.002 * (hidden + seen)
    assert hidden > 20 and seen > 20


def test_without_a_mask_or_with_occlusion_off_the_disk_is_the_free_one() -> None:
    rng = np.random.default_rng(7)
    g = _core.Grid(0.0, 0.0, H, 20, 16)
    blocked = rng.random((20, 16)) < 0.3
    for _ in range(20):
        xi = rng.random(2) * np.array([10.0, 8.0])
        free = np.asarray(_core.sensed_psi(g, sensing(), xi))
        # Exact disk cells: Psi > 0 iff the centre lies within dmax.
        cx = (np.arange(20) + 0.5) * H
        cy = (np.arange(16) + 0.5) * H
        d2 = (cx[:, None] - xi[0]) ** 2 + (cy[None, :] - xi[1]) ** 2
        np.testing.assert_allclose(free, np.where(d2 < 2.5**2, 0.04 * (d2 - 2.5**2) ** 2, 0.0))
        off = np.asarray(_core.sensed_psi(g, sensing(occlusion=False), xi, blocked))
        none_blocked = np.asarray(_core.sensed_psi(g, sensing(), xi, np.zeros((20, 16), bool)))
        assert np.array_equal(off, free) and np.array_equal(none_blocked, free)


# ------------------------------------------------------------------------- in the mission

NX, NY = 24, 20


def mission(blocked: np.ndarray | None, occlusion: bool, xi: tuple[float, float]) -> Any:
    c = _core.MissionConfig()
    for k, v in dict(
        n_robots=1, dt=0.1, n_steps=100, P0=1.0, psi_alpha=0.04, psi_dmax=3.0, seed=5
    ).items():
        setattr(c, k, v)
    c.sensing.occlusion = occlusion
    c.links.kind = "always"
    c.blocked = blocked
    m = _core.Mission(_core.Grid(0.0, 0.0, H, NX, NY), c)
    m.set_snr(np.full((NX, NY), 30.0), 25.0)  # the robot delivers everywhere
    m.set_robots(np.array([xi]), np.array([3], np.int32), np.array([xi]))  # mode 3: holds
    return m


def wall() -> np.ndarray:
    b = np.zeros((NX, NY), dtype=bool)
    b[12, :] = True  # x in [6, 6.5) m
    return b


@pytest.mark.parametrize("occlusion", [True, False])
def test_cells_behind_a_wall_are_not_sensed(occlusion: bool) -> None:
    xi = (5.2, 4.9)
    m = mission(wall(), occlusion, xi)
    p0 = np.asarray(m.P()).copy()
    m.advance(1)  # one step
    assert m.step() == 1
    p1 = np.asarray(m.P())
    cx = (np.arange(NX) + 0.5) * H
    cy = (np.arange(NY) + 0.5) * H
    in_disk = (cx[:, None] - xi[0]) ** 2 + (cy[None, :] - xi[1]) ** 2 < 9.0
    behind = in_disk & (np.arange(NX) >= 12)[:, None]
    front = in_disk & ~behind
    assert behind.sum() > 10 and front.sum() > 10
    assert (p1[front] < p0[front]).all()
    assert (p1[~in_disk] == p0[~in_disk]).all()
    if occlusion:
        assert (p1[behind] == p0[behind]).all()  # not one cell behind the wall improved
        assert (np.asarray(m.P_local(0))[behind] == 1.0).all()
    else:
        assert (p1[behind] < p0[behind]).all()  # sensing through the wall


@pytest.mark.parametrize("occlusion", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_senses_is_where_one_step_of_sensing_lowers_P(seed: int, occlusion: bool) -> None:
    # Mission.senses(k, x, y), the planner's question "does waiting here lower P at q*?",
    # against what the mission's own sensing disk then does in a step.
    rng = np.random.default_rng(seed)
    blocked = rng.random((NX, NY)) < 0.2
    xi = free_cell_point(rng, blocked)
    m = mission(blocked, occlusion, (float(xi[0]), float(xi[1])))
    p0 = np.asarray(m.P_local(0)).copy()
    m.advance(1)
    lowered = np.asarray(m.P_local(0)) < p0
    cx = (np.arange(NX) + 0.5) * H
    cy = (np.arange(NY) + 0.5) * H
    # Any point of a cell asks about that cell.
    off = rng.uniform(-0.24, 0.24, size=(NX, NY, 2)) * H
    got = np.array(
        [
            [m.senses(0, cx[i] + off[i, j, 0], cy[j] + off[i, j, 1]) for j in range(NY)]
            for i in range(NX)
        ]
    )
    np.testing.assert_array_equal(got, lowered)
    assert lowered.sum() > 10
    if occlusion:
        assert (~lowered & (np.hypot(cx[:, None] - xi[0], cy[None, :] - xi[1]) < 3.0)).sum() > 0
    with pytest.raises(ValueError, match=r"senses: robot index must be in \[0, 1\), got 1"):
        m.senses(1, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"senses: point \(-1, 1\) must lie in the workspace"):
        m.senses(0, -1.0, 1.0)
    with pytest.raises(ValueError, match="must lie in the workspace"):
        m.senses(0, float("nan"), 1.0)


def test_free_space_is_bit_for_bit_the_same_with_occlusion_on() -> None:
    runs = []
    for blocked, occlusion in ((None, False), (None, True), (np.zeros((NX, NY), bool), True)):
        m = mission(blocked, occlusion, (5.2, 4.9))
        m.set_robots(np.array([[5.2, 4.9]]), np.array([1], np.int32), np.zeros((1, 2)))
        m.advance(60)
        assert m.step() > 5 and np.asarray(m.P()).min() < 0.5  # the robot did sense
        runs.append((np.asarray(m.P()).copy(), np.asarray(m.positions()).copy()))
    for P, pos in runs[1:]:
        assert np.array_equal(P, runs[0][0]) and np.array_equal(pos, runs[0][1])


def test_the_scenario_key() -> None:
    sc = cf.Scenario.paper()
    assert sc.sensing.occlusion is True
    assert "occlusion" not in sc.to_toml()  # hidden: written only when changed
    off = sc.replace(**{"sensing.occlusion": False})
    assert "occlusion = false" in off.to_toml()
    assert cf.Scenario.from_toml(off.to_toml()).sensing.occlusion is False
    from commfield.world import mission_config

    assert mission_config(off).sensing.occlusion is False
    assert mission_config(sc).sensing.occlusion is True
    with pytest.raises(ValueError, match="occlusion"):
        sc.replace(**{"sensing.occlusion": "yes"})


def test_bad_inputs_raise_value_errors() -> None:
    g = _core.Grid(0.0, 0.0, H, 10, 8)
    with pytest.raises(ValueError, match="blocked must have the grid's shape"):
        _core.sensed_psi(g, sensing(), np.array([1.0, 1.0]), np.zeros((8, 10), bool))
    with pytest.raises(ValueError, match="xi must be a finite point"):
        _core.sensed_psi(g, sensing(), np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="psi_dmax"):
        _core.sensed_psi(g, sensing(dmax=-1.0), np.array([1.0, 1.0]))
