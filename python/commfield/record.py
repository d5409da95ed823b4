"""The record of a mission: the xarray Dataset a run writes, and reading it back.

:func:`make_dataset` collects, after the loop, the kernel's history (positions, modes,
delivered packets, Pi(t)), the final maps, the world the mission started from (true
field and SNR, lambda-bar, the learning samples), the fit and the loop's statistics as
attributes, and, with online learning, every channel-model update. :class:`Run` wraps
the Dataset; :meth:`Run.save` and :func:`load_run` write and read it as NetCDF-4.

The file follows the CF conventions 1.8 (``cfchecks`` reports no error or warning on it):
every variable has ``units`` (``1`` for probabilities, counts and indices, ``dB`` for SNR,
``m``, ``s``) or, for modes and booleans, ``flag_values``/``flag_meanings``; x and y are
projected coordinates in metres; ``time`` is the elapsed mission time in seconds (see
:func:`commfield.files.time_attrs` for why it is not a CF calendar time). The field s(q)
is a dimensionless signal (the paper's P(q, 0) = 1), so its estimate, and the variances
P in the field's units squared, have units ``1``. One variable has no single unit:
``update_params`` holds the five channel parameters (dB, 1, dB^2, m, dB^2), named in its
``param_units`` attribute. ``commfield_format_version`` marks a commfield run file.

A run in a real place adds, when it has obstacles, ``obstacle_height`` (m, on ``x``, ``y``),
``line_of_sight`` (a flag: the base antenna sees the cell's antenna) and ``mean_P_free``
(on ``time``: Pi(t) / |W_free|, the mean of P over the cells without an obstacle), with the
attributes ``obstacles_source`` and ``antenna_height``; with ``channel.kind = "map"`` the
attributes ``channel_kind``, ``channel_map`` (as the scenario names it),
``channel_map_path`` (the file read) and ``map_floored_cells`` (cells that took the floor).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _core
from .files import (
    CF_CONVENTIONS,
    bool_flag_attrs,
    decode_netcdf,
    is_temporary,
    time_attrs,
    with_grid_mapping,
    write_netcdf,
    xy_attrs,
)
from .model import PARAM_NAMES, ChannelModel
from .scenario import Scenario

if TYPE_CHECKING:
    from .online import OnlineLearner, Update
    from .world import World

__all__ = ["RUN_FORMAT_VERSION", "LoopStats", "Run", "load_run", "make_dataset"]

#: Version of the run file's layout (``commfield_format_version``). Raise it when a
#: change means an older commfield would misread a new file; :func:`load_run` refuses
#: files of a newer version.
RUN_FORMAT_VERSION = 1

#: Units of the field s(q): a dimensionless signal (see the module docstring).
FIELD_UNITS = "1"
#: Units of the variances P of its estimate: the field's units squared.
VARIANCE_UNITS = "1"

# A variable: (dimensions, values, attributes).
_Var = tuple[tuple[str, ...], Any, dict[str, Any]]


@dataclass
class LoopStats:
    """What the event loop reports: its wall time and how many events and decisions."""

    loop_seconds: float
    n_events: int
    n_decisions: int


def make_dataset(
    sc: Scenario,
    world: World,
    mission: Any,
    strategy: Any,
    stats: LoopStats,
    learner: OnlineLearner | None = None,
) -> Any:
    """The Dataset of a finished mission (see the module docstring).

    ``sc`` is the run's own scenario, which may differ from the world's outside
    :func:`commfield.world.world_key`.
    """
    import xarray as xr

    attrs = _run_attrs(sc, world, strategy, stats)
    attrs.update(_online_attrs(sc, learner))
    attrs.update(_place_attrs(world))
    attrs.update(_end_attrs(mission, sc.n_robots))
    online_vars = _online_vars(sc, world, learner)
    h = mission.history()
    data = {
        **_history_vars(h),
        **_map_vars(world, mission, sc.n_robots),
        **_obstacle_vars(world),
        **_free_history_vars(world, h),
        **online_vars,
    }
    coords = _coords(world, np.asarray(h["time"], dtype=np.float64), sc.n_robots, bool(online_vars))
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    return with_grid_mapping(ds, getattr(world, "crs", None))


def _coords(
    world: World, time: Any, n_robots: int, online: bool
) -> dict[str, tuple[str, Any, dict[str, Any]]]:
    """The coordinates: mission time, robot index, x/y labels, parameter names, cell centres."""
    grid = world.grid
    labels = {"long_name": "position component (the workspace's x and y axes)"}
    return {
        "time": ("time", time, time_attrs()),
        "robot": (
            "robot",
            np.arange(n_robots, dtype=np.int64),
            {"long_name": "robot index (0-based)", "units": "1"},
        ),
        "xy": ("xy", np.array(["x", "y"]), labels),
        **(
            {"param": ("param", np.array(PARAM_NAMES), {"long_name": "channel parameter name"})}
            if online
            else {}
        ),
        "x": ("x", grid.x(), xy_attrs("x")),
        "y": ("y", grid.y(), xy_attrs("y")),
    }


def _run_attrs(sc: Scenario, world: World, strategy: Any, stats: LoopStats) -> dict[str, Any]:
    """The run's settings, its fit and the loop's statistics."""
    described = strategy.describe() if hasattr(strategy, "describe") else {}
    name = described.get("strategy", getattr(strategy, "name", type(strategy).__name__))
    return {
        "Conventions": CF_CONVENTIONS,
        "title": "commfield mission run",
        "commfield_format_version": RUN_FORMAT_VERSION,
        "commfield_version": _core.__version__,
        "scenario": sc.to_toml(),
        "seed": int(sc.seed),
        "strategy": str(name),
        "switching": str(described.get("switching", "")),
        "n_robots": sc.n_robots,
        "n_steps": int(sc.n_steps),
        "dt": float(sc.run.dt),
        "T": float(sc.run.T),
        "cell": float(world.grid.cell),
        "threshold": float(sc.channel.threshold),
        "base": [float(v) for v in sc.channel.base],
        "base_height": float(sc.channel.base_height),
        "Pbar": float(sc.controller.Pbar),
        "P0": float(sc.sensing.P0),
        "field_source": world.field_source,
        "learning_method": sc.learning.method,
        **_fit_attrs(sc, world),
        "loop_seconds": float(stats.loop_seconds),
        "n_events": int(stats.n_events),
        "n_decisions": int(stats.n_decisions),
    }


def _end_attrs(mission: Any, n_robots: int) -> dict[str, Any]:
    """When the mission ended (``end_time``, s; before T with ``run.stop_when_done``:
    ``ended_early`` = 1) and when each robot became done (``done_time``, s; NaN: never)."""
    done = getattr(mission, "done_time", None)
    done_time = [float(v) for v in done()] if done is not None else [math.nan] * n_robots
    early = getattr(mission, "ended_early", None)
    return {
        "end_time": float(mission.time()),
        "ended_early": int(bool(early())) if early is not None else 0,
        "done_time": done_time,
    }


def _fit_attrs(sc: Scenario, world: World) -> dict[str, Any]:
    """The fitted channel parameters, the fit's log-likelihood, report and warnings."""
    model = world.model
    rep = getattr(model, "report_", None)
    if sc.learning.method == "truth" or rep is None:
        fit_ll = float(model.log_likelihood())
        extra = {"fit_n_evaluations": 0, "fit_converged": 1, "fit_bounds_binding": ""}
    else:
        fit_ll = float(rep.log_likelihood)
        extra = {
            "fit_n_evaluations": int(rep.n_evaluations),
            "fit_converged": int(rep.converged),
            "fit_bounds_binding": ",".join(rep.bounds_binding),
        }
    return {
        **{f"fit_{k}": float(v) for k, v in zip(PARAM_NAMES, _param_values(model))},
        "fit_log_likelihood": fit_ll,
        **extra,
        "fit_warnings": "\n".join(world.fit_warnings),
    }


def _param_values(model: ChannelModel) -> list[float]:
    p = model.params_
    return [p.K_PL, p.n_PL, p.zeta2, p.beta, p.omega2]


def _history_vars(h: Any) -> dict[str, _Var]:
    """The kernel's recorded history ``h``: one row every ``run.record_every`` steps."""
    modes = np.asarray(h["mode"]).astype(np.int8)
    return {
        "position": (
            ("time", "robot", "xy"),
            np.asarray(h["position"], dtype=np.float64),
            {"long_name": "robot position xi(t)", "units": "m"},
        ),
        "mode": (
            ("time", "robot"),
            modes,
            {
                "long_name": "robot mode",
                "flag_values": np.arange(4, dtype=np.int8),
                "flag_meanings": "stopped gradient go_to_target wait",
            },
        ),
        "connected": (
            ("time", "robot"),
            np.asarray(h["delivered"], dtype=bool),
            {
                "long_name": "packet reached the fusion center (true SNR >= threshold, Eq. 2)",
                **bool_flag_attrs("lost", "delivered"),
            },
        ),
        "mean_P": (
            ("time",),
            np.asarray(h["mean_P"], dtype=np.float64),
            {
                "long_name": "Pi(t) / |W|: spatial mean of P at the fusion center (Fig. 5)",
                "units": VARIANCE_UNITS,
            },
        ),
        "mean_P_connected": (
            ("time",),
            np.asarray(h["mean_P_connected"], dtype=np.float64),
            {
                "long_name": "spatial mean of P over the true connected region C",
                "units": VARIANCE_UNITS,
            },
        ),
    }


def _map_vars(world: World, mission: Any, n: int) -> dict[str, _Var]:
    """The final maps, the world's maps, the packet counts and the learning samples."""
    xy = ("x", "y")
    P = np.asarray(mission.P(), dtype=np.float64)
    P_local = np.stack([np.asarray(mission.P_local(k), dtype=np.float64) for k in range(n)])
    return {
        "P": (
            xy,
            P,
            {
                "long_name": "final error variance P(q, T) at the fusion center",
                "units": VARIANCE_UNITS,
            },
        ),
        "P_local": (
            ("robot", "x", "y"),
            P_local,
            {"long_name": "final local assessments P_l(q, T) (Eq. 10)", "units": VARIANCE_UNITS},
        ),
        "s_hat": (
            xy,
            np.asarray(mission.s_hat(), dtype=np.float64),
            {"long_name": "final estimate of s", "units": FIELD_UNITS},
        ),
        "s": (xy, world.field, {"long_name": "true field s(q)", "units": FIELD_UNITS}),
        "snr_db": (
            xy,
            world.truth.snr_db,
            {"long_name": "true SNR to the fusion center", "units": "dB"},
        ),
        "lambda_bar": (
            xy,
            world.lambda_bar,
            {"long_name": "predicted probability of connectivity (Eq. 7)", "units": "1"},
        ),
        "packets": (
            ("robot",),
            np.asarray(mission.delivered_counts(), dtype=np.int64),
            {"long_name": "packets delivered to the fusion center", "units": "1"},
        ),
        "samples": (
            ("sample", "xy"),
            world.samples,
            {"long_name": "channel learning sample positions", "units": "m"},
        ),
        "sample_snr_db": (
            ("sample",),
            world.sample_snr_db,
            {"long_name": "sampled SNR", "units": "dB"},
        ),
    }


def _place_attrs(world: World) -> dict[str, Any]:
    """Attributes of a real place: the map the channel came from, the obstacles' source.

    None for the paper's world (a simulated channel without obstacles), whose record
    stays as it was."""
    sc = world.scenario
    attrs: dict[str, Any] = {}
    if sc.channel.kind == "map":
        path = getattr(world.truth, "path", "")
        attrs.update(
            {
                "channel_kind": "map",
                "channel_map": sc.channel.map,
                "channel_map_path": str(path),
                "map_floored_cells": int(np.count_nonzero(getattr(world.truth, "floored", 0))),
            }
        )
    if world.obstacles is not None:
        attrs["channel_kind"] = sc.channel.kind
        attrs["obstacles_source"] = world.obstacles_source
        attrs["antenna_height"] = float(world.obstacles.antenna_height)
    return attrs


def _free_history_vars(world: World, h: Any) -> dict[str, _Var]:
    """``mean_P_free`` on time (Pi(t) / |W_free|, the kernel's sum over the cells without an
    obstacle) when the world has obstacles."""
    if world.obstacles is None or "mean_P_free" not in h:
        return {}
    return {
        "mean_P_free": (
            ("time",),
            np.asarray(h["mean_P_free"], dtype=np.float64),
            {
                "long_name": "Pi(t) / |W_free|: spatial mean of P over the free cells "
                "(obstacle_height = 0)",
                "units": VARIANCE_UNITS,
            },
        )
    }


def _obstacle_vars(world: World) -> dict[str, _Var]:
    """``obstacle_height`` and ``line_of_sight`` on (x, y) when the world has obstacles."""
    if world.obstacles is None:
        return {}
    xy = ("x", "y")
    out: dict[str, _Var] = {
        "obstacle_height": (
            xy,
            np.asarray(world.obstacles.heights, dtype=np.float64),
            {
                "long_name": "obstacle top above the ground (0: a free cell)",
                "units": "m",
            },
        )
    }
    if world.line_of_sight is not None:
        out["line_of_sight"] = (
            xy,
            np.asarray(world.line_of_sight, dtype=bool),
            {
                "long_name": "line of sight from the base antenna to the cell's antenna",
                **bool_flag_attrs("nlos", "los"),
            },
        )
    return out


def _online_attrs(sc: Scenario, learner: OnlineLearner | None) -> dict[str, Any]:
    """Attributes of the online learning (only ``channel_learning`` without a learner)."""
    ln = sc.learning
    attrs: dict[str, Any] = {"channel_learning": ln.channel_learning}
    if learner is None:
        return attrs
    ups = learner.updates
    attrs.update(
        {
            "online_every": float(ln.online_every),
            "online_samples": int(ln.online_samples),
            "online_refit": int(bool(ln.online_refit)),
            "online_latency": float(ln.online_latency),
            "online_neighbors": int(ln.online_neighbors),
            "online_updates": len(ups),
            "online_skipped": int(learner.skipped),
            "online_compute_seconds": float(sum(u.seconds for u in ups)),
            "online_wait_seconds": float(learner.wait_seconds),
        }
    )
    return attrs


def _online_vars(sc: Scenario, world: World, learner: OnlineLearner | None) -> dict[str, _Var]:
    """Variables of the online learning: every update, each robot's last map and samples."""
    if learner is None:
        return {}
    lam = np.stack([world.lambda_bar if m is None else m for m in learner.final_maps])
    return {
        **_update_vars(learner.updates, float(sc.run.dt)),
        "lambda_bar_learned": (
            ("robot", "x", "y"),
            lam,
            {
                "long_name": "lambda-bar of each robot's last channel-model "
                "update (the initial map before one); strategies "
                "that learn plan on it",
                "units": "1",
            },
        ),
        "samples_robot": (
            ("robot", "x", "y"),
            learner.known_maps(),
            {
                "long_name": "cells whose SNR each robot knew at T",
                **bool_flag_attrs("unknown", "known"),
            },
        ),
    }


def _update_vars(ups: list[Update], dt: float) -> dict[str, _Var]:
    """One entry per channel-model update, in the order they were handed over."""
    params = np.array([x.params for x in ups], dtype=np.float64).reshape(len(ups), len(PARAM_NAMES))
    u = ("update",)
    return {
        "update_robot": (
            u,
            np.array([x.robot for x in ups], dtype=np.int64),
            {"long_name": "robot whose model was updated (index)", "units": "1"},
        ),
        "update_reason": (
            u,
            np.array([x.reason for x in ups], dtype=str),
            {"long_name": "what triggered it: time or samples"},
        ),
        "update_start": (
            u,
            np.array([x.trigger_step * dt for x in ups]),
            {"long_name": "time the update began", "units": "s"},
        ),
        "update_time": (
            u,
            np.array([x.apply_step * dt for x in ups]),
            {"long_name": "time the robot began to plan on it", "units": "s"},
        ),
        "update_samples": (
            u,
            np.array([x.n_samples for x in ups], dtype=np.int64),
            {"long_name": "samples the model conditions on", "units": "1"},
        ),
        "update_params": (
            ("update", "param"),
            params,
            {
                "long_name": "channel parameters of the update "
                "(K_PL dB, n_PL, zeta2 dB^2, beta m, omega2 dB^2)",
                "param_units": "dB 1 dB2 m dB2",
                "comment": "no single units attribute: each parameter has its own "
                "(param_units, in the order of the param coordinate)",
            },
        ),
        "update_seconds": (
            u,
            np.array([x.seconds for x in ups]),
            {"long_name": "wall time of the update's computation", "units": "s"},
        ),
        "update_cells": (
            u,
            np.array([x.cells for x in ups], dtype=np.int64),
            {
                "long_name": "cells predicted anew (the others' neighbour sets did not change)",
                "units": "1",
            },
        ),
    }


#: Global attributes of a run *file* that the dataset in memory does not carry: when and
#: by what it was written (they would make two identical runs differ).
FILE_ATTRS = ("history", "source")


class Run:
    """A finished mission: ``dataset`` (xarray) plus metrics, saving and its scenario.

    ``file_attrs`` holds the run file's ``history`` and ``source`` when the run was read
    by :func:`load_run` (empty for a run made in this process); :meth:`save` appends to
    that history.
    """

    def __init__(self, dataset: Any, file_attrs: dict[str, Any] | None = None) -> None:
        self.dataset = dataset
        self.file_attrs: dict[str, Any] = dict(file_attrs or {})

    @property
    def scenario(self) -> Scenario:
        """The scenario the run was made from (parsed from the ``scenario`` attribute).

        A run on a radio map (``channel.kind = "map"``) names the map by its path: parsing
        it reads the map's header, so the map must still be there."""
        return Scenario.from_toml(self.dataset.attrs["scenario"])

    @property
    def loop_seconds(self) -> float:
        return float(self.dataset.attrs["loop_seconds"])

    def metrics(self) -> dict[str, Any]:
        """See :func:`commfield.metrics.compute`."""
        from .metrics import compute

        return compute(self.dataset)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the dataset as NetCDF-4 (engine h5netcdf, CF-1.8); returns the path.

        The file is written under a temporary name beside ``path`` and renamed over it
        when complete (:func:`commfield.files.atomic_write`): a process killed during
        the save leaves the previous ``path`` intact. Booleans are stored as ``int8``
        flags and strings as character arrays (:func:`commfield.files.encode_netcdf`);
        :func:`load_run` restores both. The file's global attributes add ``history``
        (when and by which commfield it was written) and ``source``, which the dataset in
        memory does not carry (they would make two identical runs differ); :func:`load_run`
        puts them in :attr:`file_attrs`.
        """
        from . import __version__

        stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        ds = self.dataset.copy()
        ds.attrs.setdefault("commfield_format_version", RUN_FORMAT_VERSION)
        ds.attrs.setdefault("title", "commfield mission run")
        old = str(self.file_attrs.get("history", "")).rstrip("\n")
        if old and "history" not in ds.attrs:
            ds.attrs["history"] = old
        return write_netcdf(
            ds,
            path,
            history=f"{stamp} written by commfield {__version__} (Run.save)",
            attrs={"source": f"commfield {__version__} mission simulation"},
        )

    def __reduce__(self) -> tuple[Any, tuple[Any, dict[str, Any]]]:
        """Pickle through the dataset, loaded into memory first: a run read lazily by
        :func:`load_run` arrives whole, not as a handle to a file the receiver may lack."""
        return (Run, (self.dataset.compute(), dict(self.file_attrs)))

    def __repr__(self) -> str:
        a = self.dataset.attrs
        return (
            f"Run(strategy={a.get('strategy')!r}, seed={a.get('seed')}, "
            f"n_robots={a.get('n_robots')}, n_steps={a.get('n_steps')}, "
            f"loop_seconds={a.get('loop_seconds', float('nan')):.3g})"
        )


def load_run(path: str | os.PathLike[str]) -> Run:
    """Read a run written by :meth:`Run.save`.

    Raises
    ------
    ValueError
        If ``path`` does not exist, is the temporary of an interrupted save, is not a
        readable NetCDF file, is a NetCDF file but not a commfield run (no
        ``commfield_format_version`` attribute; the message says what it holds), or was
        written in a newer run format than this commfield reads.

    Notes
    -----
    Runs written before run files carried a format version (title
    ``"commfield mission run"`` and a ``scenario`` attribute) are read as format 0, whose
    layout is that of format 1 without the CF encoding.
    """
    import xarray as xr

    p = Path(path)
    _check_run_path(p)
    try:
        ds = xr.load_dataset(p, engine="h5netcdf", decode_times=False, decode_timedelta=False)
    except (OSError, ValueError) as err:
        raise ValueError(f"run file {str(p)!r} is not a readable NetCDF run: {err}") from None
    _check_run_format(p, ds)
    file_attrs = {k: ds.attrs.pop(k) for k in FILE_ATTRS if k in ds.attrs}
    return Run(decode_netcdf(ds), file_attrs)


def _check_run_path(p: Path) -> None:
    if not p.is_file():
        raise ValueError(f"run file {str(p)!r} does not exist")
    target = is_temporary(p)
    if target is not None:
        raise ValueError(
            f"{str(p)!r} is the temporary file of an interrupted save of {target!r}, not a "
            f"run; the next save of {target!r} removes it"
        )


def _check_run_format(p: Path, ds: Any) -> None:
    a = ds.attrs
    version = a.get("commfield_format_version")
    if version is None:
        if a.get("title") == "commfield mission run" and "scenario" in a:
            return  # a run written before the format version (format 0)
        names = ", ".join(sorted(str(v) for v in ds.variables)) or "none"
        what = f" (title {a['title']!r})" if "title" in a else ""
        raise ValueError(
            f"{str(p)!r} is not a commfield run file (no commfield_format_version attribute); "
            f"it holds variables {names}{what}"
        )
    try:
        v = int(np.asarray(version).reshape(-1)[0])
    except (TypeError, ValueError, IndexError):
        raise ValueError(
            f"{str(p)!r}: commfield_format_version must be an integer, got {version!r}"
        ) from None
    if v > RUN_FORMAT_VERSION:
        by = a.get("commfield_version", "a newer commfield")
        raise ValueError(
            f"{str(p)!r} is a commfield run in format {v} (written by commfield {by}); this "
            f"commfield ({_core.__version__}) reads formats up to {RUN_FORMAT_VERSION}: "
            "upgrade commfield to read it"
        )
