"""Large-M channel learning and prediction: the local predictor against dense kriging, the
tapered sparse likelihood against the same likelihood built densely, the solver switch,
and bad input.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.stats import multivariate_normal

import commfield as cf
from commfield import _core

BASE = (10.0, 10.0)
HEIGHT = 0.5
PAPER = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=50.0, omega2=0.0)
# Parameters like a dense MLE's on the paper's channel (only zeta2 / beta is identified).
FITTED_LIKE = cf.ChannelParams(K_PL=68.3, n_PL=2.41, zeta2=6.4, beta=15.9, omega2=1e-5)


def gamma2(X: np.ndarray) -> np.ndarray:
    d = np.sqrt((X[:, 0] - BASE[0]) ** 2 + (X[:, 1] - BASE[1]) ** 2 + HEIGHT**2)
    return -10.0 * np.log10(d)


def tapered_covariance(
    X: np.ndarray, zeta2: float, beta: float, omega2: float, theta: float
) -> np.ndarray:
    D = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    r = D / theta
    taper = np.where(r < 1.0, (1.0 - np.minimum(r, 1.0)) ** 4 * (1.0 + 4.0 * r), 0.0)
    return zeta2 * np.exp(-D / beta) * taper + omega2 * np.eye(len(X))


def fit_quietly(model: cf.ChannelModel, X, y, allowed=(cf.BoundWarning,)):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model.fit(X, y)
    unexpected = [str(w.message) for w in caught if not issubclass(w.category, allowed)]
    assert not unexpected, unexpected
    return model, [w.category for w in caught]


@pytest.fixture(scope="module")
def grid() -> cf.Grid:
    return cf.Grid(size=(100.0, 100.0), cell=0.5)


@pytest.fixture(scope="module")
def truth(grid) -> cf.ChannelTruth:
    return cf.simulate_channel(grid, PAPER, base=BASE, base_height=HEIGHT, seed=21)


# -- local prediction against dense kriging ----------------------------------------------------
# Measured on this channel (bench/bench_large.py --accuracy, 3 seeds x 2 parameter sets, the
# full 200 x 200 map): at k = 64 the largest |mean difference| was 0.15 dB, the RMS 0.011 dB,
# the largest relative std difference 0.22 % and the largest lambda-bar difference 0.024.
# The tolerances below leave room for other seeds.
MEAN_MAX_DB, MEAN_RMS_DB, STD_REL, LAMBDA_MAX = 0.3, 0.02, 0.01, 0.05


@pytest.mark.parametrize("m, cell", [(500, 0.5), (2000, 1.0)])
@pytest.mark.parametrize("params", [PAPER, FITTED_LIKE], ids=["paper", "fitted-like"])
def test_local_matches_dense_at_the_default_k(truth, m, cell, params):
    X, y = truth.sample(n=m, seed=m + 3)
    Q = cf.Grid(size=(100.0, 100.0), cell=cell).centers().reshape(-1, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", cf.NuggetWarning)
        dense = cf.ChannelModel.from_params(params, X, y, BASE, HEIGHT, solver="dense")
        local = cf.ChannelModel.from_params(params, X, y, BASE, HEIGHT, solver="local")
    assert dense.solver_ == "dense" and local.solver_ == "local"
    assert local.k_neighbors == cf.model.K_NEIGHBORS == 64
    m0, s0 = dense.predict(Q, return_std=True)
    m1, s1 = local.predict(Q, return_std=True)
    dm = np.abs(m1 - m0)
    assert dm.max() <= MEAN_MAX_DB, dm.max()
    assert np.sqrt(np.mean(dm**2)) <= MEAN_RMS_DB
    away = s0 > 1e-3  # at the samples both deviations are ~0
    assert np.max(np.abs(s1[away] / s0[away] - 1.0)) <= STD_REL
    assert np.all(s1**2 >= s0**2 - 1e-8 * params.zeta2)  # fewer samples: never more certain
    l0 = dense.connectivity(Q, 25.0)
    l1 = local.connectivity(Q, 25.0)
    assert np.max(np.abs(l1 - l0)) <= LAMBDA_MAX


def test_local_with_all_samples_is_dense(truth):
    X, y = truth.sample(n=300, seed=5)
    rng = np.random.default_rng(3)
    Q = np.vstack([rng.uniform(0, 100, (500, 2)), X[:3], [BASE]])
    dense = cf.ChannelModel.from_params(FITTED_LIKE, X, y, BASE, HEIGHT, solver="dense")
    local = cf.ChannelModel.from_params(
        FITTED_LIKE, X, y, BASE, HEIGHT, solver="local", k_neighbors=300
    )
    for a, b in zip(
        local.predict(Q, return_std=True, return_grad=True),
        dense.predict(Q, return_std=True, return_grad=True),
    ):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-8)
    la, ga = local.connectivity(Q, 25.0, return_grad=True)
    lb, gb = dense.connectivity(Q, 25.0, return_grad=True)
    np.testing.assert_allclose(la, lb, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ga, gb, rtol=1e-6, atol=1e-9)
    assert np.all(ga[-4:] == 0.0)  # at samples and at the base


def test_local_grid_maps_and_gradients(truth):
    X, y = truth.sample(n=800, seed=8)
    model = cf.ChannelModel.from_params(PAPER, X, y, BASE, HEIGHT, solver="local", k_neighbors=16)
    g = cf.Grid(size=(50.0, 40.0), cell=0.5, origin=(20.0, 30.0))
    mean, std = model.predict_grid(g)
    lam, grad = model.connectivity_grid(g, 25.0, return_grad=True)
    assert mean.shape == std.shape == lam.shape == g.shape
    assert grad.shape == g.shape + (2,)
    assert np.all(std >= 0) and np.all((lam >= 0) & (lam <= 1))
    # Central differences where the 16 nearest samples are the same on both sides.
    rng = np.random.default_rng(4)
    Q = rng.uniform(25, 65, (40, 2))
    _, gl = model.connectivity(Q, 25.0, return_grad=True)
    h, ok = 1e-5, 0

    def tree_order(q):
        return np.sort(np.argsort(((X - q) ** 2).sum(1))[:16])

    for q, gq in zip(Q, gl):
        for axis in range(2):
            e = np.zeros(2)
            e[axis] = h
            if not np.array_equal(tree_order(q + e), tree_order(q - e)):
                continue
            fd = (model.connectivity([q + e], 25.0) - model.connectivity([q - e], 25.0))[0] / (
                2 * h
            )
            assert abs(fd - gq[axis]) <= 1e-6 + 1e-4 * abs(fd)
            ok += 1
    assert ok > 40


def test_local_inputs_any_array_like(truth):
    X, y = truth.sample(n=200, seed=9)
    model = cf.ChannelModel.from_params(PAPER, X, y, BASE, HEIGHT, solver="local", k_neighbors=10)
    Q = np.random.default_rng(1).uniform(0, 100, (50, 2))
    ref = model.predict(Q, return_std=True, return_grad=True)
    wide = np.hstack([Q, Q])
    for variant in (np.asfortranarray(Q), Q.tolist(), wide[:, :2]):
        for a, b in zip(model.predict(variant, return_std=True, return_grad=True), ref):
            np.testing.assert_array_equal(a, b)
    q32 = Q.astype(np.float32)
    np.testing.assert_array_equal(model.predict(q32), model.predict(q32.astype(np.float64)))


# -- the tapered sparse likelihood -----------------------------------------------------------
@pytest.mark.parametrize("theta", [5.0, 20.0])
def test_sparse_likelihood_equals_dense_tapered(truth, theta):
    X, y = truth.sample(n=300, seed=11)
    lik = _core.SparseLikelihood(X, y, _core.Base(BASE[0], BASE[1], HEIGHT), theta)
    G = np.column_stack([np.ones(len(y)), gamma2(X)])
    for zeta2, beta, omega2 in [(20.0, 50.0, 0.1), (6.4, 15.9, 1e-3), (3.0, 2.0, 1.0)]:
        U = tapered_covariance(X, zeta2, beta, omega2, theta)
        # Full likelihood at a given trend: scipy's Gaussian density.
        p = _core.ChannelParams(61.0, 2.2, zeta2, beta, omega2)
        ref = multivariate_normal(mean=G @ [61.0, 2.2], cov=U).logpdf(y)
        assert abs(lik.full(p) - ref) <= 1e-8 * abs(ref)
        # Profiled: the GLS trend from the dense factor.
        c = sla.cho_factor(U, lower=True)
        t = np.linalg.solve(G.T @ sla.cho_solve(c, G), G.T @ sla.cho_solve(c, y))
        ref_p = multivariate_normal(mean=G @ t, cov=U).logpdf(y)
        ll, trend, tcov = lik.profiled(np.log([zeta2, beta, omega2]))
        assert abs(ll - ref_p) <= 1e-8 * abs(ref_p)
        np.testing.assert_allclose(trend, t, rtol=1e-8)
        np.testing.assert_allclose(tcov, np.linalg.inv(G.T @ sla.cho_solve(c, G)), rtol=1e-6)
    D = np.sqrt(((X[:, None] - X[None]) ** 2).sum(-1))
    assert lik.nnz == (np.count_nonzero(D < theta) - len(X)) // 2 + len(X)


def test_sparse_fit_warns_when_the_taper_is_short(truth):
    # The paper's beta = 50 m: a sparse taper is far below 4 beta.
    X, y = truth.sample(n=1500, seed=12)
    model, cats = fit_quietly(
        cf.ChannelModel(BASE, HEIGHT, solver="sparse", fit_size=300),
        X,
        y,
        allowed=(cf.BoundWarning, cf.TaperWarning),
    )
    assert cf.TaperWarning in cats
    assert model.solver_ == "sparse"
    assert 0 < model.taper_range_ < 10 * model.params_.beta
    assert "tapered likelihood" in model.report_.message
    lik = _core.SparseLikelihood(X, y, _core.Base(BASE[0], BASE[1], HEIGHT), model.taper_range_)
    assert model.log_likelihood() == pytest.approx(lik.full(model.params_._to_core()), rel=1e-12)


def test_sparse_fit_with_a_long_enough_taper():
    # Short-range shadowing (beta = 1.5 m) sampled densely: a taper of 14 fitted beta stays
    # sparse and the tapered fit comes close to the dense fit (measured: zeta2 / beta 2 % low,
    # omega2 0.5 % high, mean RMS difference 0.006 dB, median std difference 1.0 %).
    grid = cf.Grid(size=(30.0, 30.0), cell=0.5)
    params = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=10.0, beta=1.5, omega2=0.5)
    t = cf.simulate_channel(grid, params, base=BASE, base_height=HEIGHT, seed=31)
    X, y = t.sample(n=900, seed=32)
    sparse, cats = fit_quietly(
        cf.ChannelModel(BASE, HEIGHT, solver="sparse", taper_range=20.0), X, y
    )
    assert cf.TaperWarning not in cats
    assert sparse.taper_range_ == 20.0
    dense, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT, solver="dense"), X, y)
    ps, pd = sparse.params_, dense.params_
    assert ps.zeta2 / ps.beta == pytest.approx(pd.zeta2 / pd.beta, rel=0.15)
    assert ps.omega2 == pytest.approx(pd.omega2, rel=0.35)
    Q = grid.centers().reshape(-1, 2)
    m0, s0 = dense.predict(Q, return_std=True)
    m1, s1 = sparse.predict(Q, return_std=True)
    assert np.sqrt(np.mean((m1 - m0) ** 2)) <= 0.1
    assert np.median(np.abs(s1 / s0 - 1)) <= 0.02


# -- the solver switch ----------------------------------------------------------------------
def test_auto_is_dense_up_to_the_limit_then_local(truth):
    X, y = truth.sample(n=400, seed=13)
    small, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT, dense_limit=400), X, y)
    assert small.solver_ == "dense"
    big, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT, dense_limit=399, fit_size=200), X, y)
    assert big.solver_ == "local"
    assert "fitted on 200 of 400 samples" in big.report_.message
    # The local fit is the dense fit of the strided subsample.
    sub, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT, solver="dense"), X[::2], y[::2])
    for name in ("zeta2", "beta", "omega2", "K_PL", "n_PL"):
        assert getattr(big.params_, name) == pytest.approx(getattr(sub.params_, name), rel=1e-9)
    assert big.log_likelihood() == pytest.approx(sub.log_likelihood(), rel=1e-12)
    assert "solver='auto'" in repr(big)


def test_large_m_path_predicts_the_truth(grid, truth):
    # M = 5 000 > dense_limit: a subsample fit and local prediction from every sample. The
    # issue-2 criteria for the dense path at M = 200 hold here as well.
    X, y = truth.sample(n=5000, seed=14)
    model, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT), X, y)
    assert model.solver_ == "local"
    mean, std = model.predict_grid(grid)
    agree = np.mean((model.connectivity_grid(grid, 25.0) >= 0.5) == truth.connected(25.0))
    z = np.abs(truth.snr_db - mean) / np.maximum(std, 1e-9)
    assert agree >= 0.93
    assert 0.90 <= np.mean(z <= 1.96) <= 0.99


def test_wls_with_the_local_solver(truth):
    X, y = truth.sample(n=3000, seed=15)
    model, _ = fit_quietly(cf.ChannelModel(BASE, HEIGHT, method="wls", fit_size=1000), X, y)
    assert model.solver_ == "local" and model.report_.method == "wls"
    assert np.isfinite(model.predict(X[:10])).all()


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(k_neighbors=0), "k_neighbors"),
        (dict(k_neighbors=-2), "k_neighbors"),
        (dict(k_neighbors=2.5), "k_neighbors"),
        (dict(k_neighbors=float("nan")), "k_neighbors"),
        (dict(k_neighbors=True), "k_neighbors"),
        (dict(taper_range=0.0), "taper_range"),
        (dict(taper_range=-1.0), "taper_range"),
        (dict(taper_range=float("nan")), "taper_range"),
        (dict(taper_range=float("inf")), "taper_range"),
        (dict(solver="cholmod"), "solver"),
        (dict(solver="sparse", method="wls"), "sparse"),
        (dict(dense_limit=2), "dense_limit"),
        (dict(fit_size=0), "fit_size"),
    ],
)
def test_bad_options_are_value_errors(kwargs, match, truth):
    # scikit-learn's convention: the constructor stores, fit checks.
    model = cf.ChannelModel(BASE, HEIGHT, **kwargs)
    with pytest.raises(ValueError, match=match):
        model.fit(*truth.sample(n=50, seed=3))


def test_bad_data_are_value_errors(truth):
    X, y = truth.sample(n=100, seed=16)
    Xn = X.copy()
    Xn[5, 0] = np.nan
    yn = y.copy()
    yn[7] = np.inf
    for solver in ("local", "sparse"):
        with pytest.raises(ValueError, match="X"):
            cf.ChannelModel(BASE, HEIGHT, solver=solver).fit(Xn, y)
        with pytest.raises(ValueError, match="y"):
            cf.ChannelModel(BASE, HEIGHT, solver=solver).fit(X, yn)
    model = cf.ChannelModel.from_params(PAPER, X, y, BASE, HEIGHT, solver="local")
    with pytest.raises(ValueError, match="finite"):
        model.predict([[np.nan, 1.0]])
    with pytest.raises(ValueError, match="threshold"):
        model.connectivity(X[:2], np.nan)
    # The compiled layer refuses the same (std::invalid_argument arrives as ValueError).
    with pytest.raises(ValueError, match="k_neighbors"):
        _core.LocalKriging(X, y, PAPER._to_core(), _core.Base(BASE[0], BASE[1], HEIGHT), 0)
    with pytest.raises(ValueError, match="taper_range"):
        _core.SparseLikelihood(X, y, _core.Base(BASE[0], BASE[1], HEIGHT), 0.0)
    with pytest.raises(ValueError, match="taper_range"):
        _core.SparseLikelihood(X, y, _core.Base(BASE[0], BASE[1], HEIGHT), np.nan)
    with pytest.raises(ValueError, match="finite"):
        _core.SparseLikelihood(Xn, y, _core.Base(BASE[0], BASE[1], HEIGHT), 5.0)


def test_duplicates_get_the_nugget_floor_on_the_local_path(truth):
    X, y = truth.sample(n=200, seed=17)
    X = np.vstack([X, X[:5]])
    y = np.concatenate([y, y[:5]])
    with pytest.warns(cf.NuggetWarning):
        model = cf.ChannelModel.from_params(
            PAPER, X, y, BASE, HEIGHT, solver="local", k_neighbors=20
        )
    assert np.isfinite(model.predict(X, return_std=True)[1]).all()


def test_local_predictions_are_bit_for_bit_repeatable(truth):
    # Vectorised exp/sqrt must not depend on where the work buffers happen to be allocated.
    X, y = truth.sample(n=200, seed=9)
    model = cf.ChannelModel.from_params(PAPER, X, y, BASE, HEIGHT, solver="local", k_neighbors=10)
    Q = np.random.default_rng(1).uniform(0, 100, (50, 2))
    ref = model.predict(Q, return_std=True, return_grad=True)
    for n in range(40):
        heap = [np.empty(37 * n + 1) for _ in range(3)]  # move later allocations around
        for a, b in zip(model.predict(Q, return_std=True, return_grad=True), ref):
            np.testing.assert_array_equal(a, b)
        del heap
