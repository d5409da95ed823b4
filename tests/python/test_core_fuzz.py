"""Fuzz of the compiled core's bindings (``commfield._core``), the way test_inputs.py fuzzes
the public API: coordinates, arrays and scalars that are NaN, infinite, huge, negative, of
the wrong shape or dtype, or booleans.

Each call either works or raises ValueError or TypeError (a bad argument, a wrong type):
never a crash (the process would die with the test run), never another exception type.
Where a call works on finite coordinates, what it returns is finite too (no silent NaN).

The default is a quick run (a few seconds for the file). A crash-finding run with more
examples: ``COMMFIELD_FUZZ_EXAMPLES=2000 python -X faulthandler -m pytest
tests/python/test_core_fuzz.py -q -p no:cacheprovider`` (in a subprocess of its own: a
segfault ends it, and faulthandler prints the test it was in).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from commfield import _core

NAN, INF = math.nan, math.inf
EXAMPLES = int(os.environ.get("COMMFIELD_FUZZ_EXAMPLES", "50"))
fuzz = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize="COMMFIELD_FUZZ_EXAMPLES" not in os.environ,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

# --- the values -----------------------------------------------------------------------------

SPECIAL = [NAN, INF, -INF, 1e308, -1e308, 1e200, -1e200, 1e154, 1e150, -1e150, 1e20, 0.0]
SPECIAL += [-0.0, 5e-324, -1.0, 0.5, 1.0, 2.5, 7.0, 19.99, 20.0, 1e6]
#: Any float, weighted towards the ones that break things.
floats = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(-30.0, 30.0),
    st.floats(allow_nan=True, allow_infinity=True),
)
#: What a scalar argument may be given as.
scalars = st.one_of(floats, st.integers(-5, 40), st.booleans())
ints = st.one_of(
    st.integers(-3, 25),
    st.sampled_from([-(2**31), 2**31 - 1, 2**31, 2**63, -(2**63) - 1, 10**6]),
    st.booleans(),
)
dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.bool_, np.complex128])


def _cast(a: np.ndarray, dtype: Any) -> np.ndarray:
    with np.errstate(all="ignore"):
        if np.dtype(dtype).kind in "iub":
            return np.nan_to_num(a, posinf=1e6, neginf=-1e6).clip(-1e6, 1e6).astype(dtype)
        return a.astype(dtype)


@st.composite
def coordinates(draw: Any, rows: tuple[int, int] = (0, 4), good: float = 0.7) -> Any:
    """Points: mostly (n, 2) in the workspace [0, 20] x [0, 10], else any values, shapes,
    dtypes, layouts and non-arrays."""
    n = draw(st.integers(*rows))
    if draw(st.floats(0, 1)) < good:
        a = draw(
            hnp.arrays(
                np.float64,
                (n, 2),
                elements=st.one_of(st.floats(0.0, 10.0), st.sampled_from([0.0, 10.0, 20.0])),
            )
        )
        if draw(st.booleans()):
            k = draw(st.integers(0, max(n - 1, 0)))
            if n:
                a[k, draw(st.integers(0, 1))] = draw(floats)
        return a
    shape = draw(st.sampled_from([(n, 2), (n,), (n, 3), (1, n, 2), (), (n, 1), (2,)]))
    a = draw(hnp.arrays(np.float64, shape, elements=floats))
    form = draw(st.sampled_from(["array", "dtype", "fortran", "strided", "list", "object"]))
    if form == "dtype":
        return _cast(a, draw(dtypes))
    if form == "fortran":
        return np.asfortranarray(a)
    if form == "strided" and a.ndim == 2:
        wide = np.zeros((a.shape[0], 2 * a.shape[1]))
        wide[:, ::2] = a
        return wide[:, ::2]
    if form == "list":
        return a.tolist()
    if form == "object":
        return np.array([["x", None]] * max(n, 1), dtype=object)
    return a


@st.composite
def grid_maps(draw: Any, shape: tuple[int, int], good: float = 0.6, low: float = 0.0) -> Any:
    """A map of the grid's shape (mostly finite), or of another shape, dtype or kind."""
    if draw(st.floats(0, 1)) < good:
        a = draw(hnp.arrays(np.float64, shape, elements=st.floats(low, 30.0)))
        if draw(st.booleans()):
            a[draw(st.integers(0, shape[0] - 1)), draw(st.integers(0, shape[1] - 1))] = draw(floats)
        return a
    other = draw(st.sampled_from([shape, shape[::-1], (shape[0],), (0, 0), (1, *shape)]))
    a = draw(hnp.arrays(np.float64, other, elements=floats))
    kind = draw(st.sampled_from(["array", "dtype", "list", "none", "string"]))
    if kind == "dtype":
        return _cast(a, draw(dtypes))
    if kind == "list":
        return a.tolist()
    if kind == "none":
        return None
    if kind == "string":
        return "heights"
    return a


@st.composite
def masks(draw: Any, shape: tuple[int, int]) -> Any:
    """A boolean mask of the grid's shape (few blocked cells), or something else."""
    if draw(st.floats(0, 1)) < 0.7:
        return draw(hnp.arrays(np.bool_, shape, elements=st.sampled_from([False] * 5 + [True])))
    return draw(grid_maps(shape, good=0.0))


def ok(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """fn(*args, **kwargs), or None when it refuses the arguments (ValueError, TypeError);
    any other exception fails the test (and a crash ends the run)."""
    try:
        return fn(*args, **kwargs)
    except (ValueError, TypeError):
        return None


def finite(*arrays: Any) -> None:
    for a in arrays:
        a = np.asarray(a)
        if a.dtype.kind == "f":
            assert np.isfinite(a).all(), a


def all_finite(*values: Any) -> bool:
    """Whether every value given is finite (arrays: every entry)."""
    try:
        return all(np.isfinite(np.asarray(v, dtype=np.float64)).all() for v in values)
    except (TypeError, ValueError):
        return False


# --- fixtures (module level: hypothesis runs each test many times) -----------------------------

GRID = _core.Grid(0.0, 0.0, 1.0, 20, 10)
SHAPE = (20, 10)
HEIGHTS = np.zeros(SHAPE)
HEIGHTS[8:11, 2:7] = 6.0
HEIGHTS[14:16, 5:9] = 3.0
OBS = _core.Obstacles(GRID, HEIGHTS, 1.5)
BASE = _core.Base(2.0, 2.0, 0.5)
PARAMS = _core.ChannelParams(60.0, 2.0, 20.0, 5.0, 0.1)
RNG = np.random.default_rng(0)
X = np.column_stack([RNG.uniform(0, 20, 30), RNG.uniform(0, 10, 30)])
Y = 60.0 - 20.0 * np.log10(np.hypot(X[:, 0] - 2.0, X[:, 1] - 2.0) + 0.5) + RNG.normal(0, 2, 30)
KRIGING = _core.Kriging(X, Y, PARAMS, BASE)
LOCAL = _core.LocalKriging(X, Y, PARAMS, BASE, 8)
COVS = _core.ObstacleCovariates(OBS, BASE, 2.4e9, _core.EdgeMethod.deygout, ["nlos"])
LIK = _core.Likelihood(X, Y, BASE)
SPARSE = _core.SparseLikelihood(X, Y, BASE, 8.0)
METHODS = st.sampled_from([_core.EdgeMethod.single, _core.EdgeMethod.deygout])


# --- Grid --------------------------------------------------------------------------------------


@fuzz
@given(x0=scalars, y0=scalars, cell=scalars, nx=ints, ny=ints, points=coordinates())
def test_grid(x0, y0, cell, nx, ny, points):
    g = ok(_core.Grid, x0, y0, cell, nx, ny)
    if g is not None:
        assert g.nx >= 1 and g.ny >= 1 and g.cell > 0
        assert math.isfinite(g.x0 + g.nx * g.cell) and math.isfinite(g.y0 + g.ny * g.cell)
        if g.nx * g.ny <= 10_000:
            finite(g.centers())
    ij = ok(GRID.cell_of, points)
    if ij is not None:
        assert ((ij >= 0) & (ij < [20, 10])).all()


# --- Obstacles ---------------------------------------------------------------------------------


@fuzz
@given(heights=grid_maps(SHAPE), antenna=scalars, x=scalars, y=scalars)
def test_obstacles(heights, antenna, x, y):
    o = ok(_core.Obstacles, GRID, heights, antenna)
    if o is not None:
        finite(o.heights)
        v = ok(o.profile_height, x, y)
        if v is not None:
            assert math.isfinite(v)
    v = ok(OBS.profile_height, x, y)
    if v is not None:
        assert math.isfinite(v) and v >= 0


@fuzz
@given(bx=scalars, by=scalars, bh=scalars, x=scalars, y=scalars)
def test_obstacle_base_and_profile(bx, by, bh, x, y):
    ok(OBS.check_base, bx, by, bh)
    p = ok(OBS.profile, bx, by, bh, x, y)
    if p is not None:
        finite(p)


@fuzz
@given(points=coordinates(), bx=scalars, by=scalars, bh=scalars, f=scalars, method=METHODS)
def test_obstacle_geometry(points, bx, by, bh, f, method):
    out = ok(OBS.geometry_at, points, bx, by, bh, f, method)
    if out is not None:
        finite(*out)


@fuzz
@given(top=floats, antenna=floats, bh=floats, f=floats, method=METHODS)
def test_obstacle_geometry_map_of_extreme_tops(top, antenna, bh, f, method):
    h = HEIGHTS.copy()
    h[h > 0] = top
    o = ok(_core.Obstacles, GRID, h, antenna)
    if o is not None:
        out = ok(o.geometry_map, 2.0, 2.0, bh, f, method)
        if out is not None:
            finite(*out)


@fuzz
@given(
    origin=st.tuples(
        st.one_of(st.floats(-1e3, 1e3), st.sampled_from([1e140, -1e149])),
        st.floats(-1e3, 1e3),
    ),
    cell=st.one_of(st.floats(1e-3, 1e3), st.sampled_from([1e-200, 1e-9, 1e100, 5e-324])),
    n=st.tuples(st.integers(1, 8), st.integers(1, 8)),
    tops=st.lists(st.sampled_from([0.0, 0.0, 0.05, 1.0, 4.0, 30.0, 1e150]), min_size=1),
    base=st.tuples(floats, floats, st.sampled_from([0.0, 0.5, 10.0, 1e150])),
    where=st.lists(st.tuples(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2)), max_size=4),
    f=st.sampled_from([2.4e9, 1e3, 1e15, 1e300]),
    method=METHODS,
)
def test_obstacle_walks_on_any_grid(origin, cell, n, tops, base, where, f, method):
    """Paths over random obstacles on grids of any origin and cell size, from bases
    anywhere, to points in and around the workspace (fractions of its extent)."""
    g = ok(_core.Grid, origin[0], origin[1], cell, n[0], n[1])
    if g is None:
        return
    h = np.resize(np.asarray(tops, dtype=np.float64), n)
    o = _core.Obstacles(g, h, 1.5)
    pts = np.array([[g.x0 + u * n[0] * g.cell, g.y0 + v * n[1] * g.cell] for u, v in where])
    pts = pts.reshape(-1, 2)
    for out in (
        ok(o.geometry_at, pts, *base, f, method),
        ok(o.geometry_map, *base, f, method),
    ):
        if out is not None:
            finite(*out)
    if len(pts):
        p = ok(o.profile, *base, *pts[0])
        if p is not None:
            finite(p)
    b = ok(_core.Base, *base)
    if b is not None:
        covs = ok(_core.ObstacleCovariates, o, b, f, method, ["diffraction_db", "crossings"])
        if covs is not None:
            for out in (ok(covs.values, pts), ok(covs.gradients, pts)):
                if out is not None:
                    finite(*np.atleast_1d(out))


@fuzz
@given(
    nu=st.one_of(floats, hnp.arrays(np.float64, st.integers(0, 4), elements=floats)),
    s=coordinates(good=0.0),
    h=coordinates(good=0.0),
    z_tx=scalars,
    z_rx=scalars,
    distance=scalars,
    wavelength=scalars,
    method=METHODS,
)
def test_diffraction_functions(nu, s, h, z_tx, z_rx, distance, wavelength, method):
    ok(_core.knife_edge_loss_db, nu)
    s1 = np.ravel(np.asarray(s, dtype=object))[:4] if not isinstance(s, list) else s
    h1 = np.ravel(np.asarray(h, dtype=object))[:4] if not isinstance(h, list) else h
    v = ok(_core.profile_diffraction_db, s1, h1, z_tx, z_rx, distance, wavelength, method)
    if v is not None:
        assert math.isfinite(v) and v >= 0


@fuzz
@given(
    bx=scalars,
    by=scalars,
    bh=scalars,
    f=scalars,
    kinds=st.lists(
        st.sampled_from(
            ["nlos", "nlos_log_distance", "diffraction_db", "obstructed_length", "crossings", "x"]
        ),
        max_size=3,
    ),
    Q=coordinates(),
)
def test_obstacle_covariates(bx, by, bh, f, kinds, Q):
    base = ok(_core.Base, bx, by, bh)
    if base is not None:
        ok(_core.ObstacleCovariates, OBS, base, f, _core.EdgeMethod.deygout, kinds)
    v = ok(COVS.values, Q)
    if v is not None:
        finite(v)
    g = ok(COVS.gradients, Q)
    if g is not None:
        finite(*g)


# --- channel, kriging, likelihoods ---------------------------------------------------------------


@fuzz
@given(values=st.lists(scalars, min_size=5, max_size=5), extra=st.lists(floats, max_size=2))
def test_channel_params_and_base(values, extra):
    ok(_core.ChannelParams, *values, extra)
    b = ok(_core.Base, *values[:3])
    if b is not None:
        assert all_finite(b.x, b.y, b.height)


@fuzz
@given(Q=coordinates(), threshold=scalars, spread=scalars, with_grad=st.booleans())
def test_predictors(Q, threshold, spread, with_grad):
    for k in (KRIGING, LOCAL):
        out = ok(k.predict, Q)
        if out is not None:
            finite(*out)
        out = ok(k.predict_grad, Q)
        if out is not None:
            finite(*out[:4])
        out = ok(k.connectivity, Q, threshold, with_grad, spread)
        if out is not None:
            finite(*out)


@st.composite
def samples(draw: Any) -> Any:
    """(X, y): mostly the fixture's samples with a few entries changed, else anything."""
    m = draw(st.integers(0, 30))
    Xs, ys = X[:m].copy(), Y[:m].copy()
    if draw(st.booleans()) and m:
        Xs[draw(st.integers(0, m - 1)), draw(st.integers(0, 1))] = draw(floats)
    if draw(st.booleans()) and m:
        ys[draw(st.integers(0, m - 1))] = draw(floats)
    if draw(st.booleans()):
        with np.errstate(all="ignore"):
            ys = ys * draw(st.sampled_from([1e200, 1e150, 1e-300, -1.0, 0.0, 1e100]))
    if draw(st.integers(0, 5)) == 0:
        Xs = draw(coordinates(rows=(0, 30), good=0.0))
    if draw(st.integers(0, 5)) == 0:
        ys = draw(st.one_of(coordinates(rows=(0, 30), good=0.0), st.just(ys[:-1])))
    return Xs, ys


@fuzz
@given(data=samples(), k=ints, bh=scalars)
def test_kriging_construction(data, k, bh):
    Xs, ys = data
    base = ok(_core.Base, 2.0, 2.0, bh)
    if base is None:
        return
    for make in (
        lambda: _core.Kriging(Xs, ys, PARAMS, base),
        lambda: _core.LocalKriging(Xs, ys, PARAMS, base, k),
    ):
        pred = ok(make)
        if pred is not None and all_finite(Xs, ys):
            finite(*pred.predict(X[:3]))


@fuzz
@given(
    data=samples(),
    theta=st.lists(floats, min_size=3, max_size=3),
    eta=coordinates(good=0.0),
    order=ints,
    taper=scalars,
    n=ints,
    h=scalars,
)
def test_likelihoods(data, theta, eta, order, taper, n, h):
    Xs, ys = data
    lik = ok(_core.Likelihood, Xs, ys, BASE)
    if lik is not None:
        out = ok(lik.profiled, theta)
        if out is not None and all_finite(theta):
            assert not math.isnan(out[0])
        ok(lik.concentrated, eta, order)
    ok(LIK.profiled, theta)
    ok(LIK.concentrated, eta, order)
    ok(_core.SparseLikelihood, Xs, ys, BASE, taper)
    ok(SPARSE.profiled, theta)
    ok(_core.suggest_taper_range, Xs, n)
    v = ok(_core.wendland_taper, h, taper)
    if v is not None and all_finite(h, taper) and taper > 0:
        assert 0.0 <= v <= 1.0 + 1e-12


small_ints = st.sampled_from([-1, 0, 1, 2, 3, 9, 10, 40, True, False])


@st.composite
def fit_options(draw: Any, which: str) -> Any:
    """The options of a fit, each field left alone or set to an odd value (kept cheap)."""
    opt = {
        "mle": _core.MleOptions,
        "wls": _core.WlsOptions,
        "sparse": _core.SparseMleOptions,
    }[which](**({} if which == "wls" else {"n_starts": 1, "max_evaluations": 40}))
    values: dict[str, Any] = {
        "n_starts": small_ints,
        "max_evaluations": small_ints,
        "screen_starts": st.booleans(),
        "xtol_rel": scalars,
        "start": st.lists(floats, min_size=3, max_size=3),
        "n_bins": small_ints,
        "max_distance": scalars,
        "min_pairs": small_ints,
        "taper_range": scalars,
        "taper_neighbours": small_ints,
        "explore_size": small_ints,
    }
    for name in type(opt).fields:
        if name in values and draw(st.integers(0, 3)) == 0:
            ok(setattr, opt, name, draw(values[name]))
    if "bounds" in type(opt).fields and draw(st.booleans()):
        b = _core.CovarianceBounds()
        ok(setattr, b, "lower", draw(st.lists(floats, min_size=3, max_size=3)))
        ok(setattr, b, "upper", draw(st.lists(floats, min_size=3, max_size=3)))
        opt.bounds = b
    return opt


@fuzz
@given(data=samples(), which=st.sampled_from(["mle", "wls", "sparse"]))
def test_fits(data, which):
    Xs, ys = data
    if which == "mle":
        r = ok(_core.fit_mle, Xs, ys, BASE, _core.MleOptions(n_starts=1, max_evaluations=40))
    elif which == "wls":
        r = ok(_core.fit_wls, Xs, ys, BASE)
    else:
        r = ok(_core.fit_mle_sparse, Xs, ys, BASE, _core.SparseMleOptions(max_evaluations=40))
    if r is not None:
        p = r.params
        assert all_finite(p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2)


@fuzz
@given(which=st.sampled_from(["mle", "wls", "sparse"]), data=st.data())
def test_fit_options(which, data):
    opt = data.draw(fit_options(which))
    fit = {"mle": _core.fit_mle, "wls": _core.fit_wls, "sparse": _core.fit_mle_sparse}[which]
    r = ok(fit, X, Y, BASE, opt)
    if r is not None:
        p = r.params
        assert all_finite(p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2)


# --- paths and sensing -------------------------------------------------------------------------


@fuzz
@given(
    blocked=masks(SHAPE),
    heights=grid_maps(SHAPE),
    radius=scalars,
    robot_height=scalars,
    cells=st.lists(ints, min_size=4, max_size=4),
    offset=scalars,
    a=coordinates(rows=(1, 1)),
    b=coordinates(rows=(1, 1)),
)
def test_paths(blocked, heights, radius, robot_height, cells, offset, a, b):
    ok(_core.inflate_obstacles, GRID, blocked, radius)
    ok(_core.blocked_cells, GRID, heights, robot_height, radius)
    out = ok(_core.distance_field, GRID, blocked, cells[0], cells[1], offset)
    if out is not None:
        assert not np.isnan(out[0]).any()
    out = ok(_core.shortest_path, GRID, blocked, *cells)
    if out is not None:
        finite(out[0])
    a1 = np.ravel(a)[:2] if isinstance(a, np.ndarray) and a.dtype.kind == "f" else a
    b1 = np.ravel(b)[:2] if isinstance(b, np.ndarray) and b.dtype.kind == "f" else b
    ok(_core.segment_free, GRID, blocked, a1, b1)


@fuzz
@given(
    xi=coordinates(rows=(1, 1)),
    blocked=st.one_of(st.none(), masks(SHAPE)),
    dmax=scalars,
    alpha=scalars,
    occlusion=st.booleans(),
)
def test_sensed_psi(xi, blocked, dmax, alpha, occlusion):
    s = ok(_core.SensingConfig, dmax=dmax, alpha=alpha, occlusion=occlusion)
    if s is None:
        return
    x = np.ravel(xi)[:2] if isinstance(xi, np.ndarray) and xi.dtype.kind == "f" else xi
    psi = ok(_core.sensed_psi, GRID, s, x, blocked)
    if psi is not None:
        finite(psi)


# --- the mission kernel ------------------------------------------------------------------------


def mission(n: int = 2, blocked: Any = None, **kwargs: Any) -> Any:
    cfg = _core.MissionConfig(n_robots=n, **kwargs)
    cfg.run.n_steps = 30
    cfg.blocked = blocked
    m = _core.Mission(GRID, cfg)
    m.set_field(np.ones(SHAPE))
    m.set_snr(np.full(SHAPE, 30.0), 25.0)
    m.set_robots([[1.0, 1.0], [3.0, 1.5]][:n], [1] * n, [[1.0, 1.0], [3.0, 1.5]][:n])
    return m


BLOCKED = HEIGHTS > 0


@fuzz
@given(
    config=st.dictionaries(
        st.sampled_from(
            [
                "dt",
                "kappa1",
                "kappa2",
                "rho",
                "eps1",
                "varsigma",
                "speed_limit",
                "accel_limit",
                "Pbar",
                "psi_alpha",
                "dmax",
                "P0",
                "link_radius",
                "arrive_tol",
                "connected_level",
                "footprint",
                "n_steps",
                "record_every",
                "wait_check_steps",
                "n_robots",
            ]
        ),
        st.one_of(scalars, ints),
        max_size=3,
    )
)
def test_mission_config(config):
    def build() -> Any:
        cfg = _core.MissionConfig(**config)
        cfg.run.n_steps = min(cfg.run.n_steps, 20)
        cfg.n_robots = min(cfg.n_robots, 4)
        return _core.Mission(GRID, cfg)

    m = ok(build)
    if m is not None:
        n = m.config.n_robots
        starts = np.column_stack([np.linspace(1.0, 5.0, n), np.full(n, 1.0)])
        m.set_field(np.ones(SHAPE))
        m.set_snr(np.full(SHAPE, 30.0), 25.0)
        m.set_robots(starts, np.ones(n, dtype=np.int32), starts)
        ok(m.advance, 20)
        finite(m.positions(), m.P())


@fuzz
@given(
    positions=coordinates(rows=(2, 2)),
    modes=st.one_of(
        hnp.arrays(np.float64, 2, elements=floats), st.lists(ints, min_size=2, max_size=2)
    ),
    targets=coordinates(rows=(2, 2)),
    k=ints,
    mode=ints,
    target=coordinates(rows=(1, 1)),
    obstacles=st.booleans(),
)
def test_mission_robots(positions, modes, targets, k, mode, target, obstacles):
    m = mission(blocked=BLOCKED if obstacles else None)
    ok(m.set_robots, positions, modes, targets)
    ok(m.set_robot, k, mode, target)
    ok(m.advance, 5)
    finite(m.positions(), m.targets())


@fuzz
@given(
    k=ints,
    xi=coordinates(rows=(1, 1)),
    points=coordinates(),
    x=scalars,
    y=scalars,
    i=ints,
    j=ints,
    robot=st.one_of(st.none(), ints),
)
def test_mission_queries(k, xi, points, x, y, i, j, robot):
    m = mission(blocked=BLOCKED)
    out = ok(m.controller_terms, k, xi)
    if out is not None:
        finite(*out)
    ok(m.control, k)
    out = ok(m.lambda_at, points, 0 if robot is None else robot)
    if out is not None:
        finite(*out)
    ok(m.senses, k, x, y)
    ok(m.blocked, i, j)
    ok(m.P_local, k)
    ok(m.lambda_eval, k)
    ok(m.set_connectivity_model, KRIGING, x, robot, 0.0)
    out = ok(m.lambda_at, X[:3], 0)
    if out is not None:
        finite(*out)


@fuzz
@given(
    lam=grid_maps(SHAPE),
    gx=grid_maps(SHAPE, good=0.9),
    s=grid_maps(SHAPE, good=0.8),
    snr=grid_maps(SHAPE, good=0.8),
    threshold=scalars,
    free=masks(SHAPE),
    robot=st.one_of(st.none(), ints),
    robots=st.lists(ints, max_size=3),
    exclude=st.one_of(st.none(), st.lists(st.one_of(st.none(), masks(SHAPE)), max_size=3)),
    min_distance=scalars,
)
def test_mission_maps(lam, gx, s, snr, threshold, free, robot, robots, exclude, min_distance):
    m = mission(blocked=BLOCKED)
    ok(m.set_field, s)
    ok(m.set_snr, snr, threshold)
    ok(m.set_free_cells, free)
    ok(m.set_connectivity, lam, gx, np.zeros(SHAPE), robot)
    out = ok(m.destinations, robots, exclude, min_distance)
    if out is not None:
        finite(out[0])
    ok(m.advance, 5)
    finite(m.positions(), m.P())


@fuzz
@given(
    info=grid_maps(SHAPE, low=0.01),
    lam=grid_maps(SHAPE),
    pbar=scalars,
    varsigma=scalars,
    xi=coordinates(rows=(1, 1)),
    exclude=st.one_of(st.none(), masks(SHAPE)),
    min_distance=scalars,
)
def test_find_destination(info, lam, pbar, varsigma, xi, exclude, min_distance):
    x = np.ravel(xi)[:2] if isinstance(xi, np.ndarray) and xi.dtype.kind == "f" else xi
    out = ok(_core.find_destination, GRID, info, pbar, lam, varsigma, x, exclude, min_distance)
    if out is not None:
        finite(out[0])


@fuzz
@given(
    kind=st.sampled_from(["always", "never", "disk", "fading"]),
    link=st.tuples(scalars, scalars, scalars),
    modes=st.lists(st.integers(0, 3), min_size=3, max_size=3),
    targets=hnp.arrays(np.float64, (3, 2), elements=st.floats(0.0, 10.0)),
    exact=st.sampled_from([None, "dense", "local"]),
    config=st.dictionaries(
        st.sampled_from(
            ["speed_limit", "accel_limit", "kappa1", "kappa2", "rho", "eps1", "dmax", "Pbar"]
        ),
        scalars,
        max_size=2,
    ),
    occlusion=st.booleans(),
    steps=st.integers(1, 25),
)
def test_mission_runs(kind, link, modes, targets, exact, config, occlusion, steps):
    """Whole missions among obstacles, with links over them and a channel model at the
    robots: configured with odd values, started in any mode, run for a few steps."""

    def build() -> Any:
        cfg = _core.MissionConfig(n_robots=3, **config)
        cfg.run.n_steps = 25
        cfg.links.kind = kind
        cfg.links.radius, cfg.links.sigma, cfg.links.threshold = link
        cfg.sensing.occlusion = occlusion
        cfg.learning.measure_snr = True
        cfg.blocked = BLOCKED
        return _core.Mission(GRID, cfg)

    m = ok(build)
    if m is None:
        return
    m.set_field(np.ones(SHAPE))
    m.set_snr(np.where(BLOCKED, 0.0, 30.0), 25.0)
    m.set_free_cells(~BLOCKED)
    m.set_link_obstacles(OBS, 2.4e9, _core.EdgeMethod.deygout)
    if exact is not None:
        m.set_connectivity_model(KRIGING if exact == "dense" else LOCAL, 25.0)
    starts = np.array([[1.0, 1.0], [3.0, 1.5], [18.5, 9.0]])
    if ok(m.set_robots, starts, np.array(modes, dtype=np.int32), targets) is None:
        m.set_robots(starts, np.ones(3, dtype=np.int32), starts)
    ok(m.advance, steps)
    finite(m.positions(), m.targets(), m.P(), m.s_hat())
    for k in range(3):
        cells, snr = m.take_measurements(k)
        finite(snr)
    ok(m.destinations, [0, 1, 2])


def test_the_fuzz_runs_its_examples():
    """The settings above are the ones the suite runs with (a guard against a typo)."""
    assert EXAMPLES >= 1
    with pytest.raises(ValueError):
        ok(_core.Grid, 0.0, 0.0, 1.0, 1, 1).cell_of([[2.0, 2.0]])
