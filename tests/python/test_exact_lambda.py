"""Eq. (9) with lambda-bar evaluated by the channel model at the robot's exact position.

* f of the kernel's controller with ``Mission.set_connectivity_model`` (rho = 1) is the
  central finite-difference gradient of J(xi) = lambda_bar(xi) A(xi) (Eq. 6 with Phi),
  lambda_bar taken from the model's own ``connectivity`` at each point, to 1e-6 relative,
  in free space, for the dense and the local kriging predictors.
* The interpolated maps agree with the exact values at cell centres (to rounding); between
  them the interpolation error falls as h^2.
* Next to a wall the same holds to 1e-8 with an obstacle-aware model
  (``ChannelModel(obstacles=...)``: the NLOS intercept, the knife-edge diffraction loss
  and the obstructed length as trend covariates) and occluded sensing (the wall's cells
  blocked, ``sensing.occlusion``), at points 0.05-0.3 m from the wall's faces and corners
  (within the city scenario's 0.3 m footprint of an obstacle edge): in its shadow (NLOS,
  ~43 dB of diffraction), in line of sight beside its corner where the path grazes it
  (4-22 dB of diffraction) and in front of its lit face (none).
  J is continuous only where the line-of-sight indicator (the ``nlos`` covariate jumps)
  and the visible cells of the occluded disk do not change, and smooth away from the
  half-cell lattice lines where the diffraction profile gains a point (a kink): every
  checked point is at least 0.03 m from a line-of-sight change (bisection on 72 rays;
  the NLOS points none within 0.3 m; 1.5e3 times the difference step), 0.01 m from the
  lattice, and sees the same cells from every point of the difference stencil.
  The covariates' gradients are analytic (one walk of each path on dual numbers,
  trend.hpp; the central differences of 1e-5 cells they replace left 1.4e-8 where the path
  grazes the corner and the loss rises ~600 dB/m). There the reference needs care: a plain
  central difference of J with step 1e-5 m is off by 3e-6, so the reference is its
  Richardson extrapolation from steps 2e-5 and 1e-5 m (error O(e^4)); f agrees with it to
  1e-8 (3.4e-9 at the worst point, rounding in the reference: with steps 1e-5 and
  5e-6 m the worst is 6e-9).
* The scenario key ``controller.lambda_eval`` reaches the kernel (each robot's own model,
  online learning's latest), and bad input is a ValueError / TypeError naming it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import commfield as cf
import commfield.simulation as sim
from commfield.channel import ChannelParams
from commfield.model import ChannelModel, NotFittedError
from commfield.scenario import Scenario
from commfield.strategies import CommunicationAware, Context
from commfield.world import build_world, mission_config

core = pytest.importorskip("commfield._core")

PARAMS = ChannelParams(60.0, 2.0, 20.0, 50.0, 0.0)
BASE = (10.0, 10.0)
THRESHOLD = 36.0  # near the predicted mean around the checked points: both terms of Eq. (9)
# Next to what robot 0 has explored (the sensing term leads) and on fresh ground (P_l = 1
# over the disk: the sensing term nearly cancels and the connectivity term leads).
CHECKED = np.array(
    [[19.2, 16.4], [16.1, 20.7], [21.35, 19.05], [24.6, 23.3], [26.3, 11.7], [8.6, 23.4]]
)


def _samples(n: int = 60, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """n samples of a smooth synthetic channel on [0, 40]^2, none within 1 m of CHECKED
    (the exponential covariance makes the kriging mean a cusp at each sample)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 40.0, size=(n, 2))
    for _ in range(50):
        d = np.linalg.norm(X[:, None, :] - CHECKED[None, :, :], axis=2).min(axis=1)
        near = d < 1.0
        if not near.any():
            break
        X[near] = rng.uniform(0.0, 40.0, size=(int(near.sum()), 2))
    r = np.hypot(X[:, 0] - BASE[0], X[:, 1] - BASE[1])
    y = (
        60.0
        - 20.0 * np.log10(np.hypot(r, 0.5))
        + 2.0 * np.sin(X[:, 0] / 7.0) * np.cos(X[:, 1] / 9.0)
    )
    return X, y


def _model(solver: str, k: int = 60) -> ChannelModel:
    """Dense or local kriging on the 60 samples; the local one on its k nearest. With
    k = M one neighbour set holds everywhere; with k < M it changes only across the
    (measure-zero) set of points equidistant to two samples, none within 1e-5 m of CHECKED."""
    X, y = _samples()
    return ChannelModel.from_params(PARAMS, X, y, BASE, 0.5, solver=solver, k_neighbors=k)  # type: ignore[arg-type]


def _mission(n_robots: int = 2, cell: float = 0.5, side: float = 40.0) -> Any:
    n = int(round(side / cell))
    grid = core.Grid(0.0, 0.0, cell, n, n)
    c = core.MissionConfig(
        n_robots=n_robots,
        dt=0.1,
        n_steps=1000,
        P0=1.0,
        psi_alpha=0.04,
        psi_dmax=5.0,
        Pbar=0.01,
        rho=1.0,
        eps1=1e-6,
        link_kind="never",
    )
    return core.Mission(grid, c)


def _central(J: Any, xi: np.ndarray, e: float) -> np.ndarray:
    """The central-difference gradient of J at xi, step e (m)."""
    return np.array([(J(xi + d) - J(xi - d)) / (2 * e) for d in np.eye(2) * e])


def _structured(m: Any) -> None:
    """Give robot 0's assessment some structure near the checked points."""
    z = np.zeros((2, 2))
    m.set_robots(np.array([[15.0, 15.0], [35.0, 35.0]]), np.zeros(2, dtype=np.int32), z)
    m.advance(40)
    m.set_robots(np.array([[17.3, 18.1], [35.0, 35.0]]), np.zeros(2, dtype=np.int32), z)
    m.advance(25)
    m.set_robots(np.array([[22.0, 21.0], [35.0, 35.0]]), np.zeros(2, dtype=np.int32), z)
    m.advance(15)


@pytest.mark.parametrize("spread", [None, 2.0])
@pytest.mark.parametrize(("solver", "k"), [("dense", 60), ("local", 60), ("local", 16)])
def test_exact_f_is_the_finite_difference_gradient_of_J(
    solver: str, k: int, spread: float | None
) -> None:
    # spread: lambda-bar of Eq. 7 (None) or the predicted mean's (controller.lambda_spread).
    model = _model(solver, k)
    m = _mission()
    m.set_connectivity_model(model, THRESHOLD, spread=spread or 0.0)
    assert m.lambda_eval(0) == m.lambda_eval(1) == "exact"
    _structured(m)

    def J(xi: np.ndarray) -> float:
        lam = float(model.connectivity(xi[None, :], THRESHOLD, spread=spread)[0])
        return lam * float(m.controller_terms(0, xi)[0])

    e = 1e-5
    share = []
    for xi in CHECKED:
        m.set_robots(np.array([xi, [35.0, 35.0]]), np.zeros(2, dtype=np.int32), np.zeros((2, 2)))
        f = np.asarray(m.control(0))
        fd = _central(J, xi, e)
        lam, grad = model.connectivity(xi[None, :], THRESHOLD, return_grad=True, spread=spread)
        A, B = m.controller_terms(0, xi)
        assert np.linalg.norm(f) > 1e-2
        np.testing.assert_allclose(f, grad[0] * A + lam[0] * np.asarray(B), rtol=1e-12, atol=0)
        assert np.linalg.norm(f - fd) < 1e-6 * np.linalg.norm(f), (xi, f, fd)
        share.append(np.linalg.norm(grad[0]) * A / np.linalg.norm(f))
    # Each term of Eq. (9) leads somewhere: the check sees the gradient of lambda-bar too.
    assert min(share) < 0.1 and max(share) > 0.9, share


# --- next to a wall ---------------------------------------------------------------------------

WALL = (40, 44, 28, 52)  # cells i in [40, 44), j in [28, 52): x in [20, 22), y in [14, 26)
WALL_KINDS = ("nlos", "diffraction_db", "obstructed_length")
WALL_TREND = (-3.0, -0.8, -0.5)
# (point, threshold offset in predicted std): in the wall's shadow (NLOS) 0.05-0.27 m behind
# its far face, 0.2 m beyond its far end, and in line of sight 0.05-0.2 m from its corners
# (the path grazes the wall: diffraction > 0) and 0.15-0.2 m in front of its lit face.
WALL_CHECKED = [
    ((22.1, 18.3), 0.0),
    ((22.23, 21.7), -1.0),
    ((22.05, 15.2), 1.0),
    ((22.27, 19.93), 0.5),
    ((21.3, 26.2), -0.5),
    ((22.2, 25.9), 0.0),
    ((22.12, 13.99), 0.0),
    ((22.29, 14.04), -1.0),
    ((22.22, 14.03), 0.5),
    ((19.9, 26.2), 0.5),
    ((19.8, 17.6), -3.0),
    ((19.85, 22.65), -3.0),
]


def _wall_obstacles() -> cf.Obstacles:
    grid = cf.Grid(size=(40.0, 40.0), cell=0.5)
    h = np.zeros(grid.shape)
    i0, i1, j0, j1 = WALL
    h[i0:i1, j0:j1] = 8.0
    return cf.Obstacles(grid, h, antenna_height=1.5)


WALL_OBS = _wall_obstacles()


def _wall_model(solver: str, k: int) -> ChannelModel:
    """An obstacle-aware model on 80 free samples of a synthetic channel with the wall's
    trend (NLOS intercept, diffraction loss, obstructed length), none within 1 m of a
    checked point (the kriging mean has a cusp at each sample)."""
    rng = np.random.default_rng(3)
    X = rng.uniform(0.2, 39.8, size=(400, 2))
    ij = WALL_OBS.grid.cell_of(X)
    checked = np.array([p for p, _ in WALL_CHECKED])
    far = np.linalg.norm(X[:, None] - checked[None], axis=2).min(axis=1) > 1.0
    X = X[WALL_OBS.free[ij[:, 0], ij[:, 1]] & far][:80]
    assert len(X) == 80
    g = WALL_OBS.geometry_at(X, BASE, 0.5, 2.4e9)
    r = np.hypot(X[:, 0] - BASE[0], X[:, 1] - BASE[1])
    cov = np.column_stack([~g.los, g.diffraction_db, g.obstructed_length])
    y = (
        60.0
        - 20.0 * np.log10(np.hypot(r, 0.5))
        + cov @ np.array(WALL_TREND)
        + 2.0 * np.sin(X[:, 0] / 7.0) * np.cos(X[:, 1] / 9.0)
    )
    params = ChannelParams(60.0, 2.0, 20.0, 50.0, 0.0, trend=WALL_TREND)
    return ChannelModel.from_params(
        params,
        X,
        y,
        BASE,
        0.5,
        solver=solver,
        k_neighbors=k,  # type: ignore[arg-type]
        obstacles=WALL_OBS,
        covariates=WALL_KINDS,
    )


def _wall_mission() -> Any:
    """The kernel with the wall's cells blocked and occluding the sensing disks."""
    m = _mission()
    c = m.config
    c.blocked = WALL_OBS.heights > 0
    c.occlusion = True
    return core.Mission(core.Grid(0.0, 0.0, 0.5, 80, 80), c)


def _structured_near_the_wall(m: Any) -> None:
    z = np.zeros((2, 2))
    for xy, steps in (((23.6, 18.0), 40), ((23.0, 23.5), 25), ((18.6, 21.0), 15)):
        m.set_robots(np.array([xy, [35.0, 35.0]]), np.zeros(2, dtype=np.int32), z)
        m.advance(steps)


def _los_distance(xi: np.ndarray, r_max: float = 0.3) -> float:
    """Distance from xi to the nearest change of line of sight from the base, along 72 rays
    (bisection to 1e-7 m; r_max if none within it)."""
    los0 = WALL_OBS.geometry_at(xi[None], BASE, 0.5, 2.4e9).los[0]
    best = r_max
    for a in np.linspace(0.0, 2 * np.pi, 72, endpoint=False):
        u = np.array([np.cos(a), np.sin(a)])
        r = np.linspace(0.0, r_max, 301)[1:]
        los = WALL_OBS.geometry_at(xi + r[:, None] * u, BASE, 0.5, 2.4e9).los
        if (los == los0).all():
            continue
        lo, hi = 0.0, float(r[np.argmax(los != los0)])
        while hi - lo > 1e-7:
            mid = 0.5 * (lo + hi)
            same = WALL_OBS.geometry_at((xi + mid * u)[None], BASE, 0.5, 2.4e9).los[0] == los0
            lo, hi = (mid, hi) if same else (lo, mid)
        best = min(best, lo)
    return best


def _seen(xi: np.ndarray) -> np.ndarray:
    """The cells of the sensing disk (d_max = 5 m) that xi sees past the blocked wall."""
    from commfield.paths import segment_free

    grid = WALL_OBS.grid
    c = grid.centers().reshape(-1, 2)
    near = c[np.hypot(*(c - xi).T) < 5.0]
    blocked = WALL_OBS.heights > 0
    return np.array([segment_free(grid, blocked, xi, q) for q in near])


def test_the_wall_points_are_where_j_is_smooth() -> None:
    """Each checked point is next to the wall (0.05-0.3 m from a face or corner), at least
    0.03 m from a change of line of sight, 0.01 m from the half-cell lattice and sees the
    same cells from every point of the difference stencil; both sides of the wall and both
    NLOS and LOS-with-diffraction points are checked."""
    x0, x1, y0, y1 = 20.0, 22.0, 14.0, 26.0
    e = 2e-5
    g = WALL_OBS.geometry_at(np.array([p for p, _ in WALL_CHECKED]), BASE, 0.5, 2.4e9)
    assert (~g.los).sum() >= 5 and (g.los & (g.diffraction_db > 0.5)).sum() >= 3
    assert (g.los & (g.diffraction_db == 0.0)).sum() >= 1
    for xy, _ in WALL_CHECKED:
        xi = np.array(xy)
        d_wall = np.hypot(max(x0 - xi[0], 0.0, xi[0] - x1), max(y0 - xi[1], 0.0, xi[1] - y1))
        assert 0.04 < d_wall <= 0.3, (xy, d_wall)
        assert _los_distance(xi) >= 0.03, xy
        lattice = np.abs(xi / 0.25 - np.round(xi / 0.25)) * 0.25
        assert lattice.min() >= 0.0099, (xy, lattice)
        seen = _seen(xi)
        for d in ([e, 0.0], [-e, 0.0], [0.0, e], [0.0, -e]):
            assert np.array_equal(_seen(xi + d), seen), (xy, d)


@pytest.mark.parametrize(("solver", "k"), [("dense", 80), ("local", 80), ("local", 16)])
def test_exact_f_next_to_a_wall_is_the_finite_difference_gradient_of_J(solver: str, k: int) -> None:
    model = _wall_model(solver, k)
    mean, std = model.predict(np.array([p for p, _ in WALL_CHECKED]), return_std=True)
    e = 2e-5
    share = []
    for n, (xy, offset) in enumerate(WALL_CHECKED):
        xi = np.array(xy)
        threshold = float(mean[n] + offset * std[n])  # lambda-bar 0.16-0.84, or 0.9987
        m = _wall_mission()
        m.set_connectivity_model(model, threshold)
        _structured_near_the_wall(m)

        def J(q: np.ndarray, m: Any = m, th: float = threshold) -> float:
            return float(model.connectivity(q[None, :], th)[0]) * float(m.controller_terms(0, q)[0])

        m.set_robots(np.array([xi, [35.0, 35.0]]), np.zeros(2, dtype=np.int32), np.zeros((2, 2)))
        f = np.asarray(m.control(0))
        fd = (4.0 * _central(J, xi, e / 2) - _central(J, xi, e)) / 3.0  # Richardson
        lam, grad = model.connectivity(xi[None, :], threshold, return_grad=True)
        A, B = m.controller_terms(0, xi)
        assert np.linalg.norm(f) > 1e-2
        np.testing.assert_allclose(f, grad[0] * A + lam[0] * np.asarray(B), rtol=1e-12, atol=0)
        err = float(np.linalg.norm(f - fd) / np.linalg.norm(f))
        assert err < 1e-8, (xy, f, fd, err)
        share.append(np.linalg.norm(grad[0]) * A / np.linalg.norm(f))
    assert min(share) < 0.1 and max(share) > 0.9, share


def test_interpolated_f_is_not_the_gradient_of_J() -> None:
    """The same check with the interpolated maps fails at 1e-6 (so the test above can)."""
    model = _model("dense")
    m = _mission()
    lam, grad = model.connectivity_grid(cf.Grid(size=(40.0, 40.0), cell=0.5), THRESHOLD, True)
    m.set_connectivity(lam, grad[..., 0].copy(), grad[..., 1].copy())
    assert m.lambda_eval(0) == "interpolated"
    _structured(m)
    e = 1e-5
    worst = 0.0
    for xi in CHECKED:
        m.set_robots(np.array([xi, [35.0, 35.0]]), np.zeros(2, dtype=np.int32), np.zeros((2, 2)))
        f = np.asarray(m.control(0))

        def J(q: np.ndarray) -> float:
            return float(model.connectivity(q[None, :], THRESHOLD)[0]) * float(
                m.controller_terms(0, q)[0]
            )

        fd = _central(J, xi, e)
        worst = max(worst, float(np.linalg.norm(f - fd) / np.linalg.norm(f)))
    assert worst > 1e-5


def test_exact_and_interpolated_agree_at_cell_centres_and_converge_between() -> None:
    model = _model("dense")
    X = model.X_
    errs = []
    for cell in (0.5, 0.25):
        grid = cf.Grid(size=(40.0, 40.0), cell=cell)
        lam, grad = model.connectivity_grid(grid, THRESHOLD, return_grad=True)
        mi, me = _mission(cell=cell), _mission(cell=cell)
        mi.set_connectivity(np.clip(lam, 0, 1), grad[..., 0].copy(), grad[..., 1].copy())
        me.set_connectivity_model(model, THRESHOLD)
        centres = grid.centers().reshape(-1, 2)[::37]
        li, gi = mi.lambda_at(centres)
        le, ge = me.lambda_at(centres)
        np.testing.assert_allclose(li, le, rtol=0, atol=1e-12)
        np.testing.assert_allclose(gi, ge, rtol=0, atol=1e-12 * np.abs(ge).max())
        # Between centres: points that lie in the same place relative to both grids (the
        # centre of a 0.5 m square of centres), at least 2 m from every sample.
        rng = np.random.default_rng(0)
        P = 0.5 * (rng.integers(2, 76, size=(400, 2)) + 1.0)
        far = np.linalg.norm(P[:, None, :] - X[None, :, :], axis=2).min(axis=1) > 2.0
        P = P[far]
        li, gi = mi.lambda_at(P)
        le, ge = me.lambda_at(P)
        np.testing.assert_allclose(le, model.connectivity(P, THRESHOLD), rtol=0, atol=1e-14)
        errs.append(np.abs(gi - ge).max(axis=1))
    # Interpolation error: second order in h (measured ratio about 4).
    ratio = np.median(errs[0][errs[1] > 0] / errs[1][errs[1] > 0])
    assert 3.0 < ratio < 5.5, ratio


def test_bad_input_names_the_value() -> None:
    m = _mission()
    model = _model("dense")
    with pytest.raises(TypeError, match="model must be a fitted commfield.ChannelModel"):
        m.set_connectivity_model(object(), THRESHOLD)
    with pytest.raises(NotFittedError):
        m.set_connectivity_model(ChannelModel(), THRESHOLD)
    with pytest.raises(ValueError, match="threshold must be a finite SNR in dB, got nan"):
        m.set_connectivity_model(model, float("nan"))
    with pytest.raises(ValueError, match="robot must be None .* got -1"):
        m.set_connectivity_model(model, THRESHOLD, robot=-1)
    with pytest.raises(ValueError, match=r"robot index must be in \[0, 2\), got 2"):
        m.set_connectivity_model(model, THRESHOLD, robot=2)
    with pytest.raises(ValueError, match="robot index"):
        m.lambda_eval(3)
    with pytest.raises(ValueError, match=r"controller.lambda_eval.*'exact', 'interpolated'"):
        Scenario.from_dict({"controller": {"lambda_eval": "nearest"}})
    # The predictor objects themselves are accepted, and one robot can be exact alone.
    m.set_connectivity_model(model._fitted(), THRESHOLD, robot=1)
    assert (m.lambda_eval(0), m.lambda_eval(1)) == ("interpolated", "exact")


def test_scenario_key_defaults_and_toml() -> None:
    sc = Scenario.paper()
    assert sc.controller.lambda_eval == "exact"
    assert Scenario.city().controller.lambda_eval == "exact"
    # Written at either value: a scenario text from before the default changed (no key, an
    # interpolated run) never has the run id of an exact run.
    assert 'lambda_eval = "exact"' in sc.to_toml(comments=False)
    it = sc.replace(**{"controller.lambda_eval": "interpolated"})
    assert 'lambda_eval = "interpolated"' in it.to_toml(comments=False)
    old = sc.to_toml(comments=False).replace('lambda_eval = "exact"\n', "")
    assert "lambda_eval" not in old and old != sc.to_toml(comments=False)
    assert Scenario.from_toml(it.to_toml()) == it
    assert Scenario.from_toml(sc.to_toml()) == sc


class _Spy(core.Mission):  # type: ignore[misc]
    """The kernel, remembering every set_connectivity_model call and the last instance."""

    last: Any = None

    def __init__(self, *a: Any, **k: Any) -> None:
        super().__init__(*a, **k)
        self.calls: list[tuple[int | None, Any]] = []
        _Spy.last = self

    def set_connectivity_model(
        self, model: Any, threshold: float, robot: int | None = None, spread: float = 0.0
    ) -> None:
        self.calls.append((robot, model))
        super().set_connectivity_model(model, threshold, robot, spread)


def _small(**over: Any) -> Scenario:
    d = {
        "workspace.size": [40.0, 40.0],
        "channel.beta": 15.0,
        "learning.sample_fraction": 0.01,
        "robots.start": [[12.0, 12.0], [30.0, 30.0]],
        "run.T": 30.0,
    }
    d.update(over)
    return Scenario.paper().replace(**d)


def _run_spied(
    monkeypatch: pytest.MonkeyPatch, sc: Scenario, strategy: str = "aware", world: Any = None
) -> Any:
    monkeypatch.setattr(sim, "_kernel", lambda: (core.MissionConfig, _Spy))
    _Spy.last = None
    run = sim.run(sc, strategy=strategy, world=world)
    return run, _Spy.last


def test_exact_scenario_gives_each_robot_its_model(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = _small()  # exact is the default
    world = sim.build_world(sc)
    run_e, m = _run_spied(monkeypatch, sc, world=world)
    assert [r for r, _ in m.calls] == [0, 1]
    assert all(model is world.model for _, model in m.calls)
    assert [m.lambda_eval(k) for k in range(2)] == ["exact", "exact"]
    # Oblivious and oracle do not plan on the learned channel: interpolated maps.
    for name in ("oblivious", "oracle"):
        _, mo = _run_spied(monkeypatch, sc.replace(strategy=name), name, world)
        assert mo.calls == [] and mo.lambda_eval(0) == "interpolated"
    # The faster option, named: interpolated maps, and the two runs differ.
    sc_i = sc.replace(**{"controller.lambda_eval": "interpolated"})
    run_i, mi = _run_spied(monkeypatch, sc_i, world=world)
    assert mi.calls == [] and mi.lambda_eval(0) == "interpolated"
    assert not np.array_equal(run_e.dataset["position"].values, run_i.dataset["position"].values)


@pytest.mark.parametrize("spread", ["posterior", 1.5])
def test_online_learning_hands_each_robot_its_latest_model(
    monkeypatch: pytest.MonkeyPatch, spread: str | float
) -> None:
    sc = _small(
        **{
            "controller.lambda_eval": "exact",
            "controller.lambda_spread": spread,
            "learning.channel_learning": "online",
            "learning.online_every": 5.0,
            "learning.online_latency": 1.0,
            "learning.online_neighbors": 16,
        }
    )
    s = None if spread == "posterior" else float(spread)
    run, m = _run_spied(monkeypatch, sc)
    later = m.calls[2:]  # after the two of setup
    assert {r for r, _ in later} == {0, 1}
    for _, model in later:
        assert isinstance(model, ChannelModel) and model.k_neighbors == 16
        assert model.solver_ == "local"
    # The robot's last model is what its controller reads at the end.
    for k in (0, 1):
        last = [model for r, model in later if r == k][-1]
        q = np.asarray(m.positions())[k : k + 1]
        lam, grad = m.lambda_at(q, k)
        el, eg = last.connectivity(q, sc.channel.threshold, return_grad=True, spread=s)
        assert lam[0] == el[0] and np.array_equal(grad, eg)
    assert run.dataset.attrs["n_steps"] == sc.n_steps


# --- the predicted mean's lambda-bar (controller.lambda_spread) -------------------------------


def test_spread_is_the_predicted_means_connectivity_with_its_gradient() -> None:
    from scipy.stats import norm

    model = _model("dense", 60)
    rng = np.random.default_rng(11)
    Q = rng.uniform(2.0, 38.0, size=(40, 2))
    mean, std = model.predict(Q, return_std=True)
    for s in (0.5, 1.0, 4.0):
        lam, grad = model.connectivity(Q, THRESHOLD, return_grad=True, spread=s)
        np.testing.assert_allclose(lam, norm.cdf((mean - THRESHOLD) / s), rtol=1e-12, atol=1e-300)
        e = 1e-5
        for q, g in zip(Q, grad):
            fd = _central(
                lambda p, s=s: float(model.connectivity(p[None, :], THRESHOLD, spread=s)[0]), q, e
            )
            # Relative to 1e-6, past the central difference's rounding (~1e-16 / e).
            assert np.linalg.norm(g - fd) <= 1e-6 * np.linalg.norm(g) + 1e-10, (q, g, fd)
        assert (np.linalg.norm(grad, axis=1) > 1e-2).sum() >= 5  # steep points among them
        # The same connected region (lambda-bar >= 0.5) as Eq. 7's.
        post = model.connectivity(Q, THRESHOLD)
        assert np.array_equal(lam >= 0.5, post >= 0.5)
        assert np.array_equal(lam >= 0.5, mean >= THRESHOLD)
    # A wide spread is softer than a narrow one, everywhere away from the threshold.
    lo = model.connectivity(Q, THRESHOLD, spread=0.5)
    hi = model.connectivity(Q, THRESHOLD, spread=4.0)
    assert (np.abs(lo - 0.5) >= np.abs(hi - 0.5)).all()
    # The kernel's exact source reads the same values.
    m = _mission()
    m.set_connectivity_model(model, THRESHOLD, spread=1.0)
    lam_k, grad_k = m.lambda_at(Q)
    lam, grad = model.connectivity(Q, THRESHOLD, return_grad=True, spread=1.0)
    np.testing.assert_allclose(lam_k, lam, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(grad_k, grad, rtol=1e-10, atol=1e-300)


def test_bad_spread_names_the_value() -> None:
    model = _model("dense", 60)
    Q = np.array([[10.0, 10.0]])
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"spread must be a finite number of dB > 0"):
            model.connectivity(Q, THRESHOLD, spread=bad)
    for bad in (True, "1", [1.0]):
        with pytest.raises(ValueError, match=r"spread must be a number of dB > 0"):
            model.connectivity(Q, THRESHOLD, spread=bad)  # type: ignore[arg-type]
    m = _mission()
    with pytest.raises(ValueError, match=r"spread must be a finite number >= 0 dB .* got -1"):
        m.set_connectivity_model(model, THRESHOLD, spread=-1.0)
    with pytest.raises(ValueError, match=r"spread must be a finite number >= 0 dB .* got nan"):
        m.set_connectivity_model(model, THRESHOLD, spread=float("nan"))


def test_the_planner_takes_the_spread_from_the_scenario() -> None:
    sc = _small(**{"controller.lambda_spread": 1.5})
    w = build_world(sc)
    ctx = Context(
        _Spy(w.grid._core, mission_config(sc)),
        w.grid,
        sc,
        w.lambda_bar,
        w.lambda_grad,
        threshold=sc.channel.threshold,
        channel_models=[w.model, w.model],
    )
    lam, grad = CommunicationAware().planner_maps(ctx)
    want, want_grad = w.model.connectivity_grid(w.grid, sc.channel.threshold, True, spread=1.5)
    np.testing.assert_array_equal(lam, np.clip(want, 0.0, 1.0))
    np.testing.assert_array_equal(grad, want_grad)
    assert not np.array_equal(lam, w.lambda_bar)  # the world's maps stay Eq. 7's
    # 'posterior' (the default): the world's maps as they are.
    ctx0 = Context(ctx.mission, w.grid, _small(), w.lambda_bar, w.lambda_grad)
    lam0, _ = CommunicationAware().planner_maps(ctx0)
    assert lam0 is w.lambda_bar
    with pytest.raises(ValueError, match=r"controller.lambda_spread = 1.5 needs the channel model"):
        CommunicationAware().planner_maps(
            Context(ctx.mission, w.grid, sc, w.lambda_bar, w.lambda_grad)
        )
