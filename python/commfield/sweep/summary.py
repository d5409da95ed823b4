"""The summary of a sweep: statistics per group, the printed tables and ``summary.md``.

:func:`summarize` reads ``OUT``'s rows, computes the statistics (:mod:`.stats`, SciPy),
builds the tables here as pandas DataFrames of formatted cells, renders them as text and
Markdown, and draws the figures (:mod:`.plots`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .plots import plot_summary
from .results import atomic_write, load_results
from .stats import group_stats, metric_columns, paired_stats

__all__ = ["HEADLINE_METRICS", "Summary", "summarize"]

#: The metrics of the printed summary: (column, label, better: "low" or "high").
HEADLINE_METRICS: tuple[tuple[str, str, str], ...] = (
    ("mean_P_T", "Pi(T)/|W|", "low"),
    ("mean_P_free_T", "Pi(T)/|W_free|", "low"),
    ("mean_P_free_avg", "mean Pi(t)/|W_free|", "low"),
    ("mean_P_connected_T", "mean P over C", "low"),
    ("explored_share_C", "C explored", "high"),
    ("connected_share.mean", "time connected", "high"),
    ("connected_share_mode1.mean", "connected in mode 1", "high"),
    ("rmse_C", "RMSE over C", "low"),
    ("packets.total", "packets", "high"),
    ("time_to_connect.outside", "time to connect (s)", "low"),
    ("lambda_agreement.mean", "lambda-bar agrees with C", "high"),
)

Headline = list[tuple[str, str, str]]


@dataclass
class Summary:
    """What :func:`summarize` made: the grouped statistics and the files written."""

    stats: Any  # pandas DataFrame: group columns, metric, n, mean, ci
    paired: Any  # pandas DataFrame: the same for differences against the reference
    text: str  # the printed table
    markdown: str
    paths: list[Path]


@dataclass(frozen=True)
class _Layout:
    """How a sweep's rows group: the swept axes, the strategies in order, the reference."""

    name: str
    meta: dict[str, Any]
    axis_keys: list[str]
    order: list[str]
    reference: str

    @property
    def group_cols(self) -> list[str]:
        """The columns a group of seeds shares: the strategy and the other axes."""
        return ["strategy", *self.axis_keys]


def _meta(out: Path, df: Any) -> dict[str, Any]:
    """``sweep.json``, or what the rows tell when it is missing or unreadable."""
    p = out / "sweep.json"
    if p.is_file():
        with contextlib.suppress(OSError, ValueError):
            return dict(json.loads(p.read_text(encoding="utf-8")))
    strategies = list(dict.fromkeys(df["strategy"]))
    return {
        "name": out.name,
        "strategies": strategies,
        "axes": {},
        "reference": "aware" if "aware" in strategies else strategies[0],
    }


def _layout(out: Path, df: Any) -> _Layout:
    """The grouping of the rows in ``df`` of the sweep in ``out``."""
    meta = _meta(out, df)
    axis_keys = [k for k in meta.get("axes", {}) if k in df.columns]
    present = set(df["strategy"])
    order = [s for s in meta.get("strategies", []) if s in present]
    order += [s for s in dict.fromkeys(df["strategy"]) if s not in order]
    return _Layout(
        meta.get("name", out.name), meta, axis_keys, order, meta.get("reference", "aware")
    )


def summarize(out: str | os.PathLike[str], *, plots: bool = True) -> Summary:
    """Statistics, tables and plots of a sweep's results (``out/summary.md``, ``summary_*.png``)."""
    import pandas as pd

    outp = Path(out)
    df = load_results(outp).to_pandas()
    if len(df) == 0:
        raise ValueError(f"the sweep in {str(outp)!r} has no finished runs yet")
    lay = _layout(outp, df)
    metrics = metric_columns(df, lay.axis_keys)
    df = df.copy()
    df["strategy"] = pd.Categorical(df["strategy"], categories=lay.order, ordered=True)
    stats = group_stats(df, lay.group_cols, metrics)
    paired = paired_stats(df, lay.group_cols, metrics, lay.reference)

    head = [(c, lab, better) for c, lab, better in HEADLINE_METRICS if c in metrics]
    n_seeds = df["seed"].nunique()
    text = _text(stats, paired, lay, head, n_seeds)
    md = _markdown(stats, paired, lay, head, len(df), n_seeds)
    p = outp / "summary.md"
    atomic_write(p, lambda q: q.write_text(md, encoding="utf-8"))
    paths = [p]
    if plots:
        paths += plot_summary(df, stats, outp, lay.axis_keys, head, lay.order)
    return Summary(stats, paired, text, md, paths)


# -- tables ----------------------------------------------------------------------------------
# Each table is a pandas DataFrame of strings (one column per header cell), rendered as
# Markdown (summary.md) or as aligned text (the printed summary) by the two renderers below.
_P_LABEL = "p: t-test / Wilcoxon"


def _fmt(mean: float, ci: float) -> str:
    """``mean ± ci`` in 4 and 2 significant digits; ``-`` for no value."""
    if math.isnan(mean):
        return "-"
    if math.isnan(ci):
        return f"{mean:.4g}"
    return f"{mean:.4g} ± {ci:.2g}"


def _fmt_p(p: float) -> str:
    """A p-value in 2 significant digits; ``-`` for none."""
    return "-" if math.isnan(p) else f"{p:.2g}"


def _labels(head: Headline) -> list[str]:
    """The headline metrics' column titles, each with ↓ (lower is better) or ↑."""
    return [f"{lab} {'↓' if b == 'low' else '↑'}" for _, lab, b in head]


def _groups(stats: Any, group_cols: list[str]) -> list[tuple[list[str], Any]]:
    """``(group values as text, the group's rows indexed by metric)`` in the frame's order."""
    out = []
    for key, g in stats.groupby(group_cols, observed=True, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append(([str(k) for k in key], g.set_index("metric")))
    return out


def _metric_cells(by: Any, head: Headline) -> tuple[int, list[str]]:
    """A group's n and its ``mean ± ci`` cell per headline metric (with n where fewer)."""
    n = int(by["n"].max()) if len(by) else 0
    cells = []
    for c, _, _ in head:
        if c not in by.index:
            cells.append("-")
            continue
        nc = int(by.at[c, "n"])
        cells.append(
            _fmt(float(by.at[c, "mean"]), float(by.at[c, "ci"]))
            + (f" (n={nc})" if 0 < nc < n else "")
        )
    return n, cells


def _p_cells(by: Any, head: Headline) -> list[str]:
    """A group's ``p_t / p_wilcoxon`` cell per headline metric."""
    return [
        f"{_fmt_p(float(by.at[c, 'p_t']))} / {_fmt_p(float(by.at[c, 'p_wilcoxon']))}"
        if c in by.index
        else "-"
        for c, _, _ in head
    ]


def _metric_table(
    stats: Any, group_cols: list[str], head: Headline, count: str = "n", p_rows: bool = False
) -> Any:
    """One row per group: its values, ``count`` and ``mean ± ci`` of each headline metric.

    With ``p_rows`` (paired differences) each group's row is followed by one with the
    p-values of its paired t-test and Wilcoxon test, labelled :data:`_P_LABEL`.
    """
    import pandas as pd

    columns = [*group_cols, count, *_labels(head)]
    rows = []
    for key, by in _groups(stats, group_cols) if len(stats) else []:
        n, cells = _metric_cells(by, head)
        rows.append([*key, str(n), *cells])
        if p_rows:
            rows.append([_P_LABEL, *([""] * len(group_cols)), *_p_cells(by, head)])
    return pd.DataFrame(rows, columns=columns, dtype=object)


def _md_table(table: Any) -> str:
    """A DataFrame of strings as a Markdown table (``|`` in cells escaped)."""

    def row(cells: Any) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    out = [row(table.columns), "|" + "|".join("---" for _ in table.columns) + "|"]
    out += [row(r) for r in table.itertuples(index=False)]
    return "\n".join(out)


def _text_table(table: Any, n_left: int) -> list[str]:
    """A DataFrame of strings as aligned text: the first ``n_left`` columns left-aligned."""
    cols = [str(c) for c in table.columns]
    body = [[str(c) for c in r] for r in table.itertuples(index=False)]
    widths = [max(len(r[i]) for r in [cols, *body]) for i in range(len(cols))]
    lines = [
        "  ".join(h.ljust(w) for h, w in zip(cols, widths)).rstrip(),
        "  ".join("-" * w for w in widths),
    ]
    for r in body:
        lines.append(
            "  ".join(
                c.ljust(w) if i < n_left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))
            ).rstrip()
        )
    return lines


def _text(stats: Any, paired: Any, lay: _Layout, head: Headline, n_seeds: int) -> str:
    """The printed summary: the main metrics, then the paired differences if any."""
    n_left = len(lay.group_cols)
    lines = [f"sweep '{lay.name}': mean ± 95 % CI over {n_seeds} seeds"]
    lines += _text_table(_metric_table(stats, lay.group_cols, head), n_left)
    if len(paired):
        lines += [
            "",
            f"paired differences against '{lay.reference}' (each run minus the "
            f"reference run on the same seed): mean ± 95 % CI; {_P_LABEL} p-values",
        ]
        lines += _text_table(_metric_table(paired, lay.group_cols, head, "pairs", True), n_left)
    return "\n".join(lines)


def _md_intro(meta: dict[str, Any], n_runs: int, n_seeds: int) -> list[str]:
    """The title and what was run (runs, seeds, strategies, axis values)."""
    name = meta.get("name", "sweep")
    desc = (
        f"{n_runs} runs: {n_seeds} channel realisations (seeds) x "
        f"{len(meta.get('strategies', []))} strategies"
    )
    desc += "".join(f" x {len(v)} values of `{k}`" for k, v in meta.get("axes", {}).items())
    return [
        f"# Sweep summary: {name}",
        "",
        desc + ".",
        "",
        (
            "Mean and 95 % confidence interval (Student t over the seeds, mean ± t(0.975, n-1) "
            "s/√n); n = runs with a finite value. ↓: lower is better, ↑: higher is better."
        ),
        "",
    ]


def _md_paired(paired: Any, group_cols: list[str], head: Headline, reference: str) -> list[str]:
    """The paired-differences section (nothing when there are no pairs)."""
    if not len(paired):
        return []
    table = _metric_table(paired, group_cols, head, "pairs", p_rows=True)
    return [
        f"## Paired differences against `{reference}`",
        "",
        (
            f"Each run minus the `{reference}` run on the same channel realisation (same seed "
            "and other axis values); mean and 95 % CI of the difference. Pairs with a "
            "missing value are dropped; pairs = those left. "
            f'Row "{_P_LABEL}": two-sided p-values of no difference, the paired t-test '
            "(`scipy.stats.ttest_1samp` on the differences) and the Wilcoxon signed-rank test "
            "(`scipy.stats.wilcoxon`, zero differences ranked then dropped: Pratt)."
        ),
        "",
        _md_table(table),
        "",
    ]


def _md_every_metric(stats: Any, group_cols: list[str]) -> list[str]:
    """Every metric of every group: mean and CI half-width in more digits."""
    import pandas as pd

    table = pd.DataFrame(
        {
            **{c: stats[c].astype(str) for c in group_cols},
            "metric": stats["metric"].astype(str),
            "n": stats["n"].astype(int).astype(str),
            "mean": ["-" if math.isnan(v) else f"{v:.6g}" for v in stats["mean"]],
            "95 % CI ±": ["-" if math.isnan(v) else f"{v:.3g}" for v in stats["ci"]],
        }
    )
    return ["## Every metric", "", _md_table(table), ""]


def _md_every_difference(paired: Any, group_cols: list[str]) -> list[str]:
    """Every metric's paired difference: mean, CI, both p-values and how many differences
    are zero, below zero (the run lower than its reference) and above."""
    import pandas as pd

    if not len(paired):
        return []
    table = pd.DataFrame(
        {
            **{c: paired[c].astype(str) for c in group_cols},
            "metric": paired["metric"].astype(str),
            "pairs": paired["n"].astype(int).astype(str),
            "zero": paired["n_zero"].astype(int).astype(str),
            "< 0": paired["n_below"].astype(int).astype(str),
            "> 0": paired["n_above"].astype(int).astype(str),
            "mean": ["-" if math.isnan(v) else f"{v:.6g}" for v in paired["mean"]],
            "95 % CI ±": ["-" if math.isnan(v) else f"{v:.3g}" for v in paired["ci"]],
            "p (t-test)": [_fmt_p(v) for v in paired["p_t"]],
            "p (Wilcoxon)": [_fmt_p(v) for v in paired["p_wilcoxon"]],
        }
    )
    return ["## Every paired difference", "", _md_table(table), ""]


def _markdown(
    stats: Any, paired: Any, lay: _Layout, head: Headline, n_runs: int, n_seeds: int
) -> str:
    """``summary.md``: intro, main metrics, paired differences, every metric and difference."""
    parts = _md_intro(lay.meta, n_runs, n_seeds)
    parts += ["## Main metrics", "", _md_table(_metric_table(stats, lay.group_cols, head)), ""]
    parts += _md_paired(paired, lay.group_cols, head, lay.reference)
    parts += _md_every_metric(stats, lay.group_cols)
    parts += _md_every_difference(paired, lay.group_cols)
    return "\n".join(parts)
