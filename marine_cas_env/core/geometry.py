"""Planar geometry: angles, frames, exact circle-circle and circle-polygon tests, ray casting.

Conventions (docs/design.md §1): world frame x east, y north; heading ``theta`` counter-clockwise
from +x; angles wrapped to (-pi, pi]. Body frame: x forward (bow), y to port (left).
Relative bearings in the maritime habit are measured clockwise from the bow, so a target on
the starboard side has a positive bearing: :func:`relative_bearing` is the one place that
converts.

All functions accept batched arrays with a leading dimension where noted and are pure numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

TWO_PI = 2.0 * math.pi


def wrap_angle(angle: ArrayLike) -> FloatArray | float:
    """Wrap an angle (rad) to (-pi, pi].

    ``wrap(a) = a - 2 pi * ceil((a - pi) / (2 pi))``, which maps pi to pi and -pi to pi.
    A finite Python or numpy float takes a scalar path with the same operations (same result).
    """
    if isinstance(angle, float) and math.isfinite(angle):
        x = float(angle)
        q = (x - math.pi) / TWO_PI
        c = float(math.ceil(q))
        if c == 0.0:
            c = math.copysign(0.0, q)  # np.ceil keeps the sign of zero: ceil(-0.5) = -0.0
        return x - TWO_PI * c
    a = np.asarray(angle, dtype=float)
    wrapped = a - TWO_PI * np.ceil((a - math.pi) / TWO_PI)
    if wrapped.ndim == 0:
        return float(wrapped)
    return wrapped


def rotation(theta: float) -> FloatArray:
    """2x2 rotation matrix R(theta) taking body-frame vectors to the world frame."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def world_to_body(vec: ArrayLike, theta: ArrayLike) -> FloatArray:
    """Rotate world-frame vectors into body frames of heading ``theta`` (rad).

    ``vec`` has shape (..., 2); ``theta`` broadcasts against ``vec[..., 0]``.
    Body x is the bow, body y is port: ``b = R(theta)^T w``.
    """
    v = np.asarray(vec, dtype=float)
    c = np.cos(theta)
    s = np.sin(theta)
    bx = c * v[..., 0] + s * v[..., 1]
    by = -s * v[..., 0] + c * v[..., 1]
    return np.stack([bx, by], axis=-1)


def relative_bearing(own_xy: ArrayLike, own_heading: float, target_xy: ArrayLike) -> FloatArray | float:
    """Maritime relative bearing of a target (rad), clockwise from the bow, in (-pi, pi].

    Positive values are on the starboard side. This is the only conversion between the
    project's counter-clockwise angles and the maritime clockwise habit.
    """
    d = np.asarray(target_xy, dtype=float) - np.asarray(own_xy, dtype=float)
    ccw = np.arctan2(d[..., 1], d[..., 0]) - own_heading
    return wrap_angle(-ccw)


def nautical_to_project(x_north: float, y_east: float, psi: float) -> tuple[float, float, float]:
    """Nautical (X north, Y east, psi clockwise from north, rad) to the project frame.

    ``x = Y, y = X, theta = wrap(pi/2 - psi)`` (docs/design.md §1): the one frame conversion of
    the project. Getting it wrong mirrors port and starboard (tests check a crossing case).
    """
    return float(y_east), float(x_north), float(wrap_angle(math.pi / 2 - psi))


def next_vertices(v: FloatArray) -> FloatArray:
    """``v[i + 1]`` with wrap-around for (V, 2) vertices: ``np.roll(v, -1, axis=0)``, cheaper."""
    return np.concatenate((v[1:], v[:1])) if len(v) else v.copy()


def point_segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Euclidean distance from points to segments, broadcast.

    ``points`` (..., 2), ``a`` and ``b`` (..., 2) segment end points; the result has the
    broadcast shape without the last axis. Degenerate segments (a == b) are handled.

    With ``d = b - a`` and ``w = p - a``: ``t = clip(w . d / |d|^2, 0, 1)`` (0 for ``a == b``)
    and the distance ``|p - (a + t d)|``, written per coordinate (the same operations as the
    vector form, without the broadcast ``einsum`` calls).
    """
    p = np.asarray(points, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    ax, ay = a[..., 0], a[..., 1]
    px, py = p[..., 0], p[..., 1]
    abx = b[..., 0] - ax
    aby = b[..., 1] - ay
    apx = px - ax
    apy = py - ay
    denom = abx * abx + aby * aby
    t = (apx * abx + apy * aby) / np.where(denom > 0.0, denom, 1.0)
    t = np.minimum(np.maximum(t, 0.0), 1.0)  # = np.clip(t, 0, 1), without its call overhead
    dx = px - (ax + t * abx)
    dy = py - (ay + t * aby)
    return np.sqrt(dx * dx + dy * dy)


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Even-odd (crossing number) test; works for non-convex simple polygons.

    ``points`` (P, 2) or (2,), ``polygon`` (V, 2) vertices in order (either orientation).
    Points exactly on the boundary may fall either way: combine with a distance test.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    v = np.asarray(polygon, dtype=float)
    a = v
    b = next_vertices(v)
    px = p[:, None, 0]
    py = p[:, None, 1]
    straddles = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    dy = b[None, :, 1] - a[None, :, 1]
    safe_dy = np.where(dy == 0.0, 1.0, dy)
    x_cross = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / safe_dy
    crossings = (straddles & (px < x_cross)).sum(axis=1)
    inside = (crossings % 2) == 1
    return inside if np.ndim(points) > 1 else inside[:1]


def polygon_distance(points: ArrayLike, polygon: ArrayLike) -> FloatArray:
    """Signed distance (m) from points to a polygon: negative inside, positive outside.

    ``points`` (P, 2); returns (P,).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    v = np.asarray(polygon, dtype=float)
    a = v[None, :, :]
    b = next_vertices(v)[None, :, :]
    d = point_segment_distance(p[:, None, :], a, b).min(axis=1)
    inside = points_in_polygon(p, v)
    return np.where(inside, -d, d)


def circle_polygon_intersect(center: ArrayLike, radius: float, polygon: ArrayLike) -> bool:
    """Exact test: does the closed disk (center, radius) meet the closed polygon?

    True when the centre is inside the polygon or closer than ``radius`` to any edge
    (this covers contact with edges and with corners alike).
    """
    return bool(polygon_distance(np.asarray(center, dtype=float)[None, :], polygon)[0] <= radius)


def circles_intersect(c1: ArrayLike, r1: float, c2: ArrayLike, r2: float) -> bool:
    """Exact test: do two closed disks meet? ``|c1 - c2| <= r1 + r2``."""
    d = np.asarray(c1, dtype=float) - np.asarray(c2, dtype=float)
    return bool(math.hypot(d[0], d[1]) <= r1 + r2)


def polygon_area(polygon: ArrayLike) -> float:
    """Signed area (m^2) by the shoelace formula; positive for counter-clockwise vertices."""
    v = np.asarray(polygon, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def polygon_simplicity_problem(polygon: ArrayLike) -> str | None:
    """Why a closed polygon is not simple, or None when it is (docs/reliability.md, "Polygons").

    A simple polygon's boundary meets itself only where consecutive edges share their vertex.
    Rejected: two vertices in a row at the same point (a zero-length edge), edges that cross,
    a pinch (the boundary touching itself at a vertex, e.g. a repeated vertex), and collinear
    edges that overlap (a spike that doubles back). Consecutive collinear vertices are fine.

    The test is GEOS's ``is_simple`` on the closed ring (shapely 2), a sweep in O(V log V):
    a 10,000-vertex polygon takes well under a millisecond (see BENCHMARKS.md).
    """
    import shapely

    v = np.asarray(polygon, dtype=float)
    edge = np.roll(v, -1, axis=0) - v
    zero = np.flatnonzero((edge[:, 0] == 0.0) & (edge[:, 1] == 0.0))
    if zero.size:
        k = int(zero[0])
        return (
            f"vertex {(k + 1) % len(v)} repeats vertex {k} at {v[k].tolist()} "
            "(zero-length edge; consecutive vertices must differ)"
        )
    ring = shapely.LinearRing(v)
    if shapely.is_simple(ring):
        return None
    reason = shapely.is_valid_reason(shapely.Polygon(v))
    where = reason[reason.index("[") :] if "[" in reason else ""
    where = " at [" + ", ".join(where.strip("[]").split()) + "]" if where else ""
    return (
        f"the boundary crosses or touches itself{where} (edges that cross, a pinch or repeated "
        "vertex, or collinear edges that overlap); a polygon must be simple"
    )


def segments_self_intersect(polygon: ArrayLike) -> bool:
    """True when the closed polygon is not simple (see :func:`polygon_simplicity_problem`)."""
    return polygon_simplicity_problem(polygon) is not None


def ray_segment_ranges(
    origins: FloatArray, directions: FloatArray, seg_a: FloatArray, seg_b: FloatArray, max_range: float
) -> FloatArray:
    """Distance along rays to the nearest segment, capped at ``max_range``.

    ``origins`` (N, 2), ``directions`` (N, S, 2) unit vectors, ``seg_a``/``seg_b`` (E, 2).
    Returns (N, S). Solves ``o + t d = a + s (b - a)`` for t >= 0, s in [0, 1].
    """
    n, s_count = directions.shape[0], directions.shape[1]
    if seg_a.shape[0] == 0:
        return np.full((n, s_count), max_range)
    e = seg_b - seg_a  # (E, 2)
    d = directions[:, :, None, :]  # (N, S, 1, 2)
    w = seg_a[None, None, :, :] - origins[:, None, None, :]  # (N, 1, E, 2)
    denom = d[..., 0] * e[None, None, :, 1] - d[..., 1] * e[None, None, :, 0]  # (N, S, E)
    parallel = np.abs(denom) < 1e-12
    safe = np.where(parallel, 1.0, denom)
    t = (w[..., 0] * e[None, None, :, 1] - w[..., 1] * e[None, None, :, 0]) / safe
    u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / safe
    hit = ~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    ranges = np.where(hit, t, np.inf).min(axis=2)
    return np.minimum(ranges, max_range)


def cpa(rel_position: ArrayLike, rel_velocity: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Closest point of approach of a target relative to own ship (docs/design.md §6).

    With ``p_r = p_t - p_o`` and ``v_r = v_t - v_o`` (..., 2):
    ``TCPA = -(p_r . v_r) / |v_r|^2`` (s; 0 when |v_r| is ~0) and ``DCPA = |p_r + v_r TCPA|`` (m).
    TCPA is negative once the CPA has passed.
    """
    p = np.asarray(rel_position, dtype=float)
    v = np.asarray(rel_velocity, dtype=float)
    px, py = p[..., 0], p[..., 1]
    vx, vy = v[..., 0], v[..., 1]
    vv = vx * vx + vy * vy  # per coordinate: the dot products of the vector form, same numbers
    moving = vv > 1e-12
    tcpa = np.where(moving, -(px * vx + py * vy) / np.where(moving, vv, 1.0), 0.0)
    qx = px + vx * tcpa
    qy = py + vy * tcpa
    dcpa = np.sqrt(qx * qx + qy * qy)
    return tcpa, dcpa
