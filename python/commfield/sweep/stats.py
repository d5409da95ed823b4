"""Statistics of a sweep's runs, from SciPy: mean and 95 % CI per group, paired tests.

- **Interval.** Student's t over the seeds on the finite values,
  ``mean +- t.ppf(0.975, n - 1) * sem`` (``scipy.stats.t``, ``scipy.stats.sem``: the
  standard deviation with ``ddof = 1`` over ``sqrt(n)``); no interval for ``n < 2``.
- **Paired differences.** Each run minus the reference run with the same seed and other
  axis values (see :mod:`commfield.sweep`, Summary). A pair with a missing or non-finite
  value on either side is dropped; ``n`` counts the pairs left. On them: the mean and the
  interval above, and two two-sided tests of "no difference":

  * ``p_t``: the paired t-test, ``scipy.stats.ttest_1samp(d, 0)`` on the differences
    (the same as ``scipy.stats.ttest_rel`` on the pairs);
  * ``p_wilcoxon``: the Wilcoxon signed-rank test, ``scipy.stats.wilcoxon(d,
    zero_method="pratt")``: zero differences (a strategy that ties the reference on a
    seed) take part in the ranking and are then dropped (Pratt), more conservative than
    discarding them first. The p-value is SciPy's ``method="auto"``: the exact null
    distribution for up to 50 pairs without ties or zeros; with ties or zeros every sign
    flip up to 13 pairs (:func:`_wilcoxon_p`), the normal approximation with the tie and
    zero corrections above. ``n_zero`` counts the zero differences.

  With fewer than 2 pairs both p-values are NaN; when every difference is zero both are
  1 (nothing differs); when every difference is the same non-zero value ``p_t`` is NaN
  (the t statistic is undefined) and ``p_wilcoxon`` is SciPy's.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from .rows import CURVE_COLUMNS, FREE_CURVE_COLUMN, ID_COLUMNS, RECORD_COLUMNS

__all__ = [
    "CONFIDENCE",
    "WILCOXON_ZERO_METHOD",
    "ci_halfwidth",
    "group_stats",
    "mean_ci",
    "metric_columns",
    "paired_stats",
    "paired_tests",
]

#: The confidence level of every interval of the summary.
CONFIDENCE = 0.95
#: How the Wilcoxon signed-rank test treats zero differences (``scipy.stats.wilcoxon``).
WILCOXON_ZERO_METHOD = "pratt"


def ci_halfwidth(x: Any, axis: int = 0, confidence: float = CONFIDENCE) -> Any:
    """Half-width of the Student-t interval of the mean of ``x`` along ``axis``.

    ``scipy.stats.t.ppf((1 + confidence) / 2, n - 1) * scipy.stats.sem(x)``; NaN for
    fewer than 2 values. ``x`` must hold finite values only.
    """
    from scipy import stats

    a = np.asarray(x, dtype=np.float64)
    n = a.shape[axis]
    if n < 2:
        return np.full(np.delete(a.shape, axis), math.nan) if a.ndim > 1 else math.nan
    return stats.t.ppf(0.5 + confidence / 2, n - 1) * stats.sem(a, axis=axis, ddof=1)


def _finite(a: Any) -> np.ndarray:
    """The finite values of ``a`` as float64."""
    x = np.asarray(a, dtype=np.float64).ravel()
    return x[np.isfinite(x)]


def mean_ci(a: Any) -> tuple[int, float, float]:
    """``(n, mean, half-width of the 95 % CI)`` of the finite values of ``a``."""
    x = _finite(a)
    n = int(x.size)
    if n == 0:
        return 0, math.nan, math.nan
    return n, float(x.mean()), float(ci_halfwidth(x))


def paired_tests(d: Any) -> tuple[float, float]:
    """``(p_t, p_wilcoxon)``: two-sided p-values of "mean / median difference 0".

    ``d`` are the differences of the pairs (non-finite ones are dropped); see the module
    docstring for the tests and the cases without a p-value.
    """
    from scipy import stats

    x = _finite(d)
    if x.size < 2:
        return math.nan, math.nan
    if not x.any():
        return 1.0, 1.0
    # Differences of (nearly) one value make SciPy warn of precision loss; the p-values
    # it returns are still the tests' (or NaN where the statistic is undefined).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p_t = math.nan if np.ptp(x) == 0 else float(stats.ttest_1samp(x, 0.0).pvalue)
        p_w = _wilcoxon_p(x)
    return p_t, p_w


#: Up to this many pairs with ties or zeros, SciPy's Wilcoxon test (method "auto", SciPy
#: >= 1.15) takes its p-value from all 2**n sign flips.
_EXHAUSTIVE_MAX = 13


def _signed_rank_sum(x: np.ndarray, axis: int = -1) -> Any:
    """Pratt's signed-rank statistic: the ranks of |x| (zeros ranked too) summed over x > 0."""
    from scipy import stats

    r = stats.rankdata(np.abs(x), axis=axis)
    return np.sum(np.where(x > 0, r, 0.0), axis=axis)


def _wilcoxon_p(x: np.ndarray) -> float:
    """``scipy.stats.wilcoxon(x, zero_method="pratt").pvalue`` (two-sided).

    With ties or zeros among at most 13 differences SciPy takes the p-value from every sign
    flip (``scipy.stats.permutation_test``) but calls the statistic once per flip, about a
    second each at n = 13 and too slow for a summary of hundreds of metrics; here the same
    permutation test runs on a vectorised statistic, which gives the same p-value (tested).
    """
    from scipy import stats

    a = np.abs(x)
    if x.size <= _EXHAUSTIVE_MAX and (not a.all() or np.unique(a).size < a.size):
        res = stats.permutation_test(
            (x,),
            _signed_rank_sum,
            permutation_type="samples",
            vectorized=True,
            n_resamples=np.inf,
            alternative="two-sided",
        )
        return float(res.pvalue)
    return float(stats.wilcoxon(x, zero_method=WILCOXON_ZERO_METHOD).pvalue)


def metric_columns(df: Any, axis_keys: Sequence[str]) -> list[str]:
    """The numeric columns of a results frame that are metrics (not ids, axes or records)."""
    skip = (
        set(ID_COLUMNS)
        | set(RECORD_COLUMNS)
        | set(CURVE_COLUMNS)
        | {FREE_CURVE_COLUMN}
        | set(axis_keys)
        | {"world_group_size"}
    )
    return [c for c in df.columns if c not in skip and df[c].dtype.kind in "fiub"]


def _group_key(group_cols: list[str], key: Any) -> dict[str, Any]:
    """A groupby key as ``{column: value}``."""
    return dict(zip(group_cols, key if isinstance(key, tuple) else (key,)))


def group_stats(df: Any, group_cols: list[str], metrics: list[str]) -> Any:
    """Mean and CI of each metric per group (pandas: group columns, metric, n, mean, ci)."""
    import pandas as pd

    rows = []
    for key, g in df.groupby(group_cols, observed=True, sort=True):
        for m in metrics:
            n, mean, ci = mean_ci(g[m].astype(np.float64))
            rows.append(
                {**_group_key(group_cols, key), "metric": m, "n": n, "mean": mean, "ci": ci}
            )
    return pd.DataFrame(rows)


def _paired_row(d: np.ndarray) -> dict[str, Any]:
    """The statistics of one set of differences (non-finite ones dropped)."""
    x = _finite(d)
    n, mean, ci = mean_ci(x)
    p_t, p_w = paired_tests(x)
    return {
        "n": n,
        "mean": mean,
        "ci": ci,
        "p_t": p_t,
        "p_wilcoxon": p_w,
        "n_zero": int(np.count_nonzero(x == 0)),
        "n_below": int(np.count_nonzero(x < 0)),
        "n_above": int(np.count_nonzero(x > 0)),
    }


def paired_stats(df: Any, group_cols: list[str], metrics: list[str], reference: str) -> Any:
    """Each run minus its reference run, per group of the non-reference runs.

    ``reference`` is a strategy or ``<axis key>=<value>``; a run's reference run has the
    same seed and the same values of the other group columns. Returns a pandas frame:
    group columns, metric, n (pairs with finite values), mean, ci, p_t, p_wilcoxon,
    n_zero, n_below and n_above (the pairs whose difference is 0, < 0 and > 0: for a metric
    where lower is better, n_below / n counts the pairs the run beats its reference on; see
    the module docstring); empty when no run is the reference.
    """
    import pandas as pd

    ref_col, ref_val = reference.split("=", 1) if "=" in reference else ("strategy", reference)
    if ref_col not in df.columns or not (df[ref_col].astype(str) == ref_val).any():
        return pd.DataFrame([])
    pair_on = ["seed", *(c for c in group_cols if c != ref_col)]
    is_ref = (df[ref_col].astype(str) == ref_val).to_numpy()
    ref = df[is_ref].set_index(pair_on)
    rows = []
    for key, g in df[~is_ref].groupby(group_cols, observed=True, sort=True):
        gi = g.set_index(pair_on)
        common = gi.index.intersection(ref.index)
        for m in metrics:
            d = (
                gi.loc[common, m].astype(np.float64).to_numpy()
                - ref.loc[common, m].astype(np.float64).to_numpy()
            )
            rows.append({**_group_key(group_cols, key), "metric": m, **_paired_row(d)})
    return pd.DataFrame(rows)
