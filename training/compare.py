"""Side-by-side comparison of evaluation outputs (``marine-cas compare DIR... [--png FILE]``).

Each directory is the output of :func:`training.evaluate.evaluate`. :func:`compare` returns a
Markdown table with one column per directory (policy, run directory, suite, episodes, then the
main metrics; the best value of the collision, completion, separation and decision-time rows
in bold) and optionally writes bar plots of the
main metrics per policy. This is how learned and scripted policies are put side by side.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

Summary = Mapping[str, Any]


@dataclass(frozen=True)
class MetricRow:
    """One metric row of the comparison table.

    Attributes:
        label: row label (with unit).
        key: key of the summary (:func:`training.evaluate.aggregate`).
        fmt: formats a non-None value.
        better: which direction is better; ``None``: not ranked (times, path and formation errors
            are not, since episodes end at the first collision: a policy that collides early
            sails a short, exact path).
        ci_key: key of a (low, high) interval shown after the value.
    """

    label: str
    key: str
    fmt: Callable[[float], str]
    better: Literal["low", "high"] | None = None
    ci_key: str | None = None


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f} %"


def _int(x: float) -> str:
    return f"{x:.0f}"


def _f1(x: float) -> str:
    return f"{x:.1f}"


def _f2(x: float) -> str:
    return f"{x:.2f}"


ROWS: tuple[MetricRow, ...] = (
    MetricRow("collision rate (95 % CI)", "collision_rate", _pct, "low", "collision_rate_ci95"),
    MetricRow("collisions with vessels", "collisions_vessel", _int, "low"),
    MetricRow("collisions with static polygons", "collisions_static", _int, "low"),
    MetricRow("collisions with teammates", "collisions_teammate", _int, "low"),
    MetricRow("mission completion (95 % CI)", "completion_rate", _pct, "high", "completion_rate_ci95"),
    MetricRow("mean speed / mission speed", "mean_speed_ratio", _f2),
    MetricRow("time to complete / nominal time", "mean_completion_time_ratio", _f2),
    MetricRow("risk encounters per episode", "mean_risk_encounters", _f1),
    MetricRow("mean time to complete (s)", "mean_completion_time_s", _f1),
    MetricRow("median time to complete (s)", "median_completion_time_s", _f1),
    MetricRow("mean episode time (s)", "mean_time_s", _f1),
    MetricRow("mean min separation (m)", "mean_min_separation_m", _f2, "high"),
    MetricRow("5th pct min separation (m)", "min_separation_p5_m", _f2, "high"),
    MetricRow("worst min separation (m)", "worst_min_separation_m", _f2, "high"),
    MetricRow("risk encounters (pooled)", "n_risk_encounters", _int),
    MetricRow("5th pct DCPA, risk encounters (m)", "dcpa_p5_m", _f2, "high"),
    MetricRow("median DCPA, risk encounters (m)", "dcpa_median_m", _f2),
    MetricRow(
        "COLREG-compliant give-way (95 % CI)",
        "colreg_compliance_rate",
        _pct,
        "high",
        "colreg_compliance_rate_ci95",
    ),
    MetricRow("mean extra path length", "mean_extra_path_length_ratio", _pct),
    MetricRow("mean formation error (m)", "mean_formation_error_m", _f2),
    MetricRow("mean max formation error (m)", "mean_max_formation_error_m", _f2),
    MetricRow("mean cross-track error (m)", "mean_cross_track_m", _f2),
    MetricRow("mean max cross-track error (m)", "mean_max_cross_track_m", _f2),
    MetricRow("mean distance to formation slot (m)", "mean_formation_position_error_m", _f2),
    MetricRow("re-plans per episode", "mean_replans", _f1),
    MetricRow("speed corrections per episode", "mean_speed_corrections", _f1),
    MetricRow("last-resort escapes per episode", "mean_emergencies", _f2),
    MetricRow("share of time avoiding", "time_fraction_avoiding", _pct),
    MetricRow("decision time per step (ms)", "mean_decision_time_ms", _f2, "low"),
)
"""Rows of the comparison table, in order."""

PLOTTED: tuple[tuple[str, str, float], ...] = (
    ("collision_rate", "collision rate (%)", 100.0),
    ("completion_rate", "mission completion (%)", 100.0),
    ("mean_min_separation_m", "mean min separation (m)", 1.0),
    ("dcpa_p5_m", "5th pct DCPA, risk encounters (m)", 1.0),
    ("colreg_compliance_rate", "COLREG-compliant give-way (%)", 100.0),
    ("mean_extra_path_length_ratio", "mean extra path length (%)", 100.0),
    ("mean_formation_error_m", "mean formation error (m)", 1.0),
    ("mean_cross_track_m", "mean cross-track error (m)", 1.0),
)
"""``(summary key, axis title, scale)`` of each bar plot."""


def load_summary(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The summary of an evaluation directory: ``summary.json``, else computed from ``episodes.jsonl``.

    Raises:
        ValueError: the directory holds neither file.
    """
    from training.evaluate import EPISODES_FILE, RUN_FILE, SUMMARY_JSON, read_episodes, summarize

    d = Path(run_dir)
    if (d / SUMMARY_JSON).exists():
        return json.loads((d / SUMMARY_JSON).read_text())
    if (d / EPISODES_FILE).exists():
        records = read_episodes(d / EPISODES_FILE)
        run = json.loads((d / RUN_FILE).read_text()) if (d / RUN_FILE).exists() else {}
        suite = run.get("suite", records[0]["suite"] if records else "?")
        policy = run.get("policy", records[0]["policy"] if records else "?")
        return summarize(records, suite, policy)
    raise ValueError(f"{d} is not an evaluation directory (no {SUMMARY_JSON} or {EPISODES_FILE})")


def _labels(entries: Sequence[tuple[str, Summary]]) -> list[str]:
    """Column labels: the policy, with the directory name added where policies repeat."""
    policies = [str(s.get("policy", "?")) for _, s in entries]
    labels = []
    for (run_dir, _), policy in zip(entries, policies, strict=True):
        if policies.count(policy) > 1:
            labels.append(f"{policy} ({Path(run_dir).name})")
        else:
            labels.append(policy)
    return labels


def _cell(row: MetricRow, summary: Summary) -> str:
    value = summary.get(row.key)
    if value is None:
        return "n/a"
    text = row.fmt(float(value))
    if row.ci_key and summary.get(row.ci_key):
        lo, hi = summary[row.ci_key]
        text += f" [{row.fmt(float(lo)).split()[0]}, {row.fmt(float(hi))}]"
    return text


def _escape(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(entries: Sequence[tuple[str, Summary]]) -> str:
    """Markdown table of ``(run directory, summary)`` pairs, one column each.

    The best value of each ranked row is in bold (ties all bold; nothing bold with one column).
    """
    labels = _labels(entries)
    summaries = [s for _, s in entries]
    lines = [
        "| metric | " + " | ".join(f"`{_escape(label)}`" for label in labels) + " |",
        "|---|" + "---:|" * len(entries),
        "| run directory | " + " | ".join(f"`{_escape(str(d))}`" for d, _ in entries) + " |",
        "| suite | " + " | ".join(_escape(str(s.get("suite", "?"))) for s in summaries) + " |",
        "| episodes | " + " | ".join(str(s.get("episodes", "?")) for s in summaries) + " |",
    ]
    for row in ROWS:
        cells = [_cell(row, s) for s in summaries]
        values = [s.get(row.key) for s in summaries]
        ranked = [float(v) for v in values if v is not None]
        if row.better and len(entries) > 1 and len(ranked) > 1 and min(ranked) != max(ranked):
            best = min(ranked) if row.better == "low" else max(ranked)
            cells = [
                f"**{c}**" if v is not None and float(v) == best else c
                for c, v in zip(cells, values, strict=True)
            ]
        lines.append(f"| {row.label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_bars(entries: Sequence[tuple[str, Summary]], out_png: str | os.PathLike[str]) -> Path:
    """Bar plots of the main metrics (:data:`PLOTTED`) per column, written atomically to ``out_png``.

    Collision and completion rates carry their 95 % interval as error bars.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from training.evaluate import write_bytes_atomic

    labels = _labels(entries)
    summaries = [s for _, s in entries]
    ncols = 3
    nrows = -(-len(PLOTTED) // ncols)
    width = max(9.0, 1.1 * len(entries) * ncols + 3.0)
    fig = Figure(figsize=(width, 3.3 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    colours = [f"C{i % 10}" for i in range(len(entries))]
    xs = list(range(len(entries)))
    for i, (key, title, scale) in enumerate(PLOTTED):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        heights = [float("nan") if s.get(key) is None else scale * float(s[key]) for s in summaries]
        ci_key = f"{key}_ci95"
        yerr = None
        if all(s.get(ci_key) for s in summaries):
            yerr = [
                [max(0.0, h - scale * s[ci_key][0]) for h, s in zip(heights, summaries, strict=True)],
                [max(0.0, scale * s[ci_key][1] - h) for h, s in zip(heights, summaries, strict=True)],
            ]
        ax.bar(xs, heights, color=colours, yerr=yerr, capsize=4 if yerr else 0)
        tops = heights if yerr is None else [h + e for h, e in zip(heights, yerr[1], strict=True)]
        for x, h, top in zip(xs, heights, tops, strict=True):
            if h == h:  # not NaN
                ax.annotate(
                    f"{h:.3g}",
                    (x, max(top, 0.0)),
                    ha="center",
                    va="bottom",
                    fontsize=8,
                    xytext=(0, 2),
                    textcoords="offset points",
                )
        ax.set_title(title, fontsize=10)
        ax.set_xticks(
            xs,
            labels,
            rotation=20 if len(entries) > 2 else 0,
            ha="right" if len(entries) > 2 else "center",
            fontsize=8,
        )
        ax.grid(axis="y", alpha=0.3)
    suites = sorted({str(s.get("suite", "?")) for s in summaries})
    fig.suptitle(f"suite {', '.join(suites)}")
    buf = _png_bytes(fig)
    return write_bytes_atomic(Path(out_png), buf)


def _png_bytes(fig: Any) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def compare(dirs: Sequence[str | os.PathLike[str]], out_png: str | os.PathLike[str] | None = None) -> str:
    """Markdown table comparing the evaluations in ``dirs`` (and bar plots to ``out_png`` if given).

    Args:
        dirs: evaluation output directories (at least one).
        out_png: PNG file for the bar plots; None writes none.

    Returns:
        The table, followed by a note when the directories evaluated different suites.

    Raises:
        ValueError: no directory, or one that is not an evaluation output.
    """
    if not dirs:
        raise ValueError("compare needs at least one evaluation directory")
    entries = [(str(d), load_summary(d)) for d in dirs]
    text = markdown_table(entries)
    suites = {str(s.get("suite")) for _, s in entries}
    counts = {s.get("episodes") for _, s in entries}
    if len(suites) > 1 or len(counts) > 1:
        text += "\n\nNote: these runs differ in suite or number of episodes; their columns are not directly comparable."
    if out_png is not None:
        plot_bars(entries, out_png)
    return text
