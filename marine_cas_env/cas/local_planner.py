"""The local planner (docs/design.md §4.4): a path from the craft to a rejoin point on the mission
path along a streamline of the harmonic field around the inflated obstacles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas.field_params import FieldParams
from marine_cas_env.cas.harmonic_field import HarmonicField
from marine_cas_env.cas.polygon_ops import (
    clean_polygon,
)
from marine_cas_env.cas.streamlines import streamline
from marine_cas_env.core.geometry import (
    polygon_distance,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class LocalPlan:
    """A re-planned local path from the vehicle to a rejoin point on its original path.

    Attributes:
        points: (P, 2) the path, spaced ~``params.spacing`` (first: the start; last: the goal
            if reached).
        rejoin_gamma: path parameter (m) of the rejoin goal actually used (it may have been
            moved further along the path, out of the obstacles).
        goal: the rejoin goal (2,).
        reached: whether the path reaches the goal.
        reason: what happened, in words.
        fallback: True when there is no usable path: the caller should fall back to speed
            correction or stop (docs/design.md §4.4).
        field: the field used (None when it could not be built), for overlays.
    """

    points: FloatArray
    rejoin_gamma: float
    goal: FloatArray
    reached: bool
    reason: str
    fallback: bool
    field: HarmonicField | None


def _path_point(path_points: FloatArray, gammas: FloatArray, gamma: ArrayLike) -> FloatArray:
    g = np.asarray(gamma, dtype=float)
    return np.stack([np.interp(g, gammas, path_points[:, 0]), np.interp(g, gammas, path_points[:, 1])], -1)


def _min_obstacle_distance(points: FloatArray, obstacles: Sequence[FloatArray]) -> FloatArray:
    d = np.full(len(points), np.inf)
    for poly in obstacles:
        d = np.minimum(d, polygon_distance(points, poly))
    return d


def _first_clear(
    points: FloatArray, obstacles: Sequence[FloatArray], clearance: float, chunk: int = 64
) -> int:
    """Index of the first point at least ``clearance`` (m) from every obstacle, -1 if none.

    The distances are point-wise, so they are evaluated a chunk of points at a time and the
    search stops at the first chunk holding a clear point (usually the first).
    """
    if not obstacles:
        return 0 if len(points) else -1
    for lo in range(0, len(points), chunk):
        clear = _min_obstacle_distance(points[lo : lo + chunk], obstacles) >= clearance
        if clear.any():
            return lo + int(np.argmax(clear))
    return -1


def _step_out(start: FloatArray, field: HarmonicField, clearance: float) -> FloatArray | None:
    """Nearest point ``clearance`` outside the union boundary (None if none is free)."""
    pan = field.panels
    if pan.count == 0:
        return None
    ab = pan.end - pan.start
    w = start - pan.start
    s = np.clip(np.einsum("ij,ij->i", w, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    foot = pan.start + s[:, None] * ab
    dist = np.hypot(*(foot - start).T)
    for j in np.argsort(dist)[:16]:
        for scale in (1.0, 2.0, 4.0):
            cand = foot[j] + scale * clearance * pan.normal[j]
            if (
                not field.inside_obstacle(cand[None])[0]
                and _min_obstacle_distance(cand[None], field.obstacles)[0] > 0.5 * clearance
            ):
                return cand
    return None


def plan_local_path(
    start: ArrayLike,
    heading: float,
    path_points: ArrayLike,
    path_gammas: ArrayLike,
    rejoin_gamma: float,
    obstacles: Sequence[ArrayLike],
    params: FieldParams | None = None,
) -> LocalPlan:
    """Re-plan a local path around (already inflated) obstacles to a rejoin point (docs/design.md §4.4).

    Args:
        start: vehicle position (2,).
        heading: vehicle heading (rad, CCW from +x): a stagnation push at the start goes to
            its starboard.
        path_points: the original path's points (P, 2), with their path parameters
            ``path_gammas`` (P,) (arc length, increasing).
        rejoin_gamma: the intended rejoin parameter beyond the conflict; if that point is
            inside an obstacle or closer than ``goal_clearance`` to one, the goal moves further
            along the path (steps of ``goal_search_step``) until it is clear.
        obstacles: polygons (V, 2) already inflated (real ones by ``R_vh`` + margin, virtual
            ones from :func:`swept_disk_polygon` with ``eps``); they may overlap.
        params: :class:`FieldParams`.

    A start inside an obstacle is first moved ``start_clearance`` outside the nearest boundary
    (the straight step out is part of the returned path). The result has ``fallback=True``
    when no clear rejoin point exists, the field cannot be built, or the streamline does not
    reach the goal within its length budget.
    """
    params = FieldParams() if params is None else params
    p_start = np.asarray(start, dtype=float).reshape(2)
    pts = np.asarray(path_points, dtype=float)
    gam = np.asarray(path_gammas, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or gam.shape != (len(pts),) or len(pts) < 2:
        raise ValueError("path_points must be (P, 2) with P >= 2 and path_gammas (P,)")
    if np.any(np.diff(gam) <= 0.0):
        raise ValueError("path_gammas must be strictly increasing")
    polys = [clean_polygon(o) for o in obstacles]
    g0 = float(np.clip(rejoin_gamma, gam[0], gam[-1]))

    def fail(reason: str, gamma: float, goal: FloatArray, fld: HarmonicField | None) -> LocalPlan:
        return LocalPlan(p_start[None].copy(), gamma, goal, False, reason, True, fld)

    n_search = int(math.floor((gam[-1] - g0) / params.goal_search_step)) + 1
    cand_g = np.minimum(g0 + params.goal_search_step * np.arange(n_search + 1), gam[-1])
    cand_p = _path_point(pts, gam, cand_g)
    k = _first_clear(cand_p, polys, params.goal_clearance)
    if k < 0:
        return fail("no rejoin point clear of the obstacles on the rest of the path", g0, cand_p[0], None)
    gamma_used = float(cand_g[k])
    goal = cand_p[k]
    notes = []
    if k > 0:
        notes.append(f"rejoin goal moved {gamma_used - g0:.1f} m along the path out of the obstacles")
    try:
        fld = HarmonicField(polys, goal, params, start=p_start)
    except (ValueError, RuntimeError) as exc:
        # RuntimeError: a degenerate panel system (harmonic_field.py); no field, no path.
        return fail(f"field not built: {exc}", gamma_used, goal, None)
    prefix = [p_start]
    origin = p_start
    if polys and fld.inside_obstacle(p_start[None])[0]:
        out = _step_out(p_start, fld, params.start_clearance)
        if out is None:
            return fail("start inside an obstacle and no free point near it", gamma_used, goal, fld)
        notes.append(f"start inside an obstacle: stepped out {math.hypot(*(out - p_start)):.2f} m")
        prefix.append(out)
        origin = out
    sl = streamline(fld, origin, goal, params, heading=heading)
    notes.append(sl.reason)
    body = sl.points if len(prefix) == 1 else np.vstack([prefix[0][None], sl.points])
    return LocalPlan(
        points=body,
        rejoin_gamma=gamma_used,
        goal=goal,
        reached=sl.reached,
        reason="; ".join(notes),
        fallback=not sl.reached,
        field=fld,
    )
