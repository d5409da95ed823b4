"""Sweeps on Dask: the table, resuming after a killed driver or worker, replaying a run
from its record, the summary statistics, and bad sweep files rejected before any run.

One small sweep (8 channel realisations x 2 values of controller.Pbar x 3 strategies on
a 50 m x 50 m workspace, T = 100 s) runs on a 2-process local cluster shared by the
tests; the interrupted sweeps must end with exactly its table.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from commfield import _core
from commfield.scenario import Scenario

pytestmark = pytest.mark.skipif(
    not hasattr(_core, "Mission"), reason="commfield._core has no Mission kernel"
)

N_SEEDS = 8
STRATEGIES = ["aware", "oblivious", "random_waypoint"]
PBARS = [0.05, 0.1]
N_RUNS = N_SEEDS * len(STRATEGIES) * len(PBARS)

SWEEP = f"""
name = "test"
root_seed = 11
curve_points = 21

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
"run.T" = 100.0

[axes]
seeds = {N_SEEDS}
strategies = {json.dumps(STRATEGIES)}
controller.Pbar = {json.dumps(PBARS)}
"""

# Columns that differ between two executions of the same run.
TIMING = {
    "wall_seconds",
    "world_seconds",
    "loop_seconds",
    "world_group_size",
    "online_compute_seconds",
    "online_wait_seconds",
}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("sweepfile") / "test.toml"
    p.write_text(SWEEP, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(c)
    yield c, client
    client.close()
    c.close()


@pytest.fixture(scope="module")
def reference(tmp_path_factory, sweep_file, cluster):
    """The sweep run once, uninterrupted, keeping the NetCDF files and the summary."""
    from commfield.sweep import run_sweep

    out = tmp_path_factory.mktemp("reference")
    messages: list[str] = []
    table = run_sweep(
        sweep_file, out, client=cluster[1], keep_runs=True, progress=False, log=messages.append
    )
    return out, table.to_pylist(), messages


def _by_id(rows):
    return {r["run_id"]: r for r in rows}


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def assert_same_table(rows, ref_rows) -> None:
    ids = [r["run_id"] for r in rows]
    assert len(ids) == len(set(ids)), "a run appears twice"
    assert sorted(ids) == sorted(r["run_id"] for r in ref_rows), "runs lost or added"
    ref = _by_id(ref_rows)
    for r in rows:
        q = ref[r["run_id"]]
        assert set(r) == set(q)
        bad = [k for k in r if k not in TIMING and not _same(r[k], q[k])]
        assert not bad, f"run {r['run_id']} differs in {bad[:5]}"


def _metric_columns(row):
    skip = {
        "run_id",
        "index",
        "seed_index",
        "seed",
        "strategy",
        "overrides",
        "scenario",
        "commfield_version",
        "controller.Pbar",
    } | TIMING
    return [k for k in row if k not in skip]


def test_table_has_one_row_per_run(reference):
    from commfield.sweep import HEADLINE_METRICS, derived_seed

    _, rows, messages = reference
    assert len(rows) == N_RUNS
    assert len({r["run_id"] for r in rows}) == N_RUNS
    assert [r["index"] for r in rows] == list(range(N_RUNS))
    # Every combination once.
    combos = {(r["seed_index"], r["strategy"], r["controller.Pbar"]) for r in rows}
    assert len(combos) == N_RUNS
    assert {r["strategy"] for r in rows} == set(STRATEGIES)
    assert {r["controller.Pbar"] for r in rows} == set(PBARS)
    for col in (
        "seed",
        "strategy",
        "overrides",
        "scenario",
        "wall_seconds",
        "loop_seconds",
        "mean_P_T",
        "explored_share_C",
        "connected_share.mean",
        "packets.total",
        "rmse_C",
        "connected_share.r0",
        "connected_share.r1",
        "curve_mean_P",
    ):
        assert col in rows[0], col
    # The headline metrics over free cells come with obstacles only (the paper has none).
    for c, _, _ in HEADLINE_METRICS:
        assert (c in rows[0]) != ("_free" in c), c
    for r in rows:
        for col in (
            "mean_P_T",
            "explored_share_C",
            "connected_share.mean",
            "rmse_C",
            "Pi_T",
            "wall_seconds",
            "loop_seconds",
            "C_share",
        ):
            assert math.isfinite(r[col]), (col, r[col])
        assert 0.0 <= r["mean_P_T"] <= 1.0
        assert 0.0 <= r["connected_share.mean"] <= 1.0
        assert r["packets.total"] == r["packets.r0"] + r["packets.r1"]
        assert len(r["curve_mean_P"]) == len(r["curve_time"]) == 21
        assert r["curve_time"][0] == 0.0 and r["curve_time"][-1] == pytest.approx(100.0)
        assert r["curve_mean_P"][-1] == r["mean_P_T"]
        # The recorded scenario is the run's, with the sweep's values.
        sc = Scenario.from_toml(r["scenario"])
        assert (sc.seed, sc.strategy, sc.controller.Pbar, sc.run.T) == (
            r["seed"],
            r["strategy"],
            r["controller.Pbar"],
            100.0,
        )
    # Seeds: SeedSequence(root_seed) children by the index along the seeds axis, shared
    # by the runs that differ only in strategy or Pbar.
    for r in rows:
        expect = (
            int(
                np.random.SeedSequence(11)
                .spawn(r["seed_index"] + 1)[-1]
                .generate_state(1, np.uint64)[0]
            )
            % 2**63
        )
        assert r["seed"] == expect == derived_seed(11, r["seed_index"])
    assert len({r["seed"] for r in rows}) == N_SEEDS
    # Different strategies on one realisation see the same channel, different outcomes.
    same = [r for r in rows if r["seed_index"] == 0 and r["controller.Pbar"] == 0.05]
    assert len({r["C_share"] for r in same}) == 1
    assert len({r["mean_P_T"] for r in same}) == len(same)
    assert any("0 already finished" in m for m in messages)


def test_files_written(reference):
    out, _, _ = reference
    assert (out / "results.parquet").is_file()
    assert len(list((out / "runs").glob("*.parquet"))) == N_RUNS
    assert not list(out.rglob("*.tmp"))
    assert len(list((out / "nc").glob("*.nc"))) == N_RUNS
    for name in (
        "summary.md",
        "summary_pi.png",
        "summary_controller_Pbar.png",
        "sweep.toml",
        "sweep.json",
        "base.toml",
    ):
        assert (out / name).is_file(), name
    md = (out / "summary.md").read_text(encoding="utf-8")
    for s in STRATEGIES:
        assert f"| {s} |" in md
    assert "Paired differences against `aware`" in md


def test_rerun_skips_everything(reference, sweep_file, cluster):
    from commfield.sweep import run_sweep

    out, rows, _ = reference
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    messages: list[str] = []
    table = run_sweep(
        sweep_file, out, client=cluster[1], progress=False, summary=False, log=messages.append
    )
    assert any(f"{N_RUNS} already finished, 0 to run" in m for m in messages)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")} == before
    assert_same_table(table.to_pylist(), rows)


def test_replay_from_record_is_exact(reference):
    from commfield.simulation import load_run, run
    from commfield.sweep import record_scenario, replay, run_record, single_threaded

    out, rows, _ = reference
    base = Scenario.from_toml(out / "base.toml")
    picked = [
        r
        for r in rows
        if r["seed_index"] == 2
        and r["controller.Pbar"] == 0.1
        and r["strategy"] in ("aware", "random_waypoint")
    ]
    assert len(picked) == 2
    for row in picked:
        # The overrides over base.toml give the recorded scenario (`commfield run base.toml --set ...`).
        sc = base.with_overrides(json.loads(row["overrides"]))
        assert sc == record_scenario(out, row["run_id"]) == Scenario.from_toml(row["scenario"])
        replayed = run_record(replay(out, row["run_id"]), curve_points=21)
        with single_threaded():
            again = run_record(run(sc), curve_points=21)
        kept_run = load_run(out / "nc" / f"{row['run_id']}.nc")
        assert kept_run.scenario == sc
        kept = run_record(kept_run, curve_points=21)
        for k in _metric_columns(row):
            assert _same(replayed[k], row[k]), (row["strategy"], k, replayed[k], row[k])
            assert _same(again[k], row[k]), k
            assert _same(kept[k], row[k]), k


def test_replay_with_the_cli(reference, tmp_path):
    """`commfield run OUT/base.toml --set ...` (one BLAS/OpenMP thread) gives the recorded run."""
    from commfield.simulation import load_run
    from commfield.sweep import run_record

    out, rows, _ = reference
    row = next(r for r in rows if r["seed_index"] == 5 and r["strategy"] == "aware")
    args = [
        sys.executable,
        "-m",
        "commfield.cli",
        "run",
        str(out / "base.toml"),
        "--out",
        str(tmp_path),
        "--no-figures",
        "--no-progress",
    ]
    for o in json.loads(row["overrides"]):
        args += ["--set", o]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    done = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    rec = run_record(load_run(tmp_path / "run.nc"), curve_points=21)
    bad = [k for k in _metric_columns(row) if not _same(rec[k], row[k])]
    assert not bad, bad


def _wait_for_rows(out: Path, at_least: int, timeout: float, alive) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        n = len(list((out / "runs").glob("*.parquet"))) if (out / "runs").is_dir() else 0
        if n >= at_least:
            return n
        if not alive():
            break
        time.sleep(0.01)
    raise AssertionError(
        f"no {at_least} finished runs in {out} after {time.monotonic() - t0:.0f} s"
    )


def test_killed_driver_resumes(tmp_path, sweep_file, reference, cluster):
    """Kill the whole `commfield sweep` process (driver and its workers) midway, rerun."""
    from commfield.sweep import run_sweep

    out = tmp_path / "killed"
    code = (
        "import sys; from commfield.cli import main; "
        f"sys.exit(main(['sweep', {str(sweep_file)!r}, '--out', {str(out)!r}, '--workers', '2', "
        "'--no-progress', '--no-summary']))"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        _wait_for_rows(out, 1, 180.0, lambda: proc.poll() is None)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finished = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert proc.returncode == -signal.SIGKILL, err.decode(errors="replace")[-2000:]
    assert 0 < len(finished) < N_RUNS, "the kill did not land midway"

    messages: list[str] = []
    table = run_sweep(
        sweep_file, out, client=cluster[1], progress=False, summary=False, log=messages.append
    )
    assert any(
        f"{len(finished)} already finished, {N_RUNS - len(finished)} to run" in m for m in messages
    )
    # The runs finished before the kill were not run again.
    now = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}
    assert all(now[k] == v for k, v in finished.items())
    assert_same_table(table.to_pylist(), reference[1])
    assert not list(out.rglob("*.tmp"))


def test_killed_worker_loses_nothing(tmp_path, sweep_file, reference, cluster):
    """Kill a worker process midway (through a scheduler address, as on a cluster)."""
    from commfield.sweep import run_sweep

    local, client = cluster
    out = tmp_path / "worker"
    result: dict[str, object] = {}

    def target() -> None:
        try:
            result["table"] = run_sweep(
                sweep_file,
                out,
                scheduler=local.scheduler_address,
                progress=False,
                summary=False,
                log=None,
            )
        except BaseException as err:
            result["error"] = err

    th = threading.Thread(target=target)
    th.start()
    try:
        n = _wait_for_rows(out, 1, 120.0, th.is_alive)
        assert n < N_RUNS
        pids = client.run(os.getpid)
        os.kill(next(iter(pids.values())), signal.SIGKILL)
    finally:
        th.join(timeout=300)
    assert not th.is_alive()
    assert "error" not in result, result.get("error")
    assert_same_table(result["table"].to_pylist(), reference[1])  # type: ignore[union-attr]
    client.wait_for_workers(2, timeout=60)


def test_summary_statistics(reference):
    from scipy import stats

    from commfield.sweep import summarize

    out, rows, _ = reference
    s = summarize(out, plots=False)
    # Mean and 95 % CI of one group, by hand.
    g = [
        r["mean_P_T"] for r in rows if r["strategy"] == "oblivious" and r["controller.Pbar"] == 0.05
    ]
    assert len(g) == N_SEEDS
    st = s.stats
    row = st[
        (st["strategy"] == "oblivious")
        & (st["controller.Pbar"] == 0.05)
        & (st["metric"] == "mean_P_T")
    ]
    assert len(row) == 1
    half = stats.t.ppf(0.975, N_SEEDS - 1) * np.std(g, ddof=1) / np.sqrt(N_SEEDS)
    assert row["n"].iloc[0] == N_SEEDS
    assert row["mean"].iloc[0] == pytest.approx(np.mean(g), rel=1e-12)
    assert row["ci"].iloc[0] == pytest.approx(half, rel=1e-12)
    # Paired differences: each run minus the aware run with the same seed and Pbar.
    ref = {
        (r["seed"], r["controller.Pbar"]): r["mean_P_T"] for r in rows if r["strategy"] == "aware"
    }
    d = [
        r["mean_P_T"] - ref[(r["seed"], r["controller.Pbar"])]
        for r in rows
        if r["strategy"] == "random_waypoint" and r["controller.Pbar"] == 0.1
    ]
    pr = s.paired
    prow = pr[
        (pr["strategy"] == "random_waypoint")
        & (pr["controller.Pbar"] == 0.1)
        & (pr["metric"] == "mean_P_T")
    ]
    assert prow["n"].iloc[0] == N_SEEDS
    assert prow["mean"].iloc[0] == pytest.approx(np.mean(d), rel=1e-12, abs=1e-15)
    assert prow["ci"].iloc[0] == pytest.approx(
        stats.t.ppf(0.975, N_SEEDS - 1) * np.std(d, ddof=1) / np.sqrt(N_SEEDS)
    )
    # The paired tests: SciPy's paired t-test on the pairs, Wilcoxon (Pratt) on the differences.
    a = [
        r["mean_P_T"]
        for r in rows
        if r["strategy"] == "random_waypoint" and r["controller.Pbar"] == 0.1
    ]
    b = [
        ref[(r["seed"], r["controller.Pbar"])]
        for r in rows
        if r["strategy"] == "random_waypoint" and r["controller.Pbar"] == 0.1
    ]
    assert prow["p_t"].iloc[0] == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-10)
    assert prow["p_wilcoxon"].iloc[0] == pytest.approx(
        stats.wilcoxon(d, zero_method="pratt").pvalue, rel=1e-10
    )
    assert prow["n_zero"].iloc[0] == sum(1 for v in d if v == 0)
    assert "aware" not in set(pr["strategy"])
    # The printed summary: one line per strategy and Pbar, then the paired differences,
    # each group followed by its p-values.
    lines = s.text.splitlines()
    assert sum(1 for ln in lines if ln.split() and ln.split()[0] in STRATEGIES) == (
        2 * len(STRATEGIES) - 1
    ) * len(PBARS)
    assert sum(1 for ln in lines if ln.startswith("p: t-test / Wilcoxon")) == (
        len(STRATEGIES) - 1
    ) * len(PBARS)
    assert "p: t-test / Wilcoxon" in s.markdown and "scipy.stats.wilcoxon" in s.markdown
    assert "## Every paired difference" in s.markdown


def test_paired_against_an_axis_value(reference, tmp_path):
    """reference = "<axis>=<value>": each run minus the run with that axis value and the
    same seed, strategy and other axes."""
    import shutil

    from commfield.sweep import summarize

    src, rows, _ = reference
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    meta = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    meta["reference"] = "controller.Pbar=0.05"
    (out / "sweep.json").write_text(json.dumps(meta), encoding="utf-8")
    s = summarize(out, plots=False)
    ref = {
        (r["seed"], r["strategy"]): r["explored_share_C"]
        for r in rows
        if r["controller.Pbar"] == 0.05
    }
    d = [
        r["explored_share_C"] - ref[(r["seed"], r["strategy"])]
        for r in rows
        if r["strategy"] == "oblivious" and r["controller.Pbar"] == 0.1
    ]
    pr = s.paired
    assert set(pr["controller.Pbar"]) == {0.1}
    row = pr[(pr["strategy"] == "oblivious") & (pr["metric"] == "explored_share_C")]
    assert row["n"].iloc[0] == N_SEEDS
    assert row["mean"].iloc[0] == pytest.approx(np.mean(d), rel=1e-12, abs=1e-15)
    assert "against `controller.Pbar=0.05`" in s.markdown


def test_sweep_summary_cli(reference, capsys):
    from commfield.cli import main

    out, _, _ = reference
    assert main(["sweep-summary", str(out), "--no-plots"]) == 0
    printed = capsys.readouterr().out
    assert "Pi(T)/|W|" in printed and "random_waypoint" in printed


# -- bad sweep files -------------------------------------------------------------------------
GOOD_AXES = '[axes]\nseeds = 2\nstrategies = ["aware"]\n'
BAD = [
    ("bogus = 1\n" + GOOD_AXES, "unknown sweep key 'bogus'"),
    ('base = "paper"\n', r"needs an \[axes\] table"),
    ("[axes]\n", r"sweep \[axes\] is empty"),
    ("[axes]\nseeds = 0\n", "sweep axis 'seeds' = 0 is empty"),
    ("[axes]\nseeds = []\n", "sweep axis 'seeds' is empty"),
    ('[axes]\nseeds = "many"\n', "sweep axis 'seeds' = 'many' is not allowed"),
    ("[axes]\nstrategies = []\n", "sweep axis 'strategies' is empty"),
    ('[axes]\nstrategies = ["aware", "teleport"]\n', "unknown strategy 'teleport'"),
    ('[axes]\n"channel.threshold" = []\n', "sweep axis 'channel.threshold' is empty"),
    (
        '[axes]\n"channel.threshold" = 25.0\n',
        "sweep axis 'channel.threshold' = 25.0 is not allowed",
    ),
    (
        '[axes]\n"channel.threshold" = ["high"]\n',
        "scenario key 'channel.threshold' = 'high' is not allowed",
    ),
    ('[axes]\n"channel.bogus" = [1.0]\n', "unknown scenario key 'channel.bogus'"),
    ("[axes]\nrun.dt = [0.1, 0.1]\n", "repeats a value"),
    ("[axes]\nseed = [1, 2]\n", "use the axis 'seeds'"),
    ('[axes]\n"workspace.size" = [[100.0, 100.0], [10.0, 10.0]]\n', "robot 0 at"),
    ("root_seed = -1\n" + GOOD_AXES, "sweep key 'root_seed' = -1"),
    ('base = "missing.toml"\n' + GOOD_AXES, "no scenario file"),
    ("[base]\nbogus = 1\n" + GOOD_AXES, "unknown scenario key 'bogus'"),
    ('[set]\n"sensing.dmax" = -1.0\n' + GOOD_AXES, "scenario key 'sensing.dmax' = -1.0"),
    ('reference = "oracle"\n' + GOOD_AXES, "sweep key 'reference'"),
    ('reference = "run.dt=0.1"\n' + GOOD_AXES, "one value of a swept axis"),
    (
        'reference = "learning.channel_learning=initial"\n'
        + GOOD_AXES
        + '"learning.channel_learning" = ["online"]\n',
        "one value of a swept axis",
    ),
    ("[axes\n", "does not parse"),
]


@pytest.mark.parametrize(("text", "message"), BAD)
def test_bad_sweep_files_raise_before_any_run(tmp_path, text, message):
    from commfield.sweep import load_sweep, run_sweep

    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=message):
        load_sweep(p)
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=message):
        run_sweep(p, out, workers=1, progress=False, log=None)
    assert not out.exists(), "the sweep started"


def test_bad_sweep_file_cli_exit_status(tmp_path, capsys):
    from commfield.cli import main

    p = tmp_path / "bad.toml"
    p.write_text('[axes]\nstrategies = ["teleport"]\n', encoding="utf-8")
    assert main(["sweep", str(p), "--out", str(tmp_path / "out")]) == 2
    assert "unknown strategy 'teleport'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_sweep_expansion_and_ids():
    from commfield.sweep import load_sweep

    spec = load_sweep(SWEEP)
    assert len(spec.runs) == N_RUNS
    # Seeds outermost, strategies innermost; ids are content hashes, stable across parses.
    assert [r.strategy for r in spec.runs[:3]] == STRATEGIES
    assert [r.run_id for r in load_sweep(SWEEP).runs] == [r.run_id for r in spec.runs]
    # Explicit seeds are used as given; adding seeds keeps the existing ones.
    more = load_sweep(SWEEP.replace(f"seeds = {N_SEEDS}", f"seeds = {N_SEEDS + 2}"))
    assert more.seeds[:N_SEEDS] == spec.seeds
    explicit = load_sweep(SWEEP.replace(f"seeds = {N_SEEDS}", "seeds = [3, 5]"))
    assert explicit.seeds == (3, 5)
    # Nested axis tables are the same as dotted keys.
    nested = load_sweep(
        SWEEP.replace(
            f"controller.Pbar = {json.dumps(PBARS)}",
            f"[axes.controller]\nPbar = {json.dumps(PBARS)}",
        )
    )
    assert [r.run_id for r in nested.runs] == [r.run_id for r in spec.runs]


# -- statistics on hand-made data ------------------------------------------------------------
def _old_mean_ci(a):
    """The interval as the summary computed it before it came from SciPy (by hand)."""
    from scipy.stats import t

    x = np.asarray(a, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        return 0, math.nan, math.nan
    if n < 2:
        return n, float(x.mean()), math.nan
    return n, float(x.mean()), float(t.ppf(0.975, n - 1)) * float(x.std(ddof=1)) / math.sqrt(n)


@pytest.mark.parametrize("seed", range(5))
def test_mean_ci_is_the_t_interval(seed):
    from scipy import stats

    from commfield.sweep.stats import mean_ci

    rng = np.random.default_rng(seed)
    x = rng.normal(3.0, 2.0, size=int(rng.integers(2, 60)))
    x[rng.random(x.size) < 0.1] = np.nan
    n, m, ci = mean_ci(x)
    f = x[np.isfinite(x)]
    assert n == f.size
    lo, hi = stats.ttest_1samp(f, 0.0).confidence_interval(0.95)
    assert m == pytest.approx((lo + hi) / 2, rel=1e-12)
    assert ci == pytest.approx((hi - lo) / 2, rel=1e-12)
    old = _old_mean_ci(x)
    assert old[:2] == (n, m) and ci == pytest.approx(old[2], rel=1e-12)


def test_mean_ci_edge_cases():
    from commfield.sweep.stats import mean_ci

    assert mean_ci([])[0] == 0 and all(math.isnan(v) for v in mean_ci([])[1:])
    n, m, ci = mean_ci([2.5, np.nan, np.inf])
    assert (n, m) == (1, 2.5) and math.isnan(ci)
    assert mean_ci([4.0, 4.0, 4.0]) == (3, 4.0, 0.0)


def test_paired_tests_against_scipy():
    from scipy import stats

    from commfield.sweep.stats import paired_tests

    rng = np.random.default_rng(3)
    for n in (5, 12, 30, 50, 80):
        d = rng.normal(0.3, 1.0, size=n)
        p_t, p_w = paired_tests(d)
        assert p_t == pytest.approx(stats.ttest_1samp(d, 0.0).pvalue, rel=1e-12)
        assert p_w == pytest.approx(stats.wilcoxon(d, zero_method="pratt").pvalue, rel=1e-12)
    # Missing values are dropped before either test.
    d = rng.normal(size=20)
    with_nan = np.r_[d, np.nan, np.inf]
    assert paired_tests(with_nan) == paired_tests(d)
    # Nothing to test, nothing differs, one value differs everywhere.
    assert all(math.isnan(p) for p in paired_tests([0.4]))
    assert paired_tests(np.zeros(9)) == (1.0, 1.0)
    p_t, p_w = paired_tests(np.full(6, 0.25))
    assert math.isnan(p_t) and p_w == pytest.approx(stats.wilcoxon(np.full(6, 0.25)).pvalue)


@pytest.mark.skipif(
    tuple(int(v) for v in __import__("scipy").__version__.split(".")[:2]) < (1, 15),
    reason="SciPy < 1.15 takes the normal approximation for ties and zeros",
)
def test_wilcoxon_with_ties_and_zeros_is_scipys():
    """Small samples with ties or zeros: every sign flip, as SciPy's own method="auto"."""
    from scipy import stats

    from commfield.sweep.stats import paired_tests

    rng = np.random.default_rng(4)
    cases = [np.r_[np.zeros(11), 1.0], np.r_[np.zeros(3), 1.0, 1.0, 2.0, -1.0]]
    cases += [np.round(rng.normal(0.5, 1.0, size=n), 1) for n in (4, 8, 13, 14, 40)]
    for d in cases:
        assert paired_tests(d)[1] == pytest.approx(
            stats.wilcoxon(d, zero_method="pratt").pvalue, rel=1e-12
        ), d


def test_paired_stats_drop_missing_pairs():
    """A pair with a missing value on either side is dropped; n counts the pairs left."""
    import pandas as pd
    from scipy import stats

    from commfield.sweep.stats import paired_stats

    rng = np.random.default_rng(5)
    seeds = list(range(10))
    ref = rng.normal(size=10)
    other = ref + rng.normal(0.5, 0.3, size=10)
    other[2] = np.nan
    ref[7] = np.nan
    df = pd.DataFrame(
        {"seed": seeds * 2, "strategy": ["aware"] * 10 + ["oblivious"] * 10, "m": np.r_[ref, other]}
    )
    pr = paired_stats(df, ["strategy"], ["m"], "aware")
    assert len(pr) == 1
    row = pr.iloc[0]
    keep = [i for i in seeds if i not in (2, 7)]
    d = other[keep] - ref[keep]
    assert row["n"] == 8
    assert row["mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert row["p_t"] == pytest.approx(stats.ttest_rel(other[keep], ref[keep]).pvalue, rel=1e-12)
    assert row["p_wilcoxon"] == pytest.approx(
        stats.wilcoxon(d, zero_method="pratt").pvalue, rel=1e-12
    )
    assert (row["n_below"], row["n_above"]) == (int((d < 0).sum()), int((d > 0).sum()))
    assert row["n_below"] + row["n_above"] + row["n_zero"] == 8 and row["n_above"] > 0


# -- the README's summary tables -------------------------------------------------------------
def _readme_tables():
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "readme_tables.py"
    if not path.is_file():
        pytest.skip("not run from a source checkout")
    spec = importlib.util.spec_from_file_location("readme_tables", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_tables_come_from_the_summary(reference, tmp_path):
    mod = _readme_tables()
    out, _, _ = reference
    readme = tmp_path / "README.md"
    readme.write_text(
        f"# x\n\n<!-- summary-table: {out.name} main -->\nold\n<!-- /summary-table -->\n\ntext\n\n"
        f"<!-- summary-table: {out.name} paired -->\n<!-- /summary-table -->\n",
        encoding="utf-8",
    )
    assert mod.main([str(readme), str(out.parent), "--check"]) == 1
    assert mod.main([str(readme), str(out.parent)]) == 0
    assert mod.main([str(readme), str(out.parent), "--check"]) == 0
    text = readme.read_text(encoding="utf-8")
    md = (out / "summary.md").read_text(encoding="utf-8")
    main_table = md.split("## Main metrics\n\n", 1)[1].split("\n\n", 1)[0]
    paired_table = md.split("## Paired differences against `aware`\n\n", 1)[1].split("\n\n", 2)[1]
    assert f"<!-- summary-table: {out.name} main -->\n{main_table}\n<!-- /summary-table -->" in text
    assert (
        f"<!-- summary-table: {out.name} paired -->\n{paired_table}\n<!-- /summary-table -->"
        in text
    )
    assert "| p: t-test / Wilcoxon |" in text and "\ntext\n" in text


def test_readme_marks_the_tables_of_its_sweeps():
    """Each summary table in README.md names a sweep of examples/sweeps."""
    mod = _readme_tables()
    root = Path(__file__).resolve().parents[2]
    found = [
        (m["sweep"], m["part"])
        for m in mod.BLOCK.finditer((root / "README.md").read_text(encoding="utf-8"))
    ]
    assert ("paper-comparison", "main") in found and ("paper-comparison", "paired") in found
    assert ("online-learning", "main") in found and ("online-learning", "paired") in found
    assert all((root / "examples" / "sweeps" / f"{s}.toml").is_file() for s, _ in found)


def test_city_comparison_sweep_file():
    """The shipped city sweep parses: the city preset as its base, obstacle-aware learning as
    an axis; every run's scenario is the city one with those changes."""
    from commfield.sweep import load_sweep

    path = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "city-comparison.toml"
    spec = load_sweep(path)
    assert len(spec.runs) == 20 * 4 * 2
    first = spec.runs[0].scenario
    city = Scenario.city()
    assert first.channel == city.channel and first.obstacles == city.obstacles
    assert {r.scenario.learning.obstacle_aware for r in spec.runs} == {True, False}
    # Start cells drawn per realisation, near the base (commfield.world.start_positions).
    assert {r.scenario.robots.start_draw for r in spec.runs} == {"random"}


def test_every_shipped_sweep_file_parses():
    """Each examples/sweeps/*.toml loads; the city validation and replication sweeps vary what
    their comments say, on seeds of their own (not the test sweep's root seed)."""
    from commfield.sweep import load_sweep

    root = Path(__file__).resolve().parents[2] / "examples" / "sweeps"
    specs = {p.stem: load_sweep(p) for p in sorted(root.glob("*.toml"))}
    assert {"city-comparison", "city-learning-select", "city-replication"} <= set(specs)
    learning = specs["city-learning-select"]
    assert len(learning.runs) == 20 * 2 * 2
    assert {r.scenario.learning.channel_learning for r in learning.runs} == {"initial", "online"}
    replication = specs["city-replication"]
    assert len(replication.runs) == 60 * 2
    assert {r.strategy for r in replication.runs} == {"aware", "oblivious"}
    city = Scenario.city()
    assert all(r.scenario.controller == city.controller for r in replication.runs)
    # The preset's lambda-bar and rho were chosen from these two on the same seeds.
    spread, rho = specs["city-spread-select"], specs["city-rho-select"]
    assert {r.scenario.controller.lambda_spread for r in spread.runs} == {1.0}
    assert {r.scenario.controller.lambda_spread for r in rho.runs} == {"posterior"}
    assert city.controller.lambda_spread == 1.0 and city.controller.rho == 10.0
    seeds = {name: {r.seed for r in spec.runs} for name, spec in specs.items()}
    assert seeds["city-spread-select"] == seeds["city-rho-select"]
    assert not seeds["city-spread-select"] & (seeds["city-comparison"] | seeds["city-replication"])
    assert not seeds["city-replication"] & seeds["city-comparison"]
    assert not seeds["city-learning-select"] & seeds["city-comparison"]
