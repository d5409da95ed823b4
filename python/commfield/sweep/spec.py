"""The sweep file: parsing and checking it into a :class:`SweepSpec` of :class:`RunSpec`.

The layout, the seeds and the run ids are described in :mod:`commfield.sweep`. Every
run's scenario is built by :func:`load_sweep`, so a bad value is a ValueError before any
run starts.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import baselines as _baselines  # noqa: F401  (registers the baseline strategies)
from ..scenario import Scenario
from ..strategies import available_strategies
from ..tomlio import read_toml, toml_value

__all__ = [
    "SWEEP_KEYS",
    "RunSpec",
    "SweepSpec",
    "axis_column",
    "derived_seed",
    "load_sweep",
    "run_id",
]

#: The top-level keys of a sweep file.
SWEEP_KEYS = ("name", "root_seed", "base", "set", "axes", "reference", "curve_points")
_SEED_MOD = 2**63  # TOML integers are signed 64-bit


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep."""

    index: int
    run_id: str
    seed_index: int
    seed: int
    strategy: str
    values: dict[str, Any]  # axis key -> value (canonical, as the scenario holds it)
    overrides: tuple[str, ...]  # key=value over the base scenario
    scenario: Scenario


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked sweep: the base scenario, the axes and every run."""

    name: str
    root_seed: int
    base: Scenario
    seeds: tuple[int, ...]
    strategies: tuple[str, ...]
    axes: tuple[tuple[str, tuple[Any, ...]], ...]  # the other axes, in file order
    reference: str
    curve_points: int
    source: str = ""  # the sweep file's text
    runs: tuple[RunSpec, ...] = field(default=(), repr=False)

    @property
    def axis_keys(self) -> tuple[str, ...]:
        """The scenario keys of the axes other than seeds and strategies."""
        return tuple(k for k, _ in self.axes)

    def to_json(self) -> dict[str, Any]:
        """The expanded sweep (written to ``OUT/sweep.json``)."""
        return {
            "name": self.name,
            "root_seed": self.root_seed,
            "seeds": list(self.seeds),
            "strategies": list(self.strategies),
            "axes": {k: [_plain(v) for v in vals] for k, vals in self.axes},
            "reference": self.reference,
            "curve_points": self.curve_points,
            "run_ids": [r.run_id for r in self.runs],
        }


def derived_seed(root_seed: int, r: int) -> int:
    """The scenario seed of realisation ``r`` (see :mod:`commfield.sweep`)."""
    state = np.random.SeedSequence(root_seed, spawn_key=(r,)).generate_state(1, np.uint64)[0]
    return int(state) % _SEED_MOD


def run_id(scenario: Scenario) -> str:
    """The stable id of a run: 16 hex digits of the SHA-256 of its scenario TOML."""
    return hashlib.sha256(scenario.to_toml(comments=False).encode("utf-8")).hexdigest()[:16]


def axis_column(v: Any) -> Any:
    """An axis value as a table cell: numbers, strings and flags as they are, pairs as TOML."""
    return toml_value(v) if isinstance(v, (tuple, list)) else v


def _plain(v: Any) -> Any:
    """Tuples (nested) as lists, as JSON reads them back."""
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


# -- reading the file ----------------------------------------------------------------------
def _read_source(
    source: str | os.PathLike[str] | dict[str, Any],
) -> tuple[dict[str, Any], str, Path | None]:
    """The sweep's tables, its text ("" for a dict) and the file it came from."""
    if isinstance(source, dict):
        return source, "", None
    src = read_toml(
        source,
        what="sweep",
        caller="load_sweep",
        accepts="a path, TOML text or a dict",
        parse_error="sweep file does not parse as TOML: {err}",
        one_line_is_path=True,
    )
    return src.data, src.text, src.path


def _flatten_table(d: Any, prefix: str, what: str) -> dict[str, Any]:
    """Nested tables of scenario keys as one table of dotted keys."""
    if not isinstance(d, dict):
        raise ValueError(f"sweep key '{what}' must be a table of scenario keys, got {d!r}")
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten_table(v, key + ".", what))
        else:
            out[key] = v
    return out


def _int_value(key: str, v: Any, lo: int) -> int:
    """A top-level integer key, checked to be at least ``lo``."""
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise ValueError(f"sweep key '{key}' = {v!r} is not allowed; allowed: an integer >= {lo}")
    return int(v)


def _check_keys(data: dict[str, Any]) -> None:
    """Raise on a top-level key that is not one of :data:`SWEEP_KEYS`."""
    unknown = [k for k in data if k not in SWEEP_KEYS]
    if unknown:
        raise ValueError(f"unknown sweep key '{unknown[0]}'; allowed: {', '.join(SWEEP_KEYS)}")


def _name(data: dict[str, Any], default: str) -> str:
    """The sweep's label: ``name``, or the file's stem."""
    name = data.get("name", default)
    if not isinstance(name, str) or not name:
        raise ValueError(f"sweep key 'name' = {name!r} is not allowed; allowed: a non-empty string")
    return name


# -- the base scenario ---------------------------------------------------------------------
def _base_file(raw: str, base_dir: Path | None) -> Scenario:
    """``base = "file.toml"``: a scenario file, relative to the sweep file."""
    p = Path(raw)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    if not p.is_file():
        raise ValueError(
            f"sweep key 'base' = {raw!r}: no scenario file {str(p)!r}; allowed: "
            '"paper", "city", a scenario file path (relative to the sweep file) or a table'
        )
    try:
        return Scenario.from_toml(p)
    except ValueError as err:
        raise ValueError(f"sweep key 'base' = {raw!r} (scenario file {str(p)!r}): {err}") from None


def _load_base(raw: Any, base_dir: Path | None) -> Scenario:
    """The ``base`` key: a preset ("paper", the default, or "city"), a scenario file or an
    inline table."""
    if raw is None or raw == "paper":
        return Scenario.paper()
    if raw == "city":
        return Scenario.city()
    if isinstance(raw, str):
        return _base_file(raw, base_dir)
    if isinstance(raw, dict):
        try:
            return Scenario.from_dict(raw, base_dir=base_dir)
        except ValueError as err:
            raise ValueError(f"sweep key 'base': {err}") from None
    raise ValueError(
        f'sweep key \'base\' = {raw!r} is not allowed; allowed: "paper", "city", a '
        "scenario file path or a table"
    )


def _apply_set(base: Scenario, raw: Any) -> Scenario:
    """The base after the ``[set]`` table's changes."""
    changes = _flatten_table(raw, "", "set")
    if not changes:
        return base
    for k in changes:
        if k in ("seed", "strategy"):
            raise ValueError(f"sweep [set] key '{k}': set it with the axes 'seeds' / 'strategies'")
    try:
        return base.replace(**changes)
    except ValueError as err:
        raise ValueError(f"sweep [set]: {err}") from None


# -- the axes ------------------------------------------------------------------------------
def _axes_table(data: dict[str, Any]) -> dict[str, Any]:
    """The ``[axes]`` table with dotted keys; it must exist and not be empty."""
    if "axes" not in data:
        raise ValueError("sweep file needs an [axes] table (seeds, strategies, scenario keys)")
    axes_raw = _flatten_table(data["axes"], "", "axes")
    if not axes_raw:
        raise ValueError(
            "sweep [axes] is empty; give seeds, strategies and/or scenario keys with "
            "lists of values"
        )
    return axes_raw


def _check_values(key: str, raw: Any) -> tuple[Any, ...]:
    """An axis's values: a non-empty list."""
    if isinstance(raw, (str, bytes, dict)) or not isinstance(raw, list):
        raise ValueError(
            f"sweep axis '{key}' = {raw!r} is not allowed; allowed: a non-empty list of values"
        )
    if len(raw) == 0:
        raise ValueError(f"sweep axis '{key}' is empty; allowed: a non-empty list of values")
    return tuple(raw)


def _seed_list(raw: list[Any]) -> tuple[int, ...]:
    """``seeds = [s0, s1, ...]``: the seeds as given, each in [0, 2^63)."""
    vals = _check_values("seeds", raw)
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < _SEED_MOD:
            raise ValueError(
                f"sweep axis 'seeds' value {v!r} is not allowed; allowed: integers in [0, 2^63)"
            )
    return tuple(int(v) for v in vals)


def _seeds_axis(raw: Any, base: Scenario, root_seed: int) -> tuple[int, ...]:
    """The seeds axis: the base's seed, a count of derived seeds, or a list of seeds."""
    if raw is None:
        seeds: tuple[int, ...] = (base.seed,)
    elif isinstance(raw, bool) or not isinstance(raw, (int, list)):
        raise ValueError(
            f"sweep axis 'seeds' = {raw!r} is not allowed; allowed: a count >= 1 or a "
            "non-empty list of seeds"
        )
    elif isinstance(raw, int):
        if raw < 1:
            raise ValueError(
                f"sweep axis 'seeds' = {raw!r} is empty; allowed: a count >= 1 or a "
                "non-empty list of seeds"
            )
        seeds = tuple(derived_seed(root_seed, r) for r in range(raw))
    else:
        seeds = _seed_list(raw)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"sweep axis 'seeds' repeats a seed: {list(seeds)!r}")
    return seeds


def _strategies_axis(raw: Any, base: Scenario) -> tuple[str, ...]:
    """The strategies axis: the base's strategy or a list of known, distinct names."""
    if raw is None:
        return (base.strategy,)
    known = available_strategies()
    strategies = _check_values("strategies", raw)
    for s in strategies:
        if not isinstance(s, str) or s not in known:
            raise ValueError(
                f"sweep axis 'strategies': unknown strategy {s!r}; allowed: {', '.join(known)}"
            )
    if len(set(strategies)) != len(strategies):
        raise ValueError(f"sweep axis 'strategies' repeats a strategy: {list(strategies)!r}")
    return strategies


def _scenario_axis(key: str, raw: Any, base: Scenario) -> tuple[str, tuple[Any, ...]]:
    """One scenario-key axis, each value checked alone and made canonical."""
    if key in ("seed", "strategy"):
        raise ValueError(f"sweep axis '{key}': use the axis '{key}s' instead")
    try:
        base.get(key)
    except ValueError as err:
        raise ValueError(f"sweep axis '{key}': {err}") from None
    vals = _check_values(key, raw)
    canon = []
    for v in vals:
        if isinstance(v, dict):
            raise ValueError(
                f"sweep axis '{key}' value {v!r} is not allowed; allowed: a value of '{key}'"
            )
        try:
            canon.append(base.replace(**{key: v}).get(key))
        except ValueError as err:
            raise ValueError(f"sweep axis '{key}' value {v!r}: {err}") from None
    if len({json.dumps(_plain(c)) for c in canon}) != len(canon):
        raise ValueError(f"sweep axis '{key}' repeats a value: {list(vals)!r}")
    return key, tuple(canon)


# -- the reference -------------------------------------------------------------------------
def _reference(raw: Any, strategies: tuple[str, ...]) -> str:
    """The ``reference`` key: a swept strategy (default "aware" or the first) or ``key=value``."""
    if raw is None:
        return "aware" if "aware" in strategies else strategies[0]
    if not isinstance(raw, str) or ("=" not in raw and raw not in strategies):
        raise ValueError(
            f"sweep key 'reference' = {raw!r} is not allowed; allowed: one of the "
            f"swept strategies ({', '.join(strategies)}) or '<axis key>=<value>' of a "
            "swept axis"
        )
    return raw


def _axis_reference(
    reference: str, axes: list[tuple[str, tuple[Any, ...]]], strategies: tuple[str, ...]
) -> str:
    """A ``key=value`` reference checked against the swept axes (and tidied); others as given."""
    if "=" not in reference:
        return reference
    ref_key, ref_value = (s.strip() for s in reference.split("=", 1))
    values = dict(axes).get(ref_key)
    if values is None or ref_value not in [str(axis_column(v)) for v in values]:
        swept = (
            ", ".join(f"{k}={axis_column(v)}" for k, vs in axes for v in vs)
            or "no axis but seeds and strategies"
        )
        raise ValueError(
            f"sweep key 'reference' = {reference!r} is not allowed; allowed: a swept "
            f"strategy ({', '.join(strategies)}) or one value of a swept axis "
            f"({swept})"
        )
    return f"{ref_key}={ref_value}"


# -- the whole sweep -----------------------------------------------------------------------
def load_sweep(source: str | os.PathLike[str] | dict[str, Any]) -> SweepSpec:
    """Parse and check a sweep: a file path, TOML text, or a dict of the file's layout.

    Every run's scenario is built here, so any bad value is a ValueError now, before a
    run starts. The checks run in the file's order (top-level keys, base, ``[set]``,
    seeds, strategies, reference, the other axes), so the first bad key is the one named.
    """
    data, text, path = _read_source(source)
    _check_keys(data)
    name = _name(data, "sweep" if path is None else path.stem)
    root_seed = _int_value("root_seed", data.get("root_seed", 0), 0)
    curve_points = _int_value("curve_points", data.get("curve_points", 101), 2)
    base_dir = None if path is None else path.resolve().parent
    base = _apply_set(_load_base(data.get("base"), base_dir), data.get("set", {}))

    axes_raw = _axes_table(data)
    seeds = _seeds_axis(axes_raw.pop("seeds", None), base, root_seed)
    strategies = _strategies_axis(axes_raw.pop("strategies", None), base)
    reference = _reference(data.get("reference"), strategies)
    axes = [_scenario_axis(key, raw, base) for key, raw in axes_raw.items()]
    reference = _axis_reference(reference, axes, strategies)

    spec = SweepSpec(
        name, root_seed, base, seeds, strategies, tuple(axes), reference, curve_points, text
    )
    return dataclasses.replace(spec, runs=tuple(_expand(spec)))


def _expand(spec: SweepSpec) -> Iterator[RunSpec]:
    """Every run, seeds outermost and strategies innermost."""
    keys = spec.axis_keys
    combos = list(itertools.product(*(vals for _, vals in spec.axes)))
    ids: dict[str, int] = {}
    cases = itertools.product(enumerate(spec.seeds), combos, spec.strategies)
    for index, ((r, seed), combo, strategy) in enumerate(cases):
        changes = {"seed": seed, "strategy": strategy, **dict(zip(keys, combo))}
        try:
            sc = spec.base.replace(**changes)
        except ValueError as err:
            shown = ", ".join(f"{k} = {toml_value(v)}" for k, v in changes.items())
            raise ValueError(f"sweep run {index} ({shown}): {err}") from None
        rid = run_id(sc)
        if rid in ids:
            raise ValueError(f"sweep runs {ids[rid]} and {index} have the same scenario")
        ids[rid] = index
        overrides = tuple(f"{k}={toml_value(v)}" for k, v in changes.items())
        yield RunSpec(index, rid, r, int(seed), strategy, dict(zip(keys, combo)), overrides, sc)
