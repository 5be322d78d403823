"""Figure commands by name: ``marine-cas figure NAME --out DIR``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def _fig6(out: Path, seed: int) -> list[Path]:
    from marine_cas_env.cli import write_json_atomic
    from marine_cas_env.figures.fig6_tracking import plot_fig6_tracking, record_tracking, tracking_errors

    record = record_tracking(seed=seed)
    png = plot_fig6_tracking(record, out / "fig6_tracking.png")
    errors = {"after_30s": tracking_errors(record, 30.0), "after_60s": tracking_errors(record, 60.0)}
    write_json_atomic(out / "fig6_tracking.json", errors)
    return [png, out / "fig6_tracking.json"]


FIGURES: dict[str, Callable[[Path, int], list[Path]]] = {
    "fig6": _fig6,
}


def list_figures() -> list[str]:
    """Names of the figures that can be drawn."""
    return sorted(FIGURES)


def make_figure(name: str, out: Path, seed: int = 0) -> list[Path]:
    """Draw figure ``name`` into directory ``out``; returns the files written.

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    if name not in FIGURES:
        raise ValueError(f"unknown figure {name!r}; valid: {', '.join(list_figures())}")
    out.mkdir(parents=True, exist_ok=True)
    return FIGURES[name](out, seed)
