"""The scene of the paper's Fig. 5, and a picture of a harmonic field with its streamlines."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas.harmonic_field import HarmonicField
from marine_cas_env.cas.polygon_ops import (
    inflate_polygon,
)
from marine_cas_env.cas.streamlines import streamlines

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def fig5_scene(margin: float = 2.2) -> tuple[list[FloatArray], list[FloatArray], FloatArray, FloatArray]:
    """A cluttered environment in the spirit of the paper's Fig. 5.

    Returns (real obstacles, the same inflated by ``margin``, goal (2,), starts (S, 2)): a
    square, a triangle, a U-shaped pier open to the west, a thin breakwater and a pentagon.
    """
    ang = np.linspace(0.0, 2.0 * math.pi, 5, endpoint=False) + 0.3
    real = [
        np.array([[-30.0, 8.0], [-22.0, 8.0], [-22.0, 16.0], [-30.0, 16.0]]),
        np.array([[-20.0, -22.0], [-8.0, -18.0], [-16.0, -8.0]]),
        np.array(
            [
                [4.0, 0.0],
                [16.0, 0.0],
                [16.0, 14.0],
                [4.0, 14.0],
                [4.0, 11.0],
                [13.0, 11.0],
                [13.0, 3.0],
                [4.0, 3.0],
            ]
        ),
        np.array([[-4.0, -30.0], [-3.6, -30.0], [-3.6, -12.0], [-4.0, -12.0]]),
        np.column_stack([-8.0 + 5.0 * np.cos(ang), 24.0 + 5.0 * np.sin(ang)]),
    ]
    inflated = [inflate_polygon(p, margin) for p in real]
    goal = np.array([34.0, 4.0])
    starts = np.array([[-45.0, y] for y in (-26.0, -14.0, -2.0, 10.0, 22.0, 32.0)] + [[8.0, 7.0]])
    return real, inflated, goal, starts


def plot_field(
    field: HarmonicField,
    path_png: str | os.PathLike[str],
    obstacles: Sequence[ArrayLike],
    starts: ArrayLike | None = None,
    extent: tuple[float, float, float, float] | None = None,
    resolution: int = 160,
    title: str = "Harmonic potential field (panel method): streamlines to the goal",
) -> None:
    """Draw the field like the paper's Fig. 5 and write it to ``path_png`` (atomically).

    Background: streamlines of the field (``streamplot``, coloured by log speed) on a
    ``resolution`` grid over ``extent = (xmin, xmax, ymin, ymax)`` (default: around obstacles,
    goal and starts), masked inside obstacles; ``obstacles`` (the real ones) filled, the
    field's (inflated) polygons dashed, the goal marked, and the computed streamline paths
    from ``starts`` (S, 2) drawn bold (red where the goal was not reached).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as PolygonPatch

    real = [np.asarray(o, dtype=float) for o in obstacles]
    st = None if starts is None else np.atleast_2d(np.asarray(starts, dtype=float))
    lines = [] if st is None else streamlines(field, st)
    if extent is None:
        clouds = [field.goal[None]] + list(field.obstacles) + real + [ln.points for ln in lines]
        allp = np.vstack(clouds)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 0.05 * float(np.max(hi - lo)) + 2.0
        extent = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)
    x0, x1, y0, y1 = extent
    ratio = (y1 - y0) / (x1 - x0)
    nx = int(resolution)
    ny = max(20, int(round(resolution * ratio)))
    xs = np.linspace(x0, x1, nx)
    ys = np.linspace(y0, y1, ny)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    vel = field.velocity(grid)
    masked = field.inside_obstacle(grid)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    u = np.ma.array(vel[:, 0].reshape(ny, nx), mask=masked.reshape(ny, nx))
    v = np.ma.array(vel[:, 1].reshape(ny, nx), mask=masked.reshape(ny, nx))
    spd = np.ma.array(speed.reshape(ny, nx), mask=masked.reshape(ny, nx))

    fig = Figure(figsize=(10.0, 8.2 * ratio + 1.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    finite = speed[~masked & np.isfinite(speed) & (speed > 0)]
    vmin = float(np.percentile(finite, 2)) if finite.size else 1e-3
    vmax = float(np.percentile(finite, 98)) if finite.size else 1.0
    stream = ax.streamplot(
        xs,
        ys,
        u,
        v,
        density=1.6,
        color=spd,
        cmap="Blues",
        norm=LogNorm(vmin=vmin, vmax=max(vmax, vmin * 1.01)),
        linewidth=0.7,
        arrowsize=0.8,
    )
    for k, poly in enumerate(field.obstacles):
        ax.add_patch(
            PolygonPatch(
                poly,
                closed=True,
                facecolor="#f2e6c9",
                edgecolor="#8c6d31",
                lw=0.9,
                ls="--",
                zorder=2,
                label="inflated obstacle (panels)" if k == 0 else None,
            )
        )
    for k, poly in enumerate(real):
        ax.add_patch(
            PolygonPatch(
                poly,
                closed=True,
                facecolor="#6b5a3a",
                edgecolor="#3d3321",
                lw=1.0,
                zorder=3,
                label="obstacle" if k == 0 else None,
            )
        )
    for k, line in enumerate(lines):
        colour = "#e6550d" if line.reached else "#d62728"
        ax.plot(
            line.points[:, 0],
            line.points[:, 1],
            color=colour,
            lw=2.0,
            ls="-" if line.reached else ":",
            zorder=4,
            label="computed path" if k == 0 else None,
        )
        ax.plot(*line.points[0], "o", color=colour, ms=5, zorder=5)
    ax.plot(
        *field.goal, marker="*", color="#2ca02c", ms=16, mec="k", zorder=6, ls="none", label="goal (sink)"
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(title, fontsize=11)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    cbar = fig.colorbar(stream.lines, ax=ax, shrink=0.8, pad=0.02)
    cbar.set_label("|v| (field units)")
    ax.text(
        0.99,
        0.01,
        f"{field.panels.count} panels, $V_i$ = {field.normal_speed:.3g}, "
        rf"$\sum \lambda_j L_j / (-\lambda_g)$ = {field.source_flux / -field.sink_strength:.2f}",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=8,
        color="0.25",
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
        zorder=7,
    )
    target = os.fspath(path_png)
    directory = os.path.dirname(os.path.abspath(target))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".fig5-", suffix=".png", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            fig.savefig(handle, format="png", bbox_inches="tight", pad_inches=0.1)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
