"""Prediction (Eq. 4) and connectivity (Eq. 7): against scikit-learn, finite differences and
the invariants the controller relies on."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

import commfield as cf

TH = 25.0


def sklearn_gpr(X, y, params: cf.ChannelParams, ref) -> GaussianProcessRegressor:
    """scikit-learn's GP on the residuals of the same path-loss trend, hyperparameters fixed."""
    kernel = ConstantKernel(params.zeta2, constant_value_bounds="fixed") * Matern(
        length_scale=params.beta, nu=0.5, length_scale_bounds="fixed"
    ) + WhiteKernel(params.omega2, noise_level_bounds="fixed")
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=0.0, optimizer=None, normalize_y=False)
    return gpr.fit(X, y - ref.trend(X, params.K_PL, params.n_PL))


def assert_matches_sklearn(model: cf.ChannelModel, X, y, Q, ref):
    p = model.params_
    with ref.reference_threads():
        gpr = sklearn_gpr(X, y, p, ref)
        sk_mean, sk_std = gpr.predict(Q, return_std=True)
    mean, std = model.predict(Q, return_std=True)
    resid = mean - ref.trend(Q, p.K_PL, p.n_PL)  # the kriged part of Eq. (4)
    np.testing.assert_allclose(resid, sk_mean, rtol=1e-8, atol=1e-8 * np.abs(sk_mean).max())
    np.testing.assert_allclose(std, sk_std, rtol=1e-8)
    # And the total mean, trend included.
    np.testing.assert_allclose(mean, sk_mean + ref.trend(Q, p.K_PL, p.n_PL), rtol=1e-10)


def test_matches_sklearn_given_paper_params(paper_samples, paper_params, query_points, ref):
    X, y = paper_samples
    model = cf.ChannelModel.from_params(
        paper_params, X, y, base=ref.BASE, base_height=ref.BASE_HEIGHT
    )
    assert model.params_ == paper_params
    assert_matches_sklearn(model, X, y, query_points, ref)


def test_matches_sklearn_given_params_with_nugget(nugget_samples, nugget_params, query_points, ref):
    """With omega2 > 0 the std at the samples is positive: compare there too (phi without the
    nugget at a coincident point, as in scikit-learn's WhiteKernel)."""
    X, y = nugget_samples
    model = cf.ChannelModel.from_params(
        nugget_params, X, y, base=ref.BASE, base_height=ref.BASE_HEIGHT
    )
    assert_matches_sklearn(model, X, y, np.vstack([query_points, X]), ref)


def test_matches_sklearn_with_odd_params(paper_samples, query_points, ref):
    X, y = paper_samples
    p = cf.ChannelParams(K_PL=55.0, n_PL=1.7, zeta2=3.0, beta=4.0, omega2=0.3)
    model = cf.ChannelModel.from_params(p, X, y, base=ref.BASE, base_height=ref.BASE_HEIGHT)
    assert_matches_sklearn(model, X, y, np.vstack([query_points, X]), ref)


def test_matches_sklearn_fitted_params(paper_fit, paper_samples, query_points, ref):
    X, y = paper_samples
    assert_matches_sklearn(paper_fit, X, y, query_points, ref)


def test_matches_sklearn_fitted_params_with_nugget(nugget_samples, query_points, ref):
    X, y = nugget_samples
    model, _ = ref.quiet(cf.ChannelModel(base=ref.BASE, base_height=ref.BASE_HEIGHT).fit, X, y)
    assert model.params_.omega2 > 0.1  # the multipath is seen, not at its bound
    assert_matches_sklearn(model, X, y, np.vstack([query_points, X]), ref)


# -- gradients ---------------------------------------------------------------------------
STEP = 1e-5  # m


def fd(fun, Q, h=STEP):
    """Central differences of a vector function of the points, shape (n, 2) per output."""
    outs = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        plus, minus = fun(Q + e), fun(Q - e)
        outs.append([(p - m) / (2 * h) for p, m in zip(plus, minus)])
    return [np.column_stack([outs[0][j], outs[1][j]]) for j in range(len(outs[0]))]


@pytest.fixture(
    scope="module",
    params=["paper", "nugget", "fitted"],
)
def model_and_data(
    request, paper_samples, paper_params, nugget_samples, nugget_params, paper_fit, ref
):
    if request.param == "paper":
        X, y = paper_samples
        return cf.ChannelModel.from_params(paper_params, X, y, ref.BASE, ref.BASE_HEIGHT), X
    if request.param == "nugget":
        X, y = nugget_samples
        return cf.ChannelModel.from_params(nugget_params, X, y, ref.BASE, ref.BASE_HEIGHT), X
    return paper_fit, paper_samples[0]


def test_grad_mean_and_std_match_finite_differences(model_and_data, query_points):
    model, _ = model_and_data
    mean, std, gmean, gstd = model.predict(query_points, return_std=True, return_grad=True)
    m0, s0 = model.predict(query_points, return_std=True)
    np.testing.assert_allclose(mean, m0, rtol=1e-13)
    np.testing.assert_allclose(std, s0, rtol=1e-11)
    assert gmean.shape == gstd.shape == (len(query_points), 2)
    fm, fs = fd(lambda Q: model.predict(Q, return_std=True), query_points)
    np.testing.assert_allclose(gmean, fm, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(gstd, fs, rtol=1e-5, atol=1e-7)
    assert np.abs(gstd).max() > 1e-3  # not trivially zero


def test_grad_connectivity_matches_finite_differences(model_and_data, query_points):
    model, _ = model_and_data
    lam, grad = model.connectivity(query_points, TH, return_grad=True)
    # The two code paths agree to rounding.
    np.testing.assert_allclose(lam, model.connectivity(query_points, TH), rtol=1e-12, atol=1e-300)
    assert grad.shape == (len(query_points), 2)
    (flam,) = fd(lambda Q: (model.connectivity(Q, TH),), query_points)
    np.testing.assert_allclose(grad, flam, rtol=1e-5, atol=1e-9)
    assert np.abs(grad).max() > 1e-3


def test_connectivity_is_eq7(model_and_data, query_points):
    model, X = model_and_data
    Q = np.vstack([query_points, X])
    mean, std = model.predict(Q, return_std=True)
    lam = model.connectivity(Q, TH)
    pos = std > 0
    np.testing.assert_allclose(
        lam[pos], scipy.stats.norm.cdf((mean[pos] - TH) / std[pos]), rtol=1e-12, atol=1e-300
    )
    assert ((lam >= 0) & (lam <= 1)).all()


def test_grad_connectivity_zero_at_samples_and_base(model_and_data, ref):
    model, X = model_and_data
    Q = np.vstack([X, [ref.BASE]])
    lam, grad = model.connectivity(Q, TH, return_grad=True)
    assert np.isfinite(lam).all()
    np.testing.assert_array_equal(grad, 0.0)
    # Near (but not at) them the gradient exists and is finite.
    _, grad2 = model.connectivity(Q + 0.3, TH, return_grad=True)
    assert np.isfinite(grad2).all() and np.abs(grad2).max() > 0


def test_std_never_negative_or_nan_with_zero_nugget(paper_samples, paper_params, paper_grid, ref):
    X, y = paper_samples
    model = cf.ChannelModel.from_params(paper_params, X, y, ref.BASE, ref.BASE_HEIGHT)
    mean, std = model.predict(X, return_std=True)
    assert np.isfinite(std).all() and (std >= 0).all()
    assert std.max() < 1e-4  # a sample is known exactly without multipath
    np.testing.assert_allclose(mean, y, rtol=0, atol=1e-8)  # Eq. (4) interpolates
    m2, s2, gm, gs = model.predict(X, return_std=True, return_grad=True)
    for a in (m2, s2, gm, gs):
        assert np.isfinite(a).all()
    assert (s2 >= 0).all()
    lam, grad = model.connectivity(X, TH, return_grad=True)
    assert np.isfinite(lam).all() and ((lam >= 0) & (lam <= 1)).all()
    np.testing.assert_array_equal(lam, (y > TH).astype(float))
    # Everywhere on the grid, including the cells that hold samples.
    gmean, gstd = model.predict_grid(paper_grid)
    assert np.isfinite(gstd).all() and (gstd >= 0).all()
    assert gstd.max() <= np.sqrt(paper_params.zeta2) * (1 + 1e-12)


def test_std_bounded_by_prior_with_nugget(nugget_samples, nugget_params, ref):
    X, y = nugget_samples
    model = cf.ChannelModel.from_params(nugget_params, X, y, ref.BASE, ref.BASE_HEIGHT)
    _, std = model.predict(X, return_std=True)
    # With multipath a sample does not pin the SNR down: std > 0 there, and never above
    # the prior sill.
    assert (std > 0).all()
    assert std.max() <= np.sqrt(nugget_params.zeta2 + nugget_params.omega2)


def test_grid_maps_equal_pointwise(paper_fit, paper_grid):
    g = cf.Grid(size=(20.0, 10.0), cell=0.5, origin=(40.0, 60.0))
    C = g.centers().reshape(-1, 2)
    mean, std = paper_fit.predict_grid(g)
    assert mean.shape == std.shape == g.shape
    m, s = paper_fit.predict(C, return_std=True)
    np.testing.assert_array_equal(mean, m.reshape(g.shape))
    np.testing.assert_array_equal(std, s.reshape(g.shape))
    lam, grad = paper_fit.connectivity_grid(g, TH, return_grad=True)
    assert lam.shape == g.shape and grad.shape == g.shape + (2,)
    l2, g2 = paper_fit.connectivity(C, TH, return_grad=True)
    np.testing.assert_array_equal(lam, l2.reshape(g.shape))
    np.testing.assert_array_equal(grad, g2.reshape(g.shape + (2,)))
    np.testing.assert_allclose(paper_fit.connectivity_grid(g, TH), lam, rtol=1e-12, atol=1e-300)
    # Map orientation: [i, j] with i along x.
    i, j = 7, 3
    np.testing.assert_array_equal(mean[i, j], paper_fit.predict([g.centers()[i, j]])[0])


def test_empty_queries(paper_fit):
    Q = np.zeros((0, 2))
    mean, std = paper_fit.predict(Q, return_std=True)
    assert mean.shape == std.shape == (0,)
    lam, grad = paper_fit.connectivity(Q, TH, return_grad=True)
    assert lam.shape == (0,) and grad.shape == (0, 2)


@pytest.mark.parametrize("omega2", [0.0, 0.5])
def test_matches_sklearn_at_large_m(omega2, ref):
    """M = 1100 samples, the queries in more than one block (a block holds about 2^22 / M
    queries): the same answers as scikit-learn to the same tolerance as at small M."""
    p = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=50.0, omega2=omega2)
    grid = cf.Grid(size=(100.0, 100.0), cell=1.0)
    truth = cf.simulate_channel(grid, p, base=ref.BASE, base_height=ref.BASE_HEIGHT, seed=3)
    X, y = truth.sample(n=1100, seed=4)
    rng = np.random.default_rng(5)
    Q = rng.uniform(0.0, 100.0, size=(4500, 2))
    if omega2 > 0:  # at the samples the std is then well above rounding: compare there too
        Q = np.vstack([Q, X[:50]])
    model = cf.ChannelModel.from_params(p, X, y, base=ref.BASE, base_height=ref.BASE_HEIGHT)
    assert_matches_sklearn(model, X, y, Q, ref)
