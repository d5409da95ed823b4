"""The paired comparisons of the city sweep: aware against oblivious on Pi/|W_free|, and
obstacle-aware against plain learning on the time connected in mode 1.

    commfield sweep examples/sweeps/city-comparison.toml --workers 2 --out out/city-comparison
    python examples/sweeps/city_pairs.py out/city-comparison
    python examples/sweeps/city_pairs.py out/city-comparison out/city-rho   # + city-rho.toml
    python examples/sweeps/city_pairs.py --select out/city-rho-select out/city-spread-select
                                                  # the preset's lambda-bar and rho
    python examples/sweeps/city_pairs.py --select out/city-learning-select # its learning
    python examples/sweeps/city_pairs.py --replication out/city-replication # 60 new seeds

Prints a Markdown table. For each learning variant (``learning.obstacle_aware``) and each
metric: the share of the 20 paired realisations (same seed) on which aware is better than
oblivious (and the oracle, the same planner on the true channel, on Pi(T)/|W_free|), the paired mean difference oblivious - aware (> 0: aware lower, better) with
its 95 % Student-t interval and the two-sided Wilcoxon signed-rank p
(:func:`commfield.sweep.stats.paired_tests`: ``scipy.stats.wilcoxon``, Pratt's zeros).
Pi(t)/|W_free| at an earlier time t is read off each run's curve (held at its last value
after an early end). Then the aware planner with obstacle-aware learning against plain
learning, paired by seed, and the robot positions inside obstacles over every recorded step.
With a second directory (the sweep of ``city-rho.toml``: aware with other rho on the same
realisations), also aware at each of those rho against oblivious (obstacle-aware learning).
``--select`` prints instead a validation table behind the city preset (its rho, from
city-rho-select.toml, or its channel learning, from city-learning-select.toml), and
``--replication`` the main rows on the 60 new realisations of city-replication.toml.
"""

from __future__ import annotations

import sys
import tomllib
from typing import Any

import numpy as np

from commfield.sweep import load_results
from commfield.sweep.stats import mean_ci, paired_tests

AXIS = "learning.obstacle_aware"
TIMES = (60.0, 150.0)


def _pi_at(df: Any, t: float) -> Any:
    """Pi(t)/|W_free| of each row at time t (its curve interpolated, held after its end)."""
    return np.array(
        [
            float(np.interp(t, np.asarray(ct), np.asarray(cp)))
            for ct, cp in zip(df["curve_time"], df["curve_mean_P_free"])
        ]
    )


def _by_seed(x: Any, y: Any) -> tuple[Any, Any]:
    """Rows x and y indexed by seed, on the seeds both have, in seed order."""
    x, y = x.set_index("seed"), y.set_index("seed")
    common = x.index.intersection(y.index).sort_values()
    return x.loc[common], y.loc[common]


def _pair(df: Any, a: str, b: str, aware: bool) -> tuple[Any, Any]:
    """The rows of strategies a and b with learning.obstacle_aware = aware, by seed."""
    sel = df[df[AXIS] == aware]
    return _by_seed(sel[sel["strategy"] == a], sel[sel["strategy"] == b])


def _row(label: str, d: Any, better: Any) -> str:
    """``| label | wins (ties) | mean ± ci | p |``: d the differences, better the pairs won."""
    n, mean, ci = mean_ci(d)
    _, p_w = paired_tests(d)
    ties = int(np.count_nonzero(np.asarray(d) == 0))
    won = f"{int(np.sum(better))}/{n}" + (f" ({ties} tied)" if ties else "")
    return f"| {label} | {won} | {mean:+.4f} ± {ci:.4f} | {p_w:.2g} |"


def _rho_rows(df: Any, rho_out: str) -> list[str]:
    """Aware at each rho of the sweep of city-rho.toml against oblivious, paired by seed."""
    rd = load_results(rho_out).to_pandas()
    o_all = df[(df[AXIS] == True) & (df["strategy"] == "oblivious")]  # noqa: E712
    rows: list[str] = []
    for rho in sorted(rd["controller.rho"].unique()):
        a, o = _by_seed(rd[(rd["strategy"] == "aware") & (rd["controller.rho"] == rho)], o_all)
        va, vo = a["mean_P_free_T"].to_numpy(), o["mean_P_free_T"].to_numpy()
        ca, co = a["connected_share.mean"].to_numpy(), o["connected_share.mean"].to_numpy()
        who = f"aware with rho = {rho:g}"
        rows += [
            _row(f"Pi(T)/\\|W_free\\|, oblivious - {who}", vo - va, va < vo),
            _row(f"time connected, {who} - oblivious", ca - co, ca > co),
        ]
        for name, v in (
            (f"Pi(T)/\\|W_free\\|, {who}", va),
            (f"time connected, {who}", ca),
            (f"mode-1 time connected, {who}", a["connected_share_mode1.mean"].to_numpy()),
        ):
            _, mean, ci = mean_ci(v)
            rows.append(f"| {name} | | {mean:.4f} ± {ci:.4f} | |")
    return rows


SELECT_AXES = ("controller.rho", "learning.channel_learning")


def select(out: str, spread_out: str | None = None) -> int:
    """The table behind a city preset's choice (the sweep of city-rho-select.toml: rho; of
    city-learning-select.toml: the channel learning; with the sweep of
    city-spread-select.toml as well: lambda-bar's form and rho together): for each choice,
    aware's mean Pi(T)/|W_free| and time connected, and its paired comparison with oblivious
    (the oblivious run of the same seed); the last line names the choice with the most pairs
    better than oblivious, ties broken by the lower mean Pi(T)/|W_free| of aware."""
    df = load_results(out).to_pandas()
    axis = next(a for a in SELECT_AXES if a in df.columns and df[a].nunique() > 1)
    label = {"controller.rho": "rho", "learning.channel_learning": "learning"}[axis]
    obl_all = df[df["strategy"] == "oblivious"]
    # (shown choice, aware rows, oblivious rows of the same seeds)
    choices: list[tuple[str, Any, Any]] = []
    forms = [("posterior", df)]
    if spread_out is not None:
        sp = load_results(spread_out).to_pandas()
        spread = tomllib.loads(sp["scenario"].iloc[0])["controller"]["lambda_spread"]
        forms.append((f"{spread:g} dB", sp))
    for form, d in forms:
        for value in sorted(d[axis].unique()):
            obl = obl_all[obl_all[axis] == value] if d is df else obl_all
            shown = f"{value:g}" if isinstance(value, float) else str(value)
            if spread_out is not None:
                shown = f"{form} | {shown}"
            aware = d[(d["strategy"] == "aware") & (d[axis] == value)]
            choices.append((shown, aware, obl.drop_duplicates("seed")))
    head = f"lambda-bar spread | {label}" if spread_out is not None else label
    lines = [
        f"| {head} | Pi(T)/\\|W_free\\| of aware | time connected | "
        "pairs aware better than oblivious | mean oblivious - aware ± 95 % CI | Wilcoxon p |",
        "|---" * (head.count("|") + 6) + "|",
    ]
    score: dict[str, tuple[int, float]] = {}
    for shown, aware, obl in choices:
        a, oa = _by_seed(aware, obl)
        va, vo = a["mean_P_free_T"].to_numpy(), oa["mean_P_free_T"].to_numpy()
        n, mean, ci = mean_ci(vo - va)
        _, p_w = paired_tests(vo - va)
        won = int(np.sum(va < vo))
        score[shown] = (-won, float(va.mean()))
        conn = float(a["connected_share.mean"].mean())
        lines.append(
            f"| {shown} | {va.mean():.4f} | {conn:.3f} | {won}/{n} "
            f"| {mean:+.4f} ± {ci:.4f} | {p_w:.2g} |"
        )
    o = obl_all.drop_duplicates("seed").set_index("seed")
    print("\n".join(lines))
    print(
        f"\noblivious: Pi(T)/|W_free| {o['mean_P_free_T'].mean():.4f}, "
        f"time connected {o['connected_share.mean'].mean():.3f}"
    )
    best = min(score, key=score.__getitem__)
    print(f"most pairs better than oblivious (ties: lowest mean Pi(T)/|W_free|): {head} = {best}")
    return 0


def replication(out: str) -> int:
    """Aware against oblivious on the realisations of city-replication.toml (the preset's
    learning only), paired by seed: the main rows of the comparison table."""
    df = load_results(out).to_pandas()
    a, o = _by_seed(df[df["strategy"] == "aware"], df[df["strategy"] == "oblivious"])
    va, vo = a["mean_P_free_T"].to_numpy(), o["mean_P_free_T"].to_numpy()
    ca, co = a["connected_share.mean"].to_numpy(), o["connected_share.mean"].to_numpy()
    lines = [
        "| comparison | pairs better | mean difference ± 95 % CI | Wilcoxon p |",
        "|---|---|---|---|",
        _row("Pi(T)/\\|W_free\\|, oblivious - aware", vo - va, va < vo),
        _row(
            "mean of Pi(t)/\\|W_free\\| over [0, T], oblivious - aware",
            o["mean_P_free_avg"].to_numpy() - a["mean_P_free_avg"].to_numpy(),
            a["mean_P_free_avg"].to_numpy() < o["mean_P_free_avg"].to_numpy(),
        ),
        _row("time connected, aware - oblivious", ca - co, ca > co),
    ]
    for name, v in (
        ("Pi(T)/\\|W_free\\|, aware", va),
        ("Pi(T)/\\|W_free\\|, oblivious", vo),
        ("mode-1 time connected, aware", a["connected_share_mode1.mean"].to_numpy()),
    ):
        _, mean, ci = mean_ci(v)
        lines.append(f"| {name} | | {mean:.4f} ± {ci:.4f} | |")
    inside = int(df["positions_in_obstacles"].sum())
    print("\n".join(lines))
    print(
        f"\nrobot positions inside obstacles over every recorded step of {len(df)} runs: {inside}"
    )
    return 0


def main(out: str, rho_out: str | None = None) -> int:
    df = load_results(out).to_pandas()
    lines = [
        "| comparison (learning) | pairs better | mean difference ± 95 % CI | Wilcoxon p |",
        "|---|---|---|---|",
    ]
    for aware in (True, False):
        learn = "obstacle-aware" if aware else "plain"
        a, o = _pair(df, "aware", "oblivious", aware)
        metrics: list[tuple[str, Any, Any]] = [
            ("Pi(T)/\\|W_free\\|", a["mean_P_free_T"].to_numpy(), o["mean_P_free_T"].to_numpy()),
            (
                "mean of Pi(t)/\\|W_free\\| over [0, T]",
                a["mean_P_free_avg"].to_numpy(),
                o["mean_P_free_avg"].to_numpy(),
            ),
        ]
        metrics += [(f"Pi({t:g} s)/\\|W_free\\|", _pi_at(a, t), _pi_at(o, t)) for t in TIMES]
        for name, va, vo in metrics:
            lines.append(_row(f"{name}, oblivious - aware ({learn})", vo - va, va < vo))
        ca, co = a["connected_share.mean"].to_numpy(), o["connected_share.mean"].to_numpy()
        lines.append(_row(f"time connected, aware - oblivious ({learn})", ca - co, ca > co))
    # The same planner on the true channel (it learns nothing: one row per seed serves both).
    r, o = _pair(df, "oracle", "oblivious", True)
    vr, vo = r["mean_P_free_T"].to_numpy(), o["mean_P_free_T"].to_numpy()
    lines.append(_row("Pi(T)/\\|W_free\\|, oblivious - oracle", vo - vr, vr < vo))
    aw = df[df["strategy"] == "aware"]
    on, off = _by_seed(aw[aw[AXIS] == True], aw[aw[AXIS] == False])  # noqa: E712
    m_on = on["connected_share_mode1.mean"].to_numpy()
    m_off = off["connected_share_mode1.mean"].to_numpy()
    lines.append(
        _row("mode-1 time connected, obstacle-aware - plain learning", m_on - m_off, m_on > m_off)
    )
    for name, v in (("obstacle-aware", m_on), ("plain", m_off)):
        _, mean, ci = mean_ci(v)
        lines.append(
            f"| mode-1 time connected, aware ({name} learning) | | {mean:.4f} ± {ci:.4f} | |"
        )
    if rho_out is not None:
        lines += _rho_rows(df, rho_out)
    inside = int(df["positions_in_obstacles"].sum())
    print("\n".join(lines))
    print(
        f"\nrobot positions inside obstacles over every recorded step of {len(df)} runs: {inside}"
    )
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--replication"]:
        sys.exit(replication(sys.argv[2] if len(sys.argv) > 2 else "out/city-replication"))
    if sys.argv[1:2] == ["--select"]:
        sys.exit(select(*(sys.argv[2:4] or ["out/city-rho-select"])))
    sys.exit(main(*(sys.argv[1:3] or ["out/city-comparison"])))
