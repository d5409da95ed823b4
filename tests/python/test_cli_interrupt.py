"""Ctrl-C in the command line: one line on stderr, exit status 130, no traceback.

The signal goes to the command's whole process group, as a terminal sends it (the
sweep's Dask workers included). An interrupted sweep keeps its finished rows and the
same command resumes it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from commfield import _core

pytestmark = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)

COMMFIELD = [sys.executable, "-c", "import sys; from commfield.cli import main; sys.exit(main())"]
#: The same, saying on stdout when its imports are done: a Ctrl-C during `import` is Python's
#: (a traceback), not the command's, and on a loaded machine the imports alone take seconds.
COMMFIELD_READY = [
    sys.executable,
    "-c",
    "import sys; from commfield.cli import main; print('ready', flush=True); sys.exit(main())",
]


def _start(args: list[str], cwd: Path, command: list[str] = COMMFIELD) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*command, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _interrupt(proc: subprocess.Popen[str]) -> tuple[str, str]:
    """Ctrl-C to the process group; the command's stdout and stderr."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def _wait_until(cond, timeout: float, proc: subprocess.Popen[str]) -> None:
    t0 = time.monotonic()
    while not cond():
        if proc.poll() is not None:
            raise AssertionError(f"the command ended first: {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            os.killpg(proc.pid, signal.SIGKILL)
            raise AssertionError(f"nothing happened in {timeout} s")
        time.sleep(0.05)


@pytest.mark.slow
def test_ctrl_c_during_run(tmp_path):
    # 10^8 steps, 10^5 history rows: minutes of mission, interrupted after a second of it.
    proc = _start(
        [
            "run",
            "--set",
            "run.T=1e7",
            "--set",
            "run.record_every=1000",
            "--set",
            "run.stop_when_done=false",  # else the robots are done and the run ends first
            "--no-progress",
            "--no-figures",
            "--out",
            str(tmp_path / "run"),
        ],
        tmp_path,
        COMMFIELD_READY,
    )
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready", proc.communicate()
    time.sleep(2.0)  # into the command: building the world, fitting or the mission itself
    assert proc.poll() is None, proc.communicate()
    out, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert err.strip().splitlines() == ["commfield run: interrupted"]
    assert not (tmp_path / "run" / "run.nc").exists()


SWEEP = """
name = "interrupted"
root_seed = 5
base = "paper"
[set]
"run.T" = 200.0
[axes]
seeds = 12
strategies = ["aware", "oblivious"]
"""


@pytest.mark.slow
def test_ctrl_c_during_sweep_keeps_rows_and_resumes(tmp_path):
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    sweep = tmp_path / "interrupted.toml"
    sweep.write_text(SWEEP, encoding="utf-8")
    out = tmp_path / "out"
    args = [
        "sweep",
        str(sweep),
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
        "--no-summary",
    ]
    proc = _start(args, tmp_path)
    runs = out / "runs"
    _wait_until(lambda: runs.is_dir() and any(runs.glob("*.parquet")), 240.0, proc)
    _, err = _interrupt(proc)
    finished = sorted(p.name for p in runs.glob("*.parquet"))
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("commfield sweep: interrupted; the finished runs are kept in ")
    assert "rerun the same command to resume" in lines[0]
    assert 0 < len(finished) < 24, "the interrupt did not land midway"
    assert not list(out.rglob("*.tmp"))

    again = subprocess.run(
        [*COMMFIELD, *args], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert again.returncode == 0, again.stderr
    assert f"{len(finished)} already finished, {24 - len(finished)} to run" in again.stdout
    assert len(list(runs.glob("*.parquet"))) == 24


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
