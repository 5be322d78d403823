"""Polygon operations for the field (docs/design.md §4.4): cleaning, edges, segment crossings,
the union boundary of overlapping obstacles, rays, and obstacle preparation (polygons inflated
by a margin, the disk swept along a vessel's predicted track) as simple polygons.

The offsets and the convex hull run on shapely 2 (GEOS); the union boundary of overlapping
obstacles stays hand-written because it also returns which obstacle each boundary piece comes
from, which the panel method needs (docs/architecture.md §4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import (
    points_in_polygon,
    polygon_area,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def unit_and_left(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    t = d / length[:, None]
    n_left = np.column_stack([-t[:, 1], t[:, 0]])
    return t, n_left, length


def clean_polygon(vertices: ArrayLike, scale_tol: float = 1e-12) -> FloatArray:
    """Vertices (V, 2) without repeated consecutive points (nor a repeated closing point)."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
        raise ValueError("a polygon must be a finite (V, 2) array")
    scale = max(1.0, float(np.abs(v).max(initial=0.0)))
    d = next_vertices(v) - v
    return v[np.hypot(d[:, 0], d[:, 1]) > scale_tol * scale]


def next_vertices(v: FloatArray) -> FloatArray:
    """``v[i + 1]`` with wrap-around (a cheaper ``np.roll(v, -1, axis=0)``)."""
    return np.concatenate([v[1:], v[:1]]) if len(v) else v


def polygon_edges(poly: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Edge starts, ends and outward unit normals of a simple polygon of either orientation."""
    area = polygon_area(poly)
    if len(poly) < 3 or abs(area) <= 1e-12 * max(1.0, float(np.ptp(poly, axis=0).max()) ** 2):
        raise ValueError("an obstacle polygon needs at least 3 vertices and a non-zero area")
    a = poly
    b = next_vertices(poly)
    t, n_left, _ = unit_and_left(a, b)
    normal = -n_left if area > 0.0 else n_left  # CCW: outward is the right-hand normal
    return a, b, normal


def segment_intersections(
    a1: FloatArray, b1: FloatArray, a2: FloatArray, b2: FloatArray
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Parameters (s, u) (E1, E2) of proper crossings a1 + s (b1 - a1) = a2 + u (b2 - a2)."""
    d1 = b1 - a1
    d2 = b2 - a2
    denom = d1[:, None, 0] * d2[None, :, 1] - d1[:, None, 1] * d2[None, :, 0]
    w0 = a2[None, :, 0] - a1[:, None, 0]
    w1 = a2[None, :, 1] - a1[:, None, 1]
    parallel = np.abs(denom) <= 1e-14 * (
        np.hypot(d1[:, 0], d1[:, 1])[:, None] * np.hypot(d2[:, 0], d2[:, 1])[None, :]
    )
    safe = np.where(parallel, 1.0, denom)
    s = (w0 * d2[None, :, 1] - w1 * d2[None, :, 0]) / safe
    u = (w0 * d1[:, None, 1] - w1 * d1[:, None, 0]) / safe
    eps = 1e-12
    hit = ~parallel & (s > eps) & (s < 1.0 - eps) & (u > -eps) & (u < 1.0 + eps)
    return s, u, hit


def union_pieces(polys: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """Boundary pieces (start, end, outward normal, owner) of the union of the polygons."""
    starts, ends, normals, owners = [], [], [], []
    for k, poly in enumerate(polys):
        a, b, n = polygon_edges(poly)
        starts.append(a)
        ends.append(b)
        normals.append(n)
        owners.append(np.full(len(a), k, dtype=np.int64))
    a = np.concatenate(starts)
    b = np.concatenate(ends)
    n = np.concatenate(normals)
    owner = np.concatenate(owners)
    if len(polys) == 1:
        return a, b, n, owner
    lo = np.array([p.min(axis=0) for p in polys])
    hi = np.array([p.max(axis=0) for p in polys])
    touching = np.all((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :]), axis=2)
    np.fill_diagonal(touching, False)
    if not touching.any():
        return a, b, n, owner
    # Cut edges where they cross edges of other obstacles.
    s, _, hit = segment_intersections(a, b, a, b)
    hit &= owner[:, None] != owner[None, :]
    scale = float(np.ptp(np.concatenate([a, b]), axis=0).max()) + 1.0
    delta = 1e-8 * scale
    cut_rows = hit.any(axis=1)
    pa, pb, pn, po = [a[~cut_rows]], [b[~cut_rows]], [n[~cut_rows]], [owner[~cut_rows]]
    for i in np.flatnonzero(cut_rows):
        cuts = np.sort(s[i, hit[i]])
        knots = np.concatenate([[0.0], cuts, [1.0]])
        knots = knots[np.concatenate([[True], np.diff(knots) > 1e-12])]
        if knots[-1] < 1.0:
            knots[-1] = 1.0
        d = b[i] - a[i]
        pts = a[i] + knots[:, None] * d
        pa.append(pts[:-1])
        pb.append(pts[1:])
        pn.append(np.repeat(n[i][None], len(pts) - 1, axis=0))
        po.append(np.full(len(pts) - 1, owner[i], dtype=np.int64))
    a = np.concatenate(pa)
    b = np.concatenate(pb)
    n = np.concatenate(pn)
    owner = np.concatenate(po)
    mid = 0.5 * (a + b)
    keep = np.ones(len(a), dtype=bool)
    for k, poly in enumerate(polys):
        if not touching[k].any():
            continue
        others = owner != k
        relevant = others & touching[k][owner]
        if not relevant.any():
            continue
        idx = np.flatnonzero(relevant)
        out_side = points_in_polygon(mid[idx] + delta * n[idx], poly)
        in_side = points_in_polygon(mid[idx] - delta * n[idx], poly)
        # Outer side covered by obstacle k: not on the union's boundary.
        keep[idx[out_side]] = False
        # Coincident same-side piece of a lower-numbered obstacle: keep that one only.
        dup = in_side & ~out_side & (owner[idx] > k)
        keep[idx[dup]] = False
    length = np.hypot(*(b - a).T)
    keep &= length > 1e-9 * scale
    return a[keep], b[keep], n[keep], owner[keep]


def ray_hits(origins: FloatArray, dirs: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance (N,) along each ray i to the nearest segment j != i (inf if none)."""
    e = b - a
    denom = dirs[:, None, 0] * e[None, :, 1] - dirs[:, None, 1] * e[None, :, 0]
    w0 = a[None, :, 0] - origins[:, None, 0]
    w1 = a[None, :, 1] - origins[:, None, 1]
    parallel = np.abs(denom) < 1e-14
    safe = np.where(parallel, 1.0, denom)
    t = (w0 * e[None, :, 1] - w1 * e[None, :, 0]) / safe
    u = (w0 * dirs[:, None, 1] - w1 * dirs[:, None, 0]) / safe
    ok = ~parallel & (t > 1e-9) & (u >= 0.0) & (u <= 1.0)
    np.fill_diagonal(ok, False)
    return np.where(ok, t, np.inf).min(axis=1, initial=np.inf)


def segments_cross(p: FloatArray, q: FloatArray, ea: FloatArray, eb: FloatArray) -> NDArray[np.bool_]:
    """True (S,) where segment p -> q (S, 2) meets an edge ea -> eb (E, 2) (touching counts)."""
    if len(ea) == 0 or len(p) == 0:
        return np.zeros(len(p), dtype=bool)
    dx = (q[:, 0] - p[:, 0])[:, None]
    dy = (q[:, 1] - p[:, 1])[:, None]
    ex = (eb[:, 0] - ea[:, 0])[None, :]
    ey = (eb[:, 1] - ea[:, 1])[None, :]
    pax = ea[None, :, 0] - p[:, 0:1]
    pay = ea[None, :, 1] - p[:, 1:2]
    pbx = eb[None, :, 0] - p[:, 0:1]
    pby = eb[None, :, 1] - p[:, 1:2]
    o1 = dx * pay - dy * pax
    o2 = dx * pby - dy * pbx
    o3 = ex * (-pay) - ey * (-pax)  # cross(e, p - ea)
    o4 = ex * (q[:, 1:2] - ea[None, :, 1]) - ey * (q[:, 0:1] - ea[None, :, 0])
    hit = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0) & ~((o1 == 0.0) & (o2 == 0.0))
    return hit.any(axis=1)


def _offset_pieces(loop: FloatArray, margin: float, arc_step: float) -> NDArray[np.object_]:
    """The pieces whose union, with the core, is the outward offset region of a closed loop.

    The loop is traversed with the outside on its right. Every edge contributes the rectangle
    between it and its copy shifted by ``margin`` along its right normal; every convex corner
    (a left turn, or a U-turn) of turn angle ``tau`` contributes the fan from the vertex over
    ``k = ceil(tau / arc_step)`` chords tangent to the radius-``margin`` circle (vertices at
    radius ``margin / cos(tau / 2k)``, so the fan contains the circular sector). Concave corners
    need nothing: the two rectangles overlap there and their union ends at the mitre point.
    Returns shapely polygons (GEOS geometries).
    """
    import shapely

    nxt = next_vertices(loop)
    t, _, _ = unit_and_left(loop, nxt)
    n_out = np.column_stack([t[:, 1], -t[:, 0]])
    rectangles = shapely.polygons(np.stack([loop, nxt, nxt + margin * n_out, loop + margin * n_out], axis=1))
    t_prev = np.concatenate([t[-1:], t[:-1]])
    n_prev = np.concatenate([n_out[-1:], n_out[:-1]])
    cross = t_prev[:, 0] * t[:, 1] - t_prev[:, 1] * t[:, 0]
    dot = np.einsum("ij,ij->i", t_prev, t)
    tau = np.where((dot < 0.0) & (np.abs(cross) <= 1e-12), math.pi, np.arctan2(cross, dot))
    convex = np.flatnonzero(tau > 1e-9)
    if len(convex) == 0:
        return rectangles
    k = np.maximum(1, np.ceil(tau[convex] / arc_step - 1e-9).astype(int))
    delta = tau[convex] / k
    # Fans of fewer chords repeat their last arc vertex, so all have the same length.
    j = np.minimum(np.arange(int(k.max()))[None, :], (k - 1)[:, None])
    ang = np.arctan2(n_prev[convex, 1], n_prev[convex, 0])[:, None] + (j + 0.5) * delta[:, None]
    radius = margin / np.cos(0.5 * delta)
    v = loop[convex]
    arc = v[:, None, :] + radius[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    fans = np.concatenate(
        [v[:, None], (v + margin * n_prev[convex])[:, None], arc, (v + margin * n_out[convex])[:, None]], axis=1
    )
    return np.concatenate([rectangles, shapely.polygons(fans)])


def _offset_region(loop: FloatArray, margin: float, arc_step: float, core: FloatArray | None) -> FloatArray:
    """Outer boundary of the union of ``core`` (a polygon, or None) and :func:`_offset_pieces`.

    Holes are filled (this only ever adds area), and of several parts (which a union of
    connected pieces never gives) the largest is kept. The union is GEOS's (shapely 2), which
    keeps the input vertices as they are and adds the crossings of the pieces. The result is
    counter-clockwise and starts at the vertex nearest the first convex-corner tangent point
    (the start the hand-written offset of earlier versions had).
    """
    import shapely

    pieces = _offset_pieces(loop, margin, arc_step)
    if core is not None:
        pieces = np.concatenate([[shapely.Polygon(core)], pieces])
    region = shapely.union_all(pieces)
    if region.geom_type == "MultiPolygon":
        region = max(region.geoms, key=lambda g: g.area)
    ring = _ccw(clean_polygon(shapely.get_coordinates(region.exterior)[:-1]))
    t, _, _ = unit_and_left(loop[-1:], loop[:1])
    anchor = loop[0] + margin * np.array([t[0, 1], -t[0, 0]])
    start = int(np.argmin(np.hypot(ring[:, 0] - anchor[0], ring[:, 1] - anchor[1])))
    return np.concatenate([ring[start:], ring[:start]])


def convex_hull_points(points: FloatArray) -> FloatArray:
    """Counter-clockwise convex hull (V, 2) of points (P, 2), without a repeated closing point
    (GEOS's hull, shapely 2); fewer than 3 distinct points are returned as they are."""
    import shapely

    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) < 3:
        return pts
    hull = shapely.convex_hull(shapely.multipoints(pts))
    if hull.geom_type != "Polygon":  # collinear points: the two extremes
        return shapely.get_coordinates(hull)
    return _ccw(shapely.get_coordinates(hull.exterior)[:-1])


def _ccw(poly: FloatArray) -> FloatArray:
    return poly if polygon_area(poly) > 0.0 else poly[::-1].copy()


def inflate_polygon(vertices: ArrayLike, margin: float, arc_step: float = math.pi / 8.0) -> FloatArray:
    """Outward offset of a simple polygon (convex or not, either orientation) by ``margin`` (m).

    Returns counter-clockwise vertices (V', 2) of a polygon that contains every point within
    ``margin`` of the input: edges shifted outward by ``margin``; convex corners rounded by
    arcs of radius ``margin`` sampled every ``arc_step`` rad as chords tangent to the circle
    (so at most ``margin / cos(arc_step / 2)`` out); concave corners joined by mitres (the
    shifted edges' intersection). The region is the union of the polygon, one rectangle per
    edge and one fan per convex corner (:func:`_offset_pieces`), computed by GEOS (shapely 2),
    so a margin that exceeds a feature (a cavity narrower than ``2 margin``, a concave corner
    between short edges) needs no special case; a cavity whose mouth closes is filled.
    ``margin = 0`` returns the polygon (counter-clockwise). Typical margin: ``R_vh`` + a safety
    margin for static obstacles.
    """
    poly = clean_polygon(vertices)
    if not math.isfinite(margin) or margin < 0.0:
        raise ValueError("margin must be finite and >= 0")
    if not 0.0 < arc_step <= math.pi / 2.0:
        raise ValueError("arc_step must lie in (0, pi/2]")
    polygon_edges(poly)  # validates
    poly = _ccw(poly)
    if margin == 0.0:
        return poly.copy()
    return _offset_region(poly, margin, arc_step, poly)


def swept_disk_polygon(points: ArrayLike, radius: float, arc_step: float = math.pi / 8.0) -> FloatArray:
    """Region swept by a disk of ``radius`` moving along a polyline (K, 2), as one simple polygon.

    The static virtual obstacle of docs/design.md §4.4: pass the obstacle's predicted positions over
    ``[t_i, t_f]`` and ``radius = eps``. The polyline is traversed forth and back and offset
    like :func:`inflate_polygon` (the union of a rectangle on each side of every segment and
    the fans of the convex corners): a "stadium" for a straight track, semicircular caps at the
    ends, arcs on the outside and mitres on the inside of bends; a tight turn (turn radius
    below ``radius``) or a track crossing itself needs no special case, and enclosed holes are
    filled.
    Returns counter-clockwise vertices that contain the swept region (chords are tangent to
    the circles). One point gives a circumscribed circle polygon.
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise ValueError("points must be a finite (K, 2) array with K >= 1")
    if not math.isfinite(radius) or radius <= 0.0:
        raise ValueError("radius must be finite and > 0")
    if not 0.0 < arc_step <= math.pi / 2.0:
        raise ValueError("arc_step must lie in (0, pi/2]")
    scale = max(1.0, float(np.abs(pts).max()))
    step = np.hypot(*np.diff(pts, axis=0).T)
    pts = pts[np.concatenate([[True], step > 1e-12 * scale])]
    if len(pts) == 1:
        k = max(3, int(math.ceil(2.0 * math.pi / arc_step - 1e-9)))
        ang = (np.arange(k) + 0.5) * (2.0 * math.pi / k)
        r = radius / math.cos(math.pi / k)
        return pts[0] + r * np.column_stack([np.cos(ang), np.sin(ang)])
    loop = np.vstack([pts, pts[-2:0:-1]])
    return _offset_region(loop, radius, arc_step, None)
