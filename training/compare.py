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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from training.summary_table import ROWS, MetricRow, Summary, column_labels, markdown_table

__all__ = ["PLOTTED", "ROWS", "MetricRow", "Summary", "compare", "load_summary", "markdown_table", "plot_bars"]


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



def plot_bars(entries: Sequence[tuple[str, Summary]], out_png: str | os.PathLike[str]) -> Path:
    """Bar plots of the main metrics (:data:`PLOTTED`) per column, written atomically to ``out_png``.

    Collision and completion rates carry their 95 % interval as error bars.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from marine_cas_env.atomic_io import write_bytes_atomic

    labels = column_labels(entries)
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
