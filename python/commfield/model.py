"""Channel learning and prediction: the fitted model behind Eqs. (4) and (7)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validation import as_points, as_values, as_xy, finite, positive
from .channel import ChannelParams
from .grid import Grid

__all__ = ["ChannelModel", "FitReport", "BoundWarning", "NuggetWarning"]

PARAM_NAMES = ("K_PL", "n_PL", "zeta2", "beta", "omega2")
METHODS = ("mle", "wls")


class BoundWarning(UserWarning):
    """A fitted channel parameter sits on a bound of its search box."""


class NuggetWarning(UserWarning):
    """Duplicate sample positions without multipath: a nugget floor was added."""


@dataclass(frozen=True)
class FitReport:
    """What a channel fit did.

    Attributes
    ----------
    method : "mle" or "wls"
    log_likelihood : float
        Gaussian log-likelihood of the samples at the fitted parameters.
    n_evaluations : int
        Likelihood evaluations spent.
    converged : bool
        The optimiser stopped at a point with a vanishing projected gradient.
    bounds_binding : tuple of str
        Parameters that ended on a bound (their standard error is NaN).
    stderr : dict
        Standard errors by parameter name, from the observed information (MLE) or the
        naive regressions (WLS); NaN where not available.
    message : str
    """

    method: str
    log_likelihood: float
    n_evaluations: int
    converged: bool
    bounds_binding: tuple[str, ...]
    stderr: dict[str, float] = field(default_factory=dict)
    message: str = ""


class ChannelModel:
    """Learn the channel from SNR samples and predict it (Eq. 4) and connectivity (Eq. 7).

    Parameters
    ----------
    base : (float, float)
        Fusion-center position (m).
    base_height : float
        Antenna height (m).
    method : {"mle", "wls"}
        ``"mle"``: joint Gaussian maximum likelihood (trend by GLS, NLopt L-BFGS over
        log-parameters with the analytic gradient, several starts, BOBYQA fallback).
        ``"wls"``: the authors' estimator (OLS path loss, weighted least squares of the
        binned residual correlation).
    n_starts : int
        MLE starting points.
    bounds : dict, optional
        ``{"zeta2": (lo, hi), "beta": (lo, hi), "omega2": (lo, hi)}`` for the MLE search;
        missing entries are set from the data (see the docs).
    n_bins, max_distance, min_pairs :
        WLS binning: number of distance bins, the largest lag (m; default half the sample
        diameter) and the fewest pairs a bin needs.

    Notes
    -----
    With beta comparable to the workspace only ``zeta2 / beta`` is well identified from a
    few hundred samples: the MLE reaches the likelihood's maximum, which may trade a
    smaller ``zeta2`` for a smaller ``beta`` than the truth. The predictions (mean,
    variance, connectivity) depend little on that trade.
    """

    def __init__(
        self,
        base: Any = (10.0, 10.0),
        base_height: float = 0.5,
        method: Literal["mle", "wls"] = "mle",
        *,
        n_starts: int = 4,
        max_evaluations: int = 500,
        bounds: dict[str, tuple[float, float]] | None = None,
        n_bins: int = 20,
        max_distance: float | None = None,
        min_pairs: int = 10,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
        self.base = as_xy(base, "base")
        self.base_height = positive(base_height, "base_height", allow_zero=True)
        self.method = method
        if not isinstance(n_starts, (int, np.integer)) or n_starts < 1:
            raise ValueError(f"n_starts must be a positive integer, got {n_starts!r}")
        self.n_starts = int(n_starts)
        self.max_evaluations = int(max_evaluations)
        self.bounds = dict(bounds or {})
        for k, v in self.bounds.items():
            if k not in ("zeta2", "beta", "omega2"):
                raise ValueError(f"unknown bound {k!r}; allowed: zeta2, beta, omega2")
            if len(v) != 2 or not 0 < float(v[0]) < float(v[1]) < np.inf:
                raise ValueError(f"bounds[{k!r}] must be (lower, upper) with 0 < lower < upper")
        self.n_bins = int(n_bins)
        self.max_distance = None if max_distance is None else positive(max_distance, "max_distance")
        self.min_pairs = int(min_pairs)

    # -- fitting -----------------------------------------------------------------------
    def fit(self, X: Any, y: Any) -> ChannelModel:
        """Learn the channel parameters from SNR samples ``y`` (dB) at ``X`` (m); returns self."""
        Xa, ya = self._check_samples(X, y)
        bx, by = self.base
        if self.method == "mle":
            lo = np.array([self.bounds.get(k, (np.nan, np.nan))[0] for k in ("zeta2", "beta", "omega2")])
            hi = np.array([self.bounds.get(k, (np.nan, np.nan))[1] for k in ("zeta2", "beta", "omega2")])
            p, rep = _core.fit_mle(
                Xa, ya, bx, by, self.base_height, self.n_starts, self.max_evaluations, 1e-8, lo, hi
            )
        else:
            p, rep = _core.fit_wls(
                Xa, ya, bx, by, self.base_height, self.n_bins, self.max_distance or 0.0,
                self.min_pairs,
            )
        params = ChannelParams._from_core(p)
        self.report_ = FitReport(
            method=rep["method"],
            log_likelihood=float(rep["log_likelihood"]),
            n_evaluations=int(rep["n_evaluations"]),
            converged=bool(rep["converged"]),
            bounds_binding=tuple(rep["bounds_binding"]),
            stderr=dict(zip(PARAM_NAMES, (float(s) for s in rep["stderr"]))),
            message=str(rep["message"]),
        )
        if self.report_.bounds_binding:
            warnings.warn(
                f"channel fit ({self.method}): {', '.join(self.report_.bounds_binding)} at a "
                f"bound of its search range ({self.report_.message.strip()})",
                BoundWarning,
                stacklevel=2,
            )
        self._condition(Xa, ya, params)
        return self

    @classmethod
    def from_params(
        cls,
        params: ChannelParams,
        X: Any,
        y: Any,
        base: Any = (10.0, 10.0),
        base_height: float = 0.5,
    ) -> ChannelModel:
        """A model with given parameters, conditioned on samples, without fitting."""
        if not isinstance(params, ChannelParams):
            raise ValueError(f"params must be a ChannelParams, got {type(params).__name__}")
        model = cls(base, base_height)
        Xa, ya = model._check_samples(X, y, minimum=1)
        model._condition(Xa, ya, params)
        return model

    def _check_samples(
        self, X: Any, y: Any, minimum: int = 3
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        Xa = as_points(X, "X")
        ya = as_values(y, Xa.shape[0], "y")
        if Xa.shape[0] < minimum:
            raise ValueError(f"channel learning needs at least {minimum} samples, got {Xa.shape[0]}")
        if minimum >= 3 and np.ptp(Xa, axis=0).max() == 0:
            raise ValueError("all samples are at one position: the channel cannot be learned")
        return Xa, ya

    def _condition(self, X: NDArray[np.float64], y: NDArray[np.float64], params: ChannelParams) -> None:
        n_dup = X.shape[0] - np.unique(X, axis=0).shape[0]
        floor = 1e-6 * params.zeta2
        if n_dup and params.omega2 < floor:
            warnings.warn(
                f"{n_dup} duplicate sample position(s) with omega2 = {params.omega2:g}: using a "
                f"nugget floor omega2 = {floor:g} dB^2 so the covariance stays positive definite",
                NuggetWarning,
                stacklevel=3,
            )
            params = ChannelParams(params.K_PL, params.n_PL, params.zeta2, params.beta, floor)
        self.params_ = params
        self.X_ = X
        self.y_ = y
        bx, by = self.base
        self._kriging = _core.Kriging(X, y, params._to_core(), bx, by, self.base_height)

    def _fitted(self) -> _core.Kriging:
        k = getattr(self, "_kriging", None)
        if k is None:
            raise ValueError("this ChannelModel is not fitted yet: call fit(X, y) first")
        return k

    # -- prediction --------------------------------------------------------------------
    def predict(
        self, X: Any, return_std: bool = False, return_grad: bool = False
    ) -> Any:
        """Predicted SNR mean (dB) at ``X`` (Eq. 4).

        Returns ``mean``, or ``(mean, std)`` with ``return_std``; with ``return_grad``
        also the gradients ``(n, 2)`` of the mean and, if asked, of the std:
        ``(mean, grad_mean)`` or ``(mean, std, grad_mean, grad_std)``.
        """
        k = self._fitted()
        Q = as_points(X, "X")
        if return_grad:
            mean, std, gmean, gstd, _ = k.predict_grad(Q)
            return (mean, std, gmean, gstd) if return_std else (mean, gmean)
        mean, var = k.predict(Q)
        return (mean, np.sqrt(var)) if return_std else mean

    def connectivity(self, X: Any, threshold: float, return_grad: bool = False) -> Any:
        """Probability of connectivity lambda-bar = Q((threshold - mean) / std) (Eq. 7).

        With ``return_grad`` also its gradient ``(n, 2)`` per metre, zero at sample
        positions and at the base (where it does not exist, as in the paper).
        """
        k = self._fitted()
        lam, grad = k.connectivity(as_points(X, "X"), finite(threshold, "threshold"), bool(return_grad))
        return (lam, grad) if return_grad else lam

    def predict_grid(self, grid: Grid) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and std maps (dB) over a grid, each of shape ``grid.shape``."""
        mean, std = self.predict(grid.centers().reshape(-1, 2), return_std=True)
        return mean.reshape(grid.shape), std.reshape(grid.shape)

    def connectivity_grid(
        self, grid: Grid, threshold: float, return_grad: bool = False
    ) -> Any:
        """lambda-bar over a grid, shape ``grid.shape`` (and its gradient, ``grid.shape + (2,)``)."""
        out = self.connectivity(grid.centers().reshape(-1, 2), threshold, return_grad)
        if return_grad:
            return out[0].reshape(grid.shape), out[1].reshape(grid.shape + (2,))
        return out.reshape(grid.shape)

    def log_likelihood(self, params: ChannelParams | None = None) -> float:
        """Gaussian log-likelihood of the conditioning samples at ``params`` (default: fitted)."""
        self._fitted()
        if params is not None and not isinstance(params, ChannelParams):
            raise ValueError(f"params must be a ChannelParams, got {type(params).__name__}")
        p = self.params_ if params is None else params
        lik = _core.Likelihood(self.X_, self.y_, self.base[0], self.base[1], self.base_height)
        return float(lik.full(p._to_core())[0])

    def __repr__(self) -> str:
        fitted = f", params_={self.params_}" if hasattr(self, "params_") else ""
        return f"ChannelModel(base={self.base}, base_height={self.base_height}, method={self.method!r}{fitted})"
