"""The Markdown table of evaluation summaries, one column per run (``marine-cas compare``).

:func:`markdown_table` is what ``summary.md`` of every evaluation and RESULTS.md are made of:
one row per metric (:data:`ROWS`), the best value of each ranked row in bold. It reads
summaries (plain mappings) only, so both the evaluation harness and the comparison command
use it without importing each other (docs/architecture.md).
"""

from __future__ import annotations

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
    MetricRow("&nbsp;&nbsp;of which the craft was to give way", "collisions_vessel_give_way", _int, "low"),
    MetricRow("&nbsp;&nbsp;of which the vessel was to give way", "collisions_vessel_stand_on", _int, "low"),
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


def column_labels(entries: Sequence[tuple[str, Summary]]) -> list[str]:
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
    labels = column_labels(entries)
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
