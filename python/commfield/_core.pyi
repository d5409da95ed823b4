"""
commfield's compiled numeric core (private: import commfield instead)
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import typing
__all__: list[str] = ['Base', 'ChannelParams', 'ControllerConfig', 'CovarianceBounds', 'EVENT_KINDS', 'EdgeMethod', 'FitReport', 'FitResult', 'Grid', 'Kriging', 'LearningConfig', 'Likelihood', 'LinkConfig', 'LocalKriging', 'Mission', 'MissionConfig', 'MleOptions', 'Mode', 'ObstacleCovariates', 'Obstacles', 'RunConfig', 'SensingConfig', 'SparseFitResult', 'SparseLikelihood', 'SparseMleOptions', 'TrendCovariates', 'WlsOptions', 'blocked_cells', 'covariate_names', 'distance_field', 'find_destination', 'fit_mle', 'fit_mle_sparse', 'fit_wls', 'inflate_obstacles', 'knife_edge_loss_db', 'profile_diffraction_db', 'segment_free', 'sensed_psi', 'shortest_path', 'suggest_taper_range', 'wendland_taper']
class Grid:
    """
    Axis-aligned rectangle of square cells
    """
    def __init__(self, x0: typing.SupportsFloat | typing.SupportsIndex, y0: typing.SupportsFloat | typing.SupportsIndex, cell: typing.SupportsFloat | typing.SupportsIndex, nx: typing.SupportsInt | typing.SupportsIndex, ny: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def cell_of(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.int32], "[m, 2]"]:
        """
        Cell (i, j) containing each point, (n, 2) int; ValueError outside the workspace
        """
    def centers(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]:
        """
        All cell centres, (nx * ny, 2), row k = i * ny + j
        """
    @property
    def cell(self) -> float:
        ...
    @property
    def nx(self) -> int:
        ...
    @property
    def ny(self) -> int:
        ...
    @property
    def x0(self) -> float:
        ...
    @property
    def y0(self) -> float:
        ...
class ChannelParams:
    """
    Channel parameters (dB, dB^2, m)
    """
    def __init__(self, K_PL: typing.SupportsFloat | typing.SupportsIndex, n_PL: typing.SupportsFloat | typing.SupportsIndex, zeta2: typing.SupportsFloat | typing.SupportsIndex, beta: typing.SupportsFloat | typing.SupportsIndex, omega2: typing.SupportsFloat | typing.SupportsIndex, trend_extra: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex] = []) -> None:
        ...
    @property
    def K_PL(self) -> float:
        ...
    @property
    def beta(self) -> float:
        ...
    @property
    def n_PL(self) -> float:
        ...
    @property
    def omega2(self) -> float:
        ...
    @property
    def trend_extra(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        coefficients of the extra trend covariates (empty: the paper's trend)
        """
    @property
    def zeta2(self) -> float:
        ...
class Base:
    """
    The fusion center: horizontal position and antenna height (m)
    """
    def __init__(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, height: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def height(self) -> float:
        ...
    @property
    def x(self) -> float:
        ...
    @property
    def y(self) -> float:
        ...
class EdgeMethod:
    """
    How the edges of a profile combine into one loss
    
    Members:
    
      single
    
      deygout
    """
    __members__: typing.ClassVar[dict[str, EdgeMethod]]
    deygout: typing.ClassVar[EdgeMethod]
    single: typing.ClassVar[EdgeMethod]
    @typing.overload
    def __eq__(self, other: EdgeMethod) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: EdgeMethod) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Obstacles:
    """
    Obstacle tops on the grid and the paths over them
    """
    def __init__(self, grid: Grid, heights: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"], antenna_height: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def check_base(self, base_x: typing.SupportsFloat | typing.SupportsIndex, base_y: typing.SupportsFloat | typing.SupportsIndex, base_height: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def geometry_at(self, points: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], base_x: typing.SupportsFloat | typing.SupportsIndex, base_y: typing.SupportsFloat | typing.SupportsIndex, base_height: typing.SupportsFloat | typing.SupportsIndex, frequency: typing.SupportsFloat | typing.SupportsIndex, method: EdgeMethod) -> tuple:
        """
        (los, obstructed_length, crossings, diffraction_db) at each row of points
        """
    def geometry_map(self, base_x: typing.SupportsFloat | typing.SupportsIndex, base_y: typing.SupportsFloat | typing.SupportsIndex, base_height: typing.SupportsFloat | typing.SupportsIndex, frequency: typing.SupportsFloat | typing.SupportsIndex, method: EdgeMethod) -> tuple:
        """
        (los, obstructed_length, crossings, diffraction_db) per cell, flat index i * ny + j
        """
    def profile(self, base_x: typing.SupportsFloat | typing.SupportsIndex, base_y: typing.SupportsFloat | typing.SupportsIndex, base_height: typing.SupportsFloat | typing.SupportsIndex, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]:
        """
        Diffraction profile of one path: rows (s, top height), metres
        """
    def profile_height(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        Bilinear interpolation of the cell-centre tops at (x, y)
        """
    @property
    def antenna_height(self) -> float:
        ...
    @property
    def heights(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        ...
class TrendCovariates:
    """
    Extra columns g_1(q) .. g_k(q) of the trend G(q) theta
    """
    def gradients(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]]:
        """
        (d/dx, d/dy), each (n, k), per metre
        """
    def values(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        (n, k): each covariate at each row of Q
        """
    @property
    def names(self) -> list[str]:
        ...
    @property
    def size(self) -> int:
        ...
class ObstacleCovariates(TrendCovariates):
    """
    Trend covariates from the path geometry over obstacles
    """
    def __init__(self, obstacles: Obstacles, base: Base, frequency: typing.SupportsFloat | typing.SupportsIndex, method: EdgeMethod, kinds: collections.abc.Sequence[str]) -> None:
        ...
class Kriging:
    """
    Eq. (4) prediction conditioned on SNR samples
    """
    def __init__(self, X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], params: ChannelParams, base: Base, covariates: TrendCovariates | None = None) -> None:
        ...
    def connectivity(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], threshold: typing.SupportsFloat | typing.SupportsIndex, with_grad: bool, spread: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]]:
        """
        (lambda_bar, grad) of Eq. (7); grad is zero when with_grad is false; spread > 0 (dB): Phi((mean - threshold) / spread) instead of the prediction's std
        """
    def predict(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (mean, variance) at each row of Q
        """
    def predict_grad(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]]:
        """
        (mean, std, grad_mean, grad_std, singular) at each row of Q
        """
    @property
    def size(self) -> int:
        ...
class LocalKriging:
    """
    Eq. (4) prediction from the k nearest samples of each query
    """
    def __init__(self, X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], params: ChannelParams, base: Base, k: typing.SupportsInt | typing.SupportsIndex, covariates: TrendCovariates | None = None) -> None:
        ...
    def connectivity(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], threshold: typing.SupportsFloat | typing.SupportsIndex, with_grad: bool, spread: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]]:
        """
        (lambda_bar, grad) of Eq. (7); grad is zero when with_grad is false; spread > 0 (dB): Phi((mean - threshold) / spread) instead of the prediction's std
        """
    def predict(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (mean, variance) at each row of Q
        """
    def predict_grad(self, Q: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"]) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]]:
        """
        (mean, std, grad_mean, grad_std, singular) at each row of Q
        """
    @property
    def last_factorizations(self) -> int:
        ...
    @property
    def neighbours(self) -> int:
        ...
    @property
    def size(self) -> int:
        ...
class Likelihood:
    """
    Gaussian log-likelihood of SNR samples
    """
    def __init__(self, X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], base: Base, covariates: TrendCovariates | None = None) -> None:
        ...
    def concentrated(self, eta: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"], order: typing.SupportsInt | typing.SupportsIndex = 2) -> dict:
        """
        zeta2 and the trend profiled out at eta = log(beta, omega2 / zeta2): dict of log_likelihood, zeta2, trend, gradient and hessian in eta (order >= 1, 2), information of full at the profiled point (order 2)
        """
    def full(self, params: ChannelParams) -> tuple[float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (loglik, grad in K_PL, n_PL, c..., zeta2, beta, omega2)
        """
    def observed_information(self, params: ChannelParams) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        minus the Hessian of full in (K_PL, n_PL, c..., zeta2, beta, omega2)
        """
    def profiled(self, theta: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> tuple[float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (loglik, grad, trend (K_PL, n_PL, c...)) at theta = log(zeta2, beta, omega2)
        """
    @property
    def gamma(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        the trend's columns at the samples
        """
    @property
    def trend_size(self) -> int:
        """
        2 + k
        """
class SparseLikelihood:
    """
    Gaussian log-likelihood with a tapered sparse covariance (CHOLMOD)
    """
    def __init__(self, X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], base: Base, taper_range: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def full(self, params: ChannelParams) -> float:
        """
        log-likelihood at all five parameters
        """
    def profiled(self, theta: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> tuple[float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 2]"]]:
        """
        (loglik, trend, trend covariance) at theta = log(zeta2, beta, omega2)
        """
    @property
    def factor_nnz(self) -> int:
        ...
    @property
    def nnz(self) -> int:
        ...
    @property
    def size(self) -> int:
        ...
    @property
    def taper_range(self) -> float:
        ...
class CovarianceBounds:
    """
    Search box of (zeta2, beta, omega2); a NaN or non-positive entry: from the data
    """
    fields: typing.ClassVar[tuple] = ('lower', 'upper')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    @property
    def lower(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @lower.setter
    def lower(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def upper(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        ...
    @upper.setter
    def upper(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
class MleOptions:
    """
    Options of fit_mle
    """
    fields: typing.ClassVar[tuple] = ('n_starts', 'screen_starts', 'max_evaluations', 'xtol_rel', 'bounds', 'start')
    bounds: CovarianceBounds
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    @property
    def max_evaluations(self) -> int:
        """
        per local optimisation
        """
    @max_evaluations.setter
    def max_evaluations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def n_starts(self) -> int:
        """
        starting points (the WLS estimate is one)
        """
    @n_starts.setter
    def n_starts(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def screen_starts(self) -> bool:
        """
        run the starts beyond the first only where they pay (see fit_mle)
        """
    @screen_starts.setter
    def screen_starts(self, arg0: bool) -> None:
        ...
    @property
    def start(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        a warm start (zeta2, beta, omega2) tried first; NaN: none
        """
    @start.setter
    def start(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def xtol_rel(self) -> float:
        ...
    @xtol_rel.setter
    def xtol_rel(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class WlsOptions:
    """
    Options of fit_wls
    """
    fields: typing.ClassVar[tuple] = ('n_bins', 'max_distance', 'min_pairs')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    @property
    def max_distance(self) -> float:
        """
        largest lag (m); <= 0: half the largest sample distance
        """
    @max_distance.setter
    def max_distance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def min_pairs(self) -> int:
        """
        bins with fewer pairs are skipped
        """
    @min_pairs.setter
    def min_pairs(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def n_bins(self) -> int:
        """
        distance bins
        """
    @n_bins.setter
    def n_bins(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class SparseMleOptions:
    """
    Options of fit_mle_sparse
    """
    fields: typing.ClassVar[tuple] = ('taper_range', 'taper_neighbours', 'explore_size', 'n_starts', 'max_evaluations', 'xtol_rel', 'bounds')
    bounds: CovarianceBounds
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    @property
    def explore_size(self) -> int:
        """
        samples of the dense start's strided subsample
        """
    @explore_size.setter
    def explore_size(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def max_evaluations(self) -> int:
        ...
    @max_evaluations.setter
    def max_evaluations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def n_starts(self) -> int:
        ...
    @n_starts.setter
    def n_starts(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def taper_neighbours(self) -> int:
        ...
    @taper_neighbours.setter
    def taper_neighbours(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def taper_range(self) -> float:
        """
        taper range (m); <= 0: from the data
        """
    @taper_range.setter
    def taper_range(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def xtol_rel(self) -> float:
        ...
    @xtol_rel.setter
    def xtol_rel(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class FitReport:
    """
    What a fit did
    """
    @property
    def bounds_binding(self) -> list[str]:
        """
        names of the parameters at a bound
        """
    @property
    def converged(self) -> bool:
        ...
    @property
    def log_likelihood(self) -> float:
        ...
    @property
    def message(self) -> str:
        ...
    @property
    def method(self) -> str:
        ...
    @property
    def n_evaluations(self) -> int:
        ...
    @property
    def stderr(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]:
        """
        standard errors of (K_PL, n_PL, c..., zeta2, beta, omega2); NaN: not available
        """
class FitResult:
    """
    A fit's parameters and report
    """
    @property
    def params(self) -> ChannelParams:
        ...
    @property
    def report(self) -> FitReport:
        ...
class SparseFitResult(FitResult):
    """
    A tapered fit and its taper
    """
    @property
    def factor_nnz(self) -> int:
        """
        entries of its Cholesky factor
        """
    @property
    def nnz(self) -> int:
        """
        stored entries of the lower triangle of U
        """
    @property
    def start_beta(self) -> float:
        """
        beta of the dense subsample MLE the search started from
        """
    @property
    def taper_range(self) -> float:
        """
        theta (m)
        """
class RunConfig:
    """
    The run: step, length and history period
    """
    fields: typing.ClassVar[tuple] = ('dt', 'n_steps', 'record_every', 'stop_when_done')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def dt(self) -> float:
        """
        step (s) > 0
        """
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def n_steps(self) -> int:
        """
        steps >= 1; T = n_steps * dt
        """
    @n_steps.setter
    def n_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def record_every(self) -> int:
        """
        history period (steps) >= 1
        """
    @record_every.setter
    def record_every(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def stop_when_done(self) -> bool:
        """
        end early once every robot is done (connected region explored) and stopped
        """
    @stop_when_done.setter
    def stop_when_done(self, arg0: bool) -> None:
        ...
class SensingConfig:
    """
    Psi and the filters' prior P0
    """
    fields: typing.ClassVar[tuple] = ('P0', 'alpha', 'dmax', 'psi_table', 'dpsi_table', 'occlusion')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def P0(self) -> float:
        """
        initial error variance > 0
        """
    @P0.setter
    def P0(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def alpha(self) -> float:
        """
        quartic Psi's alpha > 0
        """
    @alpha.setter
    def alpha(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def dmax(self) -> float:
        """
        sensing radius (m) > 0
        """
    @dmax.setter
    def dmax(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def dpsi_table(self) -> list[float]:
        """
        Psi' on the same distances
        """
    @dpsi_table.setter
    def dpsi_table(self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
    @property
    def occlusion(self) -> bool:
        """
        with obstacles: cells a robot cannot see (blocked cells and cells behind them) are not sensed; no effect without obstacles
        """
    @occlusion.setter
    def occlusion(self, arg0: bool) -> None:
        ...
    @property
    def psi_table(self) -> list[float]:
        """
        Psi on d = 0..dmax, uniform (replaces the quartic when non-empty)
        """
    @psi_table.setter
    def psi_table(self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
class ControllerConfig:
    """
    The controller (Eqs. 8, 9, 12, 13) and its events
    """
    fields: typing.ClassVar[tuple] = ('Pbar', 'kappa1', 'kappa2', 'rho', 'eps1', 'varsigma', 'speed_limit', 'accel_limit', 'connected_level', 'arrive_tol', 'mode2_exit_on_gradient', 'wait_check_steps')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def Pbar(self) -> float:
        """
        Phi's threshold > 0
        """
    @Pbar.setter
    def Pbar(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def accel_limit(self) -> float:
        """
        the speed rises by at most this per second (m/s^2), 0: none
        """
    @accel_limit.setter
    def accel_limit(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def arrive_tol(self) -> float:
        """
        mode-2 arrival distance (m) > 0
        """
    @arrive_tol.setter
    def arrive_tol(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def connected_level(self) -> float:
        """
        predicted connected region lambda_bar >= this, in (0, 1]
        """
    @connected_level.setter
    def connected_level(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def eps1(self) -> float:
        """
        stall threshold on ||f|| >= 0
        """
    @eps1.setter
    def eps1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def kappa1(self) -> float:
        """
        mode-1 speed (m/s) > 0
        """
    @kappa1.setter
    def kappa1(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def kappa2(self) -> float:
        """
        mode-2 gain (1/s) > 0
        """
    @kappa2.setter
    def kappa2(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mode2_exit_on_gradient(self) -> bool:
        """
        raise 'gradient' in mode 2 once ||f|| >= eps1 (the paper's literal rule)
        """
    @mode2_exit_on_gradient.setter
    def mode2_exit_on_gradient(self, arg0: bool) -> None:
        ...
    @property
    def rho(self) -> float:
        """
        weight of grad(lambda_bar) >= 0
        """
    @rho.setter
    def rho(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def speed_limit(self) -> float:
        """
        speed limit in every mode (m/s), <= 0: none
        """
    @speed_limit.setter
    def speed_limit(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def varsigma(self) -> float:
        """
        Eq. (12) distance weight (1/m) > 0
        """
    @varsigma.setter
    def varsigma(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def wait_check_steps(self) -> int:
        """
        'wait_check' period in mode 3 (steps) >= 1
        """
    @wait_check_steps.setter
    def wait_check_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class LinkConfig:
    """
    Robot-robot links
    """
    fields: typing.ClassVar[tuple] = ('kind', 'radius', 'K', 'n', 'sigma', 'threshold')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def K(self) -> float:
        """
        fading link K (dB)
        """
    @K.setter
    def K(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def kind(self) -> str:
        """
        'always', 'never', 'disk' or 'fading'
        """
    @kind.setter
    def kind(self, arg0: str) -> None:
        ...
    @property
    def n(self) -> float:
        """
        fading link path-loss exponent >= 0
        """
    @n.setter
    def n(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def radius(self) -> float:
        """
        disk link radius (m) > 0
        """
    @radius.setter
    def radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def sigma(self) -> float:
        """
        fading draw std (dB) >= 0
        """
    @sigma.setter
    def sigma(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def threshold(self) -> float:
        """
        fading link threshold (dB)
        """
    @threshold.setter
    def threshold(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class LearningConfig:
    """
    The robots' SNR measurements
    """
    fields: typing.ClassVar[tuple] = ('measure_snr', 'sample_event_count')
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def measure_snr(self) -> bool:
        """
        robots keep the SNR of every cell they measure or receive over a link
        """
    @measure_snr.setter
    def measure_snr(self, arg0: bool) -> None:
        ...
    @property
    def sample_event_count(self) -> int:
        """
        raise 'samples' when a robot holds this many untaken cells (0: never)
        """
    @sample_event_count.setter
    def sample_event_count(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class MissionConfig:
    """
    Every parameter of a mission kernel (m, s, dB) by section; MissionConfig(**fields) also takes the sections' flat names (kappa1, link_radius, psi_alpha, ...), as do its attributes
    """
    fields: typing.ClassVar[tuple] = ('n_robots', 'seed', 'run', 'sensing', 'controller', 'links', 'learning', 'blocked', 'footprint')
    controller: ControllerConfig
    learning: LearningConfig
    links: LinkConfig
    run: RunConfig
    sensing: SensingConfig
    def __getattr__(self, name: str) -> typing.Any:
        """
        A section's field by its flat name
        """
    def __init__(self, **kwargs) -> None:
        """
        Defaults, then the given fields (keywords)
        """
    def __repr__(self) -> str:
        ...
    def __setattr__(self, name: str, value: typing.Any) -> None:
        """
        A field, or a section's field by its flat name
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field
        """
    @property
    def blocked(self) -> typing.Any:
        """
        cells no robot may enter, (nx, ny) bool, or None (no obstacles)
        """
    @blocked.setter
    def blocked(self, arg1: typing.Any) -> None:
        ...
    @property
    def footprint(self) -> float:
        """
        footprint radius (m) the blocked mask was inflated by, >= 0
        """
    @footprint.setter
    def footprint(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def n_robots(self) -> int:
        """
        number of robots N >= 1
        """
    @n_robots.setter
    def n_robots(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def seed(self) -> int:
        """
        seed of the one generator (uint64)
        """
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Mode(enum.IntEnum):
    """
    Robot modes of the switching strategy (Sec. III-B, Fig. 2), as the kernel numbers them
    """
    GOTO = 2
    GRADIENT = 1
    STOPPED = 0
    WAIT = 3
    @classmethod
    def __new__(cls, value):
        ...
    def __format__(self, format_spec):
        ...
class Mission:
    """
    The mission kernel: fusion-center filter, local assessments, links, controller and motion, advanced until an event
    """
    def P(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Fusion-center error variance, (nx, ny)
        """
    def P_local(self, k: typing.SupportsInt | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Robot k's assessment P_k, (nx, ny)
        """
    def __init__(self, grid: typing.Any, config: MissionConfig) -> None:
        ...
    def advance(self, max_steps: typing.SupportsInt | typing.SupportsIndex) -> list:
        """
        Run steps until one raises events (returned as [(robot, kind)], kind one of EVENT_KINDS: 'stalled', 'arrived', 'gradient', 'wait_check', 'samples', 'end'; robot -1 for 'end') or max_steps ran ([]). The GIL is released while the steps run and taken back about every 50 ms to run Python's signal handlers: Ctrl-C raises KeyboardInterrupt after whole steps (the mission may be advanced again)
        """
    def blocked(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex) -> bool:
        """
        Whether cell (i, j) is blocked (False without obstacles)
        """
    def control(self, k: typing.SupportsInt | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        f of Eq. (9) at robot k's position, (2,)
        """
    def controller_terms(self, k: typing.SupportsInt | typing.SupportsIndex, xi: typing.Any) -> tuple[float, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]]:
        """
        (A, B (2,)): the disk sums of Eq. (9) for P_k at xi
        """
    def delivered_counts(self) -> numpy.typing.NDArray[numpy.int64]:
        ...
    def destinations(self, robots: collections.abc.Sequence[typing.SupportsInt | typing.SupportsIndex], exclude: typing.Any = None, min_distance: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, 1]"]]:
        """
        (targets (n, 2), found (n,)): Eq. (12) for each listed robot; exclude: None or one (nx, ny) bool mask (or None) per listed robot of cells it may not go to; cells nearer than min_distance (m) to the robot are not candidates either. found is False (and the target the robot's position) when no cell with P_l > Pbar is left. With obstacles psi(d) takes the shortest free path length; with run.stop_when_done a robot whose predicted connected region is explored is done: found False and the target where it should hold (see done())
        """
    def done(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        (N,) bool: robots done (stop_when_done: their predicted connected region explored)
        """
    def done_time(self) -> list[float]:
        """
        (N,) the time each robot became done (NaN: not done)
        """
    def ended_early(self) -> bool:
        """
        Whether the mission ended before n_steps (stop_when_done)
        """
    def history(self) -> dict:
        """
        time (T,), position (T, N, 2), mode (T, N), delivered (T, N), mean_P (T,), mean_P_connected (T,), mean_P_free (T,; NaN without set_free_cells)
        """
    def lambda_at(self, points: typing.Any, robot: typing.SupportsInt | typing.SupportsIndex = 0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]]:
        """
        (lam (n,), grad (n, 2)): the lambda_bar and gradient robot `robot`'s controller reads at the points (interpolated from its map, or exact from its channel model)
        """
    def lambda_eval(self, k: typing.SupportsInt | typing.SupportsIndex) -> str:
        """
        How robot k's controller evaluates lambda_bar now: 'exact' (a channel model at its position) or 'interpolated' (the map of set_connectivity)
        """
    def links(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        (N, N) bool: which robots were linked in the last step (symmetric, diagonal true)
        """
    def modes(self) -> numpy.typing.NDArray[numpy.int64]:
        ...
    def positions(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]:
        ...
    def s_hat(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        Fusion-center estimate, (nx, ny)
        """
    def senses(self, k: typing.SupportsInt | typing.SupportsIndex, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        """
        Whether robot k, where it stands, senses the cell holding (x, y): Psi > 0 there (its centre strictly within dmax and, with obstacles and sensing.occlusion, in view)
        """
    def set_connectivity(self, lambda_bar: typing.Any, grad_x: typing.Any, grad_y: typing.Any, robot: typing.SupportsInt | typing.SupportsIndex | None = None) -> None:
        """
        The planner's lambda_bar and its gradient at cell centres, each (nx, ny), for every robot (robot=None) or for one robot's own model: the destination search (Eq. 12) reads it, and the controller (Eq. 9) interpolates it at the robot's position (this call undoes set_connectivity_model for those robots)
        """
    def set_connectivity_model(self, model: typing.Any, threshold: typing.SupportsFloat | typing.SupportsIndex, robot: typing.SupportsInt | typing.SupportsIndex | None = None, spread: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        """
        The controller (Eq. 9) of every robot (robot=None) or of one robot evaluates lambda_bar and its gradient with this channel model (a fitted ChannelModel, or a _core.Kriging / LocalKriging) at the robot's exact position, for the SNR threshold (dB), from now on (spread > 0 dB: Phi((mean - threshold) / spread), the predicted mean's connectivity); the destination search (Eq. 12) keeps the map of set_connectivity, and set_connectivity makes that map the controller's source again
        """
    def set_field(self, s: typing.Any) -> None:
        """
        The true field s(q), (nx, ny)
        """
    def set_free_cells(self, free: typing.Any) -> None:
        """
        The free cells (no obstacle), (nx, ny) bool: the history's mean_P_free is the mean of P over them from the next recorded row on (NaN before and without this call)
        """
    def set_link_obstacles(self, obstacles: Obstacles, frequency: typing.SupportsFloat | typing.SupportsIndex = 2400000000.0, method: EdgeMethod = ...) -> None:
        """
        The robot-robot links see these obstacles (a _core.Obstacles on the mission's grid) from the next step on: disk links need line of sight, fading links lose the knife-edge diffraction loss at this frequency (Hz) over the path between the robots
        """
    def set_robot(self, k: typing.SupportsInt | typing.SupportsIndex, mode: typing.SupportsInt | typing.SupportsIndex, target: typing.Any) -> None:
        """
        One robot's mode and target (2,)
        """
    def set_robots(self, positions: typing.Any, modes: typing.Any, targets: typing.Any) -> None:
        """
        Positions (N, 2), modes (N,) in 0..3, targets (N, 2)
        """
    def set_snr(self, snr_db: typing.Any, threshold: typing.SupportsFloat | typing.SupportsIndex) -> None:
        """
        True SNR map (dB), (nx, ny); delivered iff snr_db at the robot's cell >= threshold
        """
    def step(self) -> int:
        ...
    def take_measurements(self, k: typing.SupportsInt | typing.SupportsIndex) -> tuple[numpy.typing.NDArray[numpy.int64], typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"]]:
        """
        (cells (m, 2) int64 [i, j], snr_db (m,)): the cells robot k measured or received over a link since the last call, each once per mission (needs measure_snr)
        """
    def targets(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"]:
        ...
    def time(self) -> float:
        ...
    @property
    def config(self) -> MissionConfig:
        ...
    @property
    def grid(self) -> Grid:
        ...
def blocked_cells(grid: Grid, heights: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]", "flags.c_contiguous"], robot_height: typing.SupportsFloat | typing.SupportsIndex, radius: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, n]"]:
    """
    (nx, ny) bool: cells with a top above robot_height, inflated by radius (m)
    """
def covariate_names() -> list[str]:
    """
    Every trend covariate ObstacleCovariates knows
    """
def distance_field(grid: Grid, blocked: typing.Any, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex, offset: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"], numpy.typing.NDArray[numpy.int64]]:
    """
    (distance (nx, ny) m, +inf where unreachable; next (nx, ny) int64 flat index of the cell one edge nearer the source, -1 at the source and where unreachable): 8-connected Dijkstra from free cell (i, j), no corner cutting
    """
def find_destination(grid: typing.Any, info: typing.Any, Pbar: typing.SupportsFloat | typing.SupportsIndex, lambda_bar: typing.Any, varsigma: typing.SupportsFloat | typing.SupportsIndex, xi: typing.Any, exclude: typing.Any = None, min_distance: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"], bool]:
    """
    (q (2,), found): Eq. (12) from a local assessment's information map info = 1/P_l, as Mission.destinations searches it for one robot
    """
def fit_mle(X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], base: Base, options: MleOptions = ..., covariates: TrendCovariates | None = None) -> FitResult:
    """
    Maximum-likelihood channel fit (Eq. 4's parameters, trend by GLS)
    """
def fit_mle_sparse(X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], base: Base, options: SparseMleOptions = ...) -> SparseFitResult:
    """
    Maximum tapered-likelihood channel fit
    """
def fit_wls(X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], y: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 1]"], base: Base, options: WlsOptions = ..., covariates: TrendCovariates | None = None) -> FitResult:
    """
    The authors' weighted least-squares channel fit
    """
def inflate_obstacles(grid: Grid, obstacle: typing.Any, radius: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.bool], "[m, n]"]:
    """
    (nx, ny) bool: cells whose centre is nearer than radius (m) to an obstacle cell's square
    """
def knife_edge_loss_db(nu: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> typing.Any:
    """
    J(nu) of ITU-R P.526 Eq. (31) in dB, 0 below its zero nu = -0.78062
    """
def profile_diffraction_db(s: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], heights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[m, 1]"], z_tx: typing.SupportsFloat | typing.SupportsIndex, z_rx: typing.SupportsFloat | typing.SupportsIndex, distance: typing.SupportsFloat | typing.SupportsIndex, wavelength: typing.SupportsFloat | typing.SupportsIndex, method: EdgeMethod) -> float:
    """
    Diffraction loss (dB) over a profile of tops (s, height) between two antennas
    """
def segment_free(grid: Grid, blocked: typing.Any, a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"], b: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]) -> bool:
    """
    Whether the segment a -> b crosses only free cells
    """
def sensed_psi(grid: Grid, sensing: SensingConfig, xi: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"], blocked: typing.Any = None) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
    """
    (nx, ny) Psi of each cell for a robot at xi, as the mission's sensing disk holds it: 0 beyond dmax and, with blocked given and sensing.occlusion, 0 at the cells the robot cannot see (blocked cells and cells behind them)
    """
def shortest_path(grid: Grid, blocked: typing.Any, si: typing.SupportsInt | typing.SupportsIndex, sj: typing.SupportsInt | typing.SupportsIndex, gi: typing.SupportsInt | typing.SupportsIndex, gj: typing.SupportsInt | typing.SupportsIndex) -> tuple[typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]"], float]:
    """
    (points (m, 2) cell centres source .. goal, length m): a shortest free path; (0, 2) and inf when the goal is unreachable
    """
def suggest_taper_range(X: typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, 2]", "flags.c_contiguous"], n_neighbours: typing.SupportsInt | typing.SupportsIndex) -> float:
    """
    Median distance from a sample to its n-th nearest other sample (m)
    """
def wendland_taper(h: typing.SupportsFloat | typing.SupportsIndex, theta: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    Wendland's taper (1 - h/theta)_+^4 (1 + 4 h/theta)
    """
EVENT_KINDS: tuple = ('stalled', 'arrived', 'gradient', 'wait_check', 'samples', 'end')
__version__: str = '0.1.0'
