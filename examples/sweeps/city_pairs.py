"""The paired comparisons of the city sweep: aware against oblivious on Pi/|W_free|, and
obstacle-aware against plain learning on the time connected in mode 1.

    commfield sweep examples/sweeps/city-comparison.toml --workers 2 --out out/city-comparison
    python examples/sweeps/city_pairs.py out/city-comparison
    python examples/sweeps/city_pairs.py out/city-comparison out/city-rho   # + city-rho.toml

Prints a Markdown table. For each learning variant (``learning.obstacle_aware``) and each
metric: the share of the 20 paired realisations (same seed) on which aware is better than
oblivious (and the oracle, the same planner on the true channel, on Pi(T)/|W_free|), the paired mean difference oblivious - aware (> 0: aware lower, better) with
its 95 % Student-t interval and the two-sided Wilcoxon signed-rank p
(:func:`commfield.sweep.stats.paired_tests`: ``scipy.stats.wilcoxon``, Pratt's zeros).
Pi(t)/|W_free| at an earlier time t is read off each run's curve (held at its last value
after an early end). Then the aware planner with obstacle-aware learning against plain
learning, paired by seed, and the robot positions inside obstacles over every recorded step.
With a second directory (the sweep of ``city-rho.toml``: aware with rho = 0 on the same
realisations), also aware with rho = 0 against oblivious (obstacle-aware learning).
"""

from __future__ import annotations

import sys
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


def _pair(df: Any, a: str, b: str, aware: bool) -> tuple[Any, Any]:
    """The rows of strategies a and b with learning.obstacle_aware = aware, by seed."""
    sel = df[df[AXIS] == aware]
    x = sel[sel["strategy"] == a].set_index("seed").sort_index()
    y = sel[sel["strategy"] == b].set_index("seed").sort_index()
    return x.loc[x.index.intersection(y.index)], y.loc[x.index.intersection(y.index)]


def _row(label: str, d: Any, better: Any) -> str:
    """``| label | wins (ties) | mean ± ci | p |``: d the differences, better the pairs won."""
    n, mean, ci = mean_ci(d)
    _, p_w = paired_tests(d)
    ties = int(np.count_nonzero(np.asarray(d) == 0))
    won = f"{int(np.sum(better))}/{n}" + (f" ({ties} tied)" if ties else "")
    return f"| {label} | {won} | {mean:+.4f} ± {ci:.4f} | {p_w:.2g} |"


def _rho_rows(df: Any, rho_out: str) -> list[str]:
    """Aware with rho = 0 (the sweep of city-rho.toml) against oblivious, paired by seed."""
    rd = load_results(rho_out).to_pandas()
    a = rd[(rd["strategy"] == "aware") & (rd["controller.rho"] == 0.0)].set_index("seed")
    sel = df[(df[AXIS] == True) & (df["strategy"] == "oblivious")]  # noqa: E712
    o = sel.set_index("seed")
    common = a.index.intersection(o.index).sort_values()
    a, o = a.loc[common], o.loc[common]
    va, vo = a["mean_P_free_T"].to_numpy(), o["mean_P_free_T"].to_numpy()
    ca, co = a["connected_share.mean"].to_numpy(), o["connected_share.mean"].to_numpy()
    rows = [
        _row("Pi(T)/\\|W_free\\|, oblivious - aware with rho = 0", vo - va, va < vo),
        _row("time connected, aware with rho = 0 - oblivious", ca - co, ca > co),
    ]
    for name, v in (
        ("Pi(T)/\\|W_free\\|, aware with rho = 0", va),
        ("time connected, aware with rho = 0", ca),
        ("mode-1 time connected, aware with rho = 0", a["connected_share_mode1.mean"].to_numpy()),
    ):
        _, mean, ci = mean_ci(v)
        rows.append(f"| {name} | | {mean:.4f} ± {ci:.4f} | |")
    return rows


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
    on, off = _pair(df, "aware", "aware", True)[0], _pair(df, "aware", "aware", False)[0]
    common = on.index.intersection(off.index)
    m_on = on.loc[common, "connected_share_mode1.mean"].to_numpy()
    m_off = off.loc[common, "connected_share_mode1.mean"].to_numpy()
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
    sys.exit(main(*(sys.argv[1:3] or ["out/city-comparison"])))
