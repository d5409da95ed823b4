"""The obstacle-aware trend G(q) theta: the likelihood against SciPy on an independent GLS,
the MLE against a SciPy L-BFGS-B fit of the same profiled model, analytic gradients against
central differences, dense against local kriging, and bad input.

A small synthetic city (two buildings on a 40 m x 30 m grid of 1 m cells) keeps it fast.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import minimize
from scipy.stats import multivariate_normal

import commfield as cf
from commfield import _core
from commfield.model import COVARIATES

threadpoolctl = pytest.importorskip("threadpoolctl")


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """NumPy's references at M = 120 are faster on one BLAS thread than on a busy machine's
    many (the results do not depend on it)."""
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        yield


BASE = (4.0, 4.0)
BASE_HEIGHT = 2.0
FREQ = 2.4e9
KINDS = ("nlos", "nlos_log_distance", "diffraction_db")
TRUE = cf.ChannelParams(40.0, 2.0, 6.0, 6.0, 0.3, trend=(-6.0, 0.4, -0.7))


def city() -> cf.Obstacles:
    grid = cf.Grid((40.0, 30.0), 1.0)
    h = np.zeros(grid.shape)
    h[14:20, 6:14] = 12.0  # i along x: x in [14, 20), y in [6, 14)
    h[24:30, 16:26] = 9.0
    return cf.Obstacles(grid, h, antenna_height=1.5)


OBS = city()


def gamma2(X: np.ndarray) -> np.ndarray:
    d2 = (X[:, 0] - BASE[0]) ** 2 + (X[:, 1] - BASE[1]) ** 2 + BASE_HEIGHT**2
    return -5.0 * np.log10(d2)


def design(X: np.ndarray, kinds=KINDS) -> np.ndarray:
    """G(q) in NumPy: [1, gamma2, covariates] from the obstacle geometry at X."""
    g = OBS.geometry_at(X, BASE, BASE_HEIGHT, FREQ)
    nlos = (~g.los).astype(float)
    cols = {
        "nlos": nlos,
        "nlos_log_distance": nlos * gamma2(X),
        "diffraction_db": g.diffraction_db,
        "obstructed_length": g.obstructed_length,
        "crossings": g.crossings.astype(float),
    }
    return np.column_stack([np.ones(len(X)), gamma2(X), *(cols[k] for k in kinds)])


def covariance(X: np.ndarray, zeta2: float, beta: float, omega2: float) -> np.ndarray:
    d = np.hypot(*(X[:, None, :] - X[None, :, :]).transpose(2, 0, 1))
    return zeta2 * np.exp(-d / beta) + omega2 * np.eye(len(X))


def samples(m: int = 120, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Free positions (not on cell centres) and SNRs drawn from the obstacle-aware model."""
    rng = np.random.default_rng(seed)
    X = np.empty((0, 2))
    while len(X) < m:
        p = rng.uniform([0.2, 0.2], [39.8, 29.8], size=(4 * m, 2))
        ij = OBS.grid.cell_of(p)
        X = np.vstack([X, p[OBS.free[ij[:, 0], ij[:, 1]]]])
    X = X[:m]
    theta = np.array([TRUE.K_PL, TRUE.n_PL, *TRUE.trend])
    U = covariance(X, TRUE.zeta2, TRUE.beta, TRUE.omega2)
    y = design(X) @ theta + np.linalg.cholesky(U) @ rng.standard_normal(m)
    return X, y


X, Y = samples()


def model(**kw) -> cf.ChannelModel:
    kw.setdefault("solver", "dense")
    kw.setdefault("covariates", KINDS)
    return cf.ChannelModel(base=BASE, base_height=BASE_HEIGHT, obstacles=OBS, frequency=FREQ, **kw)


def core_covariates(kinds=KINDS):
    return _core.ObstacleCovariates(
        OBS._core, _core.Base(*BASE, BASE_HEIGHT), FREQ, _core.EdgeMethod.deygout, list(kinds)
    )


def gls(X, y, G, zeta2, beta, omega2):
    """theta_gls and the profiled log-likelihood, in NumPy."""
    U = covariance(X, zeta2, beta, omega2)
    Ui_G = np.linalg.solve(U, G)
    theta = np.linalg.solve(G.T @ Ui_G, Ui_G.T @ y)
    return theta, multivariate_normal.logpdf(y, G @ theta, U)


def test_the_samples_see_both_sides_of_the_buildings():
    g = OBS.geometry_at(X, BASE, BASE_HEIGHT, FREQ)
    assert 10 < (~g.los).sum() < len(X) - 10
    assert (g.diffraction_db > 1.0).sum() > 10


# --- likelihood ------------------------------------------------------------------------------


@pytest.mark.parametrize("kinds", [KINDS, ("nlos", "obstructed_length", "crossings")])
def test_profiled_likelihood_is_scipy_logpdf_at_the_numpy_gls_trend(kinds):
    lik = _core.Likelihood(X, Y, _core.Base(*BASE, BASE_HEIGHT), core_covariates(kinds))
    G = design(X, kinds)
    np.testing.assert_allclose(lik.gamma, G, rtol=0, atol=1e-12)
    for z2, beta, w2 in [(6.0, 6.0, 0.3), (2.0, 15.0, 1.0), (10.0, 2.0, 0.05)]:
        ll, _, trend = lik.profiled(np.log([z2, beta, w2]))
        theta, want = gls(X, Y, G, z2, beta, w2)
        assert ll == pytest.approx(want, rel=1e-10)
        np.testing.assert_allclose(trend, theta, rtol=1e-8, atol=1e-8)
        p = cf.ChannelParams(theta[0], theta[1], z2, beta, w2, trend=tuple(theta[2:]))
        full, _ = lik.full(p.to_core())
        assert full == pytest.approx(want, rel=1e-10)


def test_full_gradient_and_information_against_central_differences():
    lik = _core.Likelihood(X, Y, _core.Base(*BASE, BASE_HEIGHT), core_covariates())
    x0 = np.array([41.0, 1.9, -5.0, 0.3, -0.6, 5.0, 7.0, 0.4])  # trend (5), zeta2, beta, omega2

    def params(x):
        return cf.ChannelParams(x[0], x[1], x[5], x[6], x[7], trend=tuple(x[2:5])).to_core()

    ll, g = lik.full(params(x0))
    info = lik.observed_information(params(x0))
    assert g.shape == (8,) and info.shape == (8, 8)
    fd = np.empty(8)
    hess = np.empty((8, 8))
    for k in range(8):
        h = 1e-5 * max(1.0, abs(x0[k]))
        e = np.zeros(8)
        e[k] = h
        fd[k] = (lik.full(params(x0 + e))[0] - lik.full(params(x0 - e))[0]) / (2 * h)
        hess[:, k] = (lik.full(params(x0 + e))[1] - lik.full(params(x0 - e))[1]) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(info, -hess, rtol=1e-5, atol=1e-5 * np.abs(info).max())


def test_mle_reaches_scipy_lbfgsb_on_the_same_profiled_model():
    m = model(n_starts=4).fit(X, Y)
    G = design(X)

    def neg(t):
        return -gls(X, Y, G, *np.exp(t))[1]

    best = np.inf
    for start in ([np.log(5.0), np.log(5.0), np.log(0.5)], [0.0, np.log(20.0), np.log(0.1)]):
        r = minimize(neg, start, method="L-BFGS-B", bounds=[(-5, 6), (-3, 6), (-12, 3)])
        best = min(best, r.fun)
    assert m.report_.log_likelihood >= -best - 1e-6
    p = m.params_
    theta, ll = gls(X, Y, G, p.zeta2, p.beta, p.omega2)
    assert ll == pytest.approx(m.report_.log_likelihood, rel=1e-9)
    np.testing.assert_allclose([p.K_PL, p.n_PL, *p.trend], theta, rtol=1e-7, atol=1e-7)
    assert m.log_likelihood() == pytest.approx(ll, rel=1e-10)
    # The stderr names every coefficient; the fitted NLOS intercept is where the truth put it.
    assert set(m.report_.stderr) == {"K_PL", "n_PL", *KINDS, "zeta2", "beta", "omega2"}
    se = m.report_.stderr
    assert all(np.isfinite(se[k]) and se[k] > 0 for k in ("K_PL", "n_PL", *KINDS))
    for k, want in zip(KINDS, TRUE.trend):
        got = p.trend[KINDS.index(k)]
        assert abs(got - want) < 5 * se[k], (k, got, want, se[k])


def test_concentrated_likelihood_with_covariates_against_numpy_and_differences():
    """zeta2 profiled out with the covariates' GLS trend: value, zeta2, gradient, Hessian."""
    lik = _core.Likelihood(X, Y, _core.Base(*BASE, BASE_HEIGHT), core_covariates())
    G = design(X)
    eta = np.log([7.0, 0.08])
    c = lik.concentrated(eta, 2)
    z = c["zeta2"]
    beta, w2 = float(np.exp(eta[0])), float(z * np.exp(eta[1]))
    theta, want = gls(X, Y, G, z, beta, w2)
    assert c["log_likelihood"] == pytest.approx(want, rel=1e-10)
    np.testing.assert_allclose(c["trend"], theta, rtol=1e-8, atol=1e-8)
    # zeta2 is the maximum along omega2 = r zeta2: the NumPy value falls either side.
    for f in (0.99, 1.01):
        assert gls(X, Y, G, f * z, beta, f * w2)[1] < want
    h = 1e-5
    fd = np.empty((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fd[:, k] = (
            lik.concentrated(eta + e, 1)["gradient"] - lik.concentrated(eta - e, 1)["gradient"]
        ) / (2 * h)
    np.testing.assert_allclose(c["hessian"], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    p = cf.ChannelParams(theta[0], theta[1], z, beta, w2, trend=tuple(theta[2:]))
    np.testing.assert_allclose(
        c["information"], lik.observed_information(p.to_core()), rtol=1e-9, atol=1e-9
    )
    # These samples' optimum has omega2 at its lower bound, outside the concentrated
    # search: the fit falls back to the box search and reports the bound.
    rep = model(n_starts=2).fit(X, Y).report_
    assert "Newton polish" not in rep.message and "omega2" in rep.bounds_binding


def test_wls_with_covariates_is_the_ols_trend():
    m = model(method="wls").fit(X, Y)
    G = design(X)
    theta = np.linalg.lstsq(G, Y, rcond=None)[0]
    np.testing.assert_allclose([m.params_.K_PL, m.params_.n_PL, *m.params_.trend], theta, rtol=1e-8)
    assert set(m.report_.stderr) == {"K_PL", "n_PL", *KINDS, "zeta2", "beta", "omega2"}


def test_covariates_improve_the_fit_of_a_channel_that_has_them():
    with_obs = model().fit(X, Y)
    without = cf.ChannelModel(base=BASE, base_height=BASE_HEIGHT, solver="dense").fit(X, Y)
    assert with_obs.report_.log_likelihood > without.report_.log_likelihood + 10


# --- prediction gradients --------------------------------------------------------------------

FITTED = model().fit(X, Y)
LOCAL = model(solver="local", k_neighbors=len(X)).fit(X, Y)


def smooth_points(n: int = 60, seed: int = 3, h: float = 1e-3) -> np.ndarray:
    """Free points where nlos is constant within 4 h and the mean's central differences at
    steps h and 2h agree (no kink of the diffraction profile between them)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform([1.0, 1.0], [39.0, 29.0], size=(8 * n, 2))
    ij = OBS.grid.cell_of(p)
    p = p[OBS.free[ij[:, 0], ij[:, 1]]]
    keep = np.ones(len(p), bool)
    los = OBS.geometry_at(p, BASE, BASE_HEIGHT, FREQ).los
    for d in ([4 * h, 0], [-4 * h, 0], [0, 4 * h], [0, -4 * h]):
        keep &= OBS.geometry_at(p + d, BASE, BASE_HEIGHT, FREQ).los == los
    for e in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        d1 = (FITTED.predict(p + h * e) - FITTED.predict(p - h * e)) / (2 * h)
        d2 = (FITTED.predict(p + 2 * h * e) - FITTED.predict(p - 2 * h * e)) / (4 * h)
        keep &= np.abs(d1 - d2) < 1e-5 * (1 + np.abs(d1))
    return p[keep][:n]


PTS = smooth_points()


def test_the_gradient_points_cover_los_nlos_and_diffraction():
    g = OBS.geometry_at(PTS, BASE, BASE_HEIGHT, FREQ)
    assert len(PTS) >= 40
    assert g.los.sum() >= 5 and (~g.los).sum() >= 5
    assert (g.diffraction_db > 0.5).sum() >= 5


@pytest.mark.parametrize("m", [FITTED, LOCAL], ids=["dense", "local"])
def test_predict_gradients_against_central_differences(m):
    mean, std, gm, gs = m.predict(PTS, return_std=True, return_grad=True)
    h = 1e-4
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        mp, sp = m.predict(PTS + e, return_std=True)
        mm, sm = m.predict(PTS - e, return_std=True)
        np.testing.assert_allclose(gm[:, k], (mp - mm) / (2 * h), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(gs[:, k], (sp - sm) / (2 * h), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("m", [FITTED, LOCAL], ids=["dense", "local"])
def test_connectivity_gradient_against_central_differences(m):
    th = float(np.median(m.predict(PTS)))
    lam, g = m.connectivity(PTS, th, return_grad=True)
    h = 1e-3
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        fd = (m.connectivity(PTS + e, th) - m.connectivity(PTS - e, th)) / (2 * h)
        np.testing.assert_allclose(g[:, k], fd, rtol=1e-4, atol=1e-6)


def test_covariate_gradients_against_central_differences():
    cov = core_covariates(COVARIATES)
    gx, gy = cov.gradients(PTS)
    h = 1e-3
    vx = (cov.values(PTS + [h, 0]) - cov.values(PTS - [h, 0])) / (2 * h)
    vy = (cov.values(PTS + [0, h]) - cov.values(PTS - [0, h])) / (2 * h)
    np.testing.assert_allclose(gx, vx, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(gy, vy, rtol=1e-4, atol=1e-6)
    assert np.abs(gx[:, COVARIATES.index("diffraction_db")]).max() > 0.1
    assert not gx[:, COVARIATES.index("nlos")].any()


def test_the_mean_is_the_trend_plus_the_kriging_term():
    """mean(q) = G(q) theta + phi(q)^T U^{-1} (y - G theta), in NumPy."""
    p = FITTED.params_
    theta = np.array([p.K_PL, p.n_PL, *p.trend])
    U = covariance(X, p.zeta2, p.beta, p.omega2)
    alpha = np.linalg.solve(U, Y - design(X) @ theta)
    d = np.hypot(*(PTS[:, None, :] - X[None, :, :]).transpose(2, 0, 1))
    phi = p.zeta2 * np.exp(-d / p.beta)
    want = design(PTS) @ theta + phi @ alpha
    var = p.zeta2 + p.omega2 - np.einsum("ij,ji->i", phi, np.linalg.solve(U, phi.T))
    mean, std = FITTED.predict(PTS, return_std=True)
    np.testing.assert_allclose(mean, want, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(std, np.sqrt(var), rtol=1e-8)


def test_dense_and_local_with_all_samples_agree():
    a = FITTED.predict(PTS, return_std=True, return_grad=True)
    b = LOCAL.predict(PTS, return_std=True, return_grad=True)
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-9, atol=1e-9)
    grid = OBS.grid
    np.testing.assert_allclose(
        FITTED.connectivity_grid(grid, 25.0), LOCAL.connectivity_grid(grid, 25.0), atol=1e-9
    )


def test_without_obstacles_the_model_is_the_paper_one_bit_for_bit():
    a = cf.ChannelModel(base=BASE, base_height=BASE_HEIGHT, solver="dense").fit(X, Y)
    b = cf.ChannelModel(
        base=BASE, base_height=BASE_HEIGHT, solver="dense", obstacles=None, frequency=5e9
    ).fit(X, Y)
    assert a.params_ == b.params_ and a.params_.trend == ()
    assert repr(a.report_) == repr(b.report_)  # NaN stderr: compare the text
    assert np.array_equal(a.predict(PTS), b.predict(PTS))
    assert "trend" not in a.params_.to_dict()


# --- the estimator's other faces -------------------------------------------------------------


def test_grid_maps_dataset_pickle_and_clone():
    grid = OBS.grid
    mean, std = FITTED.predict_grid(grid)
    lam, g = FITTED.connectivity_grid(grid, 25.0, return_grad=True)
    assert mean.shape == std.shape == lam.shape == grid.shape and g.shape == grid.shape + (2,)
    assert np.isfinite(g).all()
    ds = FITTED.to_dataset(grid, 25.0)
    assert ds.attrs["covariates"] == ",".join(KINDS)
    assert ds.attrs["fit_nlos"] == FITTED.params_.trend[0]
    assert np.isfinite(ds.attrs["stderr_diffraction_db"])
    back = pickle.loads(pickle.dumps(FITTED))
    assert np.array_equal(back.predict(PTS), FITTED.predict(PTS))
    assert np.array_equal(back.obstacles.heights, OBS.heights)
    params = FITTED.get_params()
    assert params["obstacles"] is OBS and params["covariates"] == KINDS
    sklearn = pytest.importorskip("sklearn.base")
    c = sklearn.clone(FITTED).fit(X, Y)
    assert c.params_ == FITTED.params_


def test_from_params_and_log_likelihood_take_the_trend():
    m = cf.ChannelModel.from_params(
        FITTED.params_, X, Y, BASE, BASE_HEIGHT, solver="dense", obstacles=OBS, covariates=KINDS
    )
    assert np.array_equal(m.predict(PTS), FITTED.predict(PTS))
    assert FITTED.log_likelihood(TRUE) < FITTED.log_likelihood()
    with pytest.raises(ValueError, match="3 covariate"):
        FITTED.log_likelihood(cf.ChannelParams(40.0, 2.0, 6.0, 6.0, 0.3))
    with pytest.raises(ValueError, match="params.trend has 0"):
        cf.ChannelModel.from_params(
            cf.ChannelParams(), X, Y, BASE, BASE_HEIGHT, obstacles=OBS, covariates=KINDS
        )


def test_a_few_samples_inside_obstacles_are_allowed_with_a_warning():
    Xi = np.vstack([X, [[16.5, 9.5], [26.2, 20.1]]])  # two in buildings
    yi = np.concatenate([Y, [10.0, 12.0]])
    with pytest.warns(cf.ObstacleSampleWarning, match=r"2 of 122 samples \(2 %\) lie in obstacle"):
        m = model().fit(Xi, yi)
    assert np.isfinite(m.predict([[16.5, 9.5]])).all()


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(covariates=("nlos", "rooftops")), "unknown covariate 'rooftops'.*allowed: nlos"),
        (dict(covariates=("nlos", "nlos")), "'nlos' is given twice"),
        (dict(covariates=()), "at least one"),
        (dict(covariates="nlos"), "sequence of names"),
        (dict(obstacles=np.zeros((40, 30))), "commfield.Obstacles"),
        (dict(solver="sparse"), "solver='sparse'.*does not take obstacles"),
        (dict(edge_method="bullington"), "unknown edge_method 'bullington'"),
        (dict(frequency=-1.0), "frequency"),
        (dict(base=(16.5, 9.5)), r"base at \(16.5, 9.5\) stands over obstacle cell \(16, 9\)"),
    ],
)
def test_bad_settings(kw, match):
    args = dict(base=BASE, base_height=BASE_HEIGHT, obstacles=OBS, covariates=KINDS, solver="dense")
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        cf.ChannelModel(**args).fit(X, Y)


def test_covariates_need_obstacles():
    with pytest.raises(ValueError, match="needs an obstacle map"):
        cf.ChannelModel(base=BASE, covariates=("nlos",)).fit(X, Y)


def test_samples_and_queries_outside_the_map_or_nan():
    with pytest.raises(ValueError, match=r"X row 1 = \[50.0, 5.0\] lies outside the obstacle"):
        model().fit(np.vstack([X[:1], [[50.0, 5.0]], X[2:]]), Y)
    with pytest.raises(ValueError, match="X row 0 = .* lies outside"):
        FITTED.predict([[-1.0, 3.0]])
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        model().fit(bad, Y)
    with pytest.raises(ValueError, match="finite"):
        FITTED.connectivity([[np.nan, 1.0]], 25.0)


def test_a_covariate_constant_over_the_samples_is_named():
    los = OBS.geometry_at(X, BASE, BASE_HEIGHT, FREQ).los
    with pytest.raises(ValueError, match="trend covariate 'nlos' is a combination"):
        model().fit(X[los], Y[los])
    with pytest.raises(ValueError, match="'crossings' is a combination"):
        # nlos and crossings are the same column when no path crosses two buildings
        g = OBS.geometry_at(X, BASE, BASE_HEIGHT, FREQ)
        one = g.crossings <= 1
        model(covariates=("nlos", "crossings")).fit(X[one], Y[one])


def test_cli_fit_with_obstacles(tmp_path, capsys):
    from commfield.cli import main

    g = OBS.grid
    xr.Dataset(
        {"obstacle_height": (("y", "x"), OBS.heights.T)}, coords={"x": g.x(), "y": g.y()}
    ).to_netcdf(tmp_path / "city.nc")
    csv = tmp_path / "survey.csv"
    np.savetxt(csv, np.column_stack([X, Y]), delimiter=",", header="x,y,snr_db", comments="")
    out = tmp_path / "fit"
    argv = ["fit", str(csv), "--base", f"{BASE[0]},{BASE[1]}", "--base-height", str(BASE_HEIGHT)]
    argv += ["--obstacles", str(tmp_path / "city.nc"), "--covariates", ",".join(KINDS)]
    assert main([*argv, "--antenna-height", "1.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "diffraction_db" in text and "nlos_log_distance" in text
    with xr.open_dataset(out / "fit.nc") as ds:
        assert ds.attrs["covariates"] == ",".join(KINDS)
        assert ds.attrs["obstacles_file"] == str(tmp_path / "city.nc")
        assert ds["lambda_bar"].transpose("x", "y").shape == g.shape
        assert ds.attrs["fit_nlos"] == pytest.approx(FITTED.params_.trend[0], rel=1e-6)
    assert main([*argv[:6], "--covariates", "nlos", "--out", str(out)]) == 2
    assert "--covariates needs --obstacles" in capsys.readouterr().err
    bad = [*argv[:-2], "--covariates", "nlos,walls", "--out", str(out)]
    assert main(bad) == 2
    assert "unknown covariate 'walls'" in capsys.readouterr().err
