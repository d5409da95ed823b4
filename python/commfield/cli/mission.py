"""The mission commands of the ``commfield`` CLI: ``run``, ``plot`` and ``scenario``.

``add_parsers(subparsers)`` adds them to the main parser (:mod:`commfield.cli.main`);
each sets ``func`` to a function of the parsed arguments returning the exit status.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._phases import checkpoint
from ..files import atomic_write_text
from .figures import add_figure_arguments

__all__ = ["add_parsers", "cmd_plot", "cmd_run", "cmd_scenario"]


def _load_scenario(args: argparse.Namespace) -> Any:
    """The scenario of ``run``: the file given (or the paper's) with the ``--set`` changes."""
    from ..scenario import Scenario

    sc = Scenario.paper() if args.scenario is None else Scenario.from_toml(Path(args.scenario))
    return sc.with_overrides(args.set or [])


def cmd_run(args: argparse.Namespace) -> int:
    """``commfield run``: run a mission, print its metrics, write the run and its figures."""
    from ..limits import long_run_note
    from ..metrics import format_table
    from ..simulation import run

    sc = _load_scenario(args)
    out = Path(args.out)
    source = "the paper's scenario" if args.scenario is None else str(args.scenario)
    print(
        f"commfield run: {source}, strategy {sc.strategy}, seed {sc.seed}, "
        f"{sc.n_robots} robots, T = {sc.run.T:g} s ({sc.n_steps} steps)"
    )
    if sc.channel.kind == "map":
        ws = sc.workspace
        print(
            f"  true channel: the map {sc.channel.map} ({ws.size[0]:g} m x {ws.size[1]:g} m, "
            f"{ws.cell:g} m cells), obstacles: {sc.obstacles_source()}"
        )
    note = long_run_note(sc)
    if note is not None:
        print(f"  {note}")
    r = run(sc, progress=not args.no_progress)
    a = r.dataset.attrs
    rate = sc.n_robots * sc.n_steps / max(r.loop_seconds, 1e-12)
    print(f"simulation loop {r.loop_seconds:.3f} s ({rate:,.0f} robot-steps/s)")
    if a.get("fit_warnings"):
        for line in str(a["fit_warnings"]).splitlines():
            print(f"  note: {line}")
    print(format_table(r.metrics()))
    out.mkdir(parents=True, exist_ok=True)
    nc = r.save(out / "run.nc")
    atomic_write_text(out / "scenario.toml", sc.to_toml())
    written = [nc, out / "scenario.toml"]
    if not args.no_figures:
        checkpoint("figures")
        from ..plotting import plot_run

        written += plot_run(r.dataset, out, format=args.format, dpi=args.dpi)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """``commfield plot``: the figures (and with ``--animate`` the animation) of a saved run."""
    from ..plotting import plot_run
    from ..simulation import load_run

    r = load_run(args.run)
    out = Path(args.out) if args.out is not None else Path(args.run).parent
    paths = plot_run(r.dataset, out, format=args.format, dpi=args.dpi)
    if args.animate:
        from ..plotting import animate_run

        paths.append(animate_run(r.dataset, out / "run.gif", dpi=args.dpi))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    """``commfield scenario``: print a preset scenario (paper, city) or the parameter reference."""
    from ..scenario import Scenario, docs_table

    if args.what == "paper":
        sys.stdout.write(Scenario.paper().to_toml())
    elif args.what == "city":
        sys.stdout.write(Scenario.city().to_toml())
    else:
        sys.stdout.write(docs_table())
    return 0


def add_parsers(subparsers: Any) -> None:
    """Add ``run``, ``plot`` and ``scenario`` to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "run",
        help="run a mission (default: the paper's Sec. IV scenario)",
        description="Run a field-estimation mission: simulate and learn the channel, drive the "
        "robots with the switching controller, print the metrics and write DIR/run.nc, "
        "DIR/scenario.toml and the figures.",
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default=None,
        metavar="SCENARIO.toml",
        help="scenario file (default: the paper's; `commfield scenario paper` prints it)",
    )
    p.add_argument(
        "--out", default="out/run", metavar="DIR", help="output directory, default out/run"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key (dotted, e.g. controller.Pbar=0.1, seed=3, "
        "strategy=oblivious); repeatable; values are TOML",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="write the run file only")
    add_figure_arguments(p)
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser(
        "plot",
        help="draw the figures of a saved run",
        description="Write the figures of a run file (made by `commfield run`).",
    )
    p.add_argument("run", metavar="RUN.nc", help="run file")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="output directory (default: the run file's)"
    )
    add_figure_arguments(p)
    p.add_argument(
        "--animate", action="store_true", help="also write an animation of the run (run.gif)"
    )
    p.set_defaults(func=cmd_plot)

    p = subparsers.add_parser(
        "scenario",
        help="print a scenario or the parameter reference",
        description="`paper`: the paper's scenario as TOML (edit it and pass it to `commfield "
        "run`); `city`: two robots on the shipped ray-traced city block (the map "
        "commfield:city.nc is the true channel, its buildings the obstacles); `docs`: every "
        "key with its unit and default.",
    )
    p.add_argument("what", choices=("paper", "city", "docs"))
    p.set_defaults(func=cmd_scenario)
