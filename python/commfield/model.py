"""Channel learning and prediction: the fitted model behind Eqs. (4) and (7)."""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validation import as_points, as_values, as_xy, finite, integer, positive
from .channel import ChannelParams, check_base_height
from .grid import Grid

if TYPE_CHECKING:
    from .obstacles import Obstacles

__all__ = [
    "BoundWarning",
    "ChannelModel",
    "FitReport",
    "NotFittedError",
    "NuggetWarning",
    "ObstacleSampleWarning",
    "TaperWarning",
]

try:  # scikit-learn's, so that sklearn's own checks and callers recognise it
    from sklearn.exceptions import NotFittedError
except ImportError:  # pragma: no cover - exercised only without scikit-learn

    class NotFittedError(ValueError, AttributeError):  # type: ignore[no-redef]
        """A ChannelModel used before ``fit`` (as scikit-learn's: a ValueError and an
        AttributeError, so ``except ValueError`` callers keep working)."""


PARAM_NAMES = ("K_PL", "n_PL", "zeta2", "beta", "omega2")
#: Trend covariates from obstacles (``ChannelModel(covariates=...)``); see ChannelModel.
COVARIATES = ("nlos", "nlos_log_distance", "diffraction_db", "obstructed_length", "crossings")
#: The covariates an obstacle-aware model uses unless told otherwise.
DEFAULT_COVARIATES = ("nlos", "diffraction_db", "obstructed_length")
EDGE_METHODS = ("deygout", "single")
METHODS = ("mle", "wls")
SOLVERS = ("auto", "dense", "sparse", "local")
#: Largest M that solver="auto" handles densely (see ChannelModel's notes for the measurement).
DENSE_LIMIT = 2000
#: Subsample size of the local and sparse fits.
FIT_SIZE = 1000
#: The sparse fit's default taper range is at most the median distance to this neighbour.
TAPER_NEIGHBORS = 64
#: Default neighbourhood size of the local predictor (see ChannelModel's notes).
K_NEIGHBORS = 64
#: The tapered fit warns when the taper range is below this many fitted beta (measured:
#: zeta2 / beta comes out 12 % low at 10 beta, 20 % at 8 and 37 % at 5).
TAPER_BETAS = 10.0


class BoundWarning(UserWarning):
    """A fitted channel parameter sits on a bound of its search box."""


class NuggetWarning(UserWarning):
    """Duplicate sample positions without multipath: a nugget floor was added."""


class TaperWarning(UserWarning):
    """A tapered-likelihood fit whose taper is too short for the fitted correlation length."""


class ObstacleSampleWarning(UserWarning):
    """Some samples lie in obstacle cells of the model's obstacle map (see ChannelModel)."""


#: The largest |SNR sample| (dB) taken: the samples' squares, and so their variance and the
#: covariance parameters learned from them, must stay finite (the core's kMaxSnrDb).
MAX_SNR_DB = 1e150


@dataclass(frozen=True)
class _Settings:
    """A ChannelModel's parameters once checked (by :meth:`ChannelModel.fit`)."""

    base: tuple[float, float]
    base_height: float
    method: str
    n_starts: int
    screen_starts: bool
    start: ChannelParams | None
    max_evaluations: int
    bounds: dict[str, tuple[float, float]]
    n_bins: int
    max_distance: float | None
    min_pairs: int
    solver: str
    k_neighbors: int
    taper_range: float | None
    dense_limit: int
    fit_size: int
    obstacles: Obstacles | None = None
    covariates: tuple[str, ...] = ()
    frequency: float = 2.4e9
    edge_method: str = "deygout"

    @property
    def param_names(self) -> tuple[str, ...]:
        """(K_PL, n_PL, covariates..., zeta2, beta, omega2): the core's parameter order."""
        return ("K_PL", "n_PL", *self.covariates, "zeta2", "beta", "omega2")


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
        Standard errors by parameter name (``K_PL``, ``n_PL``, the covariates' coefficients
        by covariate name, ``zeta2``, ``beta``, ``omega2``), from the observed information
        (MLE) or the naive regressions (WLS); NaN where not available.
    message : str
    omega2_at_lower_bound : bool
        omega2 is in ``bounds_binding`` at the *lower* edge of its range: the samples show
        no multipath (the paper's omega2 = 0). Recorded here, not warned about.
    """

    method: str
    log_likelihood: float
    n_evaluations: int
    converged: bool
    bounds_binding: tuple[str, ...]
    stderr: dict[str, float] = field(default_factory=dict)
    message: str = ""
    omega2_at_lower_bound: bool = False


class ChannelModel:
    """Learn the channel from SNR samples and predict it (Eq. 4) and connectivity (Eq. 7).

    Parameters
    ----------
    base : (float, float)
        Fusion-center position (m).
    base_height : float
        Antenna height (m).
    method : {"mle", "wls"}
        ``"mle"``: joint Gaussian maximum likelihood (trend by GLS and zeta2 in closed
        form, NLopt L-BFGS over log(beta, omega2 / zeta2) with the analytic gradient from
        several starts, a Newton polish with the exact Hessian; the box search over
        log(zeta2, beta, omega2) when zeta2 or omega2 binds; BOBYQA fallback).
        ``"wls"``: the authors' estimator (OLS path loss, weighted least squares of the
        binned residual correlation).
    n_starts : int
        MLE starting points. Every start that runs is polished on all the data (starts
        that explored into one basin once, from the best explored point), and the best
        polished optimum wins (optima within 1e-9 of it, relative, count as one: of those,
        the best explored): more starts never end at a lower log-likelihood, to that
        tolerance.
    screen_starts : bool
        Run the MLE starts beyond the first only where they were measured to pay: when the
        first start's optimum is at a bound of zeta2 or omega2, nugget-dominated
        (omega2 / (zeta2 + omega2) >= 0.25) or shorter-ranged than the samples' median
        nearest-neighbour distance (``bench/bench_multistart.py``). ``False``: always all.
        The screen decides how many starts run, never which polished one wins.
    start : ChannelParams, optional
        A warm start for the MLE: its zeta2, beta, omega2 are the first starting point
        (e.g. the previous fit when samples were added); ``n_starts=1`` then starts only there.
    bounds : dict, optional
        ``{"zeta2": (lo, hi), "beta": (lo, hi), "omega2": (lo, hi)}`` for the MLE search;
        missing entries are set from the data (see the docs).
    n_bins, max_distance, min_pairs :
        WLS binning: number of distance bins, the largest lag (m; default half the sample
        diameter) and the fewest pairs a bin needs.
    solver : {"auto", "dense", "local", "sparse"}
        How the fit and the predictions scale with the number of samples M:

        ``"dense"``: the fit and the predictions use every sample exactly (dense Cholesky
        of the M x M covariance; O(M^3) time, O(M^2) memory).
        ``"local"``: the fit (``method``) runs on an evenly strided subsample of at most
        ``fit_size`` samples (all of them when M is smaller); the predictions use every
        sample, each query conditioning on its ``k_neighbors`` nearest ones.
        ``"sparse"``: the fit maximises the *tapered* likelihood of all samples (the
        exponential covariance times a Wendland taper of range ``taper_range``, sparse,
        factorised by CHOLMOD; ``method="mle"`` only); predictions as for ``"local"``.
        ``"auto"`` (default): ``"dense"`` for M <= ``dense_limit``, else ``"local"``.
    k_neighbors : int
        Samples each query conditions on with the local predictor (default 64).
    taper_range : float, optional
        Taper range (m) of the sparse fit; default ``min(10 beta0, r64)`` with beta0 the
        correlation length of a dense fit on the ``fit_size`` subsample and r64 the median
        distance from a sample to its 64th nearest neighbour.
    dense_limit : int
        Largest M fitted and predicted densely by ``solver="auto"`` (default 2000).
    fit_size : int
        Samples in the strided subsample that the local fit uses, and that the sparse fit
        starts from (default 1000).
    obstacles : Obstacles, optional
        An obstacle map (:class:`commfield.Obstacles`) on the workspace: the mean becomes
        the general linear trend below, with covariates from the geometry of the path from
        the base antenna to each position. ``None`` (default): the paper's model, every
        result unchanged bit for bit. Not with ``solver="sparse"``.
    covariates : sequence of str, optional
        The trend covariates with ``obstacles`` (default ``DEFAULT_COVARIATES``:
        ``("nlos", "diffraction_db", "obstructed_length")``, the set of three with the
        highest likelihood on both shipped city maps, 200 samples, 10 draws); any of
        ``COVARIATES``, each once. Only with ``obstacles``.
    frequency : float
        Carrier frequency (Hz) of the diffraction loss (default 2.4e9).
    edge_method : {"deygout", "single"}
        How the diffraction loss combines the profile's edges (see :mod:`commfield.obstacles`).

    Notes
    -----
    **The trend.** The SNR is a linear trend plus a Gaussian-process residual,
    ``Upsilon(q) = G(q) theta + shadowing + multipath``. Without obstacles
    ``G(q) = [1, gamma2(q)]``, ``gamma2(q) = -10 log10 ||q - q_b||`` (3-D distance to the
    base antenna), ``theta = (K_PL, n_PL)``: the paper's path loss. With ``obstacles`` the
    covariates follow, ``G(q) = [1, gamma2(q), g_1(q), .., g_k(q)]`` and
    ``theta = (K_PL, n_PL, c_1, .., c_k)``; the fitted ``c`` are ``params_.trend`` in the
    order of ``covariates``. The covariates, from :meth:`Obstacles.geometry_at` with
    ``base_height`` as the base antenna's height above the robots' antenna plane:

    - ``nlos``: 1 where an obstacle top cuts the 3-D path (no line of sight), else 0; its
      coefficient is a separate NLOS intercept (dB).
    - ``nlos_log_distance``: ``nlos * gamma2(q)``, a separate NLOS path-loss exponent
      (the NLOS exponent is ``n_PL + c``), as in 3GPP TR 38.901's LOS/NLOS path loss.
    - ``diffraction_db``: the ITU-R P.526 knife-edge loss (dB, >= 0) itself; a coefficient
      of -1 subtracts it as a loss.
    - ``obstructed_length``: metres of the path below obstacle tops.
    - ``crossings``: the number of obstacles crossed.

    As without obstacles, theta is profiled out of the likelihood by GLS and the MLE is over
    (zeta2, beta, omega2) only; the prediction plugs the fitted theta in (Eq. 4: the
    variance does not depend on the trend). The gradients of the mean are analytic, also
    for ``diffraction_db`` and ``obstructed_length`` (both come from a walk over the cell
    lattice, walked once on dual numbers for their gradient, and are only piecewise smooth:
    at a kink the gradient is that of the piece the point lies in); ``nlos`` and
    ``crossings`` are piecewise constant, their gradient is 0 (it does
    not exist on a LOS/NLOS boundary, where the mean jumps). A covariate that is constant
    over the samples (``nlos`` with every sample in line of sight) makes the fit a
    ValueError naming it. Samples and queries must lie in the obstacle map's workspace.
    Queries may lie in obstacle cells (the geometry is defined there: a robot's antenna
    below a top is out of line of sight), as a ray-traced map's building cells need.
    Samples in obstacle cells are the sign of a raster registered wrongly against the
    survey (a survey is taken where a robot or a person can stand): when more than half
    of them (``MAX_OBSTACLE_SAMPLE_SHARE``) lie in obstacle cells, ``fit`` and
    ``from_params`` raise a ValueError with the counts, the first such sample and the
    extents to compare; for fewer (GPS error beside a wall, a sample taken indoors) an
    :class:`ObstacleSampleWarning` says the same and the fit goes on, taking them as
    inside the buildings.

    **Conventions.**
    scikit-learn's estimator conventions: the constructor only stores its arguments and
    :meth:`fit` checks them (a ValueError naming the bad value and what is allowed);
    :meth:`get_params` / :meth:`set_params` / ``__sklearn_tags__`` are implemented here
    rather than inherited from ``sklearn.base.BaseEstimator``, so commfield does not need
    scikit-learn and behaves the same without it, while ``sklearn.base.clone``,
    ``GridSearchCV`` and ``cross_val_score`` work on it. Fitted values end in ``_``
    (``params_``, ``report_``, ``X_``, ``y_``, ``solver_``, ``taper_range_``,
    ``n_features_in_``); before fitting, the predictions raise :class:`NotFittedError`
    (``sklearn.exceptions.NotFittedError`` when scikit-learn is installed; a ValueError).
    :meth:`score` is R^2 of the predicted mean. A fitted model pickles: the compiled
    predictor is rebuilt from ``X_``, ``y_`` and ``params_``, with the same predictions
    bit for bit.

    With beta comparable to the workspace only ``zeta2 / beta`` is well identified from a
    few hundred samples: the MLE reaches the likelihood's maximum, which may trade a
    smaller ``zeta2`` for a smaller ``beta`` than the truth. The predictions (mean,
    variance, connectivity) depend little on that trade.

    What the large-M approximations cost (the paper's channel, the 200 x 200 map of the
    0.5 m grid; ``python bench/bench_large.py --accuracy``, numbers also in README.md):

    - Local prediction, same parameters as the dense path (M = 500 and 2 000, 3 seeds,
      fitted and true parameters): the local predictor conditions on fewer samples, so its
      variance is never below the dense one. At the default k = 64 the mean differs from
      the dense kriging mean by at most 0.15 dB anywhere on the map (RMS 0.011 dB), the std
      by at most 0.22 % and lambda-bar by at most 0.024; k = 32 gives 0.42 dB, 0.029 dB,
      0.99 % and 0.071 in about a third of the time. The local mean and std jump (by that
      little) where the neighbour set changes; their gradients are those of the predictor
      active at the query.
    - Local fit (a strided subsample of ``fit_size`` samples): the parameters are a dense
      fit's on fewer samples. With 2 000 samples, fitting on 1 000 left the predictions as
      good against the truth as the dense path's (RMSE 0.712 dB both, 95 % coverage 0.957
      vs 0.959, connectivity agreement 0.9717 vs 0.9716), within 0.06 dB of its mean.
    - Sparse (tapered) fit: a compactly supported taper changes the covariance model, and
      the maximum of the tapered likelihood is biased unless the taper range theta is many
      correlation lengths. Against the dense fit of the same 1 600 samples (beta = 1.5 m):
      zeta2 / beta comes out 38 %, 18 %, 13 % and 8 % low at theta = 5, 8, 10 and 13 beta,
      omega2 96 %, 47 %, 33 % and 21 % high. On the paper's channel (beta = 50 m) a sparse
      taper is far too short: with 2 000 samples and the default theta = 10.3 m, beta runs
      to 232 m and zeta2 / beta falls thirty-fold; the 95 % intervals cover 71 % of the map
      instead of 96 % (RMSE 0.94 dB instead of 0.71). A ``TaperWarning`` says when
      theta < 10 beta; ``"local"`` is therefore the large-M default.
    """

    def __init__(
        self,
        base: Any = (10.0, 10.0),
        base_height: float = 0.5,
        method: Literal["mle", "wls"] = "mle",
        *,
        n_starts: int = 4,
        screen_starts: bool = True,
        start: ChannelParams | None = None,
        max_evaluations: int = 500,
        bounds: dict[str, tuple[float, float]] | None = None,
        n_bins: int = 20,
        max_distance: float | None = None,
        min_pairs: int = 10,
        solver: Literal["auto", "dense", "sparse", "local"] = "auto",
        k_neighbors: int = K_NEIGHBORS,
        taper_range: float | None = None,
        dense_limit: int = DENSE_LIMIT,
        fit_size: int = FIT_SIZE,
        obstacles: Obstacles | None = None,
        covariates: Sequence[str] | None = None,
        frequency: float = 2.4e9,
        edge_method: Literal["deygout", "single"] = "deygout",
    ) -> None:
        # scikit-learn's convention: __init__ only stores the parameters as given;
        # fit checks them (so set_params and clone see exactly what was passed).
        self.base = base
        self.base_height = base_height
        self.method = method
        self.n_starts = n_starts
        self.screen_starts = screen_starts
        self.start = start
        self.max_evaluations = max_evaluations
        self.bounds = bounds
        self.n_bins = n_bins
        self.max_distance = max_distance
        self.min_pairs = min_pairs
        self.solver = solver
        self.k_neighbors = k_neighbors
        self.taper_range = taper_range
        self.dense_limit = dense_limit
        self.fit_size = fit_size
        self.obstacles = obstacles
        self.covariates = covariates
        self.frequency = frequency
        self.edge_method = edge_method

    # -- scikit-learn estimator protocol ------------------------------------------------
    @classmethod
    def _get_param_names(cls) -> list[str]:
        """The constructor's parameter names, sorted (as scikit-learn's BaseEstimator)."""
        sig = inspect.signature(cls.__init__)
        return sorted(p.name for p in sig.parameters.values() if p.name != "self")

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor's parameters and their current values (``deep`` changes nothing:
        no parameter is itself an estimator)."""
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any) -> ChannelModel:
        """Set constructor parameters by name; an unknown name is a ValueError listing the
        allowed ones. Values are checked at the next ``fit``. Returns self."""
        allowed = self._get_param_names()
        for name, value in params.items():
            if name not in allowed:
                raise ValueError(
                    f"invalid parameter {name!r} for ChannelModel; allowed: {', '.join(allowed)}"
                )
            setattr(self, name, value)
        return self

    def __sklearn_tags__(self) -> Any:
        """scikit-learn's tags: a regressor on 2-D positions that needs ``y`` and a fit."""
        from sklearn.utils import InputTags, RegressorTags, Tags, TargetTags

        return Tags(
            estimator_type="regressor",
            target_tags=TargetTags(required=True, single_output=True),
            regressor_tags=RegressorTags(),
            input_tags=InputTags(two_d_array=True, allow_nan=False),
            requires_fit=True,
        )

    def _checked(self) -> _Settings:
        """This model's parameters, each checked: a ValueError names the first bad one."""
        method = self.method
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; allowed: {', '.join(METHODS)}")
        solver = self.solver
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}; allowed: {', '.join(SOLVERS)}")
        if solver == "sparse" and method != "mle":
            raise ValueError(
                "solver='sparse' fits the tapered likelihood (method='mle'); got "
                f"method={method!r}: use solver='local' for the subsampled WLS fit"
            )
        start = self.start
        if start is not None and not isinstance(start, ChannelParams):
            raise ValueError(f"start must be a ChannelParams or None, got {type(start).__name__}")
        try:
            n_starts = integer(self.n_starts, "n_starts")
        except ValueError as err:
            raise ValueError(str(err).replace("an integer in", "a positive integer in")) from None
        if not isinstance(self.screen_starts, (bool, np.bool_)):
            raise ValueError(f"screen_starts must be True or False, got {self.screen_starts!r}")
        base = as_xy(self.base, "base")
        obstacles, covariates = self._checked_obstacles(base, solver)
        return _Settings(
            base=base,
            base_height=check_base_height(self.base_height),
            method=method,
            n_starts=n_starts,
            screen_starts=bool(self.screen_starts),
            start=start,
            max_evaluations=integer(self.max_evaluations, "max_evaluations", minimum=10),
            bounds=_check_bounds(self.bounds),
            n_bins=integer(self.n_bins, "n_bins", minimum=1, maximum=MAX_BINS),
            max_distance=_optional_positive(self.max_distance, "max_distance"),
            min_pairs=integer(self.min_pairs, "min_pairs", minimum=1),
            solver=solver,
            k_neighbors=integer(self.k_neighbors, "k_neighbors"),
            taper_range=_optional_positive(self.taper_range, "taper_range"),
            dense_limit=integer(self.dense_limit, "dense_limit", minimum=3),
            fit_size=integer(self.fit_size, "fit_size", minimum=3),
            obstacles=obstacles,
            covariates=covariates,
            frequency=positive(self.frequency, "frequency"),
            edge_method=_check_edge_method(self.edge_method),
        )

    def _checked_obstacles(
        self, base: tuple[float, float], solver: str
    ) -> tuple[Obstacles | None, tuple[str, ...]]:
        """The obstacle map and the covariate names, checked (a ValueError names the bad one)."""
        from .obstacles import Obstacles

        obstacles, names = self.obstacles, self.covariates
        if obstacles is None:
            if names is not None:
                raise ValueError(
                    f"covariates={names!r} needs an obstacle map: pass obstacles=Obstacles(...) "
                    "or leave covariates=None"
                )
            return None, ()
        if not isinstance(obstacles, Obstacles):
            raise ValueError(
                f"obstacles must be a commfield.Obstacles or None, got {type(obstacles).__name__}"
            )
        if solver == "sparse":
            raise ValueError(
                "solver='sparse' (the tapered likelihood) does not take obstacles; use "
                "solver='dense', 'local' or 'auto'"
            )
        obstacles.check_base(base)
        return obstacles, _check_covariates(DEFAULT_COVARIATES if names is None else names)

    def _settings(self) -> _Settings:
        """The checked parameters the model was fitted with (checked now when not fitted)."""
        s = getattr(self, "_fit_settings", None)
        return s if s is not None else self._checked()

    def _resolve_solver(self, m: int, s: _Settings) -> str:
        if s.solver == "auto":
            return "dense" if m <= s.dense_limit else "local"
        return s.solver

    def _core_base(self, s: _Settings | None = None) -> Any:
        """The fusion center as the compiled core takes it."""
        s = s or self._settings()
        return _core.Base(s.base[0], s.base[1], s.base_height)

    def _core_covariates(self, s: _Settings) -> Any:
        """The compiled trend covariates (``_core.ObstacleCovariates``), None without obstacles."""
        if s.obstacles is None:
            return None
        from .obstacles import _METHODS

        return _core.ObstacleCovariates(
            s.obstacles._core,
            self._core_base(s),
            s.frequency,
            _METHODS[s.edge_method],
            list(s.covariates),
        )

    def _options(self, solver: str, s: _Settings) -> Any:
        """The compiled fit's options from this model's settings (the one place they are set):
        ``SparseMleOptions`` for the sparse solver, else ``MleOptions`` or ``WlsOptions``."""
        if solver != "sparse" and s.method == "wls":
            return _core.WlsOptions(
                n_bins=s.n_bins, max_distance=s.max_distance or 0.0, min_pairs=s.min_pairs
            )
        names = ("zeta2", "beta", "omega2")
        bounds = _core.CovarianceBounds(
            lower=[s.bounds.get(k, (np.nan, np.nan))[0] for k in names],
            upper=[s.bounds.get(k, (np.nan, np.nan))[1] for k in names],
        )
        common = dict(n_starts=s.n_starts, max_evaluations=s.max_evaluations, bounds=bounds)
        if solver == "sparse":
            return _core.SparseMleOptions(
                taper_range=s.taper_range or 0.0,
                taper_neighbours=TAPER_NEIGHBORS,
                explore_size=s.fit_size,
                **common,
            )
        p = s.start
        start = [np.nan] * 3 if p is None else [p.zeta2, p.beta, p.omega2]
        return _core.MleOptions(xtol_rel=1e-8, start=start, screen_starts=s.screen_starts, **common)

    # -- fitting -----------------------------------------------------------------------
    def fit(self, X: Any, y: Any) -> ChannelModel:
        """Learn the channel parameters from SNR samples ``y`` (dB) at ``X`` (m); returns self.

        The constructor's parameters are checked here (a ValueError names the bad one).
        ``BoundWarning`` when zeta2 or beta, or omega2 at its *upper* bound, ends on its
        search range's edge; omega2 at its lower bound (no multipath, as in the paper) is
        only recorded, in ``report_.bounds_binding`` and ``report_.omega2_at_lower_bound``.
        """
        s = self._checked()
        Xa, ya = self._check_samples(X, y, s)
        solver = self._resolve_solver(Xa.shape[0], s)
        result, note = self._fit_core(Xa, ya, solver, s)
        params = ChannelParams.from_core(result.params)
        self.report_ = _report(result.report, note, params, s)
        _warn_bounds(self.report_, s.method)
        theta = float(result.taper_range) if solver == "sparse" else None
        self.taper_range_: float | None = theta
        if theta is not None and theta < TAPER_BETAS * params.beta:
            warnings.warn(
                f"the taper range {theta:.3g} m is below {TAPER_BETAS:g} x the fitted "
                f"beta = {params.beta:.3g} m: the tapered likelihood's maximum is biased there "
                "(zeta2 / beta too low, omega2 too high); use solver='local' or a longer "
                "taper_range",
                TaperWarning,
                stacklevel=2,
            )
        self._condition(Xa, ya, params, solver, s)
        return self

    def _fit_core(
        self, X: NDArray[np.float64], y: NDArray[np.float64], solver: str, s: _Settings
    ) -> tuple[Any, str]:
        """The compiled fit for a solver: ``(core FitResult, note for the report)``. The
        tapered fit for ``"sparse"``; else the dense one (``method``), of an evenly strided
        subsample of ``fit_size`` samples for ``"local"``. Warns about nothing."""
        if solver == "sparse":
            return _core.fit_mle_sparse(X, y, self._core_base(s), self._options(solver, s)), ""
        note = ""
        if solver == "local" and X.shape[0] > s.fit_size:
            m = X.shape[0]
            stride = -(-m // s.fit_size)
            X, y = X[::stride], y[::stride]
            note = f" fitted on {X.shape[0]} of {m} samples (every {stride}th);"
        fit = _core.fit_mle if s.method == "mle" else _core.fit_wls
        cov = self._core_covariates(s)
        return fit(X, y, self._core_base(s), self._options(solver, s), cov), note

    def fit_parameters(
        self, X: Any, y: Any, solver: Literal["dense", "local"] = "local"
    ) -> tuple[ChannelParams, FitReport]:
        """Fit the channel parameters without conditioning a predictor or warning:
        ``(params, report)``. The model itself is left unfitted.

        ``solver="local"`` fits an evenly strided subsample of ``fit_size`` samples when
        there are more (as ``fit`` does); ``"dense"`` fits them all. This is the form
        :mod:`commfield.online` uses for its repeated refits.
        """
        if solver not in ("dense", "local"):
            raise ValueError(f"unknown solver {solver!r}; allowed: dense, local")
        s = self._checked()
        Xa, ya = self._check_samples(X, y, s)
        result, note = self._fit_core(Xa, ya, solver, s)
        params = ChannelParams.from_core(result.params)
        return params, _report(result.report, note, params, s)

    @classmethod
    def from_params(
        cls,
        params: ChannelParams,
        X: Any,
        y: Any,
        base: Any = (10.0, 10.0),
        base_height: float = 0.5,
        *,
        solver: Literal["auto", "dense", "sparse", "local"] = "auto",
        k_neighbors: int = K_NEIGHBORS,
        dense_limit: int = DENSE_LIMIT,
        obstacles: Obstacles | None = None,
        covariates: Sequence[str] | None = None,
        frequency: float = 2.4e9,
        edge_method: Literal["deygout", "single"] = "deygout",
    ) -> ChannelModel:
        """A model with given parameters, conditioned on samples, without fitting.

        ``solver`` picks the predictor: ``"dense"``, or the local one for ``"local"`` and
        ``"sparse"``; ``"auto"``: dense for at most ``dense_limit`` samples. With
        ``obstacles``, ``params.trend`` holds one coefficient per covariate.
        """
        if not isinstance(params, ChannelParams):
            raise ValueError(f"params must be a ChannelParams, got {type(params).__name__}")
        model = cls(
            base,
            base_height,
            solver=solver,
            k_neighbors=k_neighbors,
            dense_limit=dense_limit,
            obstacles=obstacles,
            covariates=covariates,
            frequency=frequency,
            edge_method=edge_method,
        )
        s = model._checked()
        if len(params.trend) != len(s.covariates):
            raise ValueError(
                f"params.trend has {len(params.trend)} coefficient(s) but the model has "
                f"{len(s.covariates)} covariate(s) {s.covariates}"
            )
        Xa, ya = model._check_samples(X, y, s, minimum=1)
        model.taper_range_ = None
        model._condition(Xa, ya, params, model._resolve_solver(Xa.shape[0], s), s)
        return model

    def _check_samples(
        self, X: Any, y: Any, s: _Settings, minimum: int = 3
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        Xa = as_points(X, "X")
        if y is None:
            raise ValueError("ChannelModel requires y to be passed, but the target y is None")
        ya = as_values(y, Xa.shape[0], "y")
        if Xa.shape[0] < minimum:
            raise ValueError(
                f"channel learning needs at least {minimum} samples, got {Xa.shape[0]}"
            )
        big = np.abs(ya) > MAX_SNR_DB
        if big.any():
            i = int(np.flatnonzero(big)[0])
            raise ValueError(
                f"y must be SNR values within +-{MAX_SNR_DB:g} dB; entry {i} is {ya[i]:g} "
                f"({int(big.sum())} such value(s); the samples' squares must stay finite)"
            )
        _check_not_at_base(Xa, s, "X")
        _check_in_map(Xa, s, "X")
        _check_in_obstacles(Xa, s, "X")
        if minimum >= 3:
            if np.ptp(Xa, axis=0).max() == 0:
                raise ValueError("all samples are at one position: the channel cannot be learned")
            if np.ptp(ya) == 0:
                raise ValueError(
                    f"y is constant (all {ya.shape[0]} samples are {ya[0]:g} dB): there is no "
                    "variation to learn the path loss and shadowing from"
                )
        return Xa, ya

    def _condition(
        self,
        X: NDArray[np.float64],
        y: NDArray[np.float64],
        params: ChannelParams,
        solver: str,
        s: _Settings,
    ) -> None:
        n_dup = X.shape[0] - np.unique(X, axis=0).shape[0]
        floor = 1e-6 * params.zeta2
        if n_dup and params.omega2 < floor:
            warnings.warn(
                f"{n_dup} duplicate sample position(s) with omega2 = {params.omega2:g}: using a "
                f"nugget floor omega2 = {floor:g} dB^2 so the covariance stays positive definite",
                NuggetWarning,
                stacklevel=3,
            )
            params = dataclasses.replace(params, omega2=floor)
        self._fit_settings = s
        self.params_ = params
        self.X_ = X
        self.y_ = y
        self.solver_ = solver
        self.n_features_in_ = 2
        self._kriging: Any = self._build_predictor()

    def _build_predictor(self) -> Any:
        """The compiled predictor of the fitted state (dense or local kriging)."""
        s = self._fit_settings
        core = self.params_.to_core()
        cov = self._core_covariates(s)
        if self.solver_ == "dense":
            return _core.Kriging(self.X_, self.y_, core, self._core_base(s), cov)
        return _core.LocalKriging(self.X_, self.y_, core, self._core_base(s), s.k_neighbors, cov)

    # -- pickling: the compiled predictor is rebuilt from the samples and parameters -----
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_kriging", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if "params_" in state:
            self._kriging = self._build_predictor()

    def _fitted(self) -> Any:
        k = getattr(self, "_kriging", None)
        if k is None:
            raise NotFittedError(
                "This ChannelModel instance is not fitted yet: call fit(X, y) (or build it "
                "with ChannelModel.from_params) before using it"
            )
        return k

    # -- prediction --------------------------------------------------------------------
    def _queries(self, X: Any) -> NDArray[np.float64]:
        Q = as_points(X, "X")
        _check_not_at_base(Q, self._fit_settings, "X")
        _check_in_map(Q, self._fit_settings, "X")
        return Q

    def predict(self, X: Any, return_std: bool = False, return_grad: bool = False) -> Any:
        """Predicted SNR mean (dB) at ``X`` (Eq. 4).

        Returns ``mean``, or ``(mean, std)`` with ``return_std``; with ``return_grad``
        also the gradients ``(n, 2)`` of the mean and, if asked, of the std:
        ``(mean, grad_mean)`` or ``(mean, std, grad_mean, grad_std)``. With
        ``base_height = 0`` the trend is undefined at the base itself: a query there is a
        ValueError.
        """
        k = self._fitted()
        Q = self._queries(X)
        if return_grad:
            mean, std, gmean, gstd, _ = k.predict_grad(Q)
            return (mean, std, gmean, gstd) if return_std else (mean, gmean)
        mean, var = k.predict(Q)
        return (mean, np.sqrt(var)) if return_std else mean

    def score(self, X: Any, y: Any, sample_weight: Any = None) -> float:
        """Coefficient of determination R^2 of the predicted mean SNR on ``(X, y)``.

        ``1 - sum w (y - mean)^2 / sum w (y - ybar)^2`` (``ybar`` the weighted mean of
        ``y``), scikit-learn's regressor score, so model selection (``GridSearchCV``,
        ``cross_val_score``) ranks channel models as it ranks any regressor. As
        ``sklearn.metrics.r2_score``: 1.0 for constant ``y`` predicted exactly, else 0.0.
        """
        mean = self.predict(X)
        yv = as_values(y, mean.shape[0], "y")
        w = (
            np.ones_like(yv)
            if sample_weight is None
            else as_values(sample_weight, yv.shape[0], "sample_weight")
        )
        ss_res = float(np.sum(w * (yv - mean) ** 2))
        ss_tot = float(np.sum(w * (yv - np.average(yv, weights=w)) ** 2))
        if ss_tot == 0.0:
            return 1.0 if ss_res == 0.0 else 0.0
        return 1.0 - ss_res / ss_tot

    def connectivity(
        self, X: Any, threshold: float, return_grad: bool = False, spread: float | None = None
    ) -> Any:
        """Probability of connectivity lambda-bar = Q((threshold - mean) / std) (Eq. 7).

        With ``return_grad`` also its gradient ``(n, 2)`` per metre, zero at sample
        positions and at the base (where it does not exist, as in the paper), and zero
        where lambda-bar is exactly 0 or 1 in double precision (an enormous threshold).

        ``spread`` (dB, > 0) replaces the prediction's std by that fixed margin:
        Phi((mean - threshold) / spread), the predicted mean's connectivity, with gradient
        phi(z) grad_mean / spread (planning on the mean). None: Eq. (7).
        """
        k = self._fitted()
        t = finite(threshold, "threshold")
        s = 0.0 if spread is None else _spread(spread)
        lam, grad = k.connectivity(self._queries(X), t, bool(return_grad), s)
        if not return_grad:
            return lam
        grad = np.asarray(grad)
        flat = ~np.isfinite(grad).all(axis=1) & ((lam == 0.0) | (lam == 1.0))
        if flat.any():
            # Q(z) at |z| so large that phi(z) underflows: the exact gradient is 0, but
            # (threshold - mean) * grad_std overflows to inf and 0 * inf gives NaN.
            grad = grad.copy()
            grad[flat] = 0.0
        return lam, grad

    def predict_grid(self, grid: Grid) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Mean and std maps (dB) over a grid, each of shape ``grid.shape``."""
        mean, std = self.predict(grid.centers().reshape(-1, 2), return_std=True)
        return mean.reshape(grid.shape), std.reshape(grid.shape)

    def connectivity_grid(
        self, grid: Grid, threshold: float, return_grad: bool = False, spread: float | None = None
    ) -> Any:
        """lambda-bar over a grid, shape ``grid.shape`` (and its gradient, ``grid.shape + (2,)``);
        ``spread`` as in :meth:`connectivity`."""
        out = self.connectivity(grid.centers().reshape(-1, 2), threshold, return_grad, spread)
        if return_grad:
            return out[0].reshape(grid.shape), out[1].reshape(grid.shape + (2,))
        return out.reshape(grid.shape)

    def to_dataset(self, grid: Grid, threshold: float, *, crs: Any = None) -> Any:
        """The predicted maps over ``grid`` with the samples and the fit, as one CF-1.8
        xarray Dataset (what ``commfield fit`` writes to ``fit.nc``).

        Variables: ``mean`` and ``std`` (dB, Eq. 4) and ``lambda_bar`` (1, Eq. 7 at
        ``threshold``) on ``(x, y)``; the conditioning samples ``samples`` (m) and
        ``snr_db`` (dB). Attributes: the threshold, the base, the fitted parameters with
        their standard errors and the fit's log-likelihood. ``crs`` (anything pyproj
        reads: the frame the positions are in) adds a CF grid-mapping variable. Write it
        with :func:`commfield.files.write_netcdf` (atomic, CF-encoded).
        """
        import xarray as xr

        from .files import cf_dataset

        self._fitted()
        mean, std = self.predict_grid(grid)
        lam = self.connectivity_grid(grid, threshold)
        p = self.params_.to_dict()
        p.pop("trend", None)
        s = self._fit_settings
        attrs: dict[str, Any] = {
            "commfield_version": _core.__version__,
            "method": self.method,
            "threshold_db": float(threshold),
            "base": [float(v) for v in as_xy(self.base, "base")],
            "base_height": float(self.base_height),
            **{f"fit_{k}": v for k, v in p.items()},
        }
        if s.obstacles is not None:
            attrs.update(
                obstacles=1,
                covariates=",".join(s.covariates),
                frequency_hz=float(s.frequency),
                edge_method=s.edge_method,
                antenna_height=float(s.obstacles.antenna_height),
                **{f"fit_{k}": float(v) for k, v in zip(s.covariates, self.params_.trend)},
            )
        rep = getattr(self, "report_", None)
        if rep is not None:
            attrs.update(
                log_likelihood=rep.log_likelihood,
                converged=int(rep.converged),
                bounds_binding=",".join(rep.bounds_binding),
                **{f"stderr_{k}": v for k, v in rep.stderr.items()},
            )
        ds = xr.Dataset(
            {
                "mean": (
                    ("x", "y"),
                    mean,
                    {"long_name": "predicted SNR mean (Eq. 4)", "units": "dB"},
                ),
                "std": (
                    ("x", "y"),
                    std,
                    {"long_name": "predicted SNR standard deviation", "units": "dB"},
                ),
                "lambda_bar": (
                    ("x", "y"),
                    lam,
                    {"long_name": "probability of connectivity (Eq. 7)"},
                ),
                "samples": (("sample", "xy"), self.X_, {"units": "m"}),
                "snr_db": (("sample",), self.y_, {"units": "dB"}),
            },
            coords={"x": grid.x(), "y": grid.y(), "xy": ["x", "y"]},
            attrs=attrs,
        )
        return cf_dataset(ds, title="commfield channel fit", crs=crs, attrs=_DATASET_ATTRS)

    def log_likelihood(self, params: ChannelParams | None = None) -> float:
        """Gaussian log-likelihood of the conditioning samples at ``params`` (default: fitted).

        With ``solver_ == "sparse"`` it is the tapered likelihood (range ``taper_range_``);
        with ``"local"`` and more than ``fit_size`` samples, the likelihood of the strided
        subsample the fit used.
        """
        self._fitted()
        if params is not None and not isinstance(params, ChannelParams):
            raise ValueError(f"params must be a ChannelParams, got {type(params).__name__}")
        p = self.params_ if params is None else params
        if not isinstance(p, ChannelParams):
            raise ValueError(f"params must be a ChannelParams, got {type(p).__name__}")
        s = self._fit_settings
        X, y = self.X_, self.y_
        if self.solver_ == "sparse" and self.taper_range_ is not None:
            lik = _core.SparseLikelihood(X, y, self._core_base(s), self.taper_range_)
            return float(lik.full(p.to_core()))
        if self.solver_ != "dense" and X.shape[0] > s.fit_size:
            stride = -(-X.shape[0] // s.fit_size)
            X, y = X[::stride], y[::stride]
        if len(p.trend) != len(s.covariates):
            raise ValueError(
                f"params.trend has {len(p.trend)} coefficient(s) but the model has "
                f"{len(s.covariates)} covariate(s) {s.covariates}"
            )
        dense = _core.Likelihood(X, y, self._core_base(s), self._core_covariates(s))
        return float(dense.full(p.to_core())[0])

    def __repr__(self) -> str:
        fitted = f", params_={self.params_}" if hasattr(self, "params_") else ""
        return (
            f"ChannelModel(base={self.base}, base_height={self.base_height}, method={self.method!r}"
            f", solver={self.solver!r}{fitted})"
        )


#: What :meth:`ChannelModel.to_dataset` adds to the CF description of its variables.
_DATASET_ATTRS = {
    "lambda_bar": {"units": "1"},
    "samples": {"long_name": "positions of the SNR measurements"},
    "snr_db": {"long_name": "measured SNR"},
}

#: The most WLS distance bins (the binned pairs are counted in C++ ints; far beyond any use).
MAX_BINS = 10**6


def _optional_positive(v: Any, name: str) -> float | None:
    return None if v is None else positive(v, name)


def _check_bounds(bounds: Any) -> dict[str, tuple[float, float]]:
    """The MLE search box overrides, checked: ``{name: (lower, upper)}``, 0 < lower < upper."""
    if bounds is None:
        return {}
    if not isinstance(bounds, dict):
        raise ValueError(f"bounds must be a dict or None, got {type(bounds).__name__}")
    out = {}
    for k, v in bounds.items():
        if k not in ("zeta2", "beta", "omega2"):
            raise ValueError(f"unknown bound {k!r}; allowed: zeta2, beta, omega2")
        try:
            lo, hi = (finite(b, f"bounds[{k!r}]") for b in v)
        except (TypeError, ValueError):
            lo = hi = np.nan
        if not 0 < lo < hi < np.inf:
            raise ValueError(
                f"bounds[{k!r}] must be (lower, upper) with 0 < lower < upper, got {v!r}"
            )
        out[k] = (lo, hi)
    return out


def _check_covariates(names: Any) -> tuple[str, ...]:
    """Covariate names, checked: a non-empty sequence of distinct names from COVARIATES."""
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ValueError(
            f"covariates must be a sequence of names from {list(COVARIATES)}, got {names!r}"
        )
    out = tuple(names)
    if not out:
        raise ValueError(f"covariates must name at least one of {list(COVARIATES)}")
    for k, name in enumerate(out):
        if name not in COVARIATES:
            raise ValueError(
                f"unknown covariate {name!r} (covariates[{k}]); allowed: {', '.join(COVARIATES)}"
            )
        if name in out[:k]:
            raise ValueError(f"covariate {name!r} is given twice")
    return out


def _check_edge_method(v: Any) -> str:
    if v not in EDGE_METHODS:
        raise ValueError(f"unknown edge_method {v!r}; allowed: {', '.join(EDGE_METHODS)}")
    return str(v)


def _check_in_map(Q: NDArray[np.float64], s: _Settings, name: str) -> None:
    """With obstacles, every position must lie in the obstacle map's workspace."""
    if s.obstacles is None:
        return
    grid = s.obstacles.grid
    outside = ~grid.contains(Q)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"{name} row {k} = {Q[k].tolist()} lies outside the obstacle map's workspace "
            f"{grid.extent}: the obstacle covariates are defined only there"
        )


#: With obstacles, a fit or a conditioned model refuses samples of which more than this share
#: lie in obstacle cells (ChannelModel's notes), and warns for fewer.
MAX_OBSTACLE_SAMPLE_SHARE = 0.5


def _check_in_obstacles(X: NDArray[np.float64], s: _Settings, name: str) -> None:
    """With obstacles, samples in obstacle cells: a ValueError when more than half of them
    are (the raster is registered wrongly against the survey), an ObstacleSampleWarning for
    fewer; both with the counts and what to check."""
    if s.obstacles is None or X.shape[0] == 0:
        return
    obs = s.obstacles
    ij = obs.grid.cell_of(X)
    h = obs.heights[ij[:, 0], ij[:, 1]]
    inside = np.flatnonzero(h > 0.0)
    if inside.size == 0:
        return
    k, m, first = inside.size, X.shape[0], int(inside[0])
    where = (
        f"{k} of {m} samples ({100.0 * k / m:.0f} %) lie in obstacle cells (height > 0) of the "
        f"obstacle map; first: {name} row {first} = {X[first].tolist()} in cell "
        f"({int(ij[first, 0])}, {int(ij[first, 1])}) of height {float(h[first]):g} m"
    )
    check = (
        "check that the obstacle raster is registered against the survey (the same CRS, "
        f"origin and axis order: the map covers {obs.grid.extent}, the samples "
        f"[{X[:, 0].min():g}, {X[:, 0].max():g}] x [{X[:, 1].min():g}, {X[:, 1].max():g}])"
    )
    if k > MAX_OBSTACLE_SAMPLE_SHARE * m:
        raise ValueError(
            f"{where}: the raster is probably registered wrongly against the survey, and a "
            f"fit on it would be wrong; {check}"
        )
    warnings.warn(
        f"{where}: the obstacle covariates take them as inside the buildings (out of line of "
        f"sight); if they are not, {check}",
        ObstacleSampleWarning,
        stacklevel=4,
    )


def _check_not_at_base(Q: NDArray[np.float64], s: _Settings, name: str) -> None:
    """With the antenna at height 0 the path loss is log(0) at the base: refuse a point there."""
    if s.base_height != 0.0:
        return
    at = np.flatnonzero((Q[:, 0] == s.base[0]) & (Q[:, 1] == s.base[1]))
    if at.size:
        raise ValueError(
            f"{name} row {int(at[0])} is the base position {s.base} and base_height is 0: the "
            "path-loss trend -10 n_PL log10(distance) is undefined at distance 0; use a "
            "positive base_height or leave out that point"
        )


def _omega2_at_lower(params: ChannelParams, s: _Settings, method: str) -> bool:
    """Whether omega2 sits on the lower edge of its search range (not the upper one):
    WLS clips it to 0; for the MLE, nearer the lower bound than the upper one on a log
    scale (the default range is 1e-6 s2 .. 10 s2, s2 ~ zeta2 + omega2)."""
    if method == "wls":
        return True
    lo, hi = s.bounds.get("omega2", (1e-6, 10.0))
    scale = 1.0 if "omega2" in s.bounds else params.zeta2 + params.omega2
    return bool(params.omega2 < np.sqrt(lo * hi) * scale)


def _warn_bounds(rep: FitReport, method: str) -> None:
    """BoundWarning for the parameters on a bound, except omega2 at its lower bound."""
    shown = [b for b in rep.bounds_binding if not (b == "omega2" and rep.omega2_at_lower_bound)]
    if shown:
        warnings.warn(
            f"channel fit ({method}): {', '.join(shown)} at a bound of its search range "
            f"({rep.message.strip()})",
            BoundWarning,
            stacklevel=3,
        )


def _report(rep: Any, note: str, params: ChannelParams, s: _Settings) -> FitReport:
    """A compiled fit's report (``_core.FitReport``) as a :class:`FitReport`; ``note`` is
    appended to its message."""
    binding = tuple(rep.bounds_binding)
    return FitReport(
        method=rep.method,
        log_likelihood=float(rep.log_likelihood),
        n_evaluations=int(rep.n_evaluations),
        converged=bool(rep.converged),
        bounds_binding=binding,
        stderr=dict(zip(s.param_names, (float(x) for x in rep.stderr))),
        message=str(rep.message) + note,
        omega2_at_lower_bound="omega2" in binding and _omega2_at_lower(params, s, rep.method),
    )


def _spread(spread: Any) -> float:
    """A fixed spread of lambda-bar (dB): a finite number > 0."""
    if isinstance(spread, bool) or not isinstance(spread, (int, float, np.integer, np.floating)):
        raise ValueError(f"spread must be a number of dB > 0 (or None: Eq. 7), got {spread!r}")
    s = float(spread)
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError(f"spread must be a finite number of dB > 0 (or None: Eq. 7), got {s!r}")
    return s
