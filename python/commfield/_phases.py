"""The named phases of ``commfield run`` and ``commfield sweep``, and a hook that interrupts one.

Each phase calls :func:`checkpoint` with its name as it starts. Normally that does nothing.
With the environment variable ``COMMFIELD_INTERRUPT_AT`` set to the name, the first
checkpoint of that name sends SIGINT as Ctrl-C in a terminal would: to this process's
whole process group when the process leads it (a sweep's Dask workers included), else to
this process alone. The tests (``tests/python/test_cli_interrupt.py``) interrupt each
phase that way, at a known point rather than after a timed sleep. The phases:

``world``
    :func:`commfield.world.build_world` starts: the true channel, obstacles, samples.
``fit``
    The channel fit of the world's samples starts.
``mission``
    The mission loop (:func:`commfield.simulation.drive`), after the kernel's first
    ``advance``: the strategy and the online learner at work.
``kernel``
    The mission loop with the compiled kernel running: a helper thread sends the signal
    once the kernel has run a step past the first ``advance``, while the loop is mostly
    inside ``Mission.advance`` (the C++ steps, the GIL released).
``write:NAME``
    An atomic write of the file called NAME (:func:`commfield.files.atomic_write`), its
    temporary complete and not yet renamed: ``write:run.nc``, ``write:scenario.toml``,
    ``write:results.parquet``, ...
``figures``
    ``commfield run`` draws its figures (the run file is written).
``sweep.start``
    ``commfield sweep`` holds its directory's lock, has written the sweep's files and is
    about to start the cluster.
``sweep.cluster``
    The local Dask cluster has started its workers, before the client connects (SIGINT is
    held in this window, :func:`commfield.sweep.interrupt.children_block_sigint`).
``sweep.workers``
    The first row is kept while the workers run the other groups.
``sweep.summary``
    Every run is finished; the summary is written.

Nothing here is public: the names and the variable may change with the code.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable

__all__ = ["ENV", "PHASES", "checkpoint"]

#: The environment variable naming the phase to interrupt.
ENV = "COMMFIELD_INTERRUPT_AT"

#: Every fixed phase name (``write:NAME`` takes any file name besides).
PHASES = (
    "world",
    "fit",
    "mission",
    "kernel",
    "figures",
    "sweep.start",
    "sweep.cluster",
    "sweep.workers",
    "sweep.summary",
)

_fired: set[str] = set()


def _interrupt() -> None:
    """SIGINT to this process's group if it leads the group, else to this process."""
    if hasattr(os, "killpg") and os.getpgrp() == os.getpid():
        os.killpg(os.getpid(), signal.SIGINT)
    else:
        os.kill(os.getpid(), signal.SIGINT)


def checkpoint(name: str, ready: Callable[[], bool] | None = None) -> None:
    """Phase ``name`` starts: interrupt it if ``COMMFIELD_INTERRUPT_AT`` names it.

    Parameters
    ----------
    name : str
        The phase.
    ready : callable, optional
        Send the signal from a daemon thread as soon as ``ready()`` is true (polled every
        millisecond) instead of now: for a phase that runs with the GIL released.

    Only the first checkpoint of that name in a process sends the signal.
    """
    if os.environ.get(ENV) != name or name in _fired:
        return
    _fired.add(name)
    if ready is None:
        _interrupt()
        return

    def wait_then_interrupt() -> None:
        while not ready():
            time.sleep(0.001)
        _interrupt()

    threading.Thread(target=wait_then_interrupt, name="commfield-interrupt", daemon=True).start()
