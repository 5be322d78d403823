"""The artists of one axes of a frame: the world (paths, land, craft, obstacles, tracks) and overlays.

:class:`WorldLayer` draws into the main view or the true-scale inset. Static artists are plain
children of the axes; moving ones are created once and updated in place each frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.rendering.overlay import OverlayStyle, as_points, style_for
from marine_cas_env.rendering.scene import Frame, Scene
from marine_cas_env.rendering.shapes import arrow_geometry, covariance_ellipses, hull_polygons
from marine_cas_env.rendering.style import (
    ARROW_SECONDS,
    COLLISION_COLOUR,
    HULL_EDGE,
    LAND_EDGE,
    LAND_FACE,
    NOMINAL_COLOUR,
    OBSTACLE_COLOUR,
    OBSTACLE_EDGE,
    SENSOR_COLOUR,
    rgba,
)

FloatArray = NDArray[np.float64]


class WorldLayer:
    """The artists of one axes (the main view, or the close-up inset).

    Static artists (paths, land) are plain children of the axes. Moving artists are created
    once and updated in place; with ``animated`` they are skipped by a full draw and drawn by
    the renderer on top of the cached background.
    """

    def __init__(
        self, ax: Any, scene: Scene, *, animated: bool, hull_scale: float, main: bool, font: float
    ) -> None:
        from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection
        from matplotlib.lines import Line2D

        self.ax = ax
        self.scene = scene
        self.animated = animated
        self.hull_scale = hull_scale
        self.main = main
        self.font = font
        n = len(scene.agents)
        lw = 1.0 if main else 0.8
        # Static layer.
        ax.plot(scene.nominal[:, 0], scene.nominal[:, 1], color=NOMINAL_COLOUR, lw=1.0 * lw, zorder=2.0)
        for i, pts in enumerate(scene.formation):
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                color=scene.colours[i],
                lw=0.8 * lw,
                ls=(0, (4, 3)),
                alpha=0.6,
                zorder=2.1,
            )
        if scene.polygons:
            ax.add_collection(
                PolyCollection(
                    list(scene.polygons),
                    facecolors=LAND_FACE,
                    edgecolors=LAND_EDGE,
                    linewidths=0.9,
                    zorder=1.5,
                ),
                autolim=False,
            )
        # Moving layer.
        self.dynamic: list[Any] = []
        self._overlay_artists: list[Any] = []

        def add(artist: Any) -> Any:
            artist.set_animated(animated)
            if isinstance(artist, Line2D):
                ax.add_line(artist)
            else:
                ax.add_collection(artist, autolim=False)
            self.dynamic.append(artist)
            return artist

        empty = np.zeros((0, 2))
        if main and scene.sensor_range > 0.0:
            self.sensor = add(
                EllipseCollection(
                    np.full(n, 2.0 * scene.sensor_range),
                    np.full(n, 2.0 * scene.sensor_range),
                    np.zeros(n),
                    units="xy",
                    offsets=np.zeros((n, 2)),
                    offset_transform=ax.transData,
                    facecolors=[rgba(SENSOR_COLOUR, 0.018)] * n,
                    edgecolors=[rgba(c, 0.28) for c in scene.colours],
                    linewidths=0.6,
                    linestyles=(0, (5, 4)),
                    zorder=0.6,
                )
            )
        else:
            self.sensor = None
        self.trails = [
            add(Line2D([], [], color=c, lw=1.5 * lw, alpha=0.9, zorder=3.0, solid_capstyle="round"))
            for c in scene.colours
        ]
        self.obstacle_disks = add(
            EllipseCollection(
                2.0 * scene.obstacle_radii,
                2.0 * scene.obstacle_radii,
                np.zeros(len(scene.obstacle_radii)),
                units="xy",
                offsets=np.zeros((len(scene.obstacle_radii), 2)),
                offset_transform=ax.transData,
                facecolors=rgba(OBSTACLE_COLOUR, 0.55),
                edgecolors=OBSTACLE_EDGE,
                linewidths=0.9,
                zorder=5.0,
            )
        )
        self.obstacle_shafts = add(LineCollection([], colors=OBSTACLE_EDGE, linewidths=1.2, zorder=5.7))
        self.obstacle_heads = add(PolyCollection([], facecolors=OBSTACLE_EDGE, edgecolors="none", zorder=5.7))
        self.track_ellipses = add(
            EllipseCollection(
                [],
                [],
                [],
                units="xy",
                offsets=empty,
                offset_transform=ax.transData,
                facecolors="none",
                linewidths=0.8,
                zorder=5.4,
            )
        )
        self.track_shafts = add(LineCollection([], linewidths=0.7, zorder=5.5))
        self.track_heads = add(PolyCollection([], edgecolors="none", zorder=5.5))
        self.track_centres = [
            add(Line2D([], [], ls="none", marker="+", ms=4.5 if main else 6.0, mew=0.9, color=c, zorder=5.6))
            for c in scene.colours
        ]
        self.radius_circles = add(
            EllipseCollection(
                2.0 * scene.radii,
                2.0 * scene.radii,
                np.zeros(n),
                units="xy",
                offsets=np.zeros((n, 2)),
                offset_transform=ax.transData,
                facecolors=[rgba(c, 0.10) for c in scene.colours],
                edgecolors=[rgba(c, 0.55) for c in scene.colours],
                linewidths=0.6,
                zorder=5.8,
            )
        )
        self.hulls = add(
            PolyCollection(
                list(hull_polygons(np.zeros((n, 3)), scene.lengths, scene.beams, hull_scale)),
                facecolors=list(scene.colours),
                edgecolors=HULL_EDGE,
                linewidths=0.7,
                zorder=6.0,
            )
        )
        self.collisions = add(
            Line2D(
                [],
                [],
                ls="none",
                marker="X",
                ms=10.0 if main else 12.0,
                mfc=COLLISION_COLOUR,
                mec="black",
                mew=0.8,
                zorder=7.0,
            )
        )
        self.labels: list[Any] = []
        if main:
            for c in scene.colours:
                text = ax.annotate(
                    "",
                    xy=(0.0, 0.0),
                    xytext=(8.0, 8.0),
                    textcoords="offset points",
                    fontsize=font * 0.95,
                    fontweight="bold",
                    color=c,
                    zorder=8.0,
                    annotation_clip=True,
                    bbox={"boxstyle": "round,pad=0.18", "fc": "white", "ec": c, "lw": 0.6, "alpha": 0.85},
                )
                text.set_animated(animated)
                text.set_visible(False)
                self.labels.append(text)
                self.dynamic.append(text)

    def px_per_m(self) -> float:
        """Pixels per metre of this axes at its current limits."""
        x0, x1 = self.ax.get_xlim()
        return float(self.ax.bbox.width) / max(abs(x1 - x0), 1e-9)

    def update(self, frame: Frame) -> list[Any]:
        """Move the artists to ``frame``; returns the moving artists in drawing order."""
        scene = self.scene
        eta = frame.eta
        xy = eta[:, :2]
        active = frame.active
        colours = scene.colours
        ppm = self.px_per_m()
        head_len = 6.5 / ppm
        head_w = 4.5 / ppm
        if self.sensor is not None:
            self.sensor.set_offsets(xy)
            self.sensor.set_visible(bool(active.any()))
            widths = np.where(active, 2.0 * scene.sensor_range, 0.0)
            self.sensor.set_widths(widths)
            self.sensor.set_heights(widths)
        for i, line in enumerate(self.trails):
            line.set_data(frame.trail[:, i, 0], frame.trail[:, i, 1])
        # Obstacles.
        obs = frame.obstacles
        self.obstacle_disks.set_offsets(obs[:, :2] if obs.shape[0] else np.zeros((0, 2)))
        if obs.shape[0]:
            heading = np.stack([np.cos(obs[:, 2]), np.sin(obs[:, 2])], axis=1)
            length = scene.obstacle_radii + np.maximum(ARROW_SECONDS * obs[:, 3], scene.obstacle_radii)
            shafts, heads = arrow_geometry(obs[:, :2], heading * length[:, None], head_len, head_w)
            self.obstacle_shafts.set_segments(list(shafts))
            self.obstacle_heads.set_verts(list(heads))
        # Tracks.
        k = frame.track_pos.shape[0]
        if k:
            w, h, ang = covariance_ellipses(frame.track_cov)
            track_colours = [colours[o] for o in frame.track_owner]
            self.track_ellipses.set_offsets(frame.track_pos)
            self.track_ellipses.set_widths(w)
            self.track_ellipses.set_heights(h)
            self.track_ellipses.set_angles(ang)
            self.track_ellipses.set_edgecolor(track_colours)
            shafts, heads = arrow_geometry(
                frame.track_pos, frame.track_vel * ARROW_SECONDS, 0.8 * head_len, 0.8 * head_w
            )
            self.track_shafts.set_segments(list(shafts))
            self.track_shafts.set_color(track_colours)
            self.track_heads.set_verts(list(heads))
            self.track_heads.set_facecolor(track_colours)
        else:
            self.track_ellipses.set_offsets(np.zeros((0, 2)))
            self.track_ellipses.set_widths([])
            self.track_ellipses.set_heights([])
            self.track_ellipses.set_angles([])
            self.track_shafts.set_segments([])
            self.track_heads.set_verts([])
        for i, line in enumerate(self.track_centres):
            sel = frame.track_owner == i
            line.set_data(frame.track_pos[sel, 0], frame.track_pos[sel, 1])
        # Craft.
        self.radius_circles.set_offsets(xy)
        self.hulls.set_verts(list(hull_polygons(eta, scene.lengths, scene.beams, self.hull_scale)))
        faces = [rgba(c, 1.0) if a else rgba(c, 0.3) for c, a in zip(colours, active, strict=True)]
        self.hulls.set_facecolor(faces)
        if frame.collisions.shape[0]:
            self.collisions.set_data(frame.collisions[:, 0], frame.collisions[:, 1])
        else:
            self.collisions.set_data([], [])
        # Overlays.
        for artist in self._overlay_artists:
            artist.remove()
        self._overlay_artists = []
        labelled = set()
        live = active if active.any() else np.ones_like(active)
        centroid = xy[live].mean(axis=0)
        for i, overlay in frame.overlays:
            self._draw_overlay(i, overlay)
            text = str(getattr(overlay, "label", "") or "")
            if self.labels and text:
                self._place_label(self.labels[i], text, xy[i], xy[i] - centroid)
                labelled.add(i)
        for i, label in enumerate(self.labels):
            if i not in labelled:
                label.set_visible(False)
        artists = self.dynamic + self._overlay_artists
        return sorted(artists, key=lambda a: a.get_zorder())

    @staticmethod
    def _place_label(label: Any, text: str, at: FloatArray, away: FloatArray) -> None:
        """Put ``text`` next to a craft at ``at``, on the side pointing ``away`` from the team."""
        norm = float(np.hypot(away[0], away[1]))
        d = away / norm if norm > 1e-6 else np.array([0.6, 0.8])
        label.set_text(text)
        label.xy = (float(at[0]), float(at[1]))
        label.xyann = (11.0 * float(d[0]), 11.0 * float(d[1]))
        label.set_horizontalalignment("left" if d[0] > 0.35 else "right" if d[0] < -0.35 else "center")
        label.set_verticalalignment("bottom" if d[1] > 0.35 else "top" if d[1] < -0.35 else "center")
        label.set_visible(True)

    def _new_line(self, pts: FloatArray, colour: str, **kwargs: Any) -> Any:
        from matplotlib.lines import Line2D

        line = Line2D(pts[:, 0], pts[:, 1], ls="none", color=colour, mew=0.9, **kwargs)
        line.set_animated(self.animated)
        self.ax.add_line(line)
        return line

    def _draw_overlay(self, i: int, overlay: Any) -> None:
        from matplotlib.collections import LineCollection, PolyCollection

        ax = self.ax
        colour = self.scene.colours[i]

        def edge(style: OverlayStyle) -> tuple[float, float, float, float]:
            return rgba(style.color or colour, style.alpha)

        for pts, key in getattr(overlay, "polygons", ()) or ():
            style = style_for(key)
            v = as_points(pts, f"overlay polygon ({key!r})", 3)
            face = rgba(style.facecolor, style.face_alpha) if style.facecolor else "none"
            coll = PolyCollection(
                [v],
                facecolors=[face],
                edgecolors=[edge(style)],
                linewidths=style.linewidth,
                linestyles=style.linestyle,
                hatch=style.hatch,
                zorder=style.zorder,
            )
            if style.hatch:
                coll.set_hatchcolor(rgba(style.color or colour, 0.55))
            self._add_overlay(coll)
        for pts, key in getattr(overlay, "polylines", ()) or ():
            style = style_for(key)
            v = as_points(pts, f"overlay polyline ({key!r})", 1)
            coll = LineCollection(
                [v],
                colors=[edge(style)],
                linewidths=style.linewidth * (1.0 if self.main else 0.9),
                linestyles=style.linestyle,
                zorder=style.zorder,
                capstyle="round",
            )
            self._add_overlay(coll)
        for pts, key in getattr(overlay, "points", ()) or ():
            style = style_for(key)
            v = as_points(pts, f"overlay point ({key!r})", 1)
            line = self._new_line(
                v,
                style.color or colour,
                marker=style.marker,
                ms=style.markersize,
                mfc=style.marker_facecolor or colour,
                mec=edge(style) if style.marker_facecolor else HULL_EDGE,
                alpha=style.alpha,
                zorder=style.zorder,
            )
            self._overlay_artists.append(line)
        ax.stale = True

    def _add_overlay(self, artist: Any) -> None:
        artist.set_animated(self.animated)
        self.ax.add_collection(artist, autolim=False)
        self._overlay_artists.append(artist)
