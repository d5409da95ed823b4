"""Ctrl-C in the command line: one line on stderr, exit status 130, no traceback, no partial file.

Each phase of ``commfield run`` and ``commfield sweep`` is interrupted at a known point by
the hook of :mod:`commfield._phases` (``COMMFIELD_INTERRUPT_AT=<phase>``): the command
sends itself SIGINT, to its whole process group as a terminal sends Ctrl-C (the sweep's
Dask workers included; each command runs in a session of its own). Every command here
starts with SIGINT at its default disposition, as from a terminal, whatever this process
inherited: ``make test &`` in a script starts the suite with SIGINT ignored, which its
children inherit, and a Python started so does not stop on Ctrl-C (which the CLI keeps,
as POSIX programs do; tested too). An interrupted sweep keeps its finished rows and the
same command resumes it. The compiled kernel's ``Mission.advance``, which runs with the
GIL released, is interrupted in this process.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from commfield import _core, _phases

pytestmark = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)

#: Sets SIGINT to the disposition named by argv[1], then execs Python on the code argv[2] with
#: the arguments after it: the command starts with that disposition, as if its shell gave it.
LAUNCH = (
    "import os, signal, sys; signal.signal(signal.SIGINT, getattr(signal, sys.argv[1])); "
    "os.execv(sys.executable, [sys.executable, '-c', *sys.argv[2:]])"
)
CLI = "import sys; from commfield.cli import main; sys.exit(main())"
INTERRUPTED_RUN = ["commfield run: interrupted"]


def _commfield(
    args: list[str], cwd: Path, phase: str | None, sigint: str = "SIG_DFL", timeout: float = 180
) -> subprocess.CompletedProcess[str]:
    """``commfield ARGS`` in a session of its own, SIGINT at ``sigint`` when it starts."""
    env = {k: v for k, v in os.environ.items() if k != _phases.ENV}
    if phase is not None:
        env[_phases.ENV] = phase
    proc = subprocess.Popen(
        [sys.executable, "-c", LAUNCH, sigint, CLI, *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of its group (workers)
        proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _assert_interrupted(r: subprocess.CompletedProcess[str], lines: list[str] | None) -> None:
    """Status 130, no traceback, and stderr exactly ``lines`` (None: one line, checked later)."""
    assert r.returncode == 130, (r.returncode, r.stdout[-2000:], r.stderr[-4000:])
    assert "Traceback" not in r.stderr and "KeyboardInterrupt" not in r.stderr, r.stderr
    got = r.stderr.strip().splitlines()
    if lines is None:
        assert len(got) == 1, r.stderr
    else:
        assert got == lines, r.stderr


def _temporaries(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.name.endswith(".tmp")]


# -- commfield run -------------------------------------------------------------------------
#: A short mission (2000 steps). In "kernel" the stall window is off, so that the kernel
#: runs long stretches between events (up to seconds) and the interrupt mostly lands in
#: one; test_advance_returns_to_python_on_ctrl_c times that case exactly.
RUN = ["run", "--set", "run.T=200", "--no-progress", "--out", "run"]
KERNEL = ["--set", "run.T=20000", "--set", "run.stop_when_done=false"]
KERNEL += ["--set", "controller.stall_window=0", "--set", "run.record_every=100"]
ONLINE = ["--set", 'learning.channel_learning="online"']  # a thread fits the robots' models

#: (phase, extra arguments, the files of run/ there after the interrupt: whole ones).
RUN_CASES = [
    ("world", [], ()),
    ("fit", [], ()),
    ("mission", [], ()),
    ("mission", ONLINE, ()),
    ("kernel", KERNEL, ()),
    ("kernel", KERNEL + ONLINE, ()),
    ("write:run.nc", [], ()),
    ("write:scenario.toml", [], ("run.nc",)),
    ("figures", [], ("run.nc", "scenario.toml")),
]
RUN_PHASES = {phase for phase, _, _ in RUN_CASES}


@pytest.mark.parametrize(
    ("phase", "extra", "kept"),
    RUN_CASES,
    ids=[phase + ("-online" if ONLINE[1] in extra else "") for phase, extra, _ in RUN_CASES],
)
def test_ctrl_c_in_each_phase_of_run(tmp_path, phase, extra, kept):
    args = RUN + extra + ([] if phase == "figures" else ["--no-figures"])
    r = _commfield(args, tmp_path, phase)
    _assert_interrupted(r, INTERRUPTED_RUN)
    out = tmp_path / "run"
    there = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    assert there == sorted(kept)
    assert not _temporaries(tmp_path)
    if "run.nc" in kept:
        from commfield.simulation import load_run

        assert load_run(out / "run.nc").dataset.sizes["time"] > 0


def test_every_phase_is_tested():
    tested = set(RUN_PHASES) | set(SWEEP_PHASES)
    assert set(_phases.PHASES) <= tested
    assert all(p in _phases.PHASES or p.startswith("write:") for p in tested)


def test_sigint_ignored_at_start_stays_ignored(tmp_path):
    """Started with SIGINT ignored (a background job of a script), ``run`` ignores it: the
    interrupt of the mission changes nothing, the run finishes and is written."""
    r = _commfield([*RUN, "--no-figures"], tmp_path, "mission", sigint="SIG_IGN")
    assert r.returncode == 0, r.stderr
    assert "interrupted" not in r.stderr
    assert (tmp_path / "run" / "run.nc").is_file()


def test_hook_is_idle_without_its_variable(tmp_path):
    r = _commfield([*RUN, "--no-figures"], tmp_path, None)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["run.nc", "scenario.toml"]


# -- commfield sweep -----------------------------------------------------------------------
N_SEEDS = 4
N_RUNS = 2 * N_SEEDS  # two strategies: groups of 2 runs sharing a world
SWEEP = f"""
name = "interrupted"
root_seed = 5

[base]
[base.workspace]
size = [50.0, 50.0]
[base.channel]
beta = 15.0
[base.learning]
sample_fraction = 0.01
[base.robots]
start = [[12.0, 12.0], [45.0, 45.0]]

[set]
"run.T" = 30.0

[axes]
seeds = {N_SEEDS}
strategies = ["aware", "oblivious"]
"""

#: phase -> how many runs are finished (have a row) after the interrupt.
SWEEP_PHASES = {
    "sweep.start": 0,  # lock held, sweep files written, no cluster yet
    "sweep.cluster": 0,  # the worker up, the client not yet connected
    "sweep.workers": 2,  # the first group's rows kept, the worker busy with the next
    "write:results.parquet": 2,  # the first merge of the table, after the first group
    "sweep.summary": N_RUNS,  # every run finished
}


def _sweep_args(tmp_path: Path) -> list[str]:
    sweep = tmp_path / "interrupted.toml"
    sweep.write_text(SWEEP, encoding="utf-8")
    return ["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1"]


@pytest.mark.slow
@pytest.mark.parametrize("phase", list(SWEEP_PHASES))
def test_ctrl_c_in_each_phase_of_sweep(tmp_path, phase):
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    args = [*_sweep_args(tmp_path), "--no-progress"]
    if phase != "sweep.summary":
        args.append("--no-summary")
    r = _commfield(args, tmp_path, phase)
    _assert_interrupted(r, None)
    out = tmp_path / "out"
    line = r.stderr.strip()
    assert line == (
        f"commfield sweep: interrupted; the finished runs are kept in {out}; rerun the same "
        "command to resume (finished runs are skipped)"
    )
    assert not _temporaries(tmp_path)
    assert not (out / "summary.md").exists()
    finished = sorted(p.stem for p in (out / "runs").glob("*.parquet"))
    assert len(finished) == SWEEP_PHASES[phase], finished
    if finished:
        from commfield.sweep import load_results

        assert sorted(load_results(out).column("run_id").to_pylist()) == finished
    if phase == "sweep.workers":  # the same command resumes, running only the others
        again = _commfield(args, tmp_path, None)
        assert again.returncode == 0, again.stderr
        assert f"{len(finished)} already finished, {N_RUNS - len(finished)} to run" in again.stdout
        assert len(list((out / "runs").glob("*.parquet"))) == N_RUNS


@pytest.mark.parametrize(
    "command",
    [["run"], ["fit", "examples/measurements.csv", "--base", "10,10"], ["sweep", "x.toml"]],
)
def test_keyboard_interrupt_is_one_line(monkeypatch, capsys, command):
    """Whatever the command was doing: status 130, one line, the sweep saying how to resume."""
    from commfield.cli import fit, main, mission
    from commfield.cli import sweep as cli_sweep

    def interrupted(args):
        raise KeyboardInterrupt

    for mod, name in ((mission, "cmd_run"), (fit, "cmd_fit"), (cli_sweep, "cmd_sweep")):
        monkeypatch.setattr(mod, name, interrupted)
    assert main(command) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"commfield {command[0]}: interrupted")
    if command[0] == "sweep":
        assert "out/sweeps/x; rerun the same command to resume" in err[0]


# -- the compiled kernel -------------------------------------------------------------------
def _still_mission(n_steps: int) -> Any:
    """Two robots standing still on a 30 m x 25 m grid, linked by fading links: no event
    until the end, every step drawing from the generator."""
    grid = _core.Grid(0.0, 0.0, 0.5, 60, 50)
    c = _core.MissionConfig()
    for key, value in dict(
        n_robots=2, n_steps=n_steps, record_every=1000, link_kind="fading", seed=7
    ).items():
        setattr(c, key, value)
    m = _core.Mission(grid, c)
    m.set_robots(
        np.array([[5.0, 5.0], [20.0, 15.0]]), np.zeros(2), np.array([[5.0, 5.0], [20.0, 15.0]])
    )
    return m


@contextlib.contextmanager
def _sigint_raises() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt in this process (even if it started ignored)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def test_advance_returns_to_python_on_ctrl_c():
    """One ``advance`` of 10^9 steps (hours) ends within a second of SIGINT with
    KeyboardInterrupt, after whole steps; the mission goes on from there."""
    n = 10**9
    m = _still_mission(n)
    sent: list[float] = []

    def interrupt_inside() -> None:
        while m.step() == 0:  # the main thread is inside its one advance() call
            time.sleep(0.001)
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    helper = threading.Thread(target=interrupt_inside, daemon=True)
    with _sigint_raises():
        helper.start()
        with pytest.raises(KeyboardInterrupt):
            m.advance(n)
        stopped = time.monotonic()
    helper.join()
    assert stopped - sent[0] < 1.0
    step = m.step()
    assert 0 < step < n
    assert m.advance(10) == [] and m.step() == step + 10


def test_advance_in_slices_is_bit_for_bit_one_call():
    """The slices of one long ``advance`` run the same steps as ``advance`` in pieces."""
    n = 100_000  # about a second: many 50 ms slices
    whole, pieces = _still_mission(n), _still_mission(n)
    assert whole.advance(n) == [(-1, "end")]  # raised by the last step
    for k in (1, 7, 1000, 12_345):
        assert pieces.advance(k) == []
    while pieces.step() < n - 1:
        assert pieces.advance(min(49_999, n - 1 - pieces.step())) == []
    assert pieces.advance(5) == [(-1, "end")]
    assert whole.step() == pieces.step() == n
    for a, b in ((whole.P(), pieces.P()), (whole.s_hat(), pieces.s_hat())):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    ha, hb = whole.history(), pieces.history()
    for key in ha:
        np.testing.assert_array_equal(ha[key], hb[key], err_msg=key)
