"""Baseline planners to compare the paper's strategy against (registered by name).

Importing this module registers, with :func:`commfield.registry.register_strategy`:

``"lawnmower"`` (:class:`Lawnmower`)
    Boustrophedon over the whole workspace: the workspace is cut into one vertical strip
    per robot, and each robot sweeps its strip in lanes parallel to y, ``spacing`` apart.
``"lawnmower_connected"`` (:class:`ConnectedLawnmower`)
    The same, restricted to the *predicted* connected region lambda-bar >= 0.5 (the
    channel model's map, Eq. 7): each lane is clipped to the stretches where its band
    (the cells within ``spacing / 2`` of the lane) holds a predicted-connected cell, and
    the disconnected gaps are crossed straight, without sweeping them. The strips split
    the predicted region into equal areas rather than the workspace into equal widths.
``"random_waypoint"`` (:class:`RandomWaypoint`)
    Each robot goes to a point drawn uniformly in the workspace, then to the next one
    (no pause); among obstacles, uniformly in the free cells it can reach, travelling the
    shortest free paths between them. The draws come from the run's root seed (see
    :class:`RandomWaypoint`), so a run is replayed bit for bit from its scenario.
``"oracle"`` (:class:`Oracle`)
    The paper's communication-aware strategy (:class:`~commfield.strategies.CommunicationAware`)
    planning on the true channel instead of the learned one: it bounds what better channel
    learning could give.

The communication-oblivious baseline (lambda-bar = 1, gradient 0) is
:class:`commfield.strategies.Oblivious` (``"oblivious"``).

The waypoint planners drive the kernel's mode 2 (go to target, Eq. 13) and move to the
next waypoint on each ``"arrived"`` event. They travel at the mode-1 speed ``kappa1`` by
default (the kernel's mode-2 speed limit, set in :meth:`~Lawnmower.configure`), so they
sense their path the way a mode-1 robot of the paper's strategy does; with no speed limit
Eq. (13) would cross a 100 m lane in about a second and sense next to nothing. A planner
that reaches the end of its route runs it again backwards, until T.

Lane spacing
------------
A robot passing a cell at lateral offset y at speed v adds, with the paper's quartic
Psi(d) = alpha (d^2 - dmax^2)^2,

    integral of Psi dt = (alpha / v) * 16 a^5 / 15,    a = sqrt(dmax^2 - y^2),

to its information 1/P. The cell is explored (P < Pbar, from P(q, 0) = P0) when that is
at least 1/Pbar - 1/P0, which holds for |y| <= y* (:func:`pass_width` returns 2 y*). The
default lane spacing is 0.9 * 2 y* (10 % overlap), so one pass explores the whole strip
wherever packets get through (the turns between lanes cover the lane ends). With the
paper's values (alpha = 0.04, dmax = 5 m, P0 = 1, Pbar = 0.05, v = 0.5 m/s),
2 y* = 8.1 m and the spacing is 7.3 m. If one pass cannot explore even its own line
(y* does not exist), the spacing is dmax.

The oracle's lambda-bar
-----------------------
The truth is the SNR map Upsilon(q) itself, which the sampled channel model of Eq. (4)
only estimates. :class:`Oracle` plans on

    lambda-bar(q) = Phi((Upsilon(q) - Upsilon_TH) / sigma0),

Phi the standard normal CDF: Eq. (7) with the prediction replaced by the true SNR and the
prediction's standard deviation by a small, fixed sigma0 (default 1 dB). At every cell
centre lambda-bar >= 0.5 exactly where the cell is truly connected; sigma0 > 0 keeps a
usable gradient across the boundary, where a hard threshold would have none. The
gradient is the chain rule, phi(z) / sigma0 times the central-difference gradient of the
true SNR map (``numpy.gradient``, one-sided at the border). The true shadowing
(exponential covariance) is rough at the cell scale, so this gradient is the true one of
the cell map, not of a smooth surface; a kriging model conditioned on the true SNR at
many cells would smooth it, at a cost (a dense solve per cell) far above a mission's.
On the paper's scenario (seeds 0-7, T = 600 s) sigma0 = 0.5, 1 and 2 dB all kept the
robots connected longer than the learned channel did (mean share 0.90-0.91 against
0.88), and 1 dB gave the lowest Pi(T); 4 dB explored C less. Only the planner's maps
change: like the paper's strategy, the oracle's robots learn whether a packet got
through from their own SNR measurement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .registry import register_strategy
from .strategies import CommunicationAware, Context, Decision, Mode, Strategy

if TYPE_CHECKING:
    from .grid import Grid
    from .scenario import Scenario

__all__ = [
    "ConnectedLawnmower",
    "Lawnmower",
    "Oracle",
    "RandomWaypoint",
    "WaypointStrategy",
    "boustrophedon",
    "pass_width",
]

#: Index of the strategies' child of the root seed: ``SeedSequence(seed).spawn(5)[4]``,
#: the one after the scenario's four (channel, samples, field, mission).
STRATEGY_SEED_CHILD = 4


def pass_width(alpha: float, dmax: float, P0: float, Pbar: float, speed: float) -> float | None:
    """Width 2 y* of the strip one straight pass explores (P < Pbar), or None if none.

    See the module docstring: a cell at lateral offset y gets (alpha / v) 16 a^5 / 15 of
    information, a = sqrt(dmax^2 - y^2), and needs 1/Pbar - 1/P0. Returns ``2 dmax`` when
    no information is needed (Pbar >= P0) and ``None`` when even the pass's own line is
    not explored.
    """
    for name, v in (("alpha", alpha), ("dmax", dmax), ("P0", P0), ("Pbar", Pbar), ("speed", speed)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"pass_width: {name} must be a finite number > 0, got {v!r}")
    need = 1.0 / Pbar - 1.0 / P0
    if need <= 0:
        return 2.0 * dmax
    a = (15.0 * speed * need / (16.0 * alpha)) ** 0.2
    if a >= dmax:
        return None
    return 2.0 * math.sqrt(dmax * dmax - a * a)


def _runs(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """``(k, 2)`` half-open index ranges [start, stop) of the runs of True in a 1-D mask."""
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    d = np.diff(m)
    return np.column_stack((np.flatnonzero(d == 1), np.flatnonzero(d == -1))).astype(np.int64)


def _strip_edges_equal(x0: float, x1: float, n: int) -> NDArray[np.float64]:
    return np.linspace(x0, x1, n + 1)


def _strip_edges_by_area(region: NDArray[np.bool_], grid: Grid, n: int) -> NDArray[np.float64]:
    """Strip edges (x, at cell edges) splitting the region's cells into n equal counts."""
    x0, x1, _, _ = grid.extent
    nx = grid.shape[0]
    cum = np.cumsum(region.sum(axis=1))
    total = int(cum[-1])
    # Column index after which each of the n - 1 inner edges falls.
    inner = np.searchsorted(cum, np.arange(1, n) * total / n, side="left") + 1
    # At least one column per strip, edges strictly increasing.
    idx = np.concatenate(([0], inner, [nx])).astype(np.int64)
    for k in range(1, n + 1):
        idx[k] = max(idx[k], idx[k - 1] + 1)
    for k in range(n - 1, -1, -1):
        idx[k] = min(idx[k], idx[k + 1] - 1)
    if idx[0] < 0:  # more robots than columns: equal strips instead
        return _strip_edges_equal(x0, x1, n)
    edges = x0 + idx * grid.cell
    edges[-1] = x1
    return edges.astype(np.float64)


def boustrophedon(
    grid: Grid,
    strip: tuple[float, float],
    spacing: float,
    start: tuple[float, float],
    region: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:
    """Waypoints ``(m, 2)`` of a lawnmower route over one vertical strip of the grid.

    Lanes are parallel to y, evenly placed in ``strip = (x_lo, x_hi)`` at most
    ``spacing`` apart, each running between the outermost cell centres. With a
    ``region`` mask (``grid.shape``), a lane keeps only the stretches of y where its band
    (cells whose centre is within half a lane pitch of the lane) holds a region cell;
    lanes with none are skipped. The lanes are visited from the strip side nearer to
    ``start``, each from its end nearer to where the previous one ended.
    """
    x_lo, x_hi = float(strip[0]), float(strip[1])
    if not x_hi > x_lo:
        raise ValueError(f"boustrophedon: strip must have x_hi > x_lo, got {strip!r}")
    if not spacing > 0:
        raise ValueError(f"boustrophedon: spacing must be > 0 m, got {spacing!r}")
    lanes = _lanes(grid, x_lo, x_hi, spacing, region)
    if not lanes:
        return np.empty((0, 2), dtype=np.float64)
    return _route(lanes, start)


# A lane: its x and the stretches (y_from, y_to) of it to drive.
_Lane = tuple[float, list[tuple[float, float]]]


def _lanes(
    grid: Grid, x_lo: float, x_hi: float, spacing: float, region: NDArray[np.bool_] | None
) -> list[_Lane]:
    """The strip's lanes, left to right, each with the stretches of y its band holds
    region cells in (the whole lane without a region; lanes with none left out)."""
    xs, ys = grid.x(), grid.y()
    x_min, x_max = float(xs[0]), float(xs[-1])
    n_lanes = max(1, math.ceil((x_hi - x_lo) / spacing - 1e-9))
    pitch = (x_hi - x_lo) / n_lanes
    lane_x = x_lo + (np.arange(n_lanes) + 0.5) * pitch
    lanes: list[_Lane] = []
    for lx in lane_x:
        x = float(min(max(lx, x_min), x_max))
        if region is None:
            lanes.append((x, [(float(ys[0]), float(ys[-1]))]))
            continue
        i0, i1 = np.searchsorted(xs, [lx - pitch / 2, lx + pitch / 2])
        if i1 <= i0:  # a band narrower than a cell: the lane's own column
            i0 = int(grid.cell_of(np.array([[x, float(ys[0])]]))[0, 0])
            i1 = i0 + 1
        band = np.asarray(region[i0:i1].any(axis=0), dtype=bool)
        segs = [(float(ys[a]), float(ys[b - 1])) for a, b in _runs(band)]
        if segs:
            lanes.append((x, segs))
    return lanes


def _route(lanes: list[_Lane], start: tuple[float, float]) -> NDArray[np.float64]:
    """The waypoints through the lanes from the side nearer to ``start``, each lane from
    its end nearer to where the previous one ended (repeated points dropped)."""
    if abs(start[0] - lanes[-1][0]) < abs(start[0] - lanes[0][0]):
        lanes.reverse()
    pts: list[tuple[float, float]] = []
    here = (float(start[0]), float(start[1]))
    for x, segs in lanes:
        up = [(x, y) for a, b in segs for y in (a, b)]
        down = up[::-1]
        d_up = math.hypot(up[0][0] - here[0], up[0][1] - here[1])
        d_down = math.hypot(down[0][0] - here[0], down[0][1] - here[1])
        route = up if d_up <= d_down else down
        pts.extend(route)
        here = route[-1]
    out = [pts[0]]
    for p in pts[1:]:
        if math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) > 1e-9:
            out.append(p)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


class WaypointStrategy(Strategy):
    """A planner that sends each robot along a list of waypoints in mode 2 (Eq. 13).

    Subclasses implement :meth:`plan` (one ``(m, 2)`` waypoint array per robot) and may
    override :meth:`next_waypoint`. On ``"arrived"`` a robot heads for its next waypoint;
    at the end of its list it runs the list again backwards (:meth:`next_waypoint`
    decides). A robot with no waypoints, or at the end of a one-point list, stops (mode 0).

    Parameters
    ----------
    speed : float, optional
        Travel speed (m/s), the kernel's mode-2 speed limit; default the scenario's
        ``controller.kappa1`` (the paper's mode-1 speed).
    """

    name = "waypoints"

    def __init__(self, speed: float | None = None) -> None:
        if speed is not None and not (
            isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0
        ):
            raise ValueError(f"speed must be a finite number > 0 m/s, got {speed!r}")
        self._speed_arg = speed

    def speed_for(self, scenario: Scenario) -> float:
        """The travel speed (m/s) for a scenario."""
        return float(self._speed_arg if self._speed_arg is not None else scenario.controller.kappa1)

    def configure(self, config: Any, scenario: Scenario) -> None:
        config.speed_limit = self.speed_for(scenario)
        config.mode2_exit_on_gradient = False

    def plan(self, ctx: Context) -> list[NDArray[np.float64]]:  # pragma: no cover - abstract
        raise NotImplementedError

    def setup(self, ctx: Context) -> list[Decision]:
        self.speed = self.speed_for(ctx.scenario)
        routes = self.plan(ctx)
        if len(routes) != ctx.n_robots:
            raise ValueError(
                f"{type(self).__name__}.plan returned {len(routes)} routes for {ctx.n_robots} robots"
            )
        x0, x1, y0, y1 = ctx.grid.extent
        self.routes: list[NDArray[np.float64]] = []
        for r in routes:
            r = np.asarray(r, dtype=np.float64).reshape(-1, 2)
            self.routes.append(
                np.column_stack((np.clip(r[:, 0], x0, x1), np.clip(r[:, 1], y0, y1)))
            )
        self.routes = _reachable_routes(ctx, self.routes)
        self.index = [0] * ctx.n_robots
        self.n_arrivals = [0] * ctx.n_robots
        return [self._goto(k) for k in range(ctx.n_robots)]

    def _goto(self, k: int) -> Decision:
        r = self.routes[k]
        if len(r) == 0:
            return Decision(k, Mode.STOPPED)
        p = r[self.index[k]]
        return Decision(k, Mode.GOTO, (float(p[0]), float(p[1])))

    def next_waypoint(self, ctx: Context, k: int) -> bool:
        """Advance robot k along its route; at the end, run it backwards (ping-pong).

        Returns False when there is nowhere else to go (a one-point route): the robot stops.
        """
        r = self.routes[k]
        if self.index[k] + 1 < len(r):
            self.index[k] += 1
            return True
        if len(r) > 1:
            self.routes[k] = r[::-1].copy()
            self.index[k] = 1
            return True
        return False

    def on_events(self, ctx: Context, events: Sequence[tuple[int, str]]) -> list[Decision]:
        out: list[Decision] = []
        for k, kind in events:
            if k < 0 or kind != "arrived" or len(self.routes[k]) == 0:
                continue
            self.n_arrivals[k] += 1
            out.append(self._goto(k) if self.next_waypoint(ctx, k) else Decision(k, Mode.STOPPED))
        return out

    def describe(self) -> dict[str, Any]:
        return {"strategy": self.name}


def _reachable_cells(ctx: Context) -> list[NDArray[np.bool_]] | None:
    """Among obstacles, per robot the ``grid.shape`` mask of the free cells it can reach from
    its start (8-connected, :func:`commfield.paths.distance_field` over the kernel's
    ``blocked`` cells); None without obstacles."""
    mask = getattr(getattr(ctx.mission, "config", None), "blocked", None)
    if mask is None or np.asarray(mask).size == 0:
        return None
    from .paths import distance_field

    blocked = np.asarray(mask, dtype=bool)
    ij = ctx.grid.cell_of(np.asarray(ctx.start_positions, dtype=np.float64).reshape(-1, 2))
    return [np.isfinite(distance_field(ctx.grid, blocked, (int(i), int(j)))[0]) for i, j in ij]


def _reachable_routes(ctx: Context, routes: list[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    """Among obstacles, each route keeps only the waypoints in free cells its robot can reach
    from its start (the kernel drives the shortest free paths between them); without
    obstacles the routes are returned as they are."""
    reach = _reachable_cells(ctx)
    if reach is None:
        return routes
    out = []
    for k, r in enumerate(routes):
        if len(r) == 0:
            out.append(r)
            continue
        ij = ctx.grid.cell_of(r)
        out.append(r[reach[k][ij[:, 0], ij[:, 1]]])
    return out


class Lawnmower(WaypointStrategy):
    """Boustrophedon over the whole workspace, one vertical strip per robot.

    The strips have equal widths; robots take them in the order of their start x. Lanes
    are ``spacing`` apart at most (default: 0.9 times :func:`pass_width` at the travel
    speed, see the module docstring).

    Parameters
    ----------
    spacing : float, optional
        Lane spacing (m).
    speed : float, optional
        Travel speed (m/s); default ``controller.kappa1``.
    """

    name = "lawnmower"
    overlap = 0.9

    def __init__(self, spacing: float | None = None, speed: float | None = None) -> None:
        super().__init__(speed)
        if spacing is not None and not (
            isinstance(spacing, (int, float)) and math.isfinite(spacing) and spacing > 0
        ):
            raise ValueError(f"spacing must be a finite number > 0 m, got {spacing!r}")
        self._spacing_arg = spacing

    def spacing_for(self, scenario: Scenario) -> float:
        """The lane spacing (m) for a scenario."""
        if self._spacing_arg is not None:
            return float(self._spacing_arg)
        s = scenario.sensing
        w = pass_width(s.alpha, s.dmax, s.P0, scenario.controller.Pbar, self.speed_for(scenario))
        return max(scenario.workspace.cell, self.overlap * w) if w is not None else s.dmax

    def region(self, ctx: Context) -> NDArray[np.bool_] | None:
        """Cells to sweep (None: all)."""
        return None

    def plan(self, ctx: Context) -> list[NDArray[np.float64]]:
        self.spacing = self.spacing_for(ctx.scenario)
        region = self.region(ctx)
        if region is not None and not region.any():
            region = None  # nothing predicted connected: sweep everything
        n = ctx.n_robots
        x0, x1, _, _ = ctx.grid.extent
        edges = (
            _strip_edges_equal(x0, x1, n)
            if region is None
            else _strip_edges_by_area(region, ctx.grid, n)
        )
        self.strips = [(float(edges[k]), float(edges[k + 1])) for k in range(n)]
        starts = ctx.start_positions
        order = np.argsort(starts[:, 0], kind="stable")
        routes: list[NDArray[np.float64]] = [np.empty((0, 2))] * n
        for rank, k in enumerate(order.tolist()):
            start = (float(starts[k, 0]), float(starts[k, 1]))
            routes[k] = boustrophedon(ctx.grid, self.strips[rank], self.spacing, start, region)
        return routes

    def describe(self) -> dict[str, Any]:
        return {"strategy": self.name, "spacing": getattr(self, "spacing", self._spacing_arg)}


class ConnectedLawnmower(Lawnmower):
    """Boustrophedon over the predicted connected region lambda-bar >= ``level``.

    ``lambda-bar`` is the channel model's map (``ctx.lambda_bar``, Eq. 7), what the
    paper's strategy plans on. Lanes are clipped to the stretches whose band holds a
    predicted-connected cell; the gaps between stretches are crossed, not swept. With no
    predicted-connected cell it sweeps the whole workspace.

    Parameters
    ----------
    level : float
        The lambda-bar level that counts as connected (default 0.5).
    spacing, speed
        As :class:`Lawnmower`.
    """

    name = "lawnmower_connected"

    def __init__(
        self, level: float = 0.5, spacing: float | None = None, speed: float | None = None
    ) -> None:
        super().__init__(spacing, speed)
        if not (isinstance(level, (int, float)) and 0 < level < 1):
            raise ValueError(f"level must be a number in (0, 1), got {level!r}")
        self.level = float(level)

    def region(self, ctx: Context) -> NDArray[np.bool_] | None:
        return np.asarray(ctx.lambda_bar) >= self.level


class RandomWaypoint(WaypointStrategy):
    """Random waypoint mobility: go to a point drawn uniformly in W, then the next.

    Among obstacles (the kernel's ``blocked`` cells) the points are drawn uniformly in the
    free cells the robot can reach from its start (8-connected, as the kernel drives): a
    cell uniformly among them, then a point uniformly in it (every cell has the same area,
    so the point is uniform over that free area). The kernel drives the shortest free path
    to each (mode 2, ``cpp/include/commfield/mission.hpp``). A robot that can reach no free
    cell stops. Without obstacles the draws are those of a plain uniform point in W.

    The points come from ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(4,)))``
    — the fifth child of the scenario's root seed (``SeedSequence(seed).spawn(5)[4]``),
    after its channel, samples, field and mission children — drawn in the order the
    robots need them (robot order at the start, then in the kernel's event order), so a
    scenario fixes the trajectory bit for bit.

    Parameters
    ----------
    speed : float, optional
        Travel speed (m/s); default ``controller.kappa1``.
    """

    name = "random_waypoint"

    def plan(self, ctx: Context) -> list[NDArray[np.float64]]:
        seq = np.random.SeedSequence(ctx.scenario.seed, spawn_key=(STRATEGY_SEED_CHILD,))
        self.rng = np.random.default_rng(seq)
        self.waypoints: list[list[tuple[float, float]]] = [[] for _ in range(ctx.n_robots)]
        reach = _reachable_cells(ctx)
        # Flat indices i * ny + j of the cells each robot may draw (None: all of W).
        self.cells: list[NDArray[np.int64]] | None = (
            None if reach is None else [np.flatnonzero(r) for r in reach]
        )
        return [self._draw(ctx, k)[None, :] for k in range(ctx.n_robots)]

    def _draw(self, ctx: Context, k: int) -> NDArray[np.float64]:
        x0, x1, y0, y1 = ctx.grid.extent
        if self.cells is None:
            p = np.array([self.rng.uniform(x0, x1), self.rng.uniform(y0, y1)])
        else:
            cells = self.cells[k]
            if len(cells) == 0:
                return np.empty(0)
            i, j = divmod(int(cells[self.rng.integers(len(cells))]), ctx.grid.shape[1])
            h = ctx.grid.cell
            # About the cell's centre, a hair (1e-9 h) inside its edges, so that rounding
            # cannot carry the point onto a neighbour.
            u, v = (self.rng.uniform(-0.5, 0.5, size=2) * (1.0 - 1e-9)).tolist()
            p = np.array([x0 + (i + 0.5 + u) * h, y0 + (j + 0.5 + v) * h])
        self.waypoints[k].append((float(p[0]), float(p[1])))
        return p

    def next_waypoint(self, ctx: Context, k: int) -> bool:
        p = self._draw(ctx, k)
        if len(p) == 0:
            return False
        self.routes[k] = p[None, :]
        self.index[k] = 0
        return True


class Oracle(CommunicationAware):
    """The paper's strategy planning on the true channel (see the module docstring).

    lambda-bar = Phi((Upsilon - Upsilon_TH) / sigma0) from the true SNR map, with its
    chain-rule gradient; everything else is :class:`~commfield.strategies.CommunicationAware`.

    Parameters
    ----------
    sigma0 : float
        Spread (dB) of the probit, > 0; default 1 dB.
    switching, wait_distance, max_wait
        As :class:`~commfield.strategies.CommunicationAware`.
    """

    name = "oracle"
    learns_channel = False  # it plans on the true channel

    def __init__(
        self,
        sigma0: float = 1.0,
        switching: str | None = None,
        wait_distance: float | None = None,
        max_wait: float | None = None,
    ) -> None:
        super().__init__(switching=switching, wait_distance=wait_distance, max_wait=max_wait)
        if not (isinstance(sigma0, (int, float)) and math.isfinite(sigma0) and sigma0 > 0):
            raise ValueError(f"sigma0 must be a finite number > 0 dB, got {sigma0!r}")
        self.sigma0 = float(sigma0)

    def planner_maps(self, ctx: Context) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        if ctx.snr_db is None:
            raise ValueError(
                "the oracle strategy needs the true SNR map (Context.snr_db), got None"
            )
        return true_connectivity(
            np.asarray(ctx.snr_db, dtype=np.float64), ctx.threshold, ctx.grid.cell, self.sigma0
        )

    def describe(self) -> dict[str, Any]:
        d = super().describe()
        d["sigma0"] = self.sigma0
        return d


def true_connectivity(
    snr_db: NDArray[np.float64], threshold: float, cell: float, sigma0: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """lambda-bar = Phi((snr_db - threshold) / sigma0) and its gradient (nx, ny, 2), 1/m.

    The gradient is phi(z) / sigma0 times ``numpy.gradient(snr_db, cell)`` (central
    differences inside, one-sided at the border).
    """
    from scipy.special import ndtr

    snr = np.asarray(snr_db, dtype=np.float64)
    if snr.ndim != 2:
        raise ValueError(f"snr_db must be a 2-D (nx, ny) map, got shape {snr.shape}")
    z = (snr - threshold) / sigma0
    lam = ndtr(z)
    dens = np.exp(-0.5 * z * z) / (math.sqrt(2.0 * math.pi) * sigma0)
    if min(snr.shape) >= 2:
        gx, gy = np.gradient(snr, cell)
    else:
        gx = np.gradient(snr, cell, axis=0) if snr.shape[0] >= 2 else np.zeros_like(snr)
        gy = np.gradient(snr, cell, axis=1) if snr.shape[1] >= 2 else np.zeros_like(snr)
    grad = np.stack((dens * gx, dens * gy), axis=-1)
    return np.ascontiguousarray(lam), np.ascontiguousarray(grad)


register_strategy("lawnmower", Lawnmower)
register_strategy("lawnmower_connected", ConnectedLawnmower)
register_strategy("random_waypoint", RandomWaypoint)
register_strategy("oracle", Oracle)
