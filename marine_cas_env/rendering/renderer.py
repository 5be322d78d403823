"""Draw the env: craft, paths, obstacles, sensor ranges, tracks and policy overlays.

:class:`Renderer` draws one frame per :meth:`Renderer.draw` call:

* the nominal path (thin grey) and each craft's formation path (thin dashed, craft colour);
* static polygons (land colour);
* each craft's trail, hull (a pointed-bow polygon of its length and beam, turned by its
  heading psi), collision-radius circle and (very faint) radar range circle;
* dynamic obstacles: a disk of their radius with an arrow along their heading (its length
  is ``radius + ARROW_SECONDS * speed``);
* the env tracker's estimates of every craft: estimated position, 2-sigma covariance
  ellipse, velocity arrow (``ARROW_SECONDS`` of motion), in that craft's colour;
* the policies' :class:`~marine_cas_env.rendering.overlay.Overlay` drawings and labels;
* red crosses where collisions happened;
* a title (scenario, time, active craft, collisions, minimum separation) and a legend.

Craft are a couple of metres long in scenes of hundreds of metres, so in the main view the
hulls are enlarged to be at least ``MIN_HULL_PX`` pixels long (the factor is printed in the
header); a close-up inset, centred on the team, draws everything at true scale. The main view
frame is fixed for an episode (paths, polygons, nearby obstacle start positions and the craft's
start positions, plus a margin), so videos do not jump.

Speed: in ``rgb_array`` mode the static layer (paths, land, axes, legend) is rendered once per
episode and cached as a bitmap; each frame restores it and draws only the moving artists,
which are created once and updated in place. matplotlib is imported inside this module's
functions only (the env imports this module lazily, when it first renders).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.rendering.overlay import DEFAULT_STYLE, STYLES
from marine_cas_env.rendering.scene import Frame, Scene
from marine_cas_env.rendering.shapes import nice_length
from marine_cas_env.rendering.style import (
    COLLISION_COLOUR,
    GRID_COLOUR,
    HULL_EDGE,
    LAND_EDGE,
    LAND_FACE,
    MIN_HULL_PX,
    MUTED_TEXT,
    NOMINAL_COLOUR,
    OBSTACLE_COLOUR,
    OBSTACLE_EDGE,
    SENSOR_COLOUR,
    TEXT_COLOUR,
    WATER_COLOUR,
    rgba,
)
from marine_cas_env.rendering.world_layer import WorldLayer

FloatArray = NDArray[np.float64]


def _backend_is_interactive() -> bool:
    import matplotlib

    backend = str(matplotlib.get_backend()).lower()
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        interactive = {b.lower() for b in backend_registry.list_builtin(BackendFilter.INTERACTIVE)}
    except ImportError:  # matplotlib < 3.9
        return backend not in {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}
    return backend in interactive


# ---------------------------------------------------------------------------- the renderer
class Renderer:
    """Draws env frames with matplotlib.

    Args:
        size: (width, height) of the frames in pixels.
        human: draw in a pyplot window (shown with ``plt.pause(1 / fps)`` when the backend is
            interactive; on a headless / Agg backend it only draws) instead of off-screen.
        fps: the pause per frame in ``human`` mode is ``1 / fps``.
        inset: draw the true-scale close-up of the team.
        dpi: figure resolution (font sizes are in points).

    :meth:`draw` returns the frame as a (height, width, 3) uint8 array (in ``human`` mode too,
    when the window's canvas is Agg-based, which all of matplotlib's GUI backends except the
    cairo ones are; otherwise ``None``). :meth:`close` releases the figure.
    """

    def __init__(
        self,
        size: tuple[int, int] = (640, 640),
        human: bool = False,
        fps: float = 10.0,
        inset: bool = True,
        dpi: float = 100.0,
    ) -> None:
        width, height = (int(v) for v in size)
        if width < 16 or height < 16:
            raise ValueError(f"Renderer size must be at least 16 x 16 pixels, got {size!r}")
        if not (fps > 0):
            raise ValueError(f"fps must be > 0, got {fps!r}")
        self.width = width
        self.height = height
        self.human = bool(human)
        self.fps = float(fps)
        self.inset = bool(inset)
        self.dpi = float(dpi)
        self.blit = not self.human
        self._scale = float(np.clip(min(width, height) / 640.0, 0.5, 2.0))
        figsize = ((width + 1e-3) / self.dpi, (height + 1e-3) / self.dpi)
        if self.human:
            self._fig, self._canvas = self._pyplot_figure(figsize)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=figsize, dpi=self.dpi, facecolor="white")
            self._canvas = FigureCanvasAgg(self._fig)
        self._scene: Scene | None = None
        self._legend_key: tuple[Any, ...] | None = None
        self._seen_styles: set[str] = set()
        self._background: Any = None
        self._main: WorldLayer | None = None
        self._inset: WorldLayer | None = None
        self._inset_ax: Any = None
        self._window: Any = None
        self._texts: dict[str, Any] = {}
        self._collision_cache: tuple[int, int, FloatArray] = (-1, -1, np.zeros((0, 2)))
        self._warned_agents: set[str] = set()
        self._closed = False

    # ------------------------------------------------------------------ figure set-up
    def _pyplot_figure(self, figsize: tuple[float, float]) -> tuple[Any, Any]:
        import matplotlib.pyplot as plt

        try:
            fig = plt.figure(figsize=figsize, dpi=self.dpi, facecolor="white")
        except Exception as exc:  # no display for the configured GUI backend
            warnings.warn(
                f"could not open a window ({type(exc).__name__}: {exc}); drawing off-screen with Agg",
                RuntimeWarning,
                stacklevel=3,
            )
            plt.switch_backend("agg")
            fig = plt.figure(figsize=figsize, dpi=self.dpi, facecolor="white")
        if fig.canvas.manager is not None:
            fig.canvas.manager.set_window_title("marine_cas_env")
        return fig, fig.canvas

    def _legend_handles(self, scene: Scene, styles: set[str], collided: bool) -> list[Any]:
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        handles: list[Any] = [
            Line2D([], [], color=c, lw=1.5, marker=(3, 0, -90), ms=6.5, mec=HULL_EDGE, mew=0.5, label=a)
            for a, c in zip(scene.agents, scene.colours, strict=True)
        ]
        handles.append(Line2D([], [], color=NOMINAL_COLOUR, lw=1.0, label="nominal path"))
        handles.append(Line2D([], [], color="#5b6773", lw=0.8, ls=(0, (4, 3)), label="formation path"))
        if scene.polygons:
            handles.append(Patch(fc=LAND_FACE, ec=LAND_EDGE, lw=0.8, label="land"))
        if scene.obstacle_radii.size:
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="o",
                    ms=6.5,
                    mfc=rgba(OBSTACLE_COLOUR, 0.55),
                    mec=OBSTACLE_EDGE,
                    label="vessel",
                )
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="o",
                    ms=7.5,
                    mfc="none",
                    mec="#5b6773",
                    mew=0.8,
                    label="track ±2σ",
                )
            )
        if scene.sensor_range > 0:
            handles.append(
                Patch(
                    fc=rgba(SENSOR_COLOUR, 0.06),
                    ec=rgba(SENSOR_COLOUR, 0.5),
                    lw=0.6,
                    ls=(0, (5, 4)),
                    label=f"radar {scene.sensor_range:g} m",
                )
            )
        for key in [k for k in STYLES if k in styles] + (["default"] if "default" in styles else []):
            style = STYLES.get(key, DEFAULT_STYLE)
            colour = style.color or "#5b6773"
            if style.facecolor:
                handles.append(
                    Patch(
                        fc=rgba(style.facecolor, max(style.face_alpha, 0.2)),
                        ec=rgba(colour, style.alpha),
                        hatch=style.hatch,
                        lw=style.linewidth,
                        ls=style.linestyle,
                        label=style.label,
                    )
                )
            elif key == "goal":
                handles.append(
                    Line2D(
                        [],
                        [],
                        ls="none",
                        marker=style.marker,
                        ms=style.markersize * 0.8,
                        mfc=style.marker_facecolor or colour,
                        mec=HULL_EDGE,
                        label=style.label,
                    )
                )
            else:
                handles.append(
                    Line2D(
                        [],
                        [],
                        color=colour,
                        lw=style.linewidth,
                        ls=style.linestyle,
                        alpha=style.alpha,
                        label=style.label,
                    )
                )
        if collided:
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="X",
                    ms=7.5,
                    mfc=COLLISION_COLOUR,
                    mec="black",
                    mew=0.7,
                    label="collision",
                )
            )
        return handles

    def _build(self, env: Any, scene: Scene, styles: set[str], collided: bool) -> None:
        """(Re)create the axes, static artists, legend and moving artists."""
        fig = self._fig
        fig.clear()
        for layer in (self._main, self._inset):
            if layer is not None:
                layer._overlay_artists = []
        W, H = self.width, self.height
        f = self._scale
        font = 8.0 * f
        compact = min(W, H) < 260
        legend_h = 0.0
        if not compact:
            handles = self._legend_handles(scene, styles, collided)

            def make_legend(ncol: int) -> Any:
                return fig.legend(
                    handles=handles,
                    loc="lower center",
                    bbox_to_anchor=(0.5, 2.0 / H),
                    ncol=ncol,
                    fontsize=font * 0.88,
                    frameon=False,
                    handlelength=1.8,
                    handletextpad=0.5,
                    columnspacing=1.1,
                    borderaxespad=0.2,
                )

            ncol = min(len(handles), 6)
            legend = make_legend(ncol)
            while ncol > 1 and legend.get_window_extent().width > W - 12:
                legend.remove()
                ncol -= 1
                legend = make_legend(ncol)
            balanced = math.ceil(len(handles) / math.ceil(len(handles) / ncol))
            if balanced != ncol:  # as many rows, filled evenly
                legend.remove()
                legend = make_legend(balanced)
            for text in legend.get_texts():
                text.set_color(TEXT_COLOUR)
            legend_h = float(legend.get_window_extent().height)
        left = 6.0 if compact else 52.0 * f
        right = 6.0 if compact else 12.0 * f
        top = 8.0 if compact else 42.0 * f
        bottom = 6.0 if compact else legend_h + 34.0 * f
        box_w = max(W - left - right, 8.0)
        box_h = max(H - top - bottom, 8.0)
        ax = fig.add_axes((left / W, bottom / H, box_w / W, box_h / H))
        ax.set_facecolor(WATER_COLOUR)
        x0, x1, y0, y1 = scene.bounds
        # Match the limits to the box so one metre is as wide as it is tall.
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half_x, half_y = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
        if half_x / box_w > half_y / box_h:
            half_y = half_x * box_h / box_w
        else:
            half_x = half_y * box_w / box_h
        ax.set_xlim(cx - half_x, cx + half_x)
        ax.set_ylim(cy - half_y, cy + half_y)
        ax.set_aspect("equal", adjustable="box")
        ax.set_autoscale_on(False)
        ax.grid(True, color=GRID_COLOUR, lw=0.6, zorder=0)
        ax.set_axisbelow(True)
        for spine in ax.spines.values():
            spine.set_color("#9aa5b1")
            spine.set_linewidth(0.8)
        if compact:
            ax.set_xticks([])
            ax.set_yticks([])
        else:
            ax.tick_params(labelsize=font * 0.85, colors=MUTED_TEXT, length=3 * f, width=0.6)
            ax.set_xlabel("x east (m)", fontsize=font * 0.9, color=MUTED_TEXT, labelpad=2)
            ax.set_ylabel("y north (m)", fontsize=font * 0.9, color=MUTED_TEXT, labelpad=2)
        ppm = box_w / (2.0 * half_x)
        hull_scale = max(1.0, math.ceil(MIN_HULL_PX * f / (float(scene.lengths.max()) * ppm)))
        self._hull_scale = hull_scale
        self._main = WorldLayer(ax, scene, animated=self.blit, hull_scale=hull_scale, main=True, font=font)
        self._ax = ax
        # Close-up inset, in the corner with the least content.
        self._inset = None
        self._inset_ax = None
        self._window = None
        if self.inset and not compact and min(box_w, box_h) >= 300 * f:
            self._build_inset(env, scene, ax, box_w, box_h, font)
        # Header.
        self._texts = {}
        if not compact:
            fig.text(
                left / W,
                1.0 - 8.0 * f / H,
                scene.scenario,
                fontsize=font * 1.3,
                fontweight="bold",
                color=TEXT_COLOUR,
                ha="left",
                va="top",
            )
            self._texts["time"] = fig.text(
                1.0 - right / W,
                1.0 - 8.0 * f / H,
                "",
                fontsize=font * 1.3,
                fontweight="bold",
                color=TEXT_COLOUR,
                ha="right",
                va="top",
                animated=self.blit,
            )
            self._texts["status"] = fig.text(
                left / W,
                1.0 - 27.0 * f / H,
                "",
                fontsize=font * 0.88,
                color=MUTED_TEXT,
                ha="left",
                va="top",
                animated=self.blit,
            )
            note = f"hulls ×{hull_scale:g}" if hull_scale > 1 else "hulls to scale"
            if self._inset_ax is not None:
                note += " · inset: team at true scale"
            fig.text(
                1.0 - right / W,
                1.0 - 27.0 * f / H,
                note,
                fontsize=font * 0.8,
                color=MUTED_TEXT,
                ha="right",
                va="top",
                style="italic",
            )
        else:
            self._texts["time"] = fig.text(
                0.02,
                0.98,
                "",
                fontsize=max(font * 0.8, 5.0),
                color=TEXT_COLOUR,
                ha="left",
                va="top",
                animated=self.blit,
            )
        if self.blit:
            self._canvas.draw()
            self._background = self._canvas.copy_from_bbox(fig.bbox)

    def _build_inset(self, env: Any, scene: Scene, ax: Any, box_w: float, box_h: float, font: float) -> None:
        from matplotlib.lines import Line2D
        from matplotlib.patches import Rectangle

        side = 0.34 * min(box_w, box_h)
        pad = 8.0 * self._scale
        fw, fh = side / box_w, side / box_h
        px, py = pad / box_w, pad / box_h
        corners = {
            "upper right": (1.0 - px - fw, 1.0 - py - fh),
            "upper left": (px, 1.0 - py - fh),
            "lower right": (1.0 - px - fw, py),
            "lower left": (px, py),
        }
        horizon = float(getattr(env, "max_steps", 0) or 0) * float(scene.world.dt)
        pts = scene.content_points(horizon)
        to_axes = ax.transLimits  # data -> axes fraction
        frac = to_axes.transform(pts)

        def crowd(origin: tuple[float, float]) -> int:
            ox, oy = origin
            inside = (
                (frac[:, 0] >= ox) & (frac[:, 0] <= ox + fw) & (frac[:, 1] >= oy) & (frac[:, 1] <= oy + fh)
            )
            return int(inside.sum())

        where = min(corners, key=lambda k: crowd(corners[k]))
        ox, oy = corners[where]
        inset = ax.inset_axes((ox, oy, fw, fh))
        inset.set_facecolor(WATER_COLOUR)
        inset.set_xticks([])
        inset.set_yticks([])
        inset.set_aspect("equal", adjustable="box")
        inset.set_autoscale_on(False)
        inset.set_zorder(20.0)
        for spine in inset.spines.values():
            spine.set_color("#56616c")
            spine.set_linewidth(0.9)
        inset.set_animated(self.blit)
        inset.text(
            0.03,
            0.97,
            "close-up · true scale",
            transform=inset.transAxes,
            fontsize=font * 0.72,
            color=MUTED_TEXT,
            ha="left",
            va="top",
            zorder=30,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
        self._scalebar = Line2D(
            [], [], color=TEXT_COLOUR, lw=1.6, transform=inset.transAxes, zorder=30, solid_capstyle="butt"
        )
        inset.add_line(self._scalebar)
        self._scalebar_text = inset.text(
            0.06,
            0.085,
            "",
            transform=inset.transAxes,
            fontsize=font * 0.72,
            color=TEXT_COLOUR,
            ha="left",
            va="bottom",
            zorder=30,
        )
        self._inset = WorldLayer(inset, scene, animated=False, hull_scale=1.0, main=False, font=font)
        self._inset_ax = inset
        window = Rectangle((0.0, 0.0), 1.0, 1.0, fill=False, ec="#56616c", lw=0.7, ls=(0, (3, 2)), zorder=7.5)
        window.set_animated(self.blit)
        ax.add_patch(window)
        self._window = window

    # ------------------------------------------------------------------ per-frame state
    def _collision_points(self, env: Any) -> FloatArray:
        metrics = getattr(env, "metrics", None)
        count = int(getattr(metrics, "collisions", 0) or 0)
        steps = int(getattr(metrics, "steps", 0) or 0)
        cached_count, cached_steps, points = self._collision_cache
        if count == 0:
            return np.zeros((0, 2))
        if count == cached_count and (steps == cached_steps or points.shape[0] >= count):
            return points
        from marine_cas_env.rendering.contact_points import infer_collision_points

        found = infer_collision_points(env)
        points = np.array([c.position for c in found]).reshape(-1, 2)
        self._collision_cache = (count, steps, points)
        return points

    def _snapshot(self, env: Any, scene: Scene) -> Frame:
        world = env.world
        n = len(scene.agents)
        active = np.asarray(world.active, dtype=bool).reshape(n)
        trail = world.trail
        if trail.shape[0] == 0:
            trail = world.eta[None, :, :2]
        pos: list[FloatArray] = []
        vel: list[FloatArray] = []
        cov: list[FloatArray] = []
        owner: list[int] = []
        for i, agent in enumerate(scene.agents):
            if not active[i]:
                continue
            for t in env.tracks(agent):
                pos.append(np.asarray(t.position, dtype=float).reshape(2))
                vel.append(np.asarray(t.velocity, dtype=float).reshape(2))
                cov.append(np.asarray(t.position_cov, dtype=float).reshape(2, 2))
                owner.append(i)
        overlays: list[tuple[int, Any]] = []
        index = {a: i for i, a in enumerate(scene.agents)}
        for agent, overlay in (getattr(env, "overlays", None) or {}).items():
            if agent not in index:
                if agent not in self._warned_agents:
                    self._warned_agents.add(agent)
                    warnings.warn(f"overlay for unknown agent {agent!r} ignored", UserWarning, stacklevel=3)
                continue
            if overlay is not None:
                overlays.append((index[agent], overlay))
        return Frame(
            time=float(world.time),
            eta=np.asarray(world.eta, dtype=float).copy(),
            active=active,
            trail=trail,
            obstacles=world.obstacle_states(),
            track_pos=np.array(pos).reshape(-1, 2),
            track_vel=np.array(vel).reshape(-1, 2),
            track_cov=np.array(cov).reshape(-1, 2, 2),
            track_owner=np.array(owner, dtype=np.intp),
            overlays=overlays,
            collisions=self._collision_points(env),
        )

    def _styles_in(self, overlays: list[tuple[int, Any]]) -> set[str]:
        keys: set[str] = set()
        for _, overlay in overlays:
            for group in ("polylines", "polygons", "points"):
                for _, key in getattr(overlay, group, ()) or ():
                    keys.add(key if key in STYLES else "default")
        return keys

    def _update_inset(self, frame: Frame) -> None:
        assert self._inset is not None and self._inset_ax is not None
        scene = self._inset.scene
        live = frame.active if frame.active.any() else np.ones_like(frame.active)
        xy = frame.eta[live, :2]
        centre = xy.mean(axis=0)
        reach = float(np.max(np.linalg.norm(xy - centre, axis=1))) if xy.shape[0] > 1 else 0.0
        half = max(scene.inset_half, 1.15 * reach + 4.0 * float(scene.radii.max()))
        inset = self._inset_ax
        inset.set_xlim(centre[0] - half, centre[0] + half)
        inset.set_ylim(centre[1] - half, centre[1] + half)
        bar = nice_length(0.4 * half)
        frac = bar / (2.0 * half)
        self._scalebar.set_data([0.06, 0.06 + frac], [0.07, 0.07])
        self._scalebar_text.set_text(f"{bar:g} m")
        self._inset.update(frame)
        if self._window is not None:
            self._window.set_bounds(centre[0] - half, centre[1] - half, 2.0 * half, 2.0 * half)

    # ------------------------------------------------------------------ drawing
    def draw(self, env: Any) -> NDArray[np.uint8] | None:
        """Draw the env's current state; returns the (height, width, 3) uint8 frame."""
        if self._closed:
            raise RuntimeError("Renderer.draw() called after close()")
        world = env.world
        if self._scene is None or self._scene.world is not world:
            self._scene = Scene.from_env(env)
            self._seen_styles = set()
            self._legend_key = None
            self._collision_cache = (-1, -1, np.zeros((0, 2)))
        scene = self._scene
        frame = self._snapshot(env, scene)
        self._seen_styles |= self._styles_in(frame.overlays)
        collided = frame.collisions.shape[0] > 0
        key = (tuple(sorted(self._seen_styles)), collided)
        if key != self._legend_key or self._main is None:
            self._build(env, scene, self._seen_styles, collided)
            self._legend_key = key
        assert self._main is not None
        artists = self._main.update(frame)
        if self._inset is not None:
            self._update_inset(frame)
        metrics = getattr(env, "metrics", None)
        summary = metrics.summary() if metrics is not None else {}
        min_sep = summary.get("min_separation_m")
        if "time" in self._texts:
            self._texts["time"].set_text(f"t = {frame.time:.1f} s")
        if "status" in self._texts:
            sep = "–" if min_sep is None else f"{min_sep:.1f} m"
            self._texts["status"].set_text(
                f"{int(frame.active.sum())}/{frame.active.size} craft active  ·  "
                f"collisions {summary.get('collisions', 0)}  ·  min separation {sep}"
            )
        if self.blit:
            canvas = self._canvas
            canvas.restore_region(self._background)
            ax = self._main.ax
            for artist in artists:
                ax.draw_artist(artist)
            if self._window is not None:
                ax.draw_artist(self._window)
            if self._inset_ax is not None:
                self._fig.draw_artist(self._inset_ax)
            for text in self._texts.values():
                self._fig.draw_artist(text)
            return self._frame_array()
        return self._draw_human()

    def _draw_human(self) -> NDArray[np.uint8] | None:
        import matplotlib.pyplot as plt

        canvas = self._canvas
        if _backend_is_interactive() and plt.fignum_exists(self._fig.number):
            canvas.draw_idle()
            plt.figure(self._fig.number)
            plt.pause(1.0 / self.fps)
        else:
            canvas.draw()
        if not hasattr(canvas, "buffer_rgba"):
            return None
        try:
            return self._frame_array()
        except (AttributeError, RuntimeError, ValueError):
            return None

    def _frame_array(self) -> NDArray[np.uint8]:
        buf = np.asarray(self._canvas.buffer_rgba())
        frame = buf[: self.height, : self.width, :3]
        if frame.shape[:2] != (self.height, self.width):
            out = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
            out[: frame.shape[0], : frame.shape[1]] = frame
            return out
        return frame.copy()

    def close(self) -> None:
        """Release the figure (and close the window in ``human`` mode)."""
        if self._closed:
            return
        self._closed = True
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        else:
            self._fig.clear()
        self._background = None
        self._main = self._inset = None
        self._inset_ax = self._window = None
        self._scene = None
        self._texts = {}
