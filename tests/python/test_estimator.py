"""ChannelModel follows scikit-learn's estimator conventions.

It does not subclass ``sklearn.base.BaseEstimator``: it implements ``get_params``,
``set_params`` and ``__sklearn_tags__`` itself (the same contract), so that commfield
does not need scikit-learn installed and behaves the same with and without it. Only
``NotFittedError`` comes from ``sklearn.exceptions`` when scikit-learn is importable
(else a local class, like sklearn's a subclass of ValueError and AttributeError).

The checks of ``sklearn.utils.estimator_checks`` run below; those that do not apply are
listed in :data:`NOT_APPLICABLE` with the reason (``xfail_strict`` makes a listed check
that starts passing a failure, so the list stays true).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import commfield as cf
from commfield.model import NotFittedError

sklearn = pytest.importorskip("sklearn")
from sklearn.base import clone, is_regressor  # noqa: E402
from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

BASE, HEIGHT = (10.0, 10.0), 0.5

# The checks' data sets have 3 to 10 feature columns (make_regression / uniform data);
# a channel model's X is positions in the plane, exactly 2 columns, so every check that
# fits on such data fails at the shape check ("X must have shape (n, 2)") before reaching
# what it tests.
_WRONG_WIDTH = "fits on sklearn's data with 3-10 features; X must be (n, 2) positions"
NOT_APPLICABLE: dict[str, str] = {
    name: _WRONG_WIDTH
    for name in (
        "check_dict_unchanged",
        "check_dont_overwrite_parameters",
        "check_dtype_object",
        "check_estimators_dtypes",
        "check_estimators_pickle",  # pickling is tested on 2-D positions in test_pickle.py
        "check_f_contiguous_array_estimator",
        "check_fit2d_predict1d",
        "check_fit_score_takes_y",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_n_features_in_after_fitting",
        "check_pipeline_consistency",
        "check_regressor_data_not_an_array",
        "check_regressors_int",
        "check_regressors_no_decision_function",
        "check_regressors_train",
        "check_supervised_y_2d",
        "check_positive_only_tag_during_fit",
    )
}
NOT_APPLICABLE.update(
    {
        "check_estimators_nan_inf": (
            "the NaN/inf refusal passes (message names NaN and inf), but the check then fits "
            "finite data with 3 features"
        ),
        "check_fit2d_1feature": (
            "expects an error naming '1 feature'; ChannelModel names the shape it needs, (n, 2)"
        ),
        "check_fit2d_1sample": (
            "fits 1 sample with 10 features: the shape error comes first, not a '1 sample' one"
        ),
        "check_estimators_empty_data_messages": (
            "expects sklearn's check_array wording for 0 features; ChannelModel says it needs "
            "shape (n, 2)"
        ),
    }
)


def _expected_failures(estimator) -> dict[str, str]:
    return NOT_APPLICABLE


# sklearn warns at collection that ChannelModel does not inherit BaseEstimator: by design
# (see the module docstring); the duck-typed contract is what the checks exercise.
with warnings.catch_warnings():
    warnings.filterwarnings(
        "ignore", message=".*does not inherit from `sklearn.base.BaseEstimator`"
    )
    _CHECKS = parametrize_with_checks(
        [cf.ChannelModel(), cf.ChannelModel(method="wls", solver="local")],
        expected_failed_checks=_expected_failures,
    )


# Random data fitted by the checks often ends with beta or zeta2 on a bound: a
# BoundWarning is right there and not what the checks test.
@pytest.mark.filterwarnings("ignore::commfield.model.BoundWarning")
@pytest.mark.filterwarnings("ignore::commfield.model.NuggetWarning")
@pytest.mark.filterwarnings("ignore:.*does not inherit from `sklearn.base.BaseEstimator`")
@_CHECKS
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


# -- the conventions, one by one -----------------------------------------------------------
@pytest.fixture(scope="module")
def samples():
    grid = cf.Grid((40.0, 30.0), 0.5)
    truth = cf.simulate_channel(grid, cf.ChannelParams(beta=8.0, omega2=0.5), BASE, HEIGHT, seed=7)
    return truth.sample(n=150, seed=8), truth.sample(n=60, seed=9)


def test_get_params_is_the_constructor_signature():
    m = cf.ChannelModel((1.0, 2.0), 0.7, "wls", n_bins=12, k_neighbors=8)
    p = m.get_params()
    assert p["base"] == (1.0, 2.0) and p["base_height"] == 0.7 and p["method"] == "wls"
    assert p["n_bins"] == 12 and p["k_neighbors"] == 8 and p["bounds"] is None
    assert set(p) == {
        "base",
        "base_height",
        "method",
        "n_starts",
        "screen_starts",
        "start",
        "max_evaluations",
        "bounds",
        "n_bins",
        "max_distance",
        "min_pairs",
        "solver",
        "k_neighbors",
        "taper_range",
        "dense_limit",
        "fit_size",
        "obstacles",
        "covariates",
        "frequency",
        "edge_method",
    }
    assert p["obstacles"] is None and p["covariates"] is None
    assert m.get_params(deep=False) == p
    assert is_regressor(m)


def test_init_stores_and_fit_checks(samples):
    (X, y), _ = samples
    m = cf.ChannelModel(method="nonsense", n_starts=-1)  # no error yet
    assert m.method == "nonsense"
    with pytest.raises(ValueError, match="unknown method 'nonsense'; allowed: mle, wls"):
        m.fit(X, y)
    ok = cf.ChannelModel(BASE, HEIGHT).fit(X, y)
    ok.method = "nonsense"  # a parameter set after fitting is checked at the next fit
    with pytest.raises(ValueError, match="unknown method 'nonsense'"):
        ok.fit(X, y)


def test_set_params(samples):
    m = cf.ChannelModel()
    assert m.set_params(method="wls", n_bins=10) is m
    assert m.method == "wls" and m.n_bins == 10
    with pytest.raises(
        ValueError, match="invalid parameter 'metod' for ChannelModel; allowed: base"
    ):
        m.set_params(metod="wls")
    m.set_params(solver="cholmod")
    with pytest.raises(ValueError, match="unknown solver 'cholmod'"):
        m.fit(*samples[0])


def test_clone(samples):
    (X, y), _ = samples
    start = cf.ChannelParams(beta=9.0)
    m = cf.ChannelModel(BASE, HEIGHT, start=start, bounds={"beta": (1.0, 50.0)}).fit(X, y)
    c = clone(m)
    assert c.get_params().keys() == m.get_params().keys()
    assert c.start == start and c.bounds == {"beta": (1.0, 50.0)}
    assert not hasattr(c, "params_")
    with pytest.raises(NotFittedError):
        c.predict(X)
    c.fit(X, y)
    np.testing.assert_array_equal(c.predict(X[:5] + 0.25), m.predict(X[:5] + 0.25))


def test_not_fitted_error_is_sklearns_and_a_value_error():
    from sklearn.exceptions import NotFittedError as SkNotFittedError

    assert NotFittedError is SkNotFittedError
    assert issubclass(NotFittedError, ValueError) and issubclass(NotFittedError, AttributeError)
    m = cf.ChannelModel()
    for call in (
        lambda: m.predict([[1.0, 2.0]]),
        lambda: m.connectivity([[1.0, 2.0]], 25.0),
        lambda: m.log_likelihood(),
        lambda: m.score([[1.0, 2.0]], [3.0]),
    ):
        with pytest.raises(NotFittedError, match="not fitted yet"):
            call()


def test_fitted_attributes_end_in_underscore(samples):
    (X, y), _ = samples
    m = cf.ChannelModel(BASE, HEIGHT)
    before = set(vars(m))
    m.fit(X, y)
    public_new = {k for k in set(vars(m)) - before if not k.startswith("_")}
    assert public_new and all(k.endswith("_") for k in public_new), public_new
    assert {"params_", "report_", "X_", "y_", "solver_", "n_features_in_"} <= public_new
    assert m.n_features_in_ == 2


@pytest.mark.parametrize("weighted", [False, True])
def test_score_is_r2(samples, weighted):
    (X, y), (Xt, yt) = samples
    m = cf.ChannelModel(BASE, HEIGHT).fit(X, y)
    w = np.linspace(0.5, 2.0, yt.shape[0]) if weighted else np.ones(yt.shape[0])
    mean = m.predict(Xt)
    ybar = np.sum(w * yt) / np.sum(w)
    by_hand = 1.0 - np.sum(w * (yt - mean) ** 2) / np.sum(w * (yt - ybar) ** 2)
    got = m.score(Xt, yt, sample_weight=w if weighted else None)
    assert got == pytest.approx(by_hand, rel=1e-12)
    from sklearn.metrics import r2_score

    assert got == pytest.approx(r2_score(yt, mean, sample_weight=w), rel=1e-12)
    assert 0.5 < got < 1.0  # a good channel model on held-out cells


def test_score_of_a_constant_target():
    m = cf.ChannelModel.from_params(cf.ChannelParams(), [[0.0, 0.0], [5.0, 5.0]], [40.0, 45.0])
    assert m.score([[20.0, 20.0], [30.0, 30.0]], [30.0, 30.0]) == 0.0


def test_omega2_at_its_lower_bound_is_reported_not_warned():
    grid = cf.Grid((100.0, 100.0), 0.5)
    truth = cf.simulate_channel(grid, cf.ChannelParams.paper(), BASE, HEIGHT, seed=1)
    X, y = truth.sample(fraction=0.005, seed=2)
    m = cf.ChannelModel(BASE, HEIGHT).fit(X, y)  # any warning fails (filterwarnings=error)
    assert "omega2" in m.report_.bounds_binding and m.report_.omega2_at_lower_bound
    # WLS clips omega2 to 0 when the residual power is below zeta2: its lower bound.
    rep = cf.ChannelModel(BASE, HEIGHT, method="wls").fit(X[::2] + 0.1, y[::2]).report_
    assert rep.omega2_at_lower_bound == ("omega2" in rep.bounds_binding)


def test_other_bounds_still_warn(samples):
    (X, y), _ = samples
    with pytest.warns(cf.BoundWarning, match="beta"):
        m = cf.ChannelModel(BASE, HEIGHT, bounds={"beta": (20.0, 200.0)}).fit(X, y)
    assert "beta" in m.report_.bounds_binding


def test_omega2_at_its_upper_bound_still_warns(samples):
    (X, y), _ = samples
    with pytest.warns(cf.BoundWarning, match="omega2"):
        m = cf.ChannelModel(BASE, HEIGHT, bounds={"omega2": (1e-3, 1e-2)}).fit(X, y)
    assert not m.report_.omega2_at_lower_bound
