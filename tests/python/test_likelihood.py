"""The Gaussian log-likelihood of the samples: value, profiling and gradients."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize
import scipy.stats

import commfield as cf
from commfield import _core

PARAM_SETS = [
    dict(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=50.0, omega2=0.0),
    dict(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=50.0, omega2=2.0),
    dict(K_PL=71.0, n_PL=2.6, zeta2=5.2, beta=11.5, omega2=1e-5),
    dict(K_PL=50.0, n_PL=1.5, zeta2=1.0, beta=3.0, omega2=0.5),
]


@pytest.fixture(scope="module", params=["paper", "nugget"])
def data(request, paper_samples, nugget_samples):
    return paper_samples if request.param == "paper" else nugget_samples


@pytest.fixture(scope="module")
def lik(data, ref):
    X, y = data
    return _core.Likelihood(X, y, _core.Base(ref.BASE[0], ref.BASE[1], ref.BASE_HEIGHT))


def scipy_loglik(X, y, p: cf.ChannelParams, ref) -> float:
    mean = ref.trend(X, p.K_PL, p.n_PL)
    cov = ref.covariance(X, p.zeta2, p.beta, p.omega2)
    return float(scipy.stats.multivariate_normal.logpdf(y, mean=mean, cov=cov))


@pytest.mark.parametrize("pd", PARAM_SETS)
def test_full_equals_scipy_logpdf(data, lik, pd, ref):
    X, y = data
    p = cf.ChannelParams(**pd)
    expected = scipy_loglik(X, y, p, ref)
    value, grad = lik.full(p._to_core())
    assert value == pytest.approx(expected, rel=1e-10)
    assert np.isfinite(grad).all()
    model = cf.ChannelModel.from_params(p, X, y, ref.BASE, ref.BASE_HEIGHT)
    assert model.log_likelihood() == pytest.approx(expected, rel=1e-10)
    # At other parameters than the model's own.
    q = cf.ChannelParams(**{**pd, "zeta2": pd["zeta2"] * 1.3, "K_PL": pd["K_PL"] - 1.0})
    assert model.log_likelihood(q) == pytest.approx(scipy_loglik(X, y, q, ref), rel=1e-10)


@pytest.mark.parametrize(
    "theta", [np.log([20.0, 50.0, 1e-4]), np.log([5.0, 10.0, 2.0]), np.log([1.0, 3.0, 0.5])]
)
def test_profiled_equals_full_at_its_gls_trend(data, lik, theta, ref):
    X, y = data
    value, grad, t = lik.profiled(theta)
    z2, beta, w2 = np.exp(theta)
    # The trend it returns is the GLS estimate.
    U = ref.covariance(X, z2, beta, w2)
    G = np.column_stack([np.ones(len(y)), ref.gamma2(X)])
    gls = np.linalg.solve(G.T @ np.linalg.solve(U, G), G.T @ np.linalg.solve(U, y))
    np.testing.assert_allclose(t, gls, rtol=1e-8)
    p = cf.ChannelParams(t[0], t[1], z2, beta, w2)
    assert value == pytest.approx(lik.full(p._to_core())[0], rel=1e-12)
    assert value == pytest.approx(scipy_loglik(X, y, p, ref), rel=1e-10)
    # ...and it maximises over the trend.
    for dK, dn in [(0.5, 0.0), (0.0, 0.05), (-0.3, -0.02)]:
        q = cf.ChannelParams(t[0] + dK, t[1] + dn, z2, beta, w2)
        assert lik.full(q._to_core())[0] < value
    # And agrees with an independent NumPy implementation.
    v2, g2, t2 = ref.NumpyProfiledLikelihood(X, y).value_grad(theta)
    assert value == pytest.approx(v2, rel=1e-10)
    np.testing.assert_allclose(grad, g2, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("pd", PARAM_SETS[1:])
def test_full_gradient_matches_finite_differences(lik, pd):
    p = np.array([pd[k] for k in ("K_PL", "n_PL", "zeta2", "beta", "omega2")])
    _, grad = lik.full(_core.ChannelParams(*p))
    fd = np.empty(5)
    for k in range(5):
        # An absolute step (roundoff ~ 1e-16 |ll| / h), kept inside omega2 > 0.
        h = min(1e-6 * max(abs(p[k]), 1.0), 0.5 * p[k]) if k == 4 else 1e-6 * max(abs(p[k]), 1.0)
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd[k] = (lik.full(_core.ChannelParams(*pp))[0] - lik.full(_core.ChannelParams(*pm))[0]) / (
            2 * h
        )
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(grad).max())


def test_full_gradient_at_zero_nugget(lik):
    """omega2 = 0 is on the domain's edge: one-sided differences for it, central for the rest."""
    p = np.array([60.0, 2.0, 20.0, 50.0, 0.0])
    v0, grad = lik.full(_core.ChannelParams(*p))
    fd = np.empty(5)
    for k in range(4):
        h = 1e-6 * max(abs(p[k]), 1.0)
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd[k] = (lik.full(_core.ChannelParams(*pp))[0] - lik.full(_core.ChannelParams(*pm))[0]) / (
            2 * h
        )
    h = 1e-7
    pp = p.copy()
    pp[4] = h
    pp2 = p.copy()
    pp2[4] = 2 * h
    # Second-order one-sided difference.
    fd[4] = (
        -3 * v0 + 4 * lik.full(_core.ChannelParams(*pp))[0] - lik.full(_core.ChannelParams(*pp2))[0]
    ) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6 * np.abs(grad).max())


@pytest.mark.parametrize(
    "theta", [np.log([20.0, 50.0, 1e-3]), np.log([5.0, 10.0, 2.0]), np.log([1.0, 3.0, 0.5])]
)
def test_profiled_gradient_matches_finite_differences(lik, theta):
    _, grad, _ = lik.profiled(theta)
    fd = np.empty(3)
    h = 1e-5
    for k in range(3):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        fd[k] = (lik.profiled(tp)[0] - lik.profiled(tm)[0]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * max(np.abs(grad).max(), 1.0))


@pytest.mark.parametrize(
    ("X", "y", "match"),
    [
        (np.zeros((2, 2)) + [[1, 2], [3, 4]], np.zeros(2), "at least 3 samples"),
        (np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 7.0]]), np.zeros(2), "3 rows but y has 2"),
        (np.array([[1.0, 2.0], [np.nan, 4.0], [5.0, 7.0]]), np.zeros(3), "must be finite"),
        (
            np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 7.0]]),
            np.array([0.0, np.inf, 1.0]),
            "must be finite",
        ),
        (np.array([[1.0, 2.0]] * 4), np.arange(4.0), "one position"),
    ],
)
def test_bad_likelihood_input(X, y, match, ref):
    with pytest.raises(ValueError, match=match):
        _core.Likelihood(X, y, _core.Base(ref.BASE[0], ref.BASE[1], ref.BASE_HEIGHT))


def test_bad_params_for_full(lik):
    with pytest.raises(ValueError, match="zeta2"):
        lik.full(_core.ChannelParams(60.0, 2.0, 0.0, 50.0, 0.0))


# --- zeta2 profiled out: the concentrated likelihood in eta = ln(beta, omega2 / zeta2) ---


def _eta_cases():
    return [np.log([50.0, 0.1]), np.log([10.0, 0.4]), np.log([3.0, 0.02])]


@pytest.mark.parametrize("eta", _eta_cases())
def test_concentrated_zeta2_is_the_numeric_maximum_over_zeta2(lik, eta):
    """The closed-form zeta2 maximises `profiled` along omega2 = r zeta2 (bounded search)."""
    c = lik.concentrated(eta, 0)
    z = c["zeta2"]

    def profiled_at(lz: float) -> float:
        return float(lik.profiled(np.array([lz, eta[0], eta[1] + lz]))[0])

    res = scipy.optimize.minimize_scalar(
        lambda lz: -profiled_at(lz),
        bounds=(np.log(z) - 3.0, np.log(z) + 3.0),
        method="bounded",
        options={"xatol": 1e-10},
    )
    assert np.exp(res.x) == pytest.approx(z, rel=1e-6)
    assert c["log_likelihood"] == pytest.approx(-res.fun, rel=1e-12, abs=1e-9)
    assert c["log_likelihood"] >= -res.fun - 1e-9
    # ... and equals the 3-parameter profile at that zeta2, with the same GLS trend.
    ll3, g3, t3 = lik.profiled(np.array([np.log(z), eta[0], eta[1] + np.log(z)]))
    assert c["log_likelihood"] == pytest.approx(ll3, rel=1e-12)
    np.testing.assert_allclose(c["trend"], t3, rtol=1e-10)
    # There d/d ln zeta2 at fixed r vanishes, and the eta-gradient is the 3-D one's tail.
    assert abs(g3[0] + g3[2]) <= 1e-8 * max(1.0, np.abs(g3).max())
    np.testing.assert_allclose(lik.concentrated(eta, 1)["gradient"], g3[1:], rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("eta", _eta_cases())
def test_concentrated_gradient_and_hessian_match_finite_differences(lik, eta):
    h = 1e-5
    c1, c2 = lik.concentrated(eta, 1), lik.concentrated(eta, 2)
    np.testing.assert_allclose(c2["gradient"], c1["gradient"], rtol=1e-9, atol=1e-9)
    assert c2["log_likelihood"] == pytest.approx(c1["log_likelihood"], rel=1e-13)
    fd_g, fd_h = np.empty(2), np.empty((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        up, dn = lik.concentrated(eta + e, 1), lik.concentrated(eta - e, 1)
        fd_g[k] = (up["log_likelihood"] - dn["log_likelihood"]) / (2 * h)
        fd_h[:, k] = (up["gradient"] - dn["gradient"]) / (2 * h)
    scale = max(np.abs(c2["hessian"]).max(), 1.0)
    np.testing.assert_allclose(c1["gradient"], fd_g, rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(c2["hessian"], fd_h, rtol=1e-5, atol=1e-6 * scale)
    assert np.allclose(c2["hessian"], c2["hessian"].T, rtol=1e-12, atol=1e-12 * scale)


def test_concentrated_information_is_observed_information_there(lik):
    eta = np.log([10.0, 0.4])
    c = lik.concentrated(eta, 2)
    z = c["zeta2"]
    t = c["trend"]
    p = _core.ChannelParams(t[0], t[1], z, float(np.exp(eta[0])), float(z * np.exp(eta[1])))
    np.testing.assert_allclose(
        c["information"], lik.observed_information(p), rtol=1e-10, atol=1e-10
    )
    assert c["information"].shape == (5, 5)
    assert lik.concentrated(eta, 0)["information"].size == 0
    assert np.isnan(lik.concentrated(eta, 0)["gradient"]).all()


def test_concentrated_rejects_a_bad_order(lik):
    with pytest.raises(ValueError, match="order must be 0, 1 or 2, got 3"):
        lik.concentrated(np.zeros(2), 3)


@pytest.mark.parametrize("m", [499, 500, 1100])
def test_information_on_either_side_of_the_threaded_path(m):
    """At and above 500 samples the exponentials, the inverse (dpotri instead of the
    recursive one) and the information's sums run on OpenMP threads (above 1 000 the
    gradient's too): the observed information still equals central differences of the
    analytic gradient, and the concentrated Hessian those of its gradient."""
    grid = cf.Grid(size=(100.0, 100.0), cell=1.0)
    p = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=15.0, omega2=1.0)
    X, y = cf.simulate_channel(grid, p, base=(10.0, 10.0), base_height=0.5, seed=5).sample(
        n=m, seed=6
    )
    lik = _core.Likelihood(X, y, _core.Base(10.0, 10.0, 0.5))
    x = np.array([61.0, 2.1, 18.0, 12.0, 1.3])
    info = lik.observed_information(_core.ChannelParams(*x))
    fd = np.empty((5, 5))
    for k in range(5):
        h = 1e-5 * max(abs(x[k]), 1.0)
        up, dn = x.copy(), x.copy()
        up[k] += h
        dn[k] -= h
        fd[:, k] = -(lik.full(_core.ChannelParams(*up))[1] - lik.full(_core.ChannelParams(*dn))[1])
        fd[:, k] /= 2 * h
    np.testing.assert_allclose(info, fd, rtol=1e-5, atol=1e-6 * np.abs(info).max())
    eta = np.log([12.0, 0.07])
    c2 = lik.concentrated(eta, 2)
    fd_h = np.empty((2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = 1e-5
        fd_h[:, k] = (
            lik.concentrated(eta + e, 1)["gradient"] - lik.concentrated(eta - e, 1)["gradient"]
        ) / 2e-5
    np.testing.assert_allclose(
        c2["hessian"], fd_h, rtol=1e-5, atol=1e-6 * np.abs(c2["hessian"]).max()
    )
