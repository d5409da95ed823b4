"""Planners: which mode each robot is in and where it goes (Sec. III-B, Fig. 2).

The mission kernel (``commfield._core.Mission``) moves the robots by their modes and
raises an event when a decision is due; a :class:`Strategy` answers the events with
decisions ``(robot, mode, target)``. The modes:

- 0 ``STOPPED``: stay (nothing left to explore, or after T);
- 1 ``GRADIENT``: the gradient controller of Eq. (8) with f of Eq. (9);
- 2 ``GOTO``: go to q* by Eq. (13) (integrated exactly by the kernel);
- 3 ``WAIT``: the auxiliary mode - stay until the local uncertainty drops.

Events (``(robot, kind)`` pairs): ``"stalled"`` (mode 1 with ||f|| < eps1),
``"arrived"`` (mode 2 within ``arrive_tol`` of q*), ``"gradient"`` (mode 2 with
||f|| >= eps1, only under the paper's rule), ``"wait_check"`` (a mode-3 robot, every
``controller.wait_check`` seconds) and ``"end"`` (t = T; with ``run.stop_when_done``
earlier, once every robot is done and stopped).

With ``run.stop_when_done`` the kernel's destination search (``Mission.destinations``)
reports a robot whose predicted connected region is explored as done (``found`` False,
the target where it should hold): :class:`CommunicationAware` then drives it there in mode
2 and stops it (mode 0) - no trips to the disconnected rest of the workspace.

Write your own planner by subclassing :class:`Strategy` (or any object with the same
``setup`` / ``on_events`` methods) and pass it to :func:`commfield.run`, or register a
factory with :func:`register_strategy` to name it in a scenario.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

# The robot modes as the kernel numbers them: the compiled core's enum.IntEnum (STOPPED,
# GRADIENT, GOTO, WAIT). Event kinds are the core's names, _core.EVENT_KINDS.
from ._core import Mode as Mode

# The registry sits below this module (commfield.registry) so that the scenario layer can
# list the names without importing the planners; re-exported here, its old home.
from .registry import available_strategies, get_strategy, register_strategy

if TYPE_CHECKING:
    from .grid import Grid
    from .scenario import Scenario

__all__ = [
    "SWITCHING_RULES",
    "CommunicationAware",
    "Context",
    "Decision",
    "Mode",
    "Oblivious",
    "Strategy",
    "available_strategies",
    "get_strategy",
    "register_strategy",
]

SWITCHING_RULES = ("hysteresis", "paper")


class Decision(NamedTuple):
    """Put ``robot`` in ``mode`` heading for ``target`` (m); ``None`` = where it is."""

    robot: int
    mode: int
    target: tuple[float, float] | None = None


@dataclass
class Context:
    """What a strategy sees.

    Attributes
    ----------
    mission : commfield._core.Mission
        The kernel: ``positions()``, ``modes()``, ``P_local(k)``, ``delivered_counts()``,
        ``destinations(robots)``, ``control(k)``, ``set_connectivity(...)``, ...
    grid : commfield.Grid
    scenario : commfield.Scenario
    lambda_bar : ndarray (nx, ny)
        The channel model's predicted probability of connectivity (Eq. 7).
    lambda_grad : ndarray (nx, ny, 2)
        Its gradient (1/m).
    snr_db : ndarray (nx, ny), optional
        The true SNR map; strategies should only read it through
        :meth:`connected_now`, a robot's measurement of its own instantaneous SNR
        (which the paper assumes each robot has, Sec. III-A).
    threshold : float
        The packet threshold (dB).
    channel_models : list of ChannelModel
        Robot k's latest channel model (the world's fitted one at the start; online
        learning replaces a robot's entry before it hands the robot's new maps to
        :meth:`Strategy.on_channel_update`); empty when there is none. With
        ``controller.lambda_eval = "exact"`` the communication-aware planners give it to
        the kernel's controller (``Mission.set_connectivity_model``).
    starts : ndarray (N, 2), optional
        Where the robots start (m): :func:`commfield.world.start_positions` in a run; None:
        ``scenario.robots.start``. Read it through :attr:`start_positions`.
    """

    mission: Any
    grid: Grid
    scenario: Scenario
    lambda_bar: NDArray[np.float64]
    lambda_grad: NDArray[np.float64]
    snr_db: NDArray[np.float64] | None = None
    threshold: float = 0.0
    channel_models: list[Any] = field(default_factory=list)
    starts: NDArray[np.float64] | None = None

    @property
    def start_positions(self) -> NDArray[np.float64]:
        """The robots' start positions ``(N, 2)`` (m)."""
        if self.starts is not None:
            return np.asarray(self.starts, dtype=np.float64).reshape(self.n_robots, 2)
        return np.asarray(self.scenario.robots.start, dtype=np.float64).reshape(self.n_robots, 2)

    def connected_now(self) -> NDArray[np.bool_]:
        """Whether each robot's packets reach the fusion center from where it is now (Eq. 2)."""
        n = self.n_robots
        if self.snr_db is None:
            return np.ones(n, dtype=bool)
        ij = self.grid.cell_of(np.asarray(self.mission.positions(), dtype=np.float64).reshape(n, 2))
        return np.asarray(self.snr_db[ij[:, 0], ij[:, 1]] >= self.threshold)

    @property
    def time(self) -> float:
        """Mission time t (s)."""
        return float(self.mission.time())

    @property
    def n_robots(self) -> int:
        return self.scenario.n_robots


class Strategy(ABC):
    """A planner: answers the kernel's events with mode decisions.

    Call order in :func:`commfield.run`: ``configure(config, scenario)`` before the
    kernel is built (adjust the kernel's ``MissionConfig``), then ``setup(ctx)`` once
    (set the planner's connectivity maps with ``ctx.mission.set_connectivity`` and
    return each robot's first mode), then ``on_events(ctx, events)`` after every step
    that raised events, until ``"end"``.
    """

    #: The name recorded in a run.
    name: str = "custom"

    def configure(self, config: Any, scenario: Scenario) -> None:
        """Adjust the kernel's configuration before it is built (default: nothing)."""

    @abstractmethod
    def setup(self, ctx: Context) -> list[Decision]:
        """Initial decisions (one per robot)."""

    @abstractmethod
    def on_events(self, ctx: Context, events: Sequence[tuple[int, str]]) -> list[Decision]:
        """Decisions in answer to one step's events (robots not named keep their mode)."""

    #: If set, :func:`commfield.run` also calls :meth:`on_tick` every this many seconds.
    tick_seconds: float | None = None

    def on_tick(self, ctx: Context) -> list[Decision]:
        """Periodic decisions (every ``tick_seconds``; default: none)."""
        return []

    def on_channel_update(
        self, ctx: Context, robot: int, lambda_bar: NDArray[np.float64], grad: NDArray[np.float64]
    ) -> list[Decision]:
        """A new channel model of ``robot`` (online learning): its lambda-bar (nx, ny) and
        gradient (nx, ny, 2). Default: ignored (the strategy keeps the maps it planned on)."""
        return []

    def describe(self) -> dict[str, Any]:
        """Settings to record with a run (name and parameters)."""
        return {"strategy": self.name}


def lambda_spread(scenario: Scenario) -> float | None:
    """``controller.lambda_spread`` as the channel model takes it: None for 'posterior'
    (Eq. 7), else the fixed spread in dB."""
    v = scenario.controller.lambda_spread
    return None if isinstance(v, str) else float(v)


@dataclass
class _Wait:
    since: float  # s, when the robot entered mode 3
    delivered: int  # its packet count then


class CommunicationAware(Strategy):
    """The paper's switching strategy (Sec. III-B, Fig. 2) on the predicted lambda-bar.

    Mode 1 runs until the kernel reports ``"stalled"`` (||f|| < eps1). Then q* of
    Eq. (12) is found over U_l (cells with P_l > Pbar): none left -> mode 0; q* closer
    than ``wait_distance`` and sensed from where the robot stands (``Mission.senses``:
    waiting lowers P_l there) -> mode 3; otherwise mode 2 towards q* (also a close q* out
    of view, behind a corner, where waiting would not lower P_l).

    Leaving mode 2 (``switching``):

    - ``"hysteresis"`` (default): stay in mode 2 until q* is reached. Once a destination
      is chosen the robot commits to it, so it cannot chatter between a local maximum
      of lambda-bar (which the connectivity term of Eq. 9 pulls it back to) and the way
      to q*.
    - ``"paper"``: back to mode 1 as soon as ||f|| >= eps1 (the kernel's
      ``mode2_exit_on_gradient``), or on arrival. Literal Sec. III-B; near a patch
      boundary it can switch 1 -> 2 -> 1 -> ... without getting anywhere.

    On arrival at q* a robot measures its SNR: connected -> mode 1; not connected ->
    the spot is remembered as *no-signal* and a new q* is chosen at once (so mode 1,
    which the paper expects to be connected, starts only where packets get through;
    the search for a connected spot happens in the transition modes 2 and 3).

    Progress guard (``stall_window``, ``stall_distance``): the kernel moves a mode-1
    robot a fixed ``kappa1 dt`` along f / ||f|| each step, so near a point where f = 0
    (e.g. a local maximum of lambda-bar balancing the pull of unexplored cells) it
    steps back and forth with ||f|| never below eps1, where the continuous-time law
    would settle and stall. Every ``stall_window`` seconds a robot that has been in
    mode 1 since the previous check and moved less than ``stall_distance`` is handled
    as stalled.

    Waiting (mode 3) and its guard: every ``wait_check`` seconds q* is recomputed; if it
    is now ``wait_distance`` or farther, or out of view, the robot goes (mode 2). If it is still close and
    either no packet of the robot reached the fusion center since it began to wait
    (it is disconnected, so its P_l cannot drop by waiting) or it has waited
    ``max_wait`` seconds, it goes instead to the best cell of Eq. (12) at least
    ``wait_distance`` away (or to the close q* if there is none). A spot where it
    waited disconnected is a no-signal spot too.

    No-signal spots: each robot's later destinations skip the cells within
    ``wait_distance`` (at least one cell) of its no-signal spots, so it does not go back
    to wait or arrive where its packets were lost.

    Parameters are read from ``scenario.controller`` unless given here.
    """

    name = "aware"
    #: Whether the robots plan on the channel models online learning updates (False for
    #: planners whose maps do not come from the learned channel).
    learns_channel = True

    def __init__(
        self,
        switching: str | None = None,
        wait_distance: float | None = None,
        max_wait: float | None = None,
    ) -> None:
        if switching is not None and switching not in SWITCHING_RULES:
            raise ValueError(
                f"unknown switching rule {switching!r}; allowed: {', '.join(SWITCHING_RULES)}"
            )
        if wait_distance is not None and not wait_distance >= 0:
            raise ValueError(f"wait_distance must be >= 0 m, got {wait_distance!r}")
        if max_wait is not None and not max_wait > 0:
            raise ValueError(f"max_wait must be > 0 s, got {max_wait!r}")
        self._switching_arg = switching
        self._wait_distance_arg = wait_distance
        self._max_wait_arg = max_wait

    # -- parameters ---------------------------------------------------------------------
    def _params(self, scenario: Scenario) -> None:
        c = scenario.controller
        self.switching = self._switching_arg or c.switching
        self.wait_distance = (
            c.wait_distance if self._wait_distance_arg is None else self._wait_distance_arg
        )
        self.max_wait = c.max_wait if self._max_wait_arg is None else self._max_wait_arg
        self.stall_distance = c.stall_distance
        self.tick_seconds = c.stall_window if c.stall_window > 0 else None
        self.Pbar = c.Pbar
        self.varsigma = c.varsigma

    def configure(self, config: Any, scenario: Scenario) -> None:
        self._params(scenario)
        config.mode2_exit_on_gradient = self.switching == "paper"

    def describe(self) -> dict[str, Any]:
        return {
            "strategy": self.name,
            "switching": getattr(self, "switching", self._switching_arg or ""),
        }

    def planner_maps(self, ctx: Context) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The lambda-bar map and its gradient (nx, ny, 2) the planner uses: the context's
        (Eq. 7), or with ``controller.lambda_spread`` a number, the predicted mean's
        connectivity from the channel model."""
        spread = lambda_spread(ctx.scenario)
        if spread is None:
            return ctx.lambda_bar, ctx.lambda_grad
        if not ctx.channel_models or ctx.channel_models[0] is None:
            raise ValueError(
                f"controller.lambda_spread = {spread!r} needs the channel model in "
                "ctx.channel_models (a Context with maps only: lambda_spread = 'posterior')"
            )
        lam, grad = ctx.channel_models[0].connectivity_grid(
            ctx.grid, ctx.threshold, return_grad=True, spread=spread
        )
        return np.clip(lam, 0.0, 1.0), np.asarray(grad, dtype=np.float64)

    def _exact_model(self, ctx: Context, robot: int) -> Any:
        """Robot ``robot``'s channel model for the kernel's controller to evaluate Eq. (9)
        with at the robot's exact position (``controller.lambda_eval = "exact"``), or None
        (interpolated from the maps; planners whose maps are not the learned channel's)."""
        if ctx.scenario.controller.lambda_eval != "exact" or not self.learns_channel:
            return None
        if robot >= len(ctx.channel_models) or ctx.channel_models[robot] is None:
            raise ValueError(
                'controller.lambda_eval = "exact" (the default) needs the robots\' channel '
                f"models in ctx.channel_models; robot {robot} has none (a Context with maps "
                'only: set controller.lambda_eval = "interpolated")'
            )
        return ctx.channel_models[robot]

    # -- decisions ----------------------------------------------------------------------
    def setup(self, ctx: Context) -> list[Decision]:
        self._params(ctx.scenario)
        lam, grad = self.planner_maps(ctx)
        lam = np.ascontiguousarray(lam, dtype=np.float64)
        ctx.mission.set_connectivity(
            lam, np.ascontiguousarray(grad[..., 0]), np.ascontiguousarray(grad[..., 1])
        )
        for k in range(ctx.n_robots):
            model = self._exact_model(ctx, k)
            if model is not None:
                ctx.mission.set_connectivity_model(
                    model, ctx.threshold, robot=k, spread=lambda_spread(ctx.scenario) or 0.0
                )
        self._lam = [lam] * ctx.n_robots  # per robot: online learning gives each its own
        self._waits: dict[int, _Wait] = {}
        self._anchor: dict[int, tuple[float, float]] = {}
        self._excluded: dict[int, NDArray[np.bool_]] = {}
        # Done robots on their way to a connected cell: robot -> (hold target, approaches).
        self._holding: dict[int, tuple[tuple[float, float], int]] = {}
        self.no_signal_spots: dict[int, list[tuple[float, float]]] = {}
        self._x = ctx.grid.x()
        self._y = ctx.grid.y()
        return [Decision(k, Mode.GRADIENT) for k in range(ctx.n_robots)]

    def on_events(self, ctx: Context, events: Sequence[tuple[int, str]]) -> list[Decision]:
        out: dict[int, Decision] = {}
        plan: list[tuple[int, str]] = []
        arrived = sorted({k for k, kind in events if k >= 0 and kind == "arrived"})
        connected = ctx.connected_now() if arrived else None
        for k, kind in events:
            if k < 0:
                continue
            if k in self._holding:  # done (run.stop_when_done): stop in the connected cell
                if kind == "arrived":
                    out[k] = self._hold(k, connected is not None and bool(connected[k]))
                continue
            if kind == "gradient" or (kind == "arrived" and connected is not None and connected[k]):
                out[k] = Decision(k, Mode.GRADIENT)
                self._anchor.pop(k, None)
            elif kind == "arrived":
                self._mark_no_signal(k, ctx)
                plan.append((k, "stalled"))
            elif kind in ("stalled", "wait_check"):
                plan.append((k, kind))
        plan = [(k, kind) for k, kind in plan if k not in out]
        out.update(self._plan(ctx, plan))
        return list(out.values())

    def on_channel_update(
        self, ctx: Context, robot: int, lambda_bar: NDArray[np.float64], grad: NDArray[np.float64]
    ) -> list[Decision]:
        """The robot plans on its new model from now on: the kernel's controller (Eq. 9) and
        destination search (Eq. 12) for that robot, and this planner's own searches. The
        robot's current mode and destination stand."""
        if not self.learns_channel:
            return []
        lam = np.ascontiguousarray(lambda_bar, dtype=np.float64)
        ctx.mission.set_connectivity(
            lam, np.ascontiguousarray(grad[..., 0]), np.ascontiguousarray(grad[..., 1]), robot=robot
        )
        model = self._exact_model(ctx, robot)
        if model is not None:
            ctx.mission.set_connectivity_model(
                model, ctx.threshold, robot=robot, spread=lambda_spread(ctx.scenario) or 0.0
            )
        self._lam[robot] = lam
        return []

    def on_tick(self, ctx: Context) -> list[Decision]:
        """Progress guard: a robot in mode 1 since the last tick that moved less than
        ``stall_distance`` is handled as if it had stalled."""
        in_mode_1 = (np.asarray(ctx.mission.modes()) == int(Mode.GRADIENT)).tolist()
        pos = np.asarray(ctx.mission.positions(), dtype=np.float64).tolist()
        plan: list[tuple[int, str]] = []
        for k, active in enumerate(in_mode_1):
            if not active:
                self._anchor.pop(k, None)
                continue
            x, y = pos[k]
            a = self._anchor.get(k)
            if a is not None and (x - a[0]) ** 2 + (y - a[1]) ** 2 < self.stall_distance**2:
                plan.append((k, "stalled"))
            else:
                self._anchor[k] = (x, y)
        return list(self._plan(ctx, plan).values())

    def _plan(self, ctx: Context, plan: list[tuple[int, str]]) -> dict[int, Decision]:
        """Decisions for stalled robots and for waiting robots due a re-check."""
        out: dict[int, Decision] = {}
        if not plan:
            return out
        robots = [k for k, _ in plan]
        targets, found = self._destinations(ctx, robots)
        pos = np.asarray(ctx.mission.positions(), dtype=np.float64)
        delivered = np.asarray(ctx.mission.delivered_counts())
        t = ctx.time
        for r, (k, kind) in enumerate(plan):
            self._anchor.pop(k, None)
            if not found[r]:
                # Nothing left to explore (with run.stop_when_done: nothing in the predicted
                # connected region): stop, or first go back to where packets got through.
                hold = (float(targets[r, 0]), float(targets[r, 1]))
                if hold != (float(pos[k, 0]), float(pos[k, 1])):
                    out[k] = Decision(k, Mode.GOTO, hold)
                    self._holding[k] = (hold, 0)
                else:
                    out[k] = Decision(k, Mode.STOPPED)
                self._waits.pop(k, None)
                continue
            q = (float(targets[r, 0]), float(targets[r, 1]))
            far = float(np.hypot(q[0] - pos[k, 0], q[1] - pos[k, 1])) >= self.wait_distance
            # Waiting lowers P only where the robot senses: a close q* out of its view
            # (behind a corner) it drives to.
            if far or not ctx.mission.senses(k, q[0], q[1]):
                out[k] = Decision(k, Mode.GOTO, q)
                self._waits.pop(k, None)
            elif kind == "stalled":
                out[k] = Decision(k, Mode.WAIT)
                self._waits[k] = _Wait(t, int(delivered[k]))
            else:
                w = self._waits.setdefault(k, _Wait(t, int(delivered[k])))
                disconnected = int(delivered[k]) <= w.delivered
                if disconnected or t - w.since >= self.max_wait - 1e-9:
                    if disconnected:
                        self._mark_no_signal(k, ctx)
                    alt = self._best_cell(ctx, k, pos[k], min_distance=self.wait_distance)
                    out[k] = Decision(k, Mode.GOTO, alt if alt is not None else q)
                    self._waits.pop(k, None)
                # else: keep waiting, no decision.
        return out

    def _hold(self, k: int, connected: bool) -> Decision:
        """A done robot arrived near its hold target: stop there once its packets get
        through; else keep approaching (Eq. 13 brings it into the target's cell within a
        few steps), at most 100 times."""
        hold, n = self._holding[k]
        if connected or n >= 100:
            return Decision(k, Mode.STOPPED)
        self._holding[k] = (hold, n + 1)
        return Decision(k, Mode.GOTO, hold)

    # -- no-signal spots ------------------------------------------------------------------
    def _mark_no_signal(self, k: int, ctx: Context) -> None:
        pos = np.asarray(ctx.mission.positions(), dtype=np.float64)[k]
        self.no_signal_spots.setdefault(k, []).append((float(pos[0]), float(pos[1])))
        mask = self._excluded.get(k)
        if mask is None:
            mask = self._excluded[k] = np.zeros(ctx.grid.shape, dtype=bool)
        r = max(self.wait_distance, ctx.grid.cell)
        # Only the disk's bounding box is touched.
        i0, i1 = np.searchsorted(self._x, [pos[0] - r, pos[0] + r])
        j0, j1 = np.searchsorted(self._y, [pos[1] - r, pos[1] + r])
        dx = self._x[i0:i1, None] - pos[0]
        dy = self._y[None, j0:j1] - pos[1]
        mask[i0:i1, j0:j1] |= dx * dx + dy * dy < r * r

    # -- destinations (Eq. 12) ------------------------------------------------------------
    def _destinations(
        self, ctx: Context, robots: list[int]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """q* for each robot outside its no-signal zone: the kernel's search (Eq. 12)."""
        exclude = [self._excluded.get(k) for k in robots]
        targets, found = ctx.mission.destinations(robots, exclude=exclude)
        return (
            np.array(targets, dtype=np.float64).reshape(len(robots), 2),
            np.array(found, dtype=bool).reshape(len(robots)),
        )

    def _best_cell(
        self, ctx: Context, k: int, xi: NDArray[np.float64], min_distance: float
    ) -> tuple[float, float] | None:
        """argmax of lambda-bar exp(-varsigma d) over cells with P_k > Pbar, at least
        ``min_distance`` from robot k's position ``xi`` and outside its no-signal zone (the
        kernel's search; ties: lowest flat index). None if no cell is left."""
        targets, found = ctx.mission.destinations(
            [k], exclude=[self._excluded.get(k)], min_distance=float(min_distance)
        )
        if not bool(np.asarray(found).reshape(1)[0]):
            return None
        q = np.asarray(targets, dtype=np.float64).reshape(2)
        return (float(q[0]), float(q[1]))


class Oblivious(CommunicationAware):
    """The communication-oblivious baseline: the same controller with lambda-bar = 1 and
    its gradient 0 (the kernel's default maps), so Eq. (9) only spreads the sensing and
    Eq. (12) picks the nearest unexplored cell. The robots still know whether their own
    packets get through (the wait guard works as in :class:`CommunicationAware`)."""

    name = "oblivious"
    learns_channel = False

    def planner_maps(self, ctx: Context) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        shape = ctx.grid.shape
        return np.ones(shape), np.zeros(shape + (2,))


# The built-in planners, first in the list of names ("aware" is the default).
register_strategy("aware", CommunicationAware)
register_strategy("oblivious", Oblivious)
