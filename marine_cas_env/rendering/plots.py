"""Static pictures of a finished episode: trajectories, and the formation error over time.

* :func:`plot_trajectories`: paths, each craft's trail (start and end marked), static
  polygons, the dynamic obstacles' tracks over the same time span, time ticks shared by craft
  and obstacles, collision markers, and the episode's minimum separation in the title.
* :func:`plot_formation_error`: the formation spread ``max_i gamma_i - min_i gamma_i`` (or any
  error signal) against time.

Figures are drawn on an Agg canvas (no pyplot, no global state) and written atomically.
matplotlib is imported inside the functions only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.atomic_io import atomic_path
from marine_cas_env.rendering.contact_points import infer_collision_points
from marine_cas_env.rendering.style import (
    GRID_COLOUR,
    LAND_EDGE,
    LAND_FACE,
    NOMINAL_COLOUR,
    OBSTACLE_COLOUR,
    WATER_COLOUR,
    agent_colour,
)

FloatArray = NDArray[np.float64]


def _nice_step(span: float, target: int) -> float:
    """A 1-2-5 step giving about ``target`` intervals over ``span``."""
    if not (span > 0.0):
        return 1.0
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * mag:
            return m * mag
    return 10.0 * mag


def _apply_axes_style(ax: Any) -> None:

    ax.set_facecolor(WATER_COLOUR)
    ax.grid(True, color=GRID_COLOUR, linewidth=0.6, zorder=0)
    ax.set_axisbelow(True)
    for spine in ax.spines.values():
        spine.set_color("#9aa5b1")
    ax.tick_params(colors="#3d4752", labelsize=8)


def plot_trajectories(
    env: Any,
    path: str | os.PathLike[str],
    collision_points: Sequence[ArrayLike] | None = None,
    title: str | None = None,
    size: tuple[float, float] | None = None,
    dpi: int = 150,
) -> Path:
    """Write a PNG of the whole episode so far (call it after the episode ran).

    Draws the nominal path, each craft's formation path and trail (start: open circle, end:
    triangle along the final heading), the static polygons, the dynamic obstacles' tracks over
    ``[0, env.world.time]`` (start: open circle, end: the obstacle's disk), time ticks at the
    same instants on all tracks, and red crosses where collisions happened.

    Args:
        env: an env after (part of) an episode.
        path: the PNG file to write (directory must exist).
        collision_points: (x, y) collision positions; by default inferred from the trail
            (:func:`infer_collision_points`).
        title: first title line (default: the scenario name and duration).
        size: figure size (inches); by default fitted to the scene's aspect ratio, with the
            legend to the right of the map.
        dpi: resolution.

    Returns:
        The written path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, Polygon


    world = env.world
    trail = world.trail
    t_end = float(world.time)
    n = trail.shape[1]
    steps = max(int(round(t_end / world.dt)), 1)
    times = np.linspace(0.0, t_end, steps + 1)
    fleet = world.fleet
    states = fleet.states_at(times) if fleet.count else np.zeros((times.size, 0, 5))
    nominal, _ = env.nominal_path.resampled(1.0)
    formation = [p.resampled(1.0)[0] for p in env.vessel_paths]
    content = [nominal, *formation, trail.reshape(-1, 2), states[:, :, :2].reshape(-1, 2)]
    content += [np.asarray(o.vertices, dtype=float) for o in world.static_obstacles]
    pts = np.concatenate([c.reshape(-1, 2) for c in content if c.size])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = max(0.04 * float(np.max(hi - lo)), 10.0)
    lo, hi = lo - margin, hi + margin
    if size is None:
        aspect = float((hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9))
        if aspect >= 1.0:
            map_h = 7.0
            map_w = float(np.clip(map_h / aspect, 3.5, 9.0))
        else:
            map_w = 8.0
            map_h = float(np.clip(map_w * aspect, 3.0, 8.0))
        size = (map_w + 2.3, map_h + 0.9)
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _apply_axes_style(ax)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_autoscale_on(False)
    ax.set_xlabel("x east (m)", fontsize=9)
    ax.set_ylabel("y north (m)", fontsize=9)

    ax.plot(nominal[:, 0], nominal[:, 1], color=NOMINAL_COLOUR, lw=1.1, zorder=2)
    for i, pts in enumerate(formation):
        ax.plot(pts[:, 0], pts[:, 1], color=agent_colour(i), lw=0.8, ls=(0, (4, 3)), alpha=0.6, zorder=2)
    for obstacle in world.static_obstacles:
        ax.add_patch(Polygon(obstacle.vertices, closed=True, fc=LAND_FACE, ec=LAND_EDGE, lw=1.0, zorder=3))

    tick_dt = _nice_step(t_end, 8) if t_end > 0 else 1.0
    tick_times = np.arange(tick_dt, t_end + 1e-9, tick_dt)
    if fleet.count:
        tick_states = fleet.states_at(tick_times) if tick_times.size else np.zeros((0, fleet.count, 5))
        for k in range(fleet.count):
            xy = states[:, k, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=OBSTACLE_COLOUR, lw=1.2, ls=(0, (5, 2)), alpha=0.85, zorder=4)
            ax.plot(*xy[0], marker="o", ms=6, mfc="white", mec=OBSTACLE_COLOUR, mew=1.4, zorder=6)
            ax.add_patch(
                Circle(
                    xy[-1],
                    float(fleet.radii[k]),
                    fc=OBSTACLE_COLOUR,
                    ec="#7b241c",
                    alpha=0.55,
                    lw=1.0,
                    zorder=6,
                )
            )
            theta = states[-1, k, 2]
            r = float(fleet.radii[k])
            ax.annotate(
                "",
                xy=(xy[-1, 0] + 2.6 * r * math.cos(theta), xy[-1, 1] + 2.6 * r * math.sin(theta)),
                xytext=(xy[-1, 0], xy[-1, 1]),
                arrowprops={"arrowstyle": "-|>", "color": "#7b241c", "lw": 1.2, "mutation_scale": 10},
                zorder=6,
            )
            if tick_states.shape[0]:
                ax.plot(
                    tick_states[:, k, 0],
                    tick_states[:, k, 1],
                    ls="none",
                    marker="o",
                    ms=3,
                    color=OBSTACLE_COLOUR,
                    zorder=5,
                )

    tick_idx = np.clip(np.round(tick_times / world.dt).astype(int), 0, trail.shape[0] - 1)
    for i in range(n):
        colour = agent_colour(i)
        xy = trail[:, i]
        ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.7, zorder=7, solid_capstyle="round")
        ax.plot(*xy[0], marker="o", ms=6, mfc="white", mec=colour, mew=1.5, zorder=8)
        psi = float(world.eta[i, 2])
        ax.plot(
            *xy[-1],
            marker=(3, 0, math.degrees(psi) - 90.0),
            ms=9,
            color=colour,
            mec="black",
            mew=0.6,
            zorder=9,
        )
        if tick_idx.size:
            ax.plot(xy[tick_idx, 0], xy[tick_idx, 1], ls="none", marker="o", ms=3, color=colour, zorder=8)

    if collision_points is None:
        points = [c.position for c in infer_collision_points(env)]
    else:
        points = [np.asarray(p, dtype=float).reshape(2) for p in collision_points]
    if points:
        pts = np.array(points)
        ax.plot(
            pts[:, 0], pts[:, 1], ls="none", marker="X", ms=13, mfc="#e3342f", mec="black", mew=0.9, zorder=10
        )

    handles: list[Any] = [Line2D([], [], color=NOMINAL_COLOUR, lw=1.1, label="nominal path")]
    handles += [
        Line2D([], [], color=agent_colour(i), lw=1.7, marker=(3, 0, -90), ms=7, mec="black", mew=0.5, label=a)
        for i, a in enumerate(env.possible_agents)
    ]
    handles.append(Line2D([], [], color="#555555", lw=0.8, ls=(0, (4, 3)), label="formation path"))
    handles.append(Line2D([], [], ls="none", marker="o", ms=6, mfc="white", mec="#555555", label="start"))
    if world.static_obstacles:
        handles.append(Patch(fc=LAND_FACE, ec=LAND_EDGE, label="land / static obstacle"))
    if fleet.count:
        handles.append(Line2D([], [], color=OBSTACLE_COLOUR, lw=1.2, ls=(0, (5, 2)), label="vessel track"))
    if tick_idx.size:
        handles.append(
            Line2D([], [], ls="none", marker="o", ms=3, color="#555555", label=f"every {tick_dt:g} s")
        )
    if points:
        handles.append(
            Line2D(
                [], [], ls="none", marker="X", ms=9, mfc="#e3342f", mec="black", mew=0.8, label="collision"
            )
        )
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        fontsize=7.5,
        framealpha=0.95,
        edgecolor="#c5ccd3",
    )

    summary = env.metrics.summary() if getattr(env, "metrics", None) is not None else {}
    min_sep = summary.get("min_separation_m")
    sep_text = "n/a" if min_sep is None else f"{min_sep:.1f} m"
    name = getattr(env.scenario, "name", "episode")
    status = "mission completed" if summary.get("mission_completed") else "mission not completed"
    fig.suptitle(
        title or f"{name}: trajectories over {t_end:.0f} s",
        x=0.01,
        ha="left",
        fontsize=11,
        fontweight="bold",
        color="#1f2a33",
    )
    ax.set_title(
        f"min separation {sep_text}  ·  collisions {summary.get('collisions', 0)}  ·  {status}",
        loc="left",
        fontsize=8.5,
        color="#3d4752",
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, facecolor="white")
    return Path(path)


def plot_formation_error(
    times: ArrayLike,
    spreads: ArrayLike | Mapping[str, ArrayLike],
    path: str | os.PathLike[str],
    title: str = "Formation error",
    ylabel: str = "formation error max γ − min γ (m)",
    size: tuple[float, float] = (7.0, 3.2),
    dpi: int = 150,
) -> Path:
    """Write a PNG line plot of a formation error against time.

    Args:
        times: (T,) times (s).
        spreads: (T,) values, or {label: (T,) values} for several curves.
        path: the PNG file to write.
        title: plot title.
        ylabel: y-axis label.
        size: figure size (inches).
        dpi: resolution.

    Raises:
        ValueError: a curve's length differs from ``times``, or values are not 1-D.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure


    t = np.asarray(times, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"times must be 1-D, got shape {t.shape}")
    curves = dict(spreads) if isinstance(spreads, Mapping) else {"": spreads}
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _apply_axes_style(ax)
    ax.set_facecolor("white")
    for k, (label, values) in enumerate(curves.items()):
        v = np.asarray(values, dtype=float)
        if v.ndim != 1 or v.shape[0] != t.shape[0]:
            raise ValueError(f"curve {label or 0!r} has shape {v.shape}; expected ({t.shape[0]},) like times")
        ax.plot(t, v, lw=1.5, color=agent_colour(k), label=label or None)
    if any(curves):
        ax.legend(fontsize=8, framealpha=0.92)
    ax.set_xlabel("time (s)", fontsize=9)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.set_title(title, loc="left", fontsize=11, fontweight="bold")
    ax.set_xlim(t[0] if t.size else 0.0, t[-1] if t.size > 1 else 1.0)
    if all(np.nanmin(np.asarray(v, dtype=float), initial=0.0) >= 0.0 for v in curves.values()):
        ax.set_ylim(bottom=0.0)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, facecolor="white")
    return Path(path)
