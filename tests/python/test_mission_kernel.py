"""The compiled mission kernel ``commfield._core.Mission`` checked through Python.

* Cross-check against the independent NumPy implementation ``bench/numpy_mission.py`` on the
  deterministic robot-robot link models ("always", "never", "disk"): after the same sequence
  of steps and mode switches, positions, modes, events, the fusion center's P, every robot's
  P_l, the controller sums, f, the interpolated lambda_bar and the destinations of Eq. (12)
  agree to rounding. (s_hat and fading links come from different generators and are not
  compared.)
* Properties of the kernel: the exact information-form filter, B = grad_xi A, f = grad J with
  rho = 1, the observation-noise model, and bit-for-bit reproducibility from a seed.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

core = pytest.importorskip("commfield._core")
if not hasattr(core, "Mission"):
    pytest.skip("commfield._core has no Mission yet", allow_module_level=True)

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from numpy_mission import NumpyMission  # noqa: E402

RTOL = 1e-10
ATOL = 1e-12

# A 30 m x 25 m workspace of 0.5 m cells; sensing radius 3 m.
GRID = dict(x0=0.0, y0=0.0, cell=0.5, nx=60, ny=50)
BASE = np.array([4.0, 5.0])


def make_grid() -> Any:
    return core.Grid(GRID["x0"], GRID["y0"], GRID["cell"], GRID["nx"], GRID["ny"])


def make_config(**over: Any) -> Any:
    c = core.MissionConfig()
    values = dict(
        n_robots=4,
        dt=0.1,
        n_steps=400,
        P0=1.0,
        psi_alpha=0.04,
        psi_dmax=3.0,
        Pbar=0.05,
        kappa1=0.5,
        kappa2=2.0,
        rho=50.0,
        eps1=0.02,
        varsigma=0.2,
        speed_limit=0.0,
        arrive_tol=0.3,
        mode2_exit_on_gradient=False,
        wait_check_steps=7,
        link_kind="always",
        link_radius=8.0,
        link_K=40.0,
        link_n=2.0,
        link_sigma=4.0,
        link_threshold=20.0,
        record_every=1,
        seed=12345,
    )
    values.update(over)
    for k, v in values.items():
        setattr(c, k, v)
    return c


def centres() -> tuple[np.ndarray, np.ndarray]:
    x = GRID["x0"] + (np.arange(GRID["nx"]) + 0.5) * GRID["cell"]
    y = GRID["y0"] + (np.arange(GRID["ny"]) + 0.5) * GRID["cell"]
    return np.meshgrid(x, y, indexing="ij")


def maps() -> dict[str, np.ndarray]:
    """Field, true SNR (two connected patches, threshold 25 dB) and a smooth lambda_bar."""
    X, Y = centres()
    s = np.sin(X / 4.0) * np.cos(Y / 5.0) + 0.1 * X
    snr = 45.0 - 20.0 * np.log10(np.hypot(X - BASE[0], Y - BASE[1]) + 0.5)
    snr = snr + 8.0 * np.exp(-((X - 22.0) ** 2 + (Y - 18.0) ** 2) / 12.0)
    lam = 1.0 / (1.0 + np.exp(-(snr - 25.0) / 2.0))
    gx, gy = np.gradient(lam, GRID["cell"], GRID["cell"])
    return dict(s=s, snr=snr, lam=lam, gx=gx, gy=gy)


def build(
    cls: Callable[..., Any],
    config: Any,
    positions: Any,
    modes: Any,
    targets: Any = None,
    connectivity: bool = True,
    snr: np.ndarray | None = None,
) -> Any:
    m = cls(make_grid(), config)
    mp = maps()
    m.set_field(mp["s"])
    m.set_snr(mp["snr"] if snr is None else snr, 25.0)
    if connectivity:
        m.set_connectivity(mp["lam"], mp["gx"], mp["gy"])
    positions = np.asarray(positions, dtype=float)
    if targets is None:
        targets = positions.copy()
    m.set_robots(positions, np.asarray(modes), np.asarray(targets, dtype=float))
    return m


def run_steps(m: Any, n: int) -> list[tuple[int, str]]:
    """Advance to step n whatever events fire on the way; returns the events seen."""
    seen: list[tuple[int, str]] = []
    while m.step() < n:
        ev = norm_events(m.advance(n - m.step()))
        seen += ev
        if (-1, "end") in ev:
            break
    return seen


def norm_events(ev: Any) -> list[tuple[int, str]]:
    return [(int(r), str(k)) for r, k in ev]


def assert_close(a: Any, b: Any, what: str) -> None:
    np.testing.assert_allclose(
        np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=RTOL, atol=ATOL, err_msg=what
    )


def compare_state(a: Any, b: Any, n: int, probes: np.ndarray) -> None:
    assert a.step() == b.step()
    assert a.time() == pytest.approx(b.time(), rel=1e-12)
    assert_close(a.positions(), b.positions(), "positions")
    np.testing.assert_array_equal(np.asarray(a.modes()), np.asarray(b.modes()), "modes")
    assert_close(a.targets(), b.targets(), "targets")
    assert_close(a.P(), b.P(), "fusion-center P")
    np.testing.assert_array_equal(
        np.asarray(a.delivered_counts()), np.asarray(b.delivered_counts()), "delivered counts"
    )
    for k in range(n):
        assert_close(a.P_local(k), b.P_local(k), f"P_local({k})")
        assert_close(a.control(k), b.control(k), f"control({k})")
        for xi in probes:
            Aa, Ba = a.controller_terms(k, xi)
            Ab, Bb = b.controller_terms(k, xi)
            assert_close(Aa, Ab, f"A of robot {k} at {xi}")
            assert_close(Ba, Bb, f"B of robot {k} at {xi}")
    la, ga = a.lambda_at(probes)
    lb, gb = b.lambda_at(probes)
    assert_close(la, lb, "lambda_at")
    assert_close(ga, gb, "lambda_at gradient")
    ta, fa = a.destinations(list(range(n)))
    tb, fb = b.destinations(list(range(n)))
    np.testing.assert_array_equal(np.asarray(fa), np.asarray(fb), "destinations found")
    assert_close(np.asarray(ta), np.asarray(tb), "destinations")


WAIT_DISTANCE = 1.5


def react(m: Any, events: list[tuple[int, str]], dests: dict[int, tuple[Any, bool]]) -> None:
    """A small switching strategy in the spirit of Fig. 2, applied identically to both."""
    pos = np.asarray(m.positions())
    for r, kind in events:
        if r < 0:
            continue
        if kind in ("stalled", "wait_check"):
            q, found = dests[r]
            if found and np.hypot(*(np.asarray(q) - pos[r])) > WAIT_DISTANCE:
                m.set_robot(r, 2, np.asarray(q, dtype=float))
            elif kind == "stalled":
                m.set_robot(r, 3, pos[r])
        elif kind in ("arrived", "gradient"):
            m.set_robot(r, 1, pos[r])


def lockstep(
    config: Any,
    positions: Any,
    modes: Any,
    targets: Any,
    rounds: int = 400,
    chunk: int = 1000,
    wake: tuple[int, int] | None = None,
) -> tuple[Any, Any, list[Any]]:
    """Drive the compiled kernel and NumpyMission through the same steps, comparing as we go."""
    n = config.n_robots
    a = build(core.Mission, config, positions, modes, targets)
    b = build(NumpyMission, config, positions, modes, targets)
    probes = np.array([[7.3, 6.1], [0.2, 24.9], [15.0, 12.5], [29.9, 0.1]])
    compare_state(a, b, n, probes)
    log: list[Any] = []
    for rnd in range(rounds):
        ea = norm_events(a.advance(chunk))
        eb = norm_events(b.advance(chunk))
        assert ea == eb, f"round {rnd}, step {a.step()}: events differ"
        compare_state(a, b, n, np.vstack([probes, np.asarray(a.positions())]))
        log.append((a.step(), ea))
        if any(kind == "end" for _, kind in ea):
            break
        if wake is not None and a.step() >= wake[0]:
            # Wake the stopped robot once.
            for m in (a, b):
                m.set_robot(wake[1], 1, np.asarray(m.positions())[wake[1]])
            wake = None
        robots = sorted({r for r, _ in ea if r >= 0})
        if robots:
            ta, fa = a.destinations(robots)
            da = {r: (np.asarray(ta)[i], bool(np.asarray(fa)[i])) for i, r in enumerate(robots)}
        else:
            da = {}
        react(a, ea, da)
        react(b, ea, da)
    return a, b, log


START = [[6.0, 6.0], [12.0, 9.0], [17.0, 13.0], [3.0, 20.0]]
TARGETS = [[10.0, 4.0], [12.0, 9.0], [17.0, 13.0], [3.0, 20.0]]
MODES = [2, 1, 3, 0]

CASES = {
    "always": dict(link_kind="always"),
    "never": dict(link_kind="never"),
    "disk": dict(link_kind="disk", link_radius=9.0),
    "disk-speed-limit-table": dict(
        link_kind="disk", link_radius=6.0, speed_limit=1.0, psi_table="quartic", record_every=3
    ),
    "always-paper-exit-rule": dict(link_kind="always", mode2_exit_on_gradient=True),
}


def psi_tables(alpha: float, dmax: float, m: int = 41) -> tuple[list[float], list[float]]:
    """A Psi of another shape as a table: alpha dmax^4 (1 - d/dmax)^3, derivative exact at nodes."""
    d = np.linspace(0.0, dmax, m)
    psi = alpha * dmax**4 * (1.0 - d / dmax) ** 3
    dpsi = -3.0 * alpha * dmax**3 * (1.0 - d / dmax) ** 2
    psi[-1] = 0.0
    return psi.tolist(), dpsi.tolist()


@pytest.mark.parametrize("case", list(CASES))
def test_core_matches_numpy_mission(case: str) -> None:
    over = dict(CASES[case])
    if over.pop("psi_table", None) == "quartic":
        over["psi_table"], over["dpsi_table"] = psi_tables(0.04, 3.0)
    config = make_config(**over)
    a, b, log = lockstep(config, START, MODES, TARGETS, wake=(60, 3))
    kinds = {k for _, ev in log for _, k in ev}
    # The run went through every mode and every event the strategy reacts to.
    assert {"stalled", "wait_check", "end"} <= kinds, kinds
    # The paper's rule leaves mode 2 as soon as f is large again, usually before arriving.
    assert ("gradient" if config.mode2_exit_on_gradient else "arrived") in kinds, kinds
    assert a.step() == config.n_steps
    ha, hb = a.history(), b.history()
    assert set(ha) >= {"time", "position", "mode", "delivered", "mean_P", "mean_P_connected"}
    for key in ("time", "position", "mean_P", "mean_P_connected"):
        assert_close(ha[key], hb[key], f"history {key}")
    for key in ("mode", "delivered"):
        np.testing.assert_array_equal(np.asarray(ha[key]), np.asarray(hb[key]), f"history {key}")
    assert len(ha["time"]) == config.n_steps // config.record_every + 1
    modes_seen = set(np.unique(np.asarray(ha["mode"])).tolist())
    assert {0, 1, 2, 3} <= modes_seen
    # Some robot moved in mode 1 and some packet was dropped: the comparison is not vacuous.
    assert np.asarray(ha["delivered"]).any() and not np.asarray(ha["delivered"]).all()


def test_large_team_matches_numpy_mission() -> None:
    """A team of 9 robots with disk links: the core adds its local assessments' updates
    regrouped by sender (teams of 8 or more, filter.hpp LocalAssessments::Order::Regrouped),
    and every P_l, control and destination still matches the NumPy kernel to rounding."""
    rng = np.random.default_rng(7)
    start = rng.uniform([2.0, 2.0], [28.0, 23.0], size=(9, 2))
    modes = [1, 1, 2, 3, 0, 1, 2, 1, 1]
    targets = start.copy()
    targets[2] = [10.0, 4.0]
    targets[6] = [20.0, 20.0]
    config = make_config(n_robots=9, link_kind="disk", link_radius=9.0, n_steps=200)
    a, b, log = lockstep(config, start.tolist(), modes, targets.tolist(), wake=(60, 4))
    assert a.step() == config.n_steps
    kinds = {k for _, ev in log for _, k in ev}
    assert {"stalled", "end"} <= kinds, kinds
    for k in range(9):  # after the last step, whole maps
        assert_close(a.P_local(k), b.P_local(k), f"P_local({k}) at the end")


def test_links_change_the_local_assessments() -> None:
    """With "never", P_l holds only robot l's own packets; with "always", everybody's (= P)."""
    pos = [[6.0, 6.0], [9.0, 7.0]]
    for cls in (core.Mission, NumpyMission):
        never = build(cls, make_config(n_robots=2, link_kind="never"), pos, [3, 3])
        always = build(cls, make_config(n_robots=2, link_kind="always"), pos, [3, 3])
        for m in (never, always):
            run_steps(m, 5)
        assert_close(always.P_local(0), always.P(), "always: P_0 = P")
        assert_close(always.P_local(1), always.P(), "always: P_1 = P")
        assert not np.allclose(never.P_local(0), never.P())
        alone = build(cls, make_config(n_robots=1), pos[:1], [3])
        run_steps(alone, 5)
        assert_close(never.P_local(0), alone.P(), "never: P_0 = robot 0 alone")


# ------------------------------------------------------------------------- properties
IMPLS = {"core": lambda: core.Mission, "numpy": lambda: NumpyMission}


@pytest.fixture(params=list(IMPLS))
def impl(request: pytest.FixtureRequest) -> Any:
    return IMPLS[request.param]()


def quartic(d2: np.ndarray, alpha: float = 0.04, dmax: float = 3.0) -> np.ndarray:
    return np.where(d2 < dmax**2, alpha * (d2 - dmax**2) ** 2, 0.0)


def test_stationary_filter_is_exact(impl: Any) -> None:
    """Robots held still: 1/P = 1/P0 + n sum_k lambda_k Psi(|q - xi_k|) dt, to 1e-12."""
    P0, dt, n = 2.0, 0.05, 37
    cfg = make_config(n_robots=3, P0=P0, dt=dt, link_kind="never")
    # Robot 2 stands outside the connected region: its packets never arrive (Eq. 2).
    pos = np.array([[6.3, 5.2], [8.1, 7.7], [28.0, 2.0]])
    m = build(impl, cfg, pos, [3, 0, 3])
    mp = maps()
    X, Y = centres()
    i, j = (pos / GRID["cell"]).astype(int).T
    lam = mp["snr"][i, j] >= 25.0
    assert lam.tolist() == [True, True, False]
    run_steps(m, n)
    assert m.step() == n
    info = np.full(X.shape, 1.0 / P0)
    for k in range(3):
        d2 = (X - pos[k, 0]) ** 2 + (Y - pos[k, 1]) ** 2
        info = info + n * lam[k] * quartic(d2) * dt
    np.testing.assert_allclose(np.asarray(m.P()), 1.0 / info, rtol=1e-12, atol=0)
    for k in range(3):
        d2 = (X - pos[k, 0]) ** 2 + (Y - pos[k, 1]) ** 2
        own = 1.0 / P0 + n * lam[k] * quartic(d2) * dt
        np.testing.assert_allclose(np.asarray(m.P_local(k)), 1.0 / own, rtol=1e-12, atol=0)
    assert np.asarray(m.positions()).tolist() == pos.tolist()
    assert np.asarray(m.delivered_counts()).tolist() == [n, n, 0]
    h = m.history()
    P = np.asarray(m.P())
    assert float(np.asarray(h["mean_P"])[-1]) == pytest.approx(P.mean(), rel=1e-12)
    C = mp["snr"] >= 25.0
    assert float(np.asarray(h["mean_P_connected"])[-1]) == pytest.approx(P[C].mean(), rel=1e-12)
    assert np.all(np.diff(np.asarray(h["mean_P"])) <= 0)


def test_s_hat_converges_with_the_noise_model(impl: Any) -> None:
    """Observed long enough, s_hat - s is N(0, P) up to the prior's pull towards 0."""
    cfg = make_config(n_robots=1, P0=1.0, dt=1.0, n_steps=3000, seed=7)
    pos = np.array([[6.25, 6.25]])
    m = build(impl, cfg, pos, [0])
    run_steps(m, 2000)
    P = np.asarray(m.P())
    s = maps()["s"]
    s_hat = np.asarray(m.s_hat())
    seen = P < 2e-3  # cells observed with information > 500 / P0
    assert seen.sum() > 50
    # The posterior mean with a N(0, P0) prior: s_hat - s = (w-average of noise) - P s / P0.
    z = (s_hat - s + P * s / cfg.P0)[seen] / np.sqrt(P[seen])
    assert abs(z.mean()) < 4.0 / np.sqrt(z.size)
    assert 0.75 < z.std() < 1.25
    assert np.abs(s_hat - s)[seen].max() < 0.2
    np.testing.assert_array_equal(s_hat[P == 1.0], 0.0)


def _explored(impl: Any, **over: Any) -> Any:
    """A mission whose robot 0 has left an uneven trail in its P_0."""
    cfg = make_config(n_robots=2, link_kind="never", **over)
    m = build(impl, cfg, [[6.0, 6.0], [14.0, 10.0]], [2, 2], [[11.0, 8.0], [14.0, 10.0]])
    run_steps(m, 25)
    return m


@pytest.mark.parametrize("table", [False, True])
def test_B_is_the_gradient_of_A(impl: Any, table: bool) -> None:
    over: dict[str, Any] = {}
    if table:
        over["psi_table"], over["dpsi_table"] = psi_tables(0.04, 3.0, m=401)
    m = _explored(impl, **over)
    rng = np.random.default_rng(3)
    e = 1e-6
    checked = 0
    for xi in rng.uniform([4.0, 3.0], [13.0, 10.0], size=(12, 2)):
        A, B = m.controller_terms(0, xi)
        B = np.asarray(B)
        fd = np.array(
            [
                (m.controller_terms(0, xi + e * u)[0] - m.controller_terms(0, xi - e * u)[0])
                / (2 * e)
                for u in np.eye(2)
            ]
        )
        # A table Psi is piecewise linear in d: its A is only piecewise smooth, and B uses the
        # tabulated derivative, so the agreement is that of the table's resolution.
        tol = 2e-3 if table else 1e-6
        np.testing.assert_allclose(B, fd, rtol=tol, atol=tol * max(abs(A), 1e-12))
        checked += np.linalg.norm(B) > 1e-3
    assert checked >= 6


def test_control_is_the_gradient_of_J_with_rho_one(impl: Any) -> None:
    """With rho = 1 and lambda_bar linear (exactly interpolated), f = grad of J = lambda_bar A."""
    X, Y = centres()
    a, bx, by = 0.2, 0.015, 0.01
    lam = a + bx * X + by * Y
    assert lam.max() <= 1.0
    m = _explored(impl, rho=1.0)
    m.set_connectivity(lam, np.full(X.shape, bx), np.full(X.shape, by))
    e = 1e-6

    def J(xi: np.ndarray) -> float:
        A, _ = m.controller_terms(0, xi)
        l, _ = m.lambda_at(xi[None, :])
        return float(np.asarray(l)[0]) * A

    xi = np.asarray(m.positions())[0]
    f = np.asarray(m.control(0))
    fd = np.array([(J(xi + e * u) - J(xi - e * u)) / (2 * e) for u in np.eye(2)])
    assert np.linalg.norm(f) > 1e-3
    np.testing.assert_allclose(f, fd, rtol=1e-6, atol=1e-9)
    # And at arbitrary points, through controller_terms and lambda_at.
    for p in np.array([[7.2, 6.9], [9.4, 5.1], [12.0, 9.0]]):
        A, B = m.controller_terms(0, p)
        l, g = m.lambda_at(p[None, :])
        f_p = np.asarray(g)[0] * A + float(np.asarray(l)[0]) * np.asarray(B)
        fd = np.array([(J(p + e * u) - J(p - e * u)) / (2 * e) for u in np.eye(2)])
        np.testing.assert_allclose(f_p, fd, rtol=1e-6, atol=1e-9)


def test_lambda_at_interpolates_bilinearly_and_clamps(impl: Any) -> None:
    X, Y = centres()
    lam = 0.3 + 0.01 * X + 0.004 * Y  # bilinear interpolation is exact on a linear map
    gx = np.sin(X)
    m = _explored(impl)
    m.set_connectivity(lam, gx, np.zeros_like(gx))
    pts = np.array([[7.3, 6.1], [0.0, 0.0], [30.0, 25.0], [0.1, 12.6], [29.95, 3.3]])
    val, grad = m.lambda_at(pts)
    cx = np.clip(pts[:, 0], 0.25, 29.75)
    cy = np.clip(pts[:, 1], 0.25, 24.75)
    np.testing.assert_allclose(np.asarray(val), 0.3 + 0.01 * cx + 0.004 * cy, rtol=1e-13)
    # At a cell centre the interpolated gradient map is the map's value there.
    _, g = m.lambda_at(np.array([[X[14, 9], Y[14, 9]]]))
    assert np.asarray(g)[0, 0] == pytest.approx(gx[14, 9], rel=1e-13)
    assert np.asarray(grad).shape == (5, 2)


def test_destination_is_the_argmax_of_eq_12(impl: Any) -> None:
    m = _explored(impl)
    X, Y = centres()
    lam = maps()["lam"]
    cfg = make_config()
    for k in range(2):
        xi = np.asarray(m.positions())[k]
        P_l = np.asarray(m.P_local(k))
        score = np.where(
            P_l > cfg.Pbar, lam * np.exp(-cfg.varsigma * np.hypot(X - xi[0], Y - xi[1])), -np.inf
        )
        i, j = np.unravel_index(np.argmax(score), score.shape)
        q, found = m.destinations([k])
        assert bool(np.asarray(found)[0])
        np.testing.assert_allclose(np.asarray(q)[0], [X[i, j], Y[i, j]], rtol=0, atol=1e-12)


def test_destination_not_found_when_everything_is_explored(impl: Any) -> None:
    cfg = make_config(n_robots=1, Pbar=1.5, P0=1.0)  # P <= P0 < Pbar everywhere: U_l is empty
    m = build(impl, cfg, [[6.0, 6.0]], [3])
    _, found = m.destinations([0])
    assert not bool(np.asarray(found)[0])
    # Phi = 0 everywhere: no pull at all, so a mode-1 robot stalls at once.
    m.set_robot(0, 1, [6.0, 6.0])
    assert norm_events(m.advance(10)) == [(0, "stalled")]
    assert np.asarray(m.control(0)).tolist() == [0.0, 0.0]


def test_goto_is_exact_and_arrives(impl: Any) -> None:
    cfg = make_config(n_robots=1, kappa2=2.0, dt=0.1, arrive_tol=0.05)
    start, q = np.array([5.0, 5.0]), np.array([11.0, 13.0])
    m = build(impl, cfg, [start], [2], [q])
    ev = norm_events(m.advance(1000))
    n = m.step()
    assert ev == [(0, "arrived")]
    # Exact solution of xi' = kappa2 (q - xi) after n steps.
    expected = q + (start - q) * np.exp(-cfg.kappa2 * cfg.dt) ** n
    np.testing.assert_allclose(np.asarray(m.positions())[0], expected, rtol=1e-12)
    dist = lambda k: np.linalg.norm(start - q) * np.exp(-cfg.kappa2 * cfg.dt * k)
    assert dist(n) < cfg.arrive_tol <= dist(n - 1)


def test_speed_limit_moves_straight_without_overshoot(impl: Any) -> None:
    cfg = make_config(n_robots=1, kappa2=5.0, dt=0.1, speed_limit=2.0, arrive_tol=0.01)
    start, q = np.array([5.0, 5.0]), np.array([11.0, 13.0])
    m = build(impl, cfg, [start], [2], [q])
    m.advance(10)  # 10 steps at 2 m/s: 2 m along the line
    u = (q - start) / np.linalg.norm(q - start)
    np.testing.assert_allclose(np.asarray(m.positions())[0], start + 2.0 * u, rtol=1e-12)
    m.advance(1000)
    p = np.asarray(m.positions())[0]
    assert np.linalg.norm(p - q) < cfg.arrive_tol
    traj = np.asarray(m.history()["position"])[:, 0]
    along = (traj - start) @ u
    assert np.all(np.diff(along) >= 0)  # never passes q* and comes back
    assert along.max() <= np.linalg.norm(q - start) + 1e-12


def test_mode1_steps_at_kappa1_and_stays_in_the_workspace(impl: Any) -> None:
    cfg = make_config(n_robots=1, kappa1=0.5, dt=0.1, eps1=1e-9, rho=1e4, n_steps=300)
    m = build(impl, cfg, [[0.3, 0.4]], [1])
    run_steps(m, 300)
    traj = np.asarray(m.history()["position"])[:, 0]
    steps = np.linalg.norm(np.diff(traj, axis=0), axis=1)
    assert np.all(steps <= cfg.kappa1 * cfg.dt * (1 + 1e-12))
    # A step is either a full kappa1 dt or shortened by the workspace walls.
    inside = (traj[1:, 0] > 0) & (traj[1:, 1] > 0) & (traj[1:, 0] < 30) & (traj[1:, 1] < 25)
    np.testing.assert_allclose(steps[inside & (steps > 0)], cfg.kappa1 * cfg.dt, rtol=1e-12)
    assert traj[:, 0].min() >= 0.0 and traj[:, 1].min() >= 0.0
    assert traj[:, 0].max() <= 30.0 and traj[:, 1].max() <= 25.0


def test_wait_check_and_end_events(impl: Any) -> None:
    cfg = make_config(n_robots=2, n_steps=20, wait_check_steps=6)
    m = build(impl, cfg, [[6.0, 6.0], [8.0, 8.0]], [3, 0])
    seen = []
    while True:
        ev = norm_events(m.advance(100))
        seen.append((m.step(), ev))
        if (-1, "end") in ev:
            break
    assert seen == [
        (6, [(0, "wait_check")]),
        (12, [(0, "wait_check")]),
        (18, [(0, "wait_check")]),
        (20, [(-1, "end")]),
    ]
    assert m.time() == pytest.approx(20 * cfg.dt)
    h = m.history()
    assert np.asarray(h["time"]).shape == (21,)
    # No motion after T.
    before = np.asarray(m.positions()).copy()
    m.set_robot(0, 2, [20.0, 20.0])
    try:
        m.advance(10)
    except ValueError:
        pass  # refusing to advance past T is fine too
    assert m.step() == cfg.n_steps
    np.testing.assert_array_equal(np.asarray(m.positions()), before)


def test_advance_without_events_runs_max_steps(impl: Any) -> None:
    cfg = make_config(n_robots=1, n_steps=100)
    m = build(impl, cfg, [[6.0, 6.0]], [0])
    assert norm_events(m.advance(30)) == []
    assert m.step() == 30
    assert norm_events(m.advance(0)) == []
    assert m.step() == 30


def run_history(cls: Any, seed: int, kind: str = "fading") -> tuple[dict[str, np.ndarray], Any]:
    cfg = make_config(seed=seed, link_kind=kind, n_steps=150)
    m = build(cls, cfg, START, [1, 1, 2, 3], TARGETS)
    while True:
        ev = norm_events(m.advance(10_000))
        if (-1, "end") in ev:
            break
        for r, kind_ in ev:
            if kind_ in ("stalled", "wait_check"):
                q, found = m.destinations([r])
                if bool(np.asarray(found)[0]):
                    m.set_robot(r, 2, np.asarray(q)[0])
            elif kind_ == "arrived":
                m.set_robot(r, 1, np.asarray(m.positions())[r])
    h = {k: np.asarray(v) for k, v in m.history().items()}
    return h, m


def test_same_seed_same_run_bit_for_bit(impl: Any) -> None:
    h1, m1 = run_history(impl, 99)
    h2, m2 = run_history(impl, 99)
    assert h1.keys() == h2.keys()
    for k in h1:
        np.testing.assert_array_equal(h1[k], h2[k], err_msg=k)
    assert np.asarray(m1.s_hat()).tobytes() == np.asarray(m2.s_hat()).tobytes()
    assert np.asarray(m1.P()).tobytes() == np.asarray(m2.P()).tobytes()
    for k in range(4):
        assert np.asarray(m1.P_local(k)).tobytes() == np.asarray(m2.P_local(k)).tobytes()
    # Another seed draws other observation noise.
    _, m3 = run_history(impl, 100)
    assert not np.array_equal(np.asarray(m1.s_hat()), np.asarray(m3.s_hat()))


def test_fading_links_share_sometimes(impl: Any) -> None:
    """Fading links with a 50 % chance at the robots' distance: P_l lies between never and always."""
    pos = [[6.0, 6.0], [9.0, 7.0]]
    d = np.hypot(3.0, 1.0)
    K = 20.0 + 10 * 2.0 * np.log10(d)  # mean gain at the threshold
    runs = {}
    for kind in ("never", "fading", "always"):
        cfg = make_config(
            n_robots=2,
            link_kind=kind,
            link_K=K,
            link_n=2.0,
            link_sigma=6.0,
            link_threshold=20.0,
            seed=5,
        )
        m = build(impl, cfg, pos, [3, 3])
        run_steps(m, 200)
        runs[kind] = np.asarray(m.P_local(0))
    # Cells seen only by robot 1: information from 0 (never) to all 200 steps (always).
    X, Y = centres()
    only1 = (np.hypot(X - pos[1][0], Y - pos[1][1]) < 3.0) & (
        np.hypot(X - pos[0][0], Y - pos[0][1]) >= 3.0
    )
    gain_always = (1 / runs["always"] - 1 / runs["never"])[only1]
    gain_fading = (1 / runs["fading"] - 1 / runs["never"])[only1]
    share = np.median(gain_fading / gain_always)
    assert 0.35 < share < 0.65


def test_bad_inputs_are_value_errors() -> None:
    m = build(core.Mission, make_config(n_robots=2), START[:2], [1, 1])
    with pytest.raises(ValueError):
        m.set_field(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        m.set_robots(np.zeros((3, 2)), np.ones(3, dtype=np.int32), np.zeros((3, 2)))
    with pytest.raises(ValueError):
        m.set_connectivity(np.full((60, 50), 1.5), np.zeros((60, 50)), np.zeros((60, 50)))
    with pytest.raises(ValueError, match="dt"):
        core.Mission(make_grid(), make_config(dt=0.0))
    with pytest.raises(ValueError, match="link_kind"):
        core.Mission(make_grid(), make_config(link_kind="telepathy"))


def test_config_sections_and_their_flat_names() -> None:
    """MissionConfig is nested by scenario section; the earlier flat names reach the same
    fields (strategies' configure hooks set them), and unknown names are refused."""
    c = core.MissionConfig(kappa1=2.0, links=core.LinkConfig(kind="disk", radius=7.0))
    assert c.controller.kappa1 == c.kappa1 == 2.0
    assert (c.link_kind, c.link_radius) == ("disk", 7.0)
    c.psi_alpha, c.dt, c.sample_event_count = 0.5, 0.2, 3
    assert (c.sensing.alpha, c.run.dt, c.learning.sample_event_count) == (0.5, 0.2, 3)
    c.controller.speed_limit = 1.5
    assert c.speed_limit == 1.5
    assert core.MissionConfig.fields == (
        "n_robots",
        "seed",
        "run",
        "sensing",
        "controller",
        "links",
        "learning",
        "blocked",
        "footprint",
    )
    assert c.blocked is None  # no obstacles
    assert "LinkConfig(kind='disk', radius=7.0" in repr(c)
    with pytest.raises(TypeError, match="MissionConfig has no field 'nope'; fields: n_robots"):
        core.MissionConfig(nope=1)
    with pytest.raises(AttributeError, match="no field 'nope'"):
        c.nope = 1
    with pytest.raises(TypeError, match="LinkConfig has no field 'radiu'"):
        core.LinkConfig(radiu=1.0)
    c.links.radius = 0.0
    with pytest.raises(ValueError, match="link_radius"):
        c.validate()


def test_modes_are_an_int_enum_and_events_the_cores_names() -> None:
    import enum

    from commfield.strategies import Mode

    assert Mode is core.Mode and issubclass(Mode, enum.IntEnum)
    assert [(m.name, int(m)) for m in Mode] == [
        ("STOPPED", 0),
        ("GRADIENT", 1),
        ("GOTO", 2),
        ("WAIT", 3),
    ]
    assert core.EVENT_KINDS == ("stalled", "arrived", "gradient", "wait_check", "samples", "end")
    m = build(core.Mission, make_config(n_robots=1, n_steps=3), START[:1], [Mode.WAIT])
    m.set_robot(0, Mode.STOPPED, START[0])
    assert int(np.asarray(m.modes())[0]) == Mode.STOPPED
    ev = m.advance(10)
    assert ev == [(-1, "end")] and type(ev[0][1]) is str


def test_mission_config_maps_each_scenario_section() -> None:
    from commfield.scenario import Scenario
    from commfield.simulation import mission_config

    sc = Scenario.paper().replace(
        **{
            "links.kind": "disk",
            "links.radius": 12.0,
            "learning.channel_learning": "online",
            "learning.online_samples": 5,
            "controller.switching": "paper",
            "controller.wait_check": 0.7,
        }
    )
    c = mission_config(sc)
    assert (c.n_robots, c.seed) == (sc.n_robots, sc.mission_seed())
    assert (c.run.dt, c.run.n_steps, c.run.record_every) == (
        sc.run.dt,
        sc.n_steps,
        sc.run.record_every,
    )
    assert (c.sensing.P0, c.sensing.alpha, c.sensing.dmax) == (
        sc.sensing.P0,
        sc.sensing.alpha,
        sc.sensing.dmax,
    )
    for k in ("Pbar", "kappa1", "kappa2", "rho", "eps1", "varsigma", "speed_limit", "arrive_tol"):
        assert getattr(c.controller, k) == getattr(sc.controller, k), k
    assert c.controller.mode2_exit_on_gradient and c.controller.wait_check_steps == 7
    assert [getattr(c.links, k) for k in c.links.fields] == [
        getattr(sc.links, k) for k in c.links.fields
    ]
    assert c.learning.measure_snr and c.learning.sample_event_count == 5
    c.validate()
