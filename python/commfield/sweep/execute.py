"""Running a sweep: the worker's task, the Dask client and the driver that feeds it.

:func:`execute_group` runs on a worker (Dask imports it there by this module's path):
the runs of one world, single-threaded. :func:`run_sweep` is the driver: it checks the
sweep, takes the results directory's lock, submits the groups not yet done, keeps each
row as it arrives and summarises at the end. See :mod:`commfield.sweep`, Execution.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import time as _time
import traceback
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .._phases import checkpoint
from ..scenario import Scenario
from .interrupt import children_block_sigint, quiet_shutdown, quiet_workers
from .results import (
    ResultStore,
    SweepLock,
    load_results,
    record_scenario,
    write_sweep_files,
)
from .rows import run_record, table_row
from .spec import RunSpec, SweepSpec, load_sweep
from .summary import summarize

__all__ = ["execute_group", "replay", "run_sweep", "single_threaded"]

Say = Callable[..., Any]


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """BLAS and OpenMP limited to one thread (threadpoolctl), as on a sweep's workers.

    The channel fit goes through LAPACK, whose multi-threaded results can differ in the
    last bits with the thread count; the sweep's runs and :func:`replay` both run
    single-threaded so that a record replays bit for bit in any process. Without
    threadpoolctl installed this does nothing (set ``OMP_NUM_THREADS=1`` instead).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        yield
        return
    with threadpool_limits(limits=1):
        yield


# -- the worker's task ---------------------------------------------------------------------
def execute_group(
    items: Sequence[tuple[str, str]], curve_points: int, nc_dir: str | None
) -> list[dict[str, Any]]:
    """Run ``(run_id, scenario TOML)`` items that share one world; a task on a worker.

    Returns one dict per item: its row columns, or ``{"run_id", "error"}`` if it raised.
    """
    import commfield.baselines  # noqa: F401  (registers the baselines on the worker)

    with single_threaded():
        return _execute_items(items, curve_points, nc_dir)


class _World:
    """The world of a group's runs, built for the first and reused by the others."""

    def __init__(self) -> None:
        self.world: Any = None
        self.seconds = math.nan

    def for_run(self, sc: Scenario) -> Any:
        """The world (built now if it is the first run) carrying ``sc`` as its scenario."""
        from ..simulation import build_world

        if self.world is None:
            t0 = _time.perf_counter()
            self.world = build_world(sc)
            self.seconds = _time.perf_counter() - t0
        # The world carries the scenario it was built for, and the run's record takes
        # its attributes from there: hand over a copy carrying this run's scenario.
        return dataclasses.replace(self.world, scenario=sc)


def _execute_one(
    rid: str, toml_text: str, world: _World, group_size: int, curve_points: int, nc_dir: str | None
) -> dict[str, Any]:
    """Run one item of a group; its row columns (and its NetCDF with ``nc_dir``)."""
    from .. import __version__
    from ..simulation import run

    sc = Scenario.from_toml(toml_text)
    w = world.for_run(sc)
    t0 = _time.perf_counter()
    r = run(sc, world=w)
    row = run_record(r, curve_points)
    row["wall_seconds"] = _time.perf_counter() - t0
    row["world_seconds"] = world.seconds
    row["world_group_size"] = group_size
    row["commfield_version"] = __version__
    if nc_dir is not None:
        r.save(Path(nc_dir) / f"{rid}.nc")  # atomic
    row["run_id"] = rid
    return row


def _execute_items(
    items: Sequence[tuple[str, str]], curve_points: int, nc_dir: str | None
) -> list[dict[str, Any]]:
    """Run each item on the group's one world; a run that raises gives its traceback."""
    out: list[dict[str, Any]] = []
    world = _World()
    for rid, toml_text in items:
        try:
            out.append(_execute_one(rid, toml_text, world, len(items), curve_points, nc_dir))
        except Exception:
            out.append({"run_id": rid, "error": traceback.format_exc()})
    return out


# -- the Dask client -----------------------------------------------------------------------
def _default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _dask_client(workers: int | None, scheduler: str | None, client: Any) -> Iterator[Any]:
    """A distributed.Client: the one given, one to a scheduler, or one to a new LocalCluster.

    A new LocalCluster's workers ignore Ctrl-C, and its shutdown after Ctrl-C is quiet
    (:mod:`.interrupt`); a Ctrl-C while it starts is raised once it has started, and it
    is closed.
    """
    if client is not None:
        yield client
        return
    from distributed import Client, LocalCluster

    if scheduler is not None:
        c = Client(scheduler)
        try:
            yield c
        finally:
            c.close()
        return
    cluster: Any = None
    local: Any = None
    try:
        with children_block_sigint():
            cluster = LocalCluster(
                n_workers=workers or _default_workers(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # any free port: None would take 8787, maybe in use
            )
            checkpoint("sweep.cluster")
        local = Client(cluster)
        quiet_workers(local)
        yield local
    except KeyboardInterrupt:
        quiet_shutdown()
        raise
    finally:
        if local is not None:
            local.close()
        if cluster is not None:
            cluster.close()


def _group_runs(runs: Sequence[RunSpec]) -> list[list[RunSpec]]:
    """The runs in groups that share a world (:func:`commfield.simulation.world_key`)."""
    from ..simulation import world_key

    groups: dict[str, list[RunSpec]] = {}
    for r in runs:
        key = json.dumps(world_key(r.scenario), sort_keys=True)
        groups.setdefault(key, []).append(r)
    return list(groups.values())


# -- the driver ----------------------------------------------------------------------------
class _Dispatch:
    """Groups submitted to a client a window at a time, their results kept as they come."""

    def __init__(
        self,
        client: Any,
        spec: SweepSpec,
        todo: list[RunSpec],
        res: ResultStore,
        nc_dir: str | None,
    ) -> None:
        from distributed import as_completed

        self.client = client
        self.spec = spec
        self.res = res
        self.nc_dir = nc_dir
        self.pending = list(reversed(_group_runs(todo)))
        self.by_id = {r.run_id: r for r in todo}
        self.inflight: dict[str, list[RunSpec]] = {}
        self.completed = as_completed()
        self.failures = 0

    def window(self) -> int:
        """How many groups to keep in flight: twice the workers' threads, at least 4."""
        try:
            return max(4, 2 * int(sum(self.client.nthreads().values())))
        except Exception:
            return 4

    def top_up(self) -> None:
        """Submit groups until the window is full (at least one when none is in flight)."""
        room = self.window() - len(self.inflight)
        for _ in range(max(1 if not self.inflight else 0, min(room, len(self.pending)))):
            g = self.pending.pop()
            items = [(r.run_id, r.scenario.to_toml(comments=False)) for r in g]
            fut = self.client.submit(
                execute_group,
                items,
                self.spec.curve_points,
                self.nc_dir,
                pure=False,
                key=f"commfield-sweep-{g[0].run_id}-{uuid.uuid4().hex[:8]}",
            )
            self.inflight[fut.key] = g
            self.completed.add(fut)

    def collect(self, fut: Any) -> int:
        """Keep a finished task's rows and failures; returns how many runs it held."""
        g = self.inflight.pop(fut.key)
        try:
            results = fut.result()
        except Exception as err:
            text = f"the Dask task {fut.key} of this run failed: {type(err).__name__}: {err}\n"
            results = [{"run_id": r.run_id, "error": text} for r in g]
        for item in results:
            if "error" in item:
                self.res.fail(item["run_id"], item["error"])
                self.failures += 1
            else:
                self.res.add(table_row(self.by_id[item["run_id"]], item))
        fut.release()
        return len(results)

    def run(self, bar: Any) -> int:
        """Submit and collect every group; returns the number of failed runs."""
        self.top_up()
        first = True
        for fut in self.completed:
            n = self.collect(fut)
            if first:
                first = False
                checkpoint("sweep.workers")
            if bar is not None:
                bar.update(n)
            self.res.maybe_merge()
            if self.pending:
                self.top_up()
        return self.failures


def _execute(
    spec: SweepSpec,
    res: ResultStore,
    todo: list[RunSpec],
    nc_dir: str | None,
    workers: int | None,
    scheduler: str | None,
    client: Any,
    progress: bool,
) -> int:
    """Run ``todo`` on Dask, keeping each row in ``res``; returns the number of failed runs."""
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), unit="run", desc=f"sweep {spec.name}")
    try:
        with _dask_client(workers, scheduler, client) as c:
            return _Dispatch(c, spec, todo, res, nc_dir).run(bar)
    finally:
        if bar is not None:
            bar.close()
        if res.dirty:
            res.merge()


def _check_where(workers: int | None, scheduler: str | None, client: Any) -> None:
    """At most one of workers, scheduler and client; workers an integer >= 1."""
    if sum(x is not None for x in (workers, scheduler, client)) > 1:
        raise ValueError("give at most one of workers, scheduler and client")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")


def _announce(spec: SweepSpec, res: ResultStore, n_todo: int, say: Say) -> None:
    """Say what the sweep holds, what is done and what is left."""
    n_done = len(spec.runs) - n_todo
    say(
        f"commfield sweep '{spec.name}': {len(spec.runs)} runs ({len(spec.seeds)} seeds x "
        f"{len(spec.strategies)} strategies"
        + "".join(f" x {len(v)} {k}" for k, v in spec.axes)
        + f"); {n_done} already finished, {n_todo} to run"
    )
    if res.stray:
        say(
            f"  note: {res.stray} run file(s) in {res.runs_dir} belong to no run of this sweep "
            "(an earlier version of the sweep file); they are left out of the table"
        )


def _nc_dir(out: Path, keep_runs: bool) -> str | None:
    """``OUT/nc`` (made now, absolute) with ``keep_runs``; else None."""
    if not keep_runs:
        return None
    (out / "nc").mkdir(exist_ok=True)
    return str((out / "nc").resolve())


def _run_locked(
    spec: SweepSpec,
    out: Path,
    keep_runs: bool,
    progress: bool,
    say: Say,
    where: tuple[int | None, str | None, Any],
) -> Any:
    """The sweep's runs not yet done, with ``out`` locked; returns the results table."""
    write_sweep_files(out, spec, say)
    res = ResultStore(out, spec)
    todo = [r for r in spec.runs if not res.done(r.run_id)]
    _announce(spec, res, len(todo), say)
    if todo:
        checkpoint("sweep.start")
        failures = _execute(spec, res, todo, _nc_dir(out, keep_runs), *where, progress)
        if failures:
            say(f"  {failures} run(s) failed; tracebacks in {res.failed_dir} (rerun to retry them)")
    path = res.merge()
    say(f"results: {path} ({len(res.rows)} of {len(spec.runs)} runs)")
    return load_results(out)


def run_sweep(
    sweep: SweepSpec | str | os.PathLike[str] | dict[str, Any],
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    keep_runs: bool = False,
    progress: bool = True,
    summary: bool = True,
    log: Say | None = print,
) -> Any:
    """Run a sweep (resuming in ``out``); returns the results table (pyarrow).

    Parameters
    ----------
    sweep : SweepSpec, path, TOML text or dict
        The sweep (:func:`load_sweep` checks it before anything starts).
    out : path
        The results directory.
    workers : int, optional
        Worker processes of the local cluster (default: the cores available).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:8786``) instead of a local cluster.
    client : distributed.Client, optional
        Use this client (and its cluster) as it is.
    keep_runs : bool
        Also write each run's NetCDF to ``out/nc/<run_id>.nc``.
    progress : bool
        Show a tqdm progress bar.
    summary : bool
        Write and print the summary at the end.
    log : callable or None
        Where messages go (default ``print``).

    A run that raises is recorded in ``out/failed/`` and left for the next invocation;
    the table then lacks it. Runs already in ``out`` are not run again.
    """
    spec = sweep if isinstance(sweep, SweepSpec) else load_sweep(sweep)
    _check_where(workers, scheduler, client)
    say: Say = log if log is not None else (lambda *a, **k: None)
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    lock = SweepLock(outp)
    try:
        table = _run_locked(spec, outp, keep_runs, progress, say, (workers, scheduler, client))
    finally:
        lock.release()
    if summary and len(table) > 0:
        checkpoint("sweep.summary")
        s = summarize(outp)
        say(s.text)
        say("wrote " + ", ".join(str(p) for p in s.paths))
    return table


def replay(out: str | os.PathLike[str], rid: str) -> Any:
    """Run a finished run of a sweep again from its record; returns the :class:`Run`."""
    from ..simulation import run

    sc = record_scenario(out, rid)
    with single_threaded():
        return run(sc)
