"""Geometric checks of a re-planned local path (beyond the paper, ``docs/cas_additions.md``).

* :func:`static_clearance`: how close a local path comes to the known (raw, not inflated)
  polygons. A streamline of the harmonic field stays outside the *inflated* polygons only up to
  the panel discretisation and the integration step; a path that comes closer than the craft
  radius to a real polygon is a leak and must be rejected (``docs/cas_additions.md``, "Static
  safety").
* :func:`rejoin_heading_error`: the angle between a local path's last segment and the mission
  path's tangent at the join (``docs/cas_additions.md``, "Rejoin").
* :func:`tangential_rejoin`: shortens a streamline where it first comes back close to the
  mission path beyond the conflict, and joins the path with a straight lead-in whose angle to the
  path tangent is at most ``max_angle``, so the craft never turns back after the join.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import polygon_distance
from marine_cas_env.guidance.path import Path, SampledPath
from marine_cas_env.guidance.projection import project_points

FloatArray = NDArray[np.float64]

__all__ = ["densify", "static_clearance", "rejoin_heading_error", "tangential_rejoin"]


def densify(points: ArrayLike, spacing: float) -> FloatArray:
    """The polyline ``points`` (P, 2) with extra points so no segment is longer than ``spacing`` (m)."""
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return p
    # Segment k gets n_k pieces, points a_k + (i / n_k)(b_k - a_k) for i = 1 .. n_k: all
    # segments at once, with the per-element operations of a loop over them (n_k from
    # math.hypot, as such a loop computes it).
    step = p[1:] - p[:-1]
    counts = [max(1, math.ceil(math.hypot(dx, dy) / spacing)) for dx, dy in step.tolist()]
    n = np.array(counts)
    seg = np.repeat(np.arange(len(step)), n)
    first = np.cumsum(n) - n
    i = np.arange(len(seg)) - first[seg] + 1
    f = (i / n[seg])[:, None]
    out = np.empty((len(seg) + 1, 2))
    out[0] = p[0]
    out[1:] = p[:-1][seg] + f * step[seg]
    return out


def static_clearance(points: ArrayLike, polygons: Iterable[ArrayLike], spacing: float = 0.5) -> float:
    """Least signed distance (m) from the polyline ``points`` to the polygons (inf if none).

    The polyline is sampled every ``spacing`` metres; the signed distance of a sample is
    negative inside a polygon (:func:`~marine_cas_env.core.geometry.polygon_distance`). A craft
    of radius ``R_vh`` following the path exactly touches a polygon when this is ``<= R_vh``.
    """
    dense = densify(points, spacing)
    best = math.inf
    for poly in polygons:
        v = np.asarray(poly, dtype=float)
        if len(v) < 3 or len(dense) == 0:
            continue
        best = min(best, float(polygon_distance(dense, v).min()))
    return best


def rejoin_heading_error(points: ArrayLike, path: Path, gamma: float) -> float:
    """Angle (rad, in [0, pi]) between the last segment of ``points`` and the path tangent at ``gamma``."""
    p = np.asarray(points, dtype=float)
    d = p[-1] - p[-2]
    tangent = np.asarray(path.tangent(gamma), dtype=float).reshape(2)
    c = float(d @ tangent) / max(math.hypot(*d), 1e-12)
    return math.acos(min(max(c, -1.0), 1.0))


def tangential_rejoin(
    points: ArrayLike,
    path: Path,
    gamma_min: float,
    gamma_max: float,
    join_distance: float,
    max_angle: float,
    lead_min: float,
    obstacles: Iterable[ArrayLike] = (),
) -> tuple[FloatArray, float]:
    """A local path that joins the mission path tangentially, ahead of the conflict.

    The streamline ``points`` (P, 2) ends at the rejoin goal ``P(gamma_max)``; a streamline that
    enters the goal sink from the side or from ahead makes the craft turn back once it is on
    the path. Here the streamline is cut at its first point ``S_k`` (after leaving the path's
    neighbourhood) that lies within ``join_distance`` (m) of the path at a parameter
    ``gamma_k >= gamma_min`` (beyond the conflict), and a straight lead-in from ``S_k`` to
    ``P(gamma_j)`` is appended, with ``gamma_j = gamma_k + max(lead_min, d_k / tan(max_angle))``
    (``d_k = |S_k - P(gamma_k)|``): its angle to the path tangent is at most ``max_angle``
    (exactly ``atan(d_k / (gamma_j - gamma_k))`` on a straight leg), and the path tangent
    segment ``P(gamma_j) -> P(gamma_j + lead_min)`` ends it, so its last segment runs along the
    path (the join may lie beyond the streamline's goal). Without such a point, or when the
    join would pass the end of the path, the streamline is kept whole and the same tangent
    segment is appended at its goal. A lead-in
    that would enter one of ``obstacles`` (the inflated polygons the streamline avoided) is not
    taken; the next streamline point is tried.

    Returns:
        ``(points, rejoin_gamma)``: the new polyline and the path parameter where it ends.
    """
    p = np.asarray(points, dtype=float)
    g_end = min(gamma_max + lead_min, path.length)
    tail = np.asarray(path.point(np.array([min(gamma_max, path.length), g_end])), dtype=float)
    whole = (np.vstack([p, tail[1:]]) if g_end > gamma_max else p, g_end)
    if len(p) < 3:
        return whole
    window = max(gamma_max - gamma_min, 1.0) + 60.0
    # Every point's projection with the same hint and window: on a polyline all at once
    # (project_points, the same numbers as one project() call each), else one by one.
    if type(path) is SampledPath:
        gam_all, dist_all = project_points(path, p, gamma_min, window)
        projections: Iterator[tuple[float, float]] = zip(dist_all.tolist(), gam_all.tolist(), strict=True)
    else:
        projections = (
            (pr.distance, pr.s) for pr in (path.project(q, s_hint=gamma_min, window=window) for q in p)
        )
    first_away = None
    for k, (dist_k, _) in enumerate(projections):
        if dist_k > join_distance:
            first_away = k
            break
    if first_away is None:
        return whole
    tan = math.tan(max_angle)
    polys = [np.asarray(o, dtype=float) for o in obstacles]
    for k, (dist_p, gam_p) in enumerate(projections, start=first_away + 1):
        dist_k, gam_k = float(dist_p), float(gam_p)
        if dist_k > join_distance or gam_k < gamma_min:
            continue
        g_j = gam_k + max(lead_min, dist_k / tan)
        if g_j + lead_min > path.length:
            break
        lead = np.asarray(path.point(np.array([g_j, g_j + lead_min])), dtype=float)
        if polys and static_clearance(np.vstack([p[k : k + 1], lead]), polys) <= 0.0:
            continue
        return np.vstack([p[: k + 1], lead]), g_j + lead_min
    return whole
