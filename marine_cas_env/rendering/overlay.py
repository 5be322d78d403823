"""What a policy asks the renderer to draw for one agent, and the look of each style key.

A policy that wants its internals in the picture (predicted obstacle trajectories, its own
plan, a re-planned local path, virtual obstacles, ...) fills one :class:`Overlay` per agent
and hands them to the env with ``env.set_overlays({agent: overlay, ...})`` before rendering.
Every geometry carries a *style key*; the renderer looks the key up in :data:`STYLES`:

======================  ==========================================  ==============================
key                     meant for                                   look
======================  ==========================================  ==============================
``"predicted"``         an obstacle's predicted trajectory          dashed red line
``"plan"``              the craft's own planned trajectory          dotted line, craft colour
``"replanned"``         a re-planned local path                     solid orange line
``"virtual_obstacle"``  a static virtual obstacle polygon           hatched translucent red
``"conflict"``          a conflict zone                             translucent amber, dashed edge
``"goal"``              the rejoin point                            gold star, craft-colour edge
(any other key)         anything else                               thin grey (warned once)
======================  ==========================================  ==============================

Any key can be used with any geometry: a line style on a polygon draws its outline in that
look, a point style on a polyline draws the line in the style's colour, and so on. Unknown
keys do not fail: they are drawn with :data:`DEFAULT_STYLE` and a ``UserWarning`` is issued
the first time each one is seen.

This module needs numpy only; matplotlib stays inside :mod:`marine_cas_env.rendering.renderer`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class OverlayStyle:
    """The look of one style key.

    Attributes:
        label: legend text.
        color: line / edge colour; ``None`` means the agent's colour.
        linestyle: matplotlib line style of lines and polygon edges.
        linewidth: line width (points).
        alpha: opacity of lines, edges and markers.
        facecolor: polygon fill colour; ``None`` leaves polygons unfilled.
        face_alpha: opacity of the polygon fill.
        hatch: matplotlib hatch pattern of polygons (``None`` for none).
        marker: marker of points.
        markersize: marker size of points (points).
        marker_facecolor: marker fill; ``None`` means the agent's colour.
        zorder: drawing order within its kind (lines, polygons, points).
    """

    label: str
    color: str | None = None
    linestyle: str | tuple[float, tuple[float, ...]] = "-"
    linewidth: float = 1.2
    alpha: float = 1.0
    facecolor: str | None = None
    face_alpha: float = 0.0
    hatch: str | None = None
    marker: str = "o"
    markersize: float = 5.0
    marker_facecolor: str | None = None
    zorder: float = 4.0


STYLES: dict[str, OverlayStyle] = {
    "predicted": OverlayStyle(
        label="predicted obstacle track",
        color="#d62728",
        linestyle=(0.0, (4.0, 2.5)),
        linewidth=1.2,
        alpha=0.9,
        marker="o",
        markersize=3.0,
        marker_facecolor="#d62728",
        zorder=4.2,
    ),
    "plan": OverlayStyle(
        label="own plan",
        color=None,
        linestyle=(0.0, (1.0, 1.8)),
        linewidth=1.6,
        alpha=0.95,
        marker=".",
        markersize=4.0,
        zorder=4.3,
    ),
    "replanned": OverlayStyle(
        label="re-planned path",
        color="#ff7f0e",
        linestyle="-",
        linewidth=1.8,
        alpha=0.95,
        marker="D",
        markersize=3.5,
        marker_facecolor="#ff7f0e",
        zorder=4.4,
    ),
    "virtual_obstacle": OverlayStyle(
        label="virtual obstacle",
        color="#c0392b",
        linestyle="-",
        linewidth=0.9,
        alpha=0.85,
        facecolor="#e74c3c",
        face_alpha=0.18,
        hatch="////",
        marker="s",
        markersize=4.0,
        marker_facecolor="#e74c3c",
        zorder=3.6,
    ),
    "conflict": OverlayStyle(
        label="conflict zone",
        color="#d68910",
        linestyle=(0.0, (3.0, 2.0)),
        linewidth=1.0,
        alpha=0.9,
        facecolor="#f5b041",
        face_alpha=0.22,
        marker="h",
        markersize=5.0,
        marker_facecolor="#f5b041",
        zorder=3.5,
    ),
    "goal": OverlayStyle(
        label="rejoin point",
        color=None,
        linestyle="-",
        linewidth=1.2,
        alpha=1.0,
        marker="*",
        markersize=11.0,
        marker_facecolor="#ffd54f",
        zorder=7.5,
    ),
}
"""The documented style keys and their look (see the module docstring)."""

DEFAULT_STYLE = OverlayStyle(
    label="other overlay",
    color="#7f8c8d",
    linestyle="-",
    linewidth=1.0,
    alpha=0.8,
    facecolor="#95a5a6",
    face_alpha=0.15,
    marker="o",
    markersize=4.0,
    marker_facecolor="#95a5a6",
    zorder=3.4,
)
"""The look of a style key that is not in :data:`STYLES`."""

STYLE_KEYS: tuple[str, ...] = tuple(STYLES)
"""The documented style keys."""

_warned_keys: set[str] = set()


def style_for(key: str) -> OverlayStyle:
    """The style of ``key``: :data:`STYLES` entry, or :data:`DEFAULT_STYLE` (warning once per key)."""
    style = STYLES.get(key)
    if style is not None:
        return style
    if key not in _warned_keys:
        _warned_keys.add(key)
        warnings.warn(
            f"unknown overlay style key {key!r}; drawing it with the default style "
            f"(known keys: {', '.join(STYLE_KEYS)})",
            UserWarning,
            stacklevel=2,
        )
    return DEFAULT_STYLE


def as_points(points: ArrayLike, what: str = "overlay geometry", min_points: int = 1) -> FloatArray:
    """``points`` as a finite float (P, 2) array (a single (2,) point becomes (1, 2)).

    Raises:
        ValueError: not (P, 2) / (2,), fewer than ``min_points`` points, or not finite.
    """
    a = np.asarray(points, dtype=float)
    if a.ndim == 1 and a.shape[0] == 2:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{what} must be an array of shape (P, 2) (or one (2,) point), got shape {a.shape}")
    if a.shape[0] < min_points:
        raise ValueError(f"{what} needs at least {min_points} point(s), got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} contains NaN or inf")
    return a


@dataclass
class Overlay:
    """Drawings for one agent, filled by a policy (see the module docstring for the styles).

    Attributes:
        label: short text drawn next to the craft (e.g. the supervisor state ``"AVOID"``).
        polylines: ``(points (P, 2), style key)`` open lines in world coordinates (m).
        polygons: ``(vertices (V, 2), style key)`` closed polygons in world coordinates (m).
        points: ``(point (2,) or points (P, 2), style key)`` markers in world coordinates (m).
    """

    label: str = ""
    polylines: list[tuple[np.ndarray, str]] = field(default_factory=list)
    polygons: list[tuple[np.ndarray, str]] = field(default_factory=list)
    points: list[tuple[np.ndarray, str]] = field(default_factory=list)

    def add_polyline(self, points: ArrayLike, style: str = "plan") -> None:
        """Append an open line of (P >= 2, 2) points (m)."""
        self.polylines.append((as_points(points, "overlay polyline", 2), style))

    def add_polygon(self, vertices: ArrayLike, style: str = "virtual_obstacle") -> None:
        """Append a closed polygon of (V >= 3, 2) vertices (m)."""
        self.polygons.append((as_points(vertices, "overlay polygon", 3), style))

    def add_point(self, point: ArrayLike, style: str = "goal") -> None:
        """Append a marker at a (2,) point, or markers at (P, 2) points (m)."""
        self.points.append((as_points(point, "overlay point"), style))

    def clear(self) -> None:
        """Remove every drawing and the label."""
        self.label = ""
        self.polylines.clear()
        self.polygons.clear()
        self.points.clear()

    def style_keys(self) -> set[str]:
        """The style keys used by this overlay."""
        return {key for group in (self.polylines, self.polygons, self.points) for _, key in group}

    @property
    def is_empty(self) -> bool:
        """True when there is nothing to draw (no label, no geometry)."""
        return not (self.label or self.polylines or self.polygons or self.points)
