"""Online channel learning: the robots' own SNR measurements join their channel models.

With ``learning.channel_learning = "online"`` the kernel keeps, for each robot, the SNR of
every cell the robot has measured (its own cell, every step) or received from a robot
linked to it at that step (the links the observations travel over), each cell once. The
learner here turns them into the robot's own channel model on the scenario's schedule:

- every ``learning.online_every`` seconds (all robots), and/or when a robot holds
  ``learning.online_samples`` new cells (the kernel's ``"samples"`` event);
- the robot's samples so far (the initial ones and every cell it holds, at cell centres:
  the true SNR is one value per cell, so nothing is lost and no two samples coincide)
  are conditioned on with the local k-nearest-sample kriging, with the initial
  parameters, or with parameters refitted (``online_refit``);
- lambda-bar and its gradient are predicted *in a background thread* — on the whole grid
  at a robot's first update or after a refit, afterwards only at the cells whose k nearest
  samples the new samples can change (a new sample no farther than the cell's k-th
  nearest, or a tie there); every other cell keeps its value, which is exactly what the
  whole-grid prediction gives it (the local predictor depends on the neighbour set only) —
  while the mission goes on, and handed to the strategy ``online_latency`` seconds after
  the update began (``Strategy.on_channel_update``; the communication-aware strategies
  give it to the kernel for that robot's controller and destination search). The robot's
  new model itself goes into ``ctx.channel_models`` first: with
  ``controller.lambda_eval = "exact"`` the robot's controller evaluates it at the robot's
  position (Eq. 9), the destination search keeps reading the maps (Eq. 12).

The maps change at fixed steps whatever the machine's speed, so a seed fixes a run bit for
bit; the loop waits for an update only if it has not finished by then (recorded as
``online_wait_seconds``). A robot's next update is skipped while its previous one is still
being computed.
"""

from __future__ import annotations

import time as _time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .channel import ChannelParams
from .model import PARAM_NAMES, ChannelModel
from .strategies import lambda_spread
from .world import model_options

if TYPE_CHECKING:
    from .strategies import Context, Decision, Strategy
    from .world import World

__all__ = ["OnlineLearner", "Update"]


@dataclass
class Update:
    """One update of one robot's channel model."""

    robot: int
    reason: str  # "time" or "samples"
    trigger_step: int
    apply_step: int
    n_samples: int
    params: tuple[float, ...] = ()
    seconds: float = float("nan")  # wall time of the computation
    bounds_binding: str = ""
    cells: int = 0  # cells whose prediction was computed (the rest kept their value)


@dataclass
class _Result:
    lam: NDArray[np.float64]
    grad: NDArray[np.float64]
    params: ChannelParams
    seconds: float
    bounds_binding: str
    cells: int
    model: ChannelModel | None = None  # the robot's new model (the worker is done with it)


@dataclass
class _Maps:
    """A robot's last update, kept by the worker thread for the next one."""

    n: int  # samples it conditioned on (the first n of the robot's list)
    params: ChannelParams
    lam: NDArray[np.float64]  # (n_cells,)
    grad: NDArray[np.float64]  # (n_cells, 2)
    rk: NDArray[np.float64]  # (n_cells,) distance to the k-th nearest sample
    tie: NDArray[np.bool_]  # (n_cells,) the (k+1)-th is as near: the set is not unique


@dataclass
class _RobotSamples:
    known: NDArray[np.bool_]  # (n_cells,) cells in the robot's sample set
    X: list[NDArray[np.float64]] = field(default_factory=list)
    y: list[NDArray[np.float64]] = field(default_factory=list)

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return np.concatenate(self.X), np.concatenate(self.y)


class OnlineLearner:
    """Schedules, computes and hands over the robots' channel-model updates (see the
    module docstring); :func:`commfield.simulation.drive` calls it."""

    def __init__(self, world: World, mission: Any) -> None:
        sc = world.scenario
        ln = sc.learning
        dt = sc.run.dt
        self.world = world
        self.mission = mission
        self.n_robots = sc.n_robots
        self.every = int(round(ln.online_every / dt)) if ln.online_every > 0 else 0
        self.latency = max(1, int(round(ln.online_latency / dt)))
        self.refit = bool(ln.online_refit) and ln.method != "truth"
        self.k = int(ln.online_neighbors)
        self.threshold = float(sc.channel.threshold)
        # The planner's lambda-bar (controller.lambda_spread: Eq. 7 or the mean's).
        self.spread = lambda_spread(sc)
        # The robots learn the same kind of model as the world's (obstacle-aware or not).
        self._aware = model_options(sc, world.obstacles)
        grid = world.grid
        self._centres = grid.centers().reshape(-1, 2)
        self._ny = grid.shape[1]
        X0 = np.asarray(world.samples, dtype=np.float64).reshape(-1, 2)
        y0 = np.asarray(world.sample_snr_db, dtype=np.float64)
        ij0 = grid.cell_of(X0)
        flat0 = ij0[:, 0] * self._ny + ij0[:, 1]
        self._robots = []
        for _ in range(self.n_robots):
            known = np.zeros(grid.n_cells, dtype=bool)
            known[flat0] = True
            self._robots.append(_RobotSamples(known, [X0], [y0]))
        self._params0 = world.model.params_
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="commfield-online")
        self._pending: dict[int, tuple[Update, Future[_Result]]] = {}
        self._maps: list[_Maps | None] = [None] * self.n_robots  # the worker's only
        self.updates: list[Update] = []
        self.skipped = 0
        self.wait_seconds = 0.0
        self.next_time = self.every if self.every else None
        self.final_maps: list[NDArray[np.float64] | None] = [None] * self.n_robots

    # -- the loop's interface ---------------------------------------------------------------
    def next_stop(self) -> int | None:
        """The next step at which the learner must act (an update due or a scheduled one)."""
        steps = [u.apply_step for u, _ in self._pending.values()]
        if self.next_time is not None:
            steps.append(self.next_time)
        return min(steps) if steps else None

    def at_step(
        self, ctx: Context, strategy: Strategy, step: int, sample_robots: list[int]
    ) -> list[Decision]:
        """Hand over the updates due at ``step``, then start those triggered at it."""
        decisions: list[Decision] = []
        for k in sorted(k for k, (u, _) in self._pending.items() if u.apply_step == step):
            decisions.extend(self._apply(ctx, strategy, k))
        robots = set(sample_robots)
        reason = {k: "samples" for k in robots}
        if self.next_time is not None and step >= self.next_time:
            for k in range(self.n_robots):
                reason.setdefault(k, "time")
            self.next_time = (step // self.every + 1) * self.every
        for k in sorted(reason):
            self._trigger(k, step, reason[k])
        return decisions

    def finish(self) -> None:
        """At the end of the mission: drop unfinished updates, take the last measurements
        (so the recorded sample sets are complete) and stop the worker thread."""
        for _, fut in self._pending.values():
            fut.cancel()
        self._executor.shutdown(wait=True, cancel_futures=True)
        self._pending.clear()
        for k in range(self.n_robots):
            self._take(k)

    def close(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)

    # -- records ------------------------------------------------------------------------------
    def known_maps(self) -> NDArray[np.bool_]:
        """(N, nx, ny): the cells in each robot's sample set."""
        shape = self.world.grid.shape
        return np.stack([r.known.reshape(shape) for r in self._robots])

    # -- internals ----------------------------------------------------------------------------
    def _take(self, k: int) -> None:
        cells, snr = self.mission.take_measurements(k)
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if cells.shape[0] == 0:
            return
        flat = cells[:, 0] * self._ny + cells[:, 1]
        r = self._robots[k]
        new = ~r.known[flat]  # the initial samples' cells are already in
        r.known[flat[new]] = True
        r.X.append(self._centres[flat[new]])
        r.y.append(np.asarray(snr, dtype=np.float64)[new])

    def _trigger(self, k: int, step: int, reason: str) -> None:
        self._take(k)  # also re-arms the kernel's "samples" event
        if k in self._pending:
            self.skipped += 1
            return
        X, y = self._robots[k].arrays()
        u = Update(k, reason, step, step + self.latency, int(X.shape[0]))
        self._pending[k] = (u, self._executor.submit(self._compute, X, y, k))

    def _apply(self, ctx: Context, strategy: Strategy, k: int) -> list[Decision]:
        u, fut = self._pending.pop(k)
        t0 = _time.perf_counter()
        res = fut.result()  # waits only if the update is not done yet
        self.wait_seconds += _time.perf_counter() - t0
        u.params = tuple(float(getattr(res.params, n)) for n in PARAM_NAMES)
        u.seconds = res.seconds
        u.bounds_binding = res.bounds_binding
        u.cells = res.cells
        self.updates.append(u)
        self.final_maps[k] = res.lam
        if k < len(ctx.channel_models):
            ctx.channel_models[k] = res.model
        hook = getattr(strategy, "on_channel_update", None)
        out = hook(ctx, k, res.lam, res.grad) if hook is not None else None
        return list(out or [])

    def _compute(
        self, X: NDArray[np.float64], y: NDArray[np.float64], robot: int | None = None
    ) -> _Result:
        """The worker thread's job: the robot's model and its lambda-bar maps (see the module
        docstring). The compiled parts release the GIL, so the mission loop runs meanwhile.
        ``robot=None``: the whole grid, nothing kept."""
        t0 = _time.perf_counter()
        w = self.world
        ch = w.scenario.channel
        prev = None if robot is None else self._maps[robot]
        params, binding = self._params0, ""
        if self.refit:
            # MLE warm-started at the robot's previous parameters (one start); WLS refits.
            warm = prev.params if prev is not None else self._params0
            fitter = ChannelModel(
                ch.base,
                ch.base_height,
                w.scenario.learning.method,  # type: ignore[arg-type]
                solver="local",
                n_starts=1,
                start=warm,
                **self._aware,
            )
            params, rep = fitter.fit_parameters(X, y, "local")
            binding = ",".join(rep.bounds_binding)
        model = ChannelModel.from_params(
            params, X, y, ch.base, ch.base_height, solver="local", k_neighbors=self.k, **self._aware
        )
        Q = self._centres
        if prev is None or prev.params != params:
            lam, grad = model.connectivity(Q, self.threshold, return_grad=True, spread=self.spread)
            lam, grad = np.clip(lam, 0.0, 1.0), np.asarray(grad, dtype=np.float64)
            rk, tie = self._kth_distance(X, Q)
            cells = Q.shape[0]
        else:
            from scipy.spatial import cKDTree

            lam, grad, rk, tie = prev.lam.copy(), prev.grad.copy(), prev.rk.copy(), prev.tie.copy()
            d_new = (
                cKDTree(X[prev.n :]).query(Q, k=1, workers=-1)[0]
                if X.shape[0] > prev.n
                else np.full(Q.shape[0], np.inf)
            )
            hit = np.flatnonzero((d_new <= rk * (1.0 + 1e-9)) | tie)
            if hit.size:
                lh, gh = model.connectivity(
                    Q[hit], self.threshold, return_grad=True, spread=self.spread
                )
                lam[hit] = np.clip(lh, 0.0, 1.0)
                grad[hit] = gh
                rk[hit], tie[hit] = self._kth_distance(X, Q[hit])
            cells = int(hit.size)
        if robot is not None:
            self._maps[robot] = _Maps(X.shape[0], params, lam, grad, rk, tie)
        shape = w.grid.shape
        return _Result(
            lam.reshape(shape).copy(),
            grad.reshape(shape + (2,)).copy(),
            params,
            _time.perf_counter() - t0,
            binding,
            cells,
            model,
        )

    def _kth_distance(
        self, X: NDArray[np.float64], Q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Distance from each query to its k-th nearest sample, and whether the (k+1)-th is
        as near (then "the k nearest" is not one set). With k >= M every sample is a
        neighbour: any new sample changes the prediction (infinite distance)."""
        from scipy.spatial import cKDTree

        k = self.k
        if X.shape[0] <= k:
            return np.full(Q.shape[0], np.inf), np.zeros(Q.shape[0], dtype=bool)
        d = cKDTree(X).query(Q, k=[k, k + 1], workers=-1)[0]
        return d[:, 0], d[:, 1] <= d[:, 0] * (1.0 + 1e-9)
