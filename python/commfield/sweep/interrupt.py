"""Ctrl-C during a sweep on a local cluster: only the driver stops, quietly.

A terminal sends Ctrl-C (SIGINT) to the whole process group, so the local cluster's
worker processes get it too; each would print a traceback while the driver keeps the
finished rows and closes the cluster. Here

- :func:`children_block_sigint` blocks SIGINT (the signal mask) in the driver's main
  thread while the cluster starts: the threads started meanwhile (the cluster's event
  loop and the threads that start the worker processes) inherit the mask, and so do the
  worker processes, across ``exec``, restarted ones included; a SIGINT sent to them stays
  pending, never delivered. The driver loses nothing: a Ctrl-C in those seconds is held
  and raised as KeyboardInterrupt when the block ends (and the cluster, made whole, is
  closed). A driver started with SIGINT ignored leaves it ignored (its workers inherit
  that);
- :func:`quiet_workers` registers a worker plugin that ignores SIGINT on every worker
  (which drops a pending one) and drops the "Async instruction ... ended with
  CancelledError" warning distributed logs for each task still running when its worker
  closes (which it says happens only in ``Worker.close``);
- :func:`quiet_shutdown` silences the driver's ``distributed`` loggers once the sweep is
  interrupted: the nannies' warnings and tracebacks while they kill the busy workers
  tell nothing the user does not know.

A cluster reached through ``--scheduler`` is left alone: its workers are not in the
terminal's process group and go on serving other clients.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["children_block_sigint", "quiet_shutdown", "quiet_workers"]


@contextlib.contextmanager
def children_block_sigint() -> Iterator[None]:
    """SIGINT blocked in the threads and processes started inside the block; held, not lost.

    Inside the block SIGINT is blocked in this thread (and so in the threads it starts,
    and the processes they start) and caught by a handler that only notes it. When the
    block ends, the mask and the handler are restored and a noted Ctrl-C is handed to the
    handler that was there before (Python's raises KeyboardInterrupt); so is one that
    arrives while the mask is restored. If the block raises, that exception wins.

    Outside the main thread (where signals cannot be set), where there is no
    ``signal.pthread_sigmask`` (not POSIX), and when SIGINT is ignored (the process
    started with it ignored: its children inherit that), nothing changes.
    """
    old = signal.getsignal(signal.SIGINT)
    if (
        threading.current_thread() is not threading.main_thread()
        or not hasattr(signal, "pthread_sigmask")
        or old is signal.SIG_IGN
        or old is None  # a handler not set from Python: leave it alone
    ):
        yield
        return
    _start_resource_tracker()
    noted: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: noted.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending SIGINT is noted now
        finally:
            signal.signal(signal.SIGINT, old)
    if noted:
        if callable(old):
            old(signal.SIGINT, None)
        else:  # SIG_DFL: the default action (the process ends)
            signal.raise_signal(signal.SIGINT)


def _start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker now, if it is not running.

    The thread that starts it (the first to create a process-shared lock, e.g. a
    cluster's event loop) leaves SIGINT unblocked afterwards (``SIG_UNBLOCK``, not the
    mask it had), and the worker processes that thread starts would get the signal.
    """
    try:
        from multiprocessing import resource_tracker
    except ImportError:  # pragma: no cover - not POSIX
        return
    resource_tracker.ensure_running()


class _CancelledTaskFilter(logging.Filter):
    """Drops distributed's "Async instruction ... ended with CancelledError" warning."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "ended with CancelledError" not in record.getMessage()


def _quiet_this_worker() -> None:
    """On a worker (its main thread): ignore SIGINT (dropping a pending one), filter the
    cancelled-task warning."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    log = logging.getLogger("distributed.worker.state_machine")
    if not any(isinstance(f, _CancelledTaskFilter) for f in log.filters):
        log.addFilter(_CancelledTaskFilter())


def quiet_workers(client: Any) -> None:
    """Run :func:`_quiet_this_worker` on each of ``client``'s workers as it starts."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class QuietWorker(WorkerPlugin):  # type: ignore[misc,unused-ignore]  # untyped base
        """Ignores SIGINT and the cancelled-task warning on the worker it is set up on."""

        def setup(self, worker: Any) -> None:
            _quiet_this_worker()

    register = getattr(client, "register_plugin", None) or client.register_worker_plugin
    register(QuietWorker(), name="commfield-quiet-worker")


def quiet_shutdown() -> None:
    """Silence this process's ``distributed`` loggers (the sweep was interrupted)."""
    logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
