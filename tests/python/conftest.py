"""Shared fixtures for the channel-core tests: the paper's grid, channel and samples at
fixed seeds, and small independent NumPy reference implementations of the model
(path-loss trend, covariance, Gaussian log-likelihood) that the tests compare against.
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

import numpy as np
import pytest

import commfield as cf

# The paper's Sec. IV.
BASE = (10.0, 10.0)
BASE_HEIGHT = 0.5
THRESHOLD = 25.0
PAPER = dict(K_PL=60.0, n_PL=2.0, zeta2=20.0, beta=50.0, omega2=0.0)


# -- independent reference formulas (NumPy only, no commfield._core) ---------------------
def gamma2(X: np.ndarray, base=BASE, height=BASE_HEIGHT) -> np.ndarray:
    """-10 log10 of the 3-D distance from ground points X to the base antenna."""
    X = np.asarray(X, dtype=float)
    d = np.sqrt((X[:, 0] - base[0]) ** 2 + (X[:, 1] - base[1]) ** 2 + height**2)
    return -10.0 * np.log10(d)


def trend(X: np.ndarray, K_PL: float, n_PL: float, base=BASE, height=BASE_HEIGHT) -> np.ndarray:
    """K_PL - 10 n_PL log10 sqrt(|q - q_b|^2 + h^2)."""
    return K_PL + n_PL * gamma2(X, base, height)


def distances(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    return np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))


def covariance(X: np.ndarray, zeta2: float, beta: float, omega2: float) -> np.ndarray:
    """U = zeta2 exp(-D / beta) + omega2 I."""
    D = distances(X)
    return zeta2 * np.exp(-D / beta) + omega2 * np.eye(len(D))


def ols_trend(X: np.ndarray, y: np.ndarray, base=BASE, height=BASE_HEIGHT) -> np.ndarray:
    G = np.column_stack([np.ones(len(y)), gamma2(X, base, height)])
    return np.linalg.lstsq(G, y, rcond=None)[0]


def default_box(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The MLE's default search box, rows (zeta2, beta, omega2), columns (lower, upper).

    As documented in learning.hpp: zeta2 in [1e-4, 1e3] s2, beta in [1e-3, 1e2] L,
    omega2 in [1e-6, 10] s2, s2 the OLS residual variance (M - 2 dof), L the sample
    diameter.
    """
    th = ols_trend(X, y)
    r = y - trend(X, *th)
    s2 = r @ r / (len(y) - 2)
    diam = distances(X).max()
    return np.array([[1e-4 * s2, 1e3 * s2], [1e-3 * diam, 1e2 * diam], [1e-6 * s2, 10 * s2]])


class NumpyProfiledLikelihood:
    """Gaussian log-likelihood with the GLS trend profiled out, in log-parameters.

    Written from the model's definition with NumPy/SciPy only, as an independent check
    of ``_core.Likelihood.profiled``.
    """

    def __init__(self, X: np.ndarray, y: np.ndarray, base=BASE, height=BASE_HEIGHT) -> None:
        self.y = np.asarray(y, dtype=float)
        self.D = distances(X)
        self.G = np.column_stack([np.ones(len(y)), gamma2(X, base, height)])

    def value_grad(self, theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        import scipy.linalg as sla

        zeta2, beta, omega2 = np.exp(theta)
        m = len(self.y)
        R = np.exp(-self.D / beta)
        U = zeta2 * R + omega2 * np.eye(m)
        c = sla.cho_factor(U, lower=True)
        UiG = sla.cho_solve(c, self.G)
        Uiy = sla.cho_solve(c, self.y)
        t = np.linalg.solve(self.G.T @ UiG, self.G.T @ Uiy)
        e = self.y - self.G @ t
        a = sla.cho_solve(c, e)
        logdet = 2.0 * np.log(np.diag(c[0])).sum()
        ll = -0.5 * (m * np.log(2 * np.pi) + logdet + e @ a)
        Ui, info = sla.lapack.dpotri(c[0], lower=1)  # lower triangle of U^{-1}
        assert info == 0
        Ui = np.tril(Ui) + np.tril(Ui, -1).T
        dU = (R, zeta2 * R * self.D / beta**2, np.eye(m))
        # The GLS trend is stationary, so only the covariance enters the gradient.
        g = np.array([0.5 * (a @ Uk @ a - np.sum(Ui * Uk)) for Uk in dU])
        return float(ll), g * np.exp(theta), t

    def __call__(self, theta: np.ndarray) -> float:
        return self.value_grad(theta)[0]


def reference_threads():
    """A context in which BLAS runs on one thread, for the NumPy/SciPy/scikit-learn references.

    They are checks, not the code under test; on a busy 2-core machine multi-threaded
    BLAS in them costs 5-10x their single-threaded time.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def quiet(fn, *args, allowed=(cf.BoundWarning,), **kwargs):
    """Call fn, letting through only the warning categories in ``allowed``.

    Returns (result, list of warning categories raised).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    cats = [w.category for w in caught]
    unexpected = [str(w.message) for w in caught if not issubclass(w.category, allowed)]
    assert not unexpected, f"unexpected warnings: {unexpected}"
    return out, cats


@pytest.fixture(scope="session")
def ref():
    """The reference formulas above, for tests (conftest is not imported directly)."""
    return SimpleNamespace(
        gamma2=gamma2,
        trend=trend,
        distances=distances,
        covariance=covariance,
        ols_trend=ols_trend,
        default_box=default_box,
        NumpyProfiledLikelihood=NumpyProfiledLikelihood,
        quiet=quiet,
        reference_threads=reference_threads,
        BASE=BASE,
        BASE_HEIGHT=BASE_HEIGHT,
        THRESHOLD=THRESHOLD,
        PAPER=PAPER,
    )


# -- the paper's scenario at fixed seeds ----------------------------------------------------
@pytest.fixture(scope="session")
def paper_grid() -> cf.Grid:
    return cf.Grid(size=(100.0, 100.0), cell=0.5)


@pytest.fixture(scope="session")
def paper_params() -> cf.ChannelParams:
    return cf.ChannelParams(**PAPER)


@pytest.fixture(scope="session")
def paper_truth(paper_grid, paper_params) -> cf.ChannelTruth:
    return cf.simulate_channel(paper_grid, paper_params, base=BASE, base_height=BASE_HEIGHT, seed=1)


@pytest.fixture(scope="session")
def paper_samples(paper_truth) -> tuple[np.ndarray, np.ndarray]:
    """200 samples: 0.5 % of the cells."""
    X, y = paper_truth.sample(fraction=0.005, seed=2)
    assert X.shape == (200, 2)
    return X, y


@pytest.fixture(scope="session")
def nugget_params() -> cf.ChannelParams:
    """The paper's channel with multipath omega2 = 2 dB^2."""
    return cf.ChannelParams(**{**PAPER, "omega2": 2.0})


@pytest.fixture(scope="session")
def nugget_truth(paper_grid, nugget_params) -> cf.ChannelTruth:
    return cf.simulate_channel(
        paper_grid, nugget_params, base=BASE, base_height=BASE_HEIGHT, seed=11
    )


@pytest.fixture(scope="session")
def nugget_samples(nugget_truth) -> tuple[np.ndarray, np.ndarray]:
    return nugget_truth.sample(n=200, seed=12)


@pytest.fixture(scope="session")
def paper_fit(paper_samples) -> cf.ChannelModel:
    """MLE fit on the paper samples (omega2 binds at its lower bound: BoundWarning)."""
    X, y = paper_samples
    model, _ = quiet(cf.ChannelModel(base=BASE, base_height=BASE_HEIGHT).fit, X, y)
    return model


@pytest.fixture(scope="session")
def query_points(paper_samples) -> np.ndarray:
    """Random points in the workspace at least 1 m from every sample and from the base."""
    X, _ = paper_samples
    rng = np.random.default_rng(7)
    Q = rng.uniform(0.0, 100.0, size=(400, 2))
    d = np.sqrt(((Q[:, None, :] - X[None, :, :]) ** 2).sum(-1)).min(axis=1)
    db = np.hypot(Q[:, 0] - BASE[0], Q[:, 1] - BASE[1])
    Q = Q[(d > 1.0) & (db > 1.0)][:150]
    assert len(Q) == 150
    return Q


#: Modules whose tests take the longest in all (subprocesses, clusters, large fits): collected
#: first, so that pytest-xdist's loadscope hands them out before the short ones and no worker
#: is left alone with one of them at the end (the order of the tests is otherwise kept).
_LONG_MODULES = (
    "test_cli_interrupt.py",
    "test_sweep.py",
    "test_large.py",
    "test_regression.py",
    "test_simulation.py",
    "test_shadowing.py",
    "test_paper_claims.py",
    "test_limits.py",
    "test_files.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: k for k, name in enumerate(_LONG_MODULES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
