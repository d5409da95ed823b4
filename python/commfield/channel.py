"""The true channel on a grid: path loss + shadowing + multipath (the paper's Sec. II-A).

Shadowing is drawn exactly by circulant embedding (:mod:`commfield.shadowing`, whose
:func:`shadowing_field` and :func:`shadowing_fields` are re-exported here): the field's
covariance on the grid is exactly ``zeta2 * exp(-h / beta)``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validation import as_points, as_xy, finite, positive
from .grid import Grid
from .shadowing import shadowing_field, shadowing_fields

__all__ = [
    "MAX_HEIGHT",
    "MAX_VARIANCE",
    "ChannelParams",
    "ChannelTruth",
    "check_base_height",
    "path_loss",
    "shadowing_field",
    "shadowing_fields",
    "simulate_channel",
]

#: The highest antenna (m) taken: its square, in the 3-D distance, must stay finite.
MAX_HEIGHT = 1e150
#: The largest shadowing or multipath variance (dB^2) a channel is simulated with: its
#: exact draw (the circulant embedding's eigenvalues, zeta2 times the cells of the torus)
#: must stay finite.
MAX_VARIANCE = 1e200


def check_base_height(v: Any, name: str = "base_height") -> float:
    """Return the antenna height as a float in ``[0, MAX_HEIGHT]`` (a ValueError otherwise)."""
    h = positive(v, name, allow_zero=True)
    if h > MAX_HEIGHT:
        raise ValueError(
            f"{name} must be at most {MAX_HEIGHT:g} m (its square enters the 3-D distance "
            f"and must stay finite), got {v!r}"
        )
    return h


@dataclass(frozen=True)
class ChannelParams:
    """Channel parameters: Upsilon(q) = K_PL - 10 n_PL log10 ||q - q_b|| + Upsilon_SH + Upsilon_MP.

    Attributes
    ----------
    K_PL : float
        Path-loss intercept (dB).
    n_PL : float
        Path-loss exponent.
    zeta2 : float
        Shadowing variance (dB^2), > 0.
    beta : float
        Shadowing decorrelation distance (m), > 0.
    omega2 : float
        Multipath variance (dB^2), >= 0.
    trend : tuple of float
        Coefficients of the extra trend covariates (``ChannelModel(obstacles=...)``), in
        the order of the model's ``covariates``; empty (the default) for the paper's trend
        ``K_PL - 10 n_PL log10 d``.

    Notes
    -----
    The shadowing covariance is ``zeta2 * exp(-d / beta)`` with ``d`` the 3-D distance
    between two positions (at one antenna height, the horizontal distance): an exponential
    covariance of variance ``zeta2``, plus ``omega2`` on the diagonal (multipath, the
    nugget). ``beta`` is the e-folding length, which other libraries name differently:

    - GSTools ``Exponential(var=zeta2, len_scale=beta)``;
    - scikit-learn ``ConstantKernel(zeta2) * Matern(length_scale=beta, nu=0.5)``
      (+ ``WhiteKernel(omega2)``);
    - PyKrige ``variogram_model="exponential"`` with ``sill = zeta2``, ``nugget = omega2``
      and ``range = 3 * beta`` (PyKrige's range is the practical range, where the
      correlation has fallen to exp(-3) = 5 %).

    ``omega2 = 0`` (the paper's value) is the lower end of the multipath range; a fit that
    ends there records it (``FitReport.omega2_at_lower_bound``) without a warning.
    """

    K_PL: float = 60.0
    n_PL: float = 2.0
    zeta2: float = 20.0
    beta: float = 50.0
    omega2: float = 0.0
    trend: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("K_PL", "n_PL"):
            object.__setattr__(self, name, finite(getattr(self, name), name))
        if isinstance(self.trend, (str, bytes)) or not hasattr(self.trend, "__iter__"):
            raise ValueError(f"trend must be a sequence of numbers, got {self.trend!r}")
        trend = tuple(finite(v, f"trend[{k}]") for k, v in enumerate(self.trend))
        object.__setattr__(self, "trend", trend)
        object.__setattr__(self, "zeta2", positive(self.zeta2, "zeta2"))
        object.__setattr__(self, "beta", positive(self.beta, "beta"))
        object.__setattr__(self, "omega2", positive(self.omega2, "omega2", allow_zero=True))

    @classmethod
    def paper(cls) -> ChannelParams:
        """The paper's Sec. IV: K_PL = 60 dB, n_PL = 2, zeta2 = 20 dB^2, beta = 50 m, omega2 = 0."""
        return cls()

    def to_dict(self) -> dict[str, Any]:
        """The parameters by name; ``trend`` only when it is not empty."""
        d: dict[str, Any] = asdict(self)
        if not self.trend:
            del d["trend"]
        return d

    def to_core(self) -> _core.ChannelParams:
        """These parameters as the compiled core's ``ChannelParams``."""
        return _core.ChannelParams(
            self.K_PL, self.n_PL, self.zeta2, self.beta, self.omega2, list(self.trend)
        )

    @classmethod
    def from_core(cls, p: _core.ChannelParams) -> ChannelParams:
        """Parameters from the compiled core's ``ChannelParams`` (checked as any others)."""
        extra = tuple(float(v) for v in p.trend_extra)
        return cls(p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2, extra)

    # The former private names, kept for callers of older versions.
    _to_core = to_core
    _from_core = from_core


def path_loss(
    points: NDArray[np.float64], K_PL: float, n_PL: float, base: tuple[float, float], height: float
) -> NDArray[np.float64]:
    """K_PL - 10 n_PL log10 of the 3-D distance to the base antenna, in dB."""
    d2 = (points[..., 0] - base[0]) ** 2 + (points[..., 1] - base[1]) ** 2 + height**2
    return K_PL - 5.0 * n_PL * np.log10(d2)


class ChannelTruth:
    """A realisation of the true channel on a grid (returned by :func:`simulate_channel`).

    Attributes
    ----------
    snr_db : ndarray, shape ``grid.shape``
        Upsilon at each cell centre (dB).
    path_loss_db, shadowing_db, multipath_db : ndarray
        Its three components.
    """

    def __init__(
        self,
        grid: Grid,
        params: ChannelParams,
        base: tuple[float, float],
        base_height: float,
        path_loss_db: NDArray[np.float64],
        shadowing_db: NDArray[np.float64],
        multipath_db: NDArray[np.float64],
    ) -> None:
        self.grid = grid
        self.params = params
        self.base = base
        self.base_height = base_height
        self.path_loss_db = path_loss_db
        self.shadowing_db = shadowing_db
        self.multipath_db = multipath_db
        self.snr_db = path_loss_db + shadowing_db + multipath_db

    def connected(self, threshold: float) -> NDArray[np.bool_]:
        """Cells where a packet gets through: Upsilon >= threshold (Eq. 2)."""
        return self.snr_db >= finite(threshold, "threshold")

    def at(self, points: Any) -> NDArray[np.float64]:
        """True SNR (dB) at positions: the value of the cell containing each."""
        ij = self.grid.cell_of(points)
        return self.snr_db[ij[:, 0], ij[:, 1]]

    def sample(
        self,
        fraction: float | None = None,
        *,
        n: int | None = None,
        positions: Any = None,
        seed: int | np.random.Generator | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """SNR samples ``(X, y)``: at distinct random cells or at given positions.

        Give exactly one of ``fraction`` (share of the cells, the paper: 0.005), ``n``
        (number of cells) or ``positions`` (an ``(M, 2)`` array; each gets the value of
        its cell). Random cells are drawn without replacement and sampled at their
        centres.
        """
        given = [v is not None for v in (fraction, n, positions)]
        if sum(given) != 1:
            raise ValueError("give exactly one of fraction, n or positions")
        if positions is not None:
            X = as_points(positions, "positions")
            return X, self.at(X)
        total = self.grid.n_cells
        if fraction is not None:
            f = positive(fraction, "fraction")
            if f > 1:
                raise ValueError(f"fraction must be in (0, 1], got {fraction}")
            count = max(1, int(round(f * total)))
        else:
            wrong = f"n must be an integer in [1, {total}], got {n!r}"
            if isinstance(n, (bool, np.bool_)):  # True is no count
                raise ValueError(wrong)
            if not isinstance(n, (int, np.integer)) or not 1 <= n <= total:
                raise ValueError(wrong)
            count = int(n)
        rng = np.random.default_rng(seed)
        flat = np.sort(rng.choice(total, size=count, replace=False))
        X = self.grid.centers().reshape(-1, 2)[flat]
        return X, self.snr_db.reshape(-1)[flat].copy()


def simulate_channel(
    grid: Grid,
    params: ChannelParams,
    base: Any = (10.0, 10.0),
    base_height: float = 0.5,
    seed: int | np.random.Generator | None = None,
) -> ChannelTruth:
    """Draw a true channel on ``grid``: path loss + exact shadowing + i.i.d. multipath.

    Parameters
    ----------
    grid : Grid
    params : ChannelParams
    base : (float, float)
        Fusion-center position (m).
    base_height : float
        Antenna height (m); the path-loss distance is the 3-D one, so never zero.
    seed : int or numpy Generator
        Fixes the draw bit for bit.

    Raises
    ------
    ValueError
        For ``params.zeta2`` or ``params.omega2`` above ``MAX_VARIANCE`` (1e200 dB^2), and
        for a channel whose SNR would not be finite somewhere (a path loss beyond double
        range: ``K_PL`` and ``n_PL`` name it): never a map holding inf or NaN.
    """
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a commfield.Grid, got {type(grid).__name__}")
    if not isinstance(params, ChannelParams):
        raise ValueError(f"params must be a commfield.ChannelParams, got {type(params).__name__}")
    b = as_xy(base, "base")
    h = check_base_height(base_height)
    if h == 0 and grid.contains(np.array([b]))[0]:
        # Distance 0 at the base cell would put the path loss at infinity.
        raise ValueError("base_height must be positive when the base lies inside the workspace")
    for name in ("zeta2", "omega2"):
        v = getattr(params, name)
        if v > MAX_VARIANCE:
            raise ValueError(
                f"{name} must be at most {MAX_VARIANCE:g} dB^2 to simulate a channel (its draw "
                f"must stay finite); allowed: {'(0' if name == 'zeta2' else '[0'}, "
                f"{MAX_VARIANCE:g}], got {v!r}"
            )
    rng = np.random.default_rng(seed)
    with np.errstate(over="ignore", invalid="ignore"):
        pl = path_loss(grid.centers(), params.K_PL, params.n_PL, b, h)
    sh = shadowing_field(grid, params.zeta2, params.beta, rng)
    mp = (
        np.sqrt(params.omega2) * rng.standard_normal(grid.shape)
        if params.omega2 > 0
        else np.zeros(grid.shape)
    )
    with np.errstate(over="ignore", invalid="ignore"):
        snr = pl + sh + mp
    if not np.isfinite(snr).all():
        i, j = (int(v) for v in np.argwhere(~np.isfinite(snr))[0])
        raise ValueError(
            f"the simulated SNR is not finite at cell ({i}, {j}) (path loss {pl[i, j]:g}, "
            f"shadowing {sh[i, j]:g}, multipath {mp[i, j]:g} dB): K_PL = {params.K_PL:g}, "
            f"n_PL = {params.n_PL:g}, zeta2 = {params.zeta2:g}, omega2 = {params.omega2:g} "
            "are beyond double range; allowed: parameters whose path loss "
            "K_PL - 10 n_PL log10(d) and sum with the draws are finite numbers of dB"
        )
    return ChannelTruth(grid, params, b, h, pl, sh, mp)
