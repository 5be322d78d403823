"""Figure commands by name: ``marine-cas figure NAME --out DIR``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path


def _fig6(out: Path, seed: int) -> list[Path]:
    from marine_cas_env.atomic_io import write_json_atomic
    from marine_cas_env.figures.fig6_tracking import plot_fig6_tracking, record_tracking, tracking_errors

    record = record_tracking(seed=seed)
    png = plot_fig6_tracking(record, out / "fig6_tracking.png")
    errors = {"after_30s": tracking_errors(record, 30.0), "after_60s": tracking_errors(record, 60.0)}
    write_json_atomic(out / "fig6_tracking.json", errors, allow_nan=True)
    return [png, out / "fig6_tracking.json"]


def _fig5(out: Path, seed: int) -> list[Path]:
    from marine_cas_env.figures.cas_figures import figure5

    return figure5(out)


def _fig6_prediction(out: Path, seed: int) -> list[Path]:
    from marine_cas_env.figures.cas_figures import figure6_prediction

    return figure6_prediction(out, seed)


def _fig7(out: Path, seed: int) -> list[Path]:
    from marine_cas_env.figures.cas_figures import figure7

    return figure7(out, seed)


FIGURES: dict[str, Callable[[Path, int], list[Path]]] = {
    "fig5": _fig5,
    "fig6": _fig6,
    "fig6_prediction": _fig6_prediction,
    "fig7": _fig7,
}
"""``fig5``: potential field; ``fig6``: IMM tracking; ``fig6_prediction``: the CAS's prediction,
virtual obstacle and re-plan; ``fig7``: the team through the bottleneck."""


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
