"""The argument parser of the ``commfield`` command line and the dispatch to its commands.

Each subcommand module (:mod:`.fit`, :mod:`.mission`, :mod:`.sweep`) has
``add_parsers(subparsers)``, which adds its commands and sets ``func`` on each to a
function of the parsed arguments returning the exit status; they are listed in
:data:`COMMAND_MODULES`, in the order of the help.

Ctrl-C (SIGINT)
---------------
Whatever a command is doing (building the world, fitting the channel, the mission loop,
writing a file, a sweep's cluster starting or its workers running), Ctrl-C ends it with
exit status :data:`EXIT_INTERRUPTED` and one line on stderr, no traceback: the compiled
mission loop looks for a pending signal about every 50 ms, other compiled calls (a
channel fit) when they return. Files are written whole or not at all, and an interrupted sweep keeps its finished runs for the same command to
resume. A command started with SIGINT ignored (e.g. a background job ``commfield run &``
of a non-interactive shell) leaves it ignored, as POSIX programs do, and so do the
processes it starts: SIGINT does not stop it; SIGTERM does (at once, without that line;
a sweep resumes from its finished runs).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .. import __version__
from . import fit, mission, sweep

__all__ = ["COMMAND_MODULES", "EXIT_INTERRUPTED", "build_parser", "main"]

#: The modules that add the subcommands, in the order of the help.
COMMAND_MODULES = (fit, mission, sweep)


def build_parser() -> argparse.ArgumentParser:
    """The ``commfield`` parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="commfield",
        description="Communication-aware robotic field estimation.",
        epilog="Ctrl-C stops a command with exit status 130 and one line on stderr (an "
        "interrupted sweep resumes when rerun). Started with SIGINT ignored (e.g. `commfield "
        "... &` in a script), commfield keeps it ignored, as other programs do: stop it with "
        "SIGTERM then.",
    )
    parser.add_argument("--version", action="version", version=f"commfield {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.add_parsers(sub)
    return parser


#: The exit status after Ctrl-C (SIGINT): 128 + 2, as shells report a process it ended.
EXIT_INTERRUPTED = 130


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line on ``argv`` (default: ``sys.argv[1:]``); returns the exit status.

    A ValueError from a command, or an ImportError for a missing optional dependency, is
    printed as ``commfield COMMAND: error: ...`` with status 2. Ctrl-C (KeyboardInterrupt)
    prints one line, ``commfield COMMAND: interrupted`` and what the command keeps (a
    command's parser may set ``interrupt_note``, a function of the arguments returning that
    text), with status :data:`EXIT_INTERRUPTED`. SIGINT ignored when the process started
    stays ignored (see the module docstring).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, ImportError) as err:
        print(f"commfield {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        note = getattr(args, "interrupt_note", None)
        tail = f"; {note(args)}" if note is not None else ""
        print(f"commfield {args.command}: interrupted{tail}", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
