"""Nothing lost: every file is replaced whole or not at all, and ``load_run`` reads only
commfield runs.

The kill test saves a run over an older valid ``run.nc`` in a loop and SIGKILLs the
writer 20 times at moments drawn with a fixed seed: each time ``run.nc`` is a complete run,
and the temporary the killed save leaves is refused by ``load_run`` and removed by the
next save.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from commfield import files
from commfield.record import RUN_FORMAT_VERSION, Run, load_run

xr = pytest.importorskip("xarray")

REGRESSION_RUN = Path(__file__).resolve().parent / "regression" / "paper_run.nc"


def small_run(n: int = 30, index: int = 0) -> Run:
    rng = np.random.default_rng(0)
    ds = xr.Dataset(
        {
            "payload": (("x", "y"), rng.random((n, n)), {"units": "1", "long_name": "payload"}),
            "flag": (("x",), np.arange(n) % 2 == 0, {"long_name": "even column"}),
        },
        coords={"x": np.arange(n) + 0.5, "y": np.arange(n) + 0.5, "xy": ["x", "y"]},
        attrs={
            "Conventions": "CF-1.8",
            "title": "commfield mission run",
            "commfield_format_version": RUN_FORMAT_VERSION,
            "save_index": index,
        },
    )
    return Run(ds)


def temporaries(directory: Path) -> list[Path]:
    return sorted(directory.glob(".*.tmp"))


# ---------------------------------------------------------------------------- atomic_write
def test_atomic_write_replaces_the_file(tmp_path: Path) -> None:
    p = tmp_path / "sub" / "a.txt"
    assert files.atomic_write(p, lambda q: q.write_text("one")) == p
    files.atomic_write(p, lambda q: q.write_text("two"))
    assert p.read_text() == "two"
    assert temporaries(p.parent) == []


def test_atomic_write_text(tmp_path: Path) -> None:
    p = files.atomic_write_text(tmp_path / "scenario.toml", "seed = 1\n# \u00e9\n")
    assert p.read_text(encoding="utf-8") == "seed = 1\n# \u00e9\n"


def test_a_failing_writer_leaves_the_old_file(tmp_path: Path) -> None:
    p = tmp_path / "a.txt"
    p.write_text("old")

    def half(q: Path) -> None:
        q.write_text("half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        files.atomic_write(p, half)
    assert p.read_text() == "old"
    assert temporaries(tmp_path) == []
    with pytest.raises(RuntimeError, match="did not create"):
        files.atomic_write(p, lambda q: None)
    assert p.read_text() == "old"


def test_temporaries_are_named_apart_and_stale_ones_removed(tmp_path: Path) -> None:
    p = tmp_path / "run.nc"
    dead = _dead_pid()
    stale = tmp_path / f".run.nc.{dead}.0123456789ab.tmp"
    mine = tmp_path / f".run.nc.{os.getpid()}.0123456789ac.tmp"
    alive = tmp_path / f".run.nc.{os.getppid()}.0123456789ad.tmp"  # another live process
    other = tmp_path / f".fit.nc.{dead}.0123456789ae.tmp"  # another target
    for q in (stale, mine, alive, other):
        q.write_bytes(b"partial")
    assert files.is_temporary(stale) == "run.nc"
    assert files.is_temporary(p) is None
    assert not list(tmp_path.glob("*.nc"))  # a glob for runs finds no temporary
    files.atomic_write(p, lambda q: q.write_text("new"))
    assert not stale.exists() and not mine.exists()
    assert alive.exists() and other.exists()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# ---------------------------------------------------------------------------- load_run
def test_load_run_reads_what_save_wrote(tmp_path: Path) -> None:
    r = small_run()
    back = load_run(r.save(tmp_path / "run.nc"))
    xr.testing.assert_identical(back.dataset, r.dataset)
    assert back.dataset["flag"].dtype == bool
    assert back.dataset["xy"].dtype.kind == "U"


def test_load_run_refuses_other_netcdf(tmp_path: Path) -> None:
    p = tmp_path / "other.nc"
    xr.Dataset(
        {"t2m": (("lat",), np.zeros(3)), "pr": (("lat",), np.ones(3))},
        attrs={"title": "ERA5 extract"},
    ).to_netcdf(p, engine="h5netcdf")
    with pytest.raises(
        ValueError,
        match=r"is not a commfield run file \(no commfield_format_version "
        r"attribute\); it holds variables pr, t2m \(title 'ERA5 extract'\)",
    ):
        load_run(p)


def test_load_run_refuses_a_newer_format(tmp_path: Path) -> None:
    r = small_run()
    r.dataset.attrs["commfield_format_version"] = RUN_FORMAT_VERSION + 1
    p = r.save(tmp_path / "run.nc")
    with pytest.raises(
        ValueError,
        match=f"format {RUN_FORMAT_VERSION + 1}.*reads formats up to {RUN_FORMAT_VERSION}",
    ):
        load_run(p)
    r.dataset.attrs["commfield_format_version"] = "one"
    with pytest.raises(ValueError, match="must be an integer"):
        load_run(r.save(p))


def test_load_run_refuses_temporaries_and_partial_files(tmp_path: Path) -> None:
    p = small_run().save(tmp_path / "run.nc")
    data = p.read_bytes()
    tmp = tmp_path / f".run.nc.{os.getpid()}.0123456789ab.tmp"
    tmp.write_bytes(data)
    with pytest.raises(ValueError, match="temporary file of an interrupted save of 'run.nc'"):
        load_run(tmp)
    cut = tmp_path / "cut.nc"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a readable NetCDF run"):
        load_run(cut)


def test_a_run_from_before_the_format_version_loads(tmp_path: Path) -> None:
    """A run file written before run files had a format version (the regression record with
    that attribute taken out, as the files of then were) still loads."""
    old = tmp_path / "old_run.nc"
    with xr.open_dataset(REGRESSION_RUN, engine="h5netcdf", decode_cf=False) as raw:
        ds = raw.load()
    ds.attrs.pop("commfield_format_version", None)
    ds.to_netcdf(old, engine="h5netcdf")
    with xr.open_dataset(old, engine="h5netcdf") as raw:
        assert "commfield_format_version" not in raw.attrs
        P = raw["P"].values
    r = load_run(old)
    assert np.array_equal(r.dataset["P"].values, P)
    assert r.dataset["connected"].dtype == bool


# ---------------------------------------------------------------------------- SIGKILL
WRITER = textwrap.dedent(
    """
    import os, sys
    import numpy as np, xarray as xr
    from commfield.record import Run

    out, n = sys.argv[1], int(sys.argv[2])
    rng = np.random.default_rng(0)
    ds = xr.Dataset(
        {"payload": (("x", "y"), rng.random((1500, 1000)), {"units": "1", "long_name": "p"})},
        coords={"x": np.arange(1500.0), "y": np.arange(1000.0)},
        attrs={"title": "commfield mission run", "commfield_format_version": 1, "save_index": -1},
    )
    Run(ds).save(out)  # the older valid run.nc
    print("ready", flush=True)
    for _ in range(n):
        sys.stdin.readline()  # the test is ready for the next writer
        pid = os.fork()
        if pid == 0:  # saves until it is killed
            k = 0
            while True:
                ds.attrs["save_index"] = k
                Run(ds).save(out)
                k += 1
        print(pid, flush=True)
        sys.stdin.readline()  # the test has killed it
        os.waitpid(pid, 0)
        print("reaped", flush=True)
    """
)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="the writer forks (POSIX)")
def test_sigkill_during_save_never_loses_the_run(tmp_path: Path) -> None:
    kills = 20
    out = tmp_path / "out" / "run.nc"
    out.parent.mkdir()
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    delays = np.random.default_rng(20240501).uniform(0.05, 0.6, kills)
    with subprocess.Popen(
        [sys.executable, str(script), str(out), str(kills)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    ) as proc:
        running: list[int] = []  # the writer started and not yet reaped
        try:
            interrupted = _kill_writers(proc, out, delays, running)
        finally:
            for pid in running:  # a failed check must not leave a writer saving forever
                os.kill(pid, signal.SIGKILL)
            proc.kill()
    # Most kills hit a save in progress (the test is about them).
    assert interrupted >= kills // 2, f"only {interrupted} of {kills} kills interrupted a save"
    small_run().save(out)
    assert temporaries(out.parent) == []


def _kill_writers(
    proc: subprocess.Popen[str], out: Path, delays: np.ndarray, running: list[int]
) -> int:
    """Start, SIGKILL and check one writer per delay; returns how many kills hit a save."""
    import time

    assert proc.stdin is not None and proc.stdout is not None
    payload = np.random.default_rng(0).random((1500, 1000))
    interrupted = 0
    assert proc.stdout.readline().strip() == "ready"
    for delay in delays:
        proc.stdin.write("go\n")
        proc.stdin.flush()
        pid = int(proc.stdout.readline())
        running.append(pid)
        time.sleep(delay)
        os.kill(pid, signal.SIGKILL)
        proc.stdin.write("killed\n")
        proc.stdin.flush()
        assert proc.stdout.readline().strip() == "reaped"
        running.remove(pid)
        run = load_run(out)  # always a complete run
        assert np.array_equal(run.dataset["payload"].transpose("x", "y").values, payload)
        assert isinstance(int(run.dataset.attrs["save_index"]), int)
        left = [q for q in temporaries(out.parent) if f".{pid}." in q.name]
        interrupted += bool(left)
        for q in left:  # the killed save's temporary is never taken for a run
            with pytest.raises(ValueError, match="temporary"):
                load_run(q)
        # This writer's first save removed the temporaries of the ones before.
        assert all(f".{pid}." in q.name for q in temporaries(out.parent))
    print(f"{interrupted} of {len(delays)} kills interrupted a save")
    return interrupted
