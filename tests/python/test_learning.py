"""Channel learning: the MLE reaches the maximum, WLS works, and the learned model predicts
the paper's connectivity map."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.optimize
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

import commfield as cf
from commfield import _core

TOL = 1e-6  # absolute, in log-likelihood


# -- the paper's scenario ---------------------------------------------------------------
def test_paper_scenario_connectivity_and_coverage(paper_grid, paper_params, ref):
    """Paper parameters, 200 samples (0.5 % of the cells), 10 fixed seeds: the predicted
    connectivity map (lambda-bar >= 0.5) agrees with the true one on >= 93 % of the cells
    (median) and the 95 % prediction intervals cover 90-99 % of the cells (median)."""
    agreement, coverage = [], []
    for seed in range(10):
        truth = cf.simulate_channel(
            paper_grid, paper_params, ref.BASE, ref.BASE_HEIGHT, seed=1000 + seed
        )
        X, y = truth.sample(fraction=0.005, seed=2000 + seed)
        assert len(y) == 200
        model, _ = ref.quiet(cf.ChannelModel(base=ref.BASE, base_height=ref.BASE_HEIGHT).fit, X, y)
        lam = model.connectivity_grid(paper_grid, ref.THRESHOLD)
        mean, std = model.predict_grid(paper_grid)
        agreement.append(np.mean((lam >= 0.5) == truth.connected(ref.THRESHOLD)))
        coverage.append(np.mean(np.abs(truth.snr_db - mean) <= 1.96 * std))
    msg = f"agreement {np.round(agreement, 4)}, coverage {np.round(coverage, 4)}"
    assert np.median(agreement) >= 0.93, msg
    assert 0.90 <= np.median(coverage) <= 0.99, msg


# -- the MLE finds the maximum ----------------------------------------------------------
def sklearn_fit(X, y, box, ref):
    """scikit-learn's own GP fit (its optimizer, restarts) on the OLS residuals, same box."""
    th = ref.ols_trend(X, y)
    r = y - ref.trend(X, *th)
    s2, diam = r.var(), ref.distances(X).max()
    kernel = ConstantKernel(s2, constant_value_bounds=tuple(box[0])) * Matern(
        length_scale=0.1 * diam, length_scale_bounds=tuple(box[1]), nu=0.5
    ) + WhiteKernel(0.1 * s2, noise_level_bounds=tuple(box[2]))
    gpr = GaussianProcessRegressor(
        kernel=kernel, alpha=0.0, normalize_y=False, n_restarts_optimizer=1, random_state=0
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # a parameter at its bound
        gpr.fit(X, r)
    k = gpr.kernel_
    return np.log([k.k1.k1.constant_value, k.k1.k2.length_scale, k.k2.noise_level])


def scipy_fit(X, y, box, ref):
    """L-BFGS-B on an independent NumPy profiled likelihood, from several starts."""
    nl = ref.NumpyProfiledLikelihood(X, y)
    lo, hi = np.log(box[:, 0]), np.log(box[:, 1])
    s2 = box[0, 0] / 1e-4
    diam = box[1, 0] / 1e-3
    starts = [
        (s2, 0.2 * diam, 0.1 * s2),
        (0.3 * s2, 0.05 * diam, 0.3 * s2),
        (2.0 * s2, diam, 0.01 * s2),
    ]

    def f(theta):
        try:
            v, g, _ = nl.value_grad(theta)
        except np.linalg.LinAlgError:
            return 1e300, np.zeros(3)
        return -v, -g

    best = None
    for s in starts:
        t0 = np.clip(np.log(s), lo, hi)
        res = scipy.optimize.minimize(
            f,
            t0,
            jac=True,
            method="L-BFGS-B",
            bounds=list(zip(lo, hi)),
            options=dict(ftol=1e-15, gtol=1e-9, maxiter=1000),
        )
        if best is None or res.fun < best.fun:
            best = res
    return best.x, -best.fun, nl


@pytest.fixture(
    scope="module",
    params=[("paper", 200), ("paper", 500), ("nugget", 200)],
    ids=lambda p: f"{p[0]}-M{p[1]}",
)
def dataset(request, paper_truth, paper_samples, nugget_truth, nugget_samples):
    kind, m = request.param
    if m == 200:
        return kind, (paper_samples if kind == "paper" else nugget_samples)
    truth = paper_truth if kind == "paper" else nugget_truth
    return kind, truth.sample(n=m, seed=5)


@pytest.fixture(scope="module")
def mle(dataset, ref):
    kind, (X, y) = dataset
    model, cats = ref.quiet(cf.ChannelModel(base=ref.BASE, base_height=ref.BASE_HEIGHT).fit, X, y)
    return model, cats


def test_mle_beats_sklearn_and_scipy(dataset, mle, ref):
    kind, (X, y) = dataset
    model, _ = mle
    lik = _core.Likelihood(X, y, _core.Base(ref.BASE[0], ref.BASE[1], ref.BASE_HEIGHT))
    ours = model.report_.log_likelihood
    assert np.isfinite(ours)
    # The reported value is the likelihood at the fitted parameters (GLS trend included).
    assert model.log_likelihood() == pytest.approx(ours, rel=1e-10)
    p = model.params_
    v, _, t = lik.profiled(np.log([p.zeta2, p.beta, p.omega2]))
    assert v == pytest.approx(ours, rel=1e-10)
    np.testing.assert_allclose(t, [p.K_PL, p.n_PL], rtol=1e-8)

    box = ref.default_box(X, y)
    assert box[0, 0] * (1 - 1e-9) <= p.zeta2 <= box[0, 1] * (1 + 1e-9)
    assert box[1, 0] * (1 - 1e-9) <= p.beta <= box[1, 1] * (1 + 1e-9)
    assert box[2, 0] * (1 - 1e-9) <= p.omega2 <= box[2, 1] * (1 + 1e-9)

    with ref.reference_threads():
        theta_sk = sklearn_fit(X, y, box, ref)
        theta_sp, ll_sp, _ = scipy_fit(X, y, box, ref)
    ll_sk = lik.profiled(theta_sk)[0]
    assert lik.profiled(theta_sp)[0] == pytest.approx(ll_sp, rel=1e-10)  # same function
    # The true covariance parameters (omega2 = 0 moved onto the box).
    true = np.clip(
        np.log([20.0, 50.0, 2.0 if kind == "nugget" else box[2, 0]]),
        np.log(box[:, 0]),
        np.log(box[:, 1]),
    )
    ll_true = lik.profiled(true)[0]
    msg = (
        f"ours {ours:.9f} at {[p.zeta2, p.beta, p.omega2]}, "
        f"sklearn {ll_sk:.9f} at {np.exp(theta_sk)}, scipy {ll_sp:.9f} at {np.exp(theta_sp)}, "
        f"truth {ll_true:.9f}"
    )
    assert ours >= ll_sk - TOL, msg
    assert ours >= ll_sp - TOL, msg
    assert ours >= ll_true - TOL, msg


def test_mle_report(dataset, mle):
    kind, (X, y) = dataset
    model, cats = mle
    rep = model.report_
    assert rep.method == "mle"
    assert rep.converged
    assert rep.n_evaluations > 0
    assert set(rep.stderr) == {"K_PL", "n_PL", "zeta2", "beta", "omega2"}
    for name in ("K_PL", "n_PL", "zeta2", "beta"):
        assert np.isfinite(rep.stderr[name]) and rep.stderr[name] > 0, rep
    if kind == "paper":
        # omega2 = 0 in truth: it ends on its lower bound, said by the report (no warning).
        assert cf.BoundWarning not in cats
        assert "omega2" in rep.bounds_binding and rep.omega2_at_lower_bound
        assert np.isnan(rep.stderr["omega2"])
    else:
        assert cats == [] and rep.bounds_binding == ()
        assert np.isfinite(rep.stderr["omega2"])
        assert 0.5 < model.params_.omega2 < 8.0


def test_mle_stderr_match_a_numpy_hessian(dataset, mle):
    """The standard errors (analytic observed information) equal those of a NumPy central
    finite-difference Hessian of the full log-likelihood (p^2 values) to 1e-4 relative."""
    _, (X, y) = dataset
    model, _ = mle
    lik = _core.Likelihood(X, y, model._core_base())
    names = ("K_PL", "n_PL", "zeta2", "beta", "omega2")
    x0 = np.array([getattr(model.params_, k) for k in names])
    free = [k for k, name in enumerate(names) if np.isfinite(model.report_.stderr[name])]
    steps = np.array([1e-4 * max(abs(x0[k]), 1.0) if k < 2 else 1e-4 * x0[k] for k in free])

    def ll(da: int, sa: int, db: int, sb: int) -> float:
        x = x0.copy()
        x[free[da]] += sa * steps[da]
        x[free[db]] += sb * steps[db]
        return float(lik.full(_core.ChannelParams(*[float(v) for v in x]))[0])

    n = len(free)
    h = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            h[a, b] = -(ll(a, 1, b, 1) - ll(a, 1, b, -1) - ll(a, -1, b, 1) + ll(a, -1, b, -1)) / (
                4 * steps[a] * steps[b]
            )
    want = np.sqrt(np.diag(np.linalg.inv(h)))
    got = np.array([model.report_.stderr[names[k]] for k in free])
    np.testing.assert_allclose(got, want, rtol=1e-4)


def test_wls(dataset, mle, ref):
    kind, (X, y) = dataset
    model, _ = ref.quiet(
        cf.ChannelModel(base=ref.BASE, base_height=ref.BASE_HEIGHT, method="wls").fit, X, y
    )
    p = model.params_
    assert all(np.isfinite(v) for v in p.to_dict().values())
    assert p.zeta2 > 0 and p.beta > 0 and p.omega2 >= 0
    rep = model.report_
    assert rep.method == "wls" and np.isfinite(rep.log_likelihood) and rep.n_evaluations >= 1
    assert isinstance(rep.bounds_binding, tuple) and isinstance(rep.message, str) and rep.message
    assert set(rep.stderr) == {"K_PL", "n_PL", "zeta2", "beta", "omega2"}
    # The trend is ordinary least squares.
    np.testing.assert_allclose([p.K_PL, p.n_PL], ref.ols_trend(X, y), rtol=1e-9)
    assert model.log_likelihood() == pytest.approx(rep.log_likelihood, rel=1e-10)
    assert mle[0].report_.log_likelihood >= rep.log_likelihood - TOL


def test_fit_is_deterministic(paper_samples, nugget_samples, ref):
    for X, y in (paper_samples, nugget_samples):
        for method in ("mle", "wls"):
            a, _ = ref.quiet(cf.ChannelModel(method=method).fit, X, y)
            b, _ = ref.quiet(cf.ChannelModel(method=method).fit, X, y)
            assert a.params_ == b.params_
            assert a.report_ == b.report_ or (
                a.report_.log_likelihood == b.report_.log_likelihood
                and a.report_.n_evaluations == b.report_.n_evaluations
            )
            Q = np.array([[50.0, 50.0], [90.0, 12.0]])
            np.testing.assert_array_equal(a.predict(Q), b.predict(Q))


def test_user_bounds_bind_with_a_warning(paper_samples, paper_fit, ref):
    X, y = paper_samples
    assert paper_fit.params_.beta < 20.0  # the unconstrained optimum
    model = cf.ChannelModel(
        base=ref.BASE, base_height=ref.BASE_HEIGHT, bounds={"beta": (20.0, 200.0)}
    )
    with pytest.warns(cf.BoundWarning, match="beta"):
        model.fit(X, y)
    assert "beta" in model.report_.bounds_binding
    assert model.params_.beta == pytest.approx(20.0, rel=1e-6)
    assert model.report_.log_likelihood <= paper_fit.report_.log_likelihood + TOL


# -- which starts run -------------------------------------------------------------------
def _field_samples(beta: float, omega2: float, seed: int, zeta2: float = 20.0):
    p = cf.ChannelParams(K_PL=60.0, n_PL=2.0, zeta2=zeta2, beta=beta, omega2=omega2)
    grid = cf.Grid(size=(100.0, 100.0), cell=0.5)
    truth = cf.simulate_channel(grid, p, base=(10.0, 10.0), base_height=0.5, seed=1000 + seed)
    return truth.sample(n=200, seed=seed)


def _fit(X, y, **options):
    base = cf.ChannelModel(base=(10.0, 10.0), base_height=0.5)._core_base()
    return _core.fit_mle(X, y, base, _core.MleOptions(**options))


def _nesting_tolerance(ll: float) -> float:
    """How far a search with more starts may end below one with fewer, in log-likelihood.

    The candidates nest exactly (each start's polish depends on that start alone), so the
    slack is only where two candidates are taken as one: a start whose explored point lies
    in an earlier start's basin is not polished again, and the box search's optimum replaces
    the fast path's only when higher by more than 1e-9 of |ll|. Both polishes stop within
    about 5e-9 of their maximum (Newton: a step gain g'd below 1e-8; L-BFGS: xtol_rel
    1e-8, ftol_abs 1e-10), hence 1e-9 |ll| + 1e-8, doubled for the two stops."""
    return 2 * (1e-9 * abs(ll) + 1e-8)


#: Fields of bench/bench_multistart.py's survey (zeta2, beta, omega2) x seeds, among them the
#: two where the first start alone ends in a worse basin (beta = 2, seed 3; beta = 1, seed 33).
MULTISTART_SURVEY = [
    (20.0, 50.0, 0.5, 0),
    (20.0, 50.0, 0.5, 1),
    (20.0, 2.0, 0.5, 3),
    (20.0, 2.0, 0.5, 7),
    (20.0, 5.0, 0.5, 2),
    (20.0, 10.0, 0.5, 4),
    (20.0, 2.0, 5.0, 5),
    (10.0, 5.0, 10.0, 6),
    (20.0, 20.0, 20.0, 8),
    (20.0, 1.0, 2.0, 33),
    (20.0, 1.0, 2.0, 9),
]


@pytest.mark.parametrize(("zeta2", "beta", "omega2", "seed"), MULTISTART_SURVEY)
def test_more_starts_never_end_lower(zeta2, beta, omega2, seed):
    """Every start ran >= the screened starts >= one start, in log-likelihood."""
    X, y = _field_samples(beta, omega2, seed, zeta2=zeta2)
    one = _fit(X, y, n_starts=1).report.log_likelihood
    screened = _fit(X, y, n_starts=4).report.log_likelihood
    every = _fit(X, y, n_starts=4, screen_starts=False).report.log_likelihood
    tol = _nesting_tolerance(every)
    assert every >= screened - tol, (every, screened, one)
    assert screened >= one - tol, (every, screened, one)


@pytest.mark.parametrize(
    ("beta", "omega2", "seed"),
    [(2.0, 0.5, 3), (1.0, 2.0, 33)],
    ids=["beta2-nugget-dominated-first", "beta1-below-spacing-first"],
)
def test_screened_starts_still_find_the_better_basin(beta, omega2, seed):
    """Two short-beta fields (from bench/bench_multistart.py's survey) where the first start
    alone ends in a worse basin: the screen sees it and runs the other starts, and ends where
    every start ends (both polish every basin their starts explored)."""
    X, y = _field_samples(beta, omega2, seed)
    one = _fit(X, y, n_starts=1)
    screened = _fit(X, y, n_starts=4)
    every = _fit(X, y, n_starts=4, screen_starts=False)
    assert screened.report.log_likelihood > one.report.log_likelihood + 0.3
    tol = _nesting_tolerance(every.report.log_likelihood)
    assert screened.report.log_likelihood == pytest.approx(every.report.log_likelihood, abs=tol)
    assert "from 4 of 4 starts" in screened.report.message


@pytest.mark.parametrize("seed", [0, 1])
def test_screened_starts_stop_at_the_first_on_the_paper_channel(seed):
    """The paper's beta = 50 m with a nugget (omega2 = 0.5): an interior optimum, the first
    start's, which the other starts only repeat."""
    X, y = _field_samples(50.0, 0.5, seed)
    screened = _fit(X, y, n_starts=4)
    every = _fit(X, y, n_starts=4, screen_starts=False)
    assert "from 1 of 4 starts, zeta2 profiled out" in screened.report.message
    assert screened.report.n_evaluations < every.report.n_evaluations
    assert screened.report.log_likelihood == pytest.approx(every.report.log_likelihood, abs=1e-8)


def test_screen_starts_must_be_a_bool(paper_samples):
    X, y = paper_samples
    with pytest.raises(ValueError, match=r"screen_starts must be True or False, got 'no'"):
        cf.ChannelModel(screen_starts="no").fit(X, y)  # type: ignore[arg-type]
