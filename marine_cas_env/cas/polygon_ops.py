"""Polygon operations for the field (docs/design.md §4.4): cleaning, edges, segment crossings,
the union boundary of overlapping obstacles, rays, and obstacle preparation (polygons inflated
by a margin, the disk swept along a vessel's predicted track) as simple polygons.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import (
    point_segment_distance,
    points_in_polygon,
    polygon_area,
    polygon_distance,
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


def _offset_raw(loop: FloatArray, margin: float, arc_step: float) -> FloatArray:
    """Raw outward offset curve of a closed loop traversed with the outside on its right.

    Edges are shifted by ``margin`` along their right normals; convex corners (left turns,
    and U-turns) get circumscribed arcs (chords tangent to the radius-``margin`` circle, so the
    result contains the true offset); concave corners get the mitre point when it lies on both
    shifted edges, otherwise a detour through the vertex that the clean-up removes.
    """
    e = np.roll(loop, -1, axis=0) - loop
    lengths = np.hypot(e[:, 0], e[:, 1])
    t = e / lengths[:, None]
    n_out = np.column_stack([t[:, 1], -t[:, 0]])
    pts: list[FloatArray] = []
    for i in range(len(loop)):
        tp, tn = t[i - 1], t[i]
        npv, nn = n_out[i - 1], n_out[i]
        v = loop[i]
        cross = tp[0] * tn[1] - tp[1] * tn[0]
        dot = tp[0] * tn[0] + tp[1] * tn[1]
        tau = math.atan2(cross, dot)
        if dot < 0.0 and abs(cross) <= 1e-12:
            tau = math.pi
        if tau > 1e-9:
            k = max(1, int(math.ceil(tau / arc_step - 1e-9)))
            delta = tau / k
            theta0 = math.atan2(npv[1], npv[0])
            ang = theta0 + (np.arange(k) + 0.5) * delta
            r = margin / math.cos(0.5 * delta)
            pts.append((v + margin * npv)[None])
            pts.append(v + r * np.column_stack([np.cos(ang), np.sin(ang)]))
            pts.append((v + margin * nn)[None])
        elif tau < -1e-9:
            reach = margin * math.tan(min(-0.5 * tau, 0.5 * math.pi - 1e-9))
            if reach <= 0.5 * min(lengths[i - 1], lengths[i]):
                pts.append((v + margin * (npv + nn) / (1.0 + float(npv @ nn)))[None])
            else:
                pts.append(np.vstack([v + margin * npv, v, v + margin * nn]))
        else:
            pts.append((v + margin * nn)[None])
    return np.vstack(pts)


def _clean_offset(
    curve: FloatArray, core_distance: Callable[[FloatArray], FloatArray], margin: float
) -> FloatArray:
    """Outer boundary of ``{x : core_distance(x) <= margin}`` from a raw offset curve.

    The curve's edges are cut at its self-crossings; pieces whose outer side (right) is closer
    than ``margin`` to the core are inside the region and dropped; the rest are chained into
    loops and the largest one is returned counter-clockwise (enclosed holes are filled: this
    only ever adds area).
    """
    curve = clean_polygon(curve)
    a = curve
    b = np.roll(curve, -1, axis=0)
    n_e = len(a)
    s, _, hit = segment_intersections(a, b, a, b)
    idx = np.arange(n_e)
    adjacent = (np.abs(idx[:, None] - idx[None, :]) <= 1) | (np.abs(idx[:, None] - idx[None, :]) == n_e - 1)
    hit &= ~adjacent
    scale = float(np.ptp(curve, axis=0).max()) + margin + 1.0
    delta = 1e-7 * scale
    pa_list, pb_list = [], []
    for i in range(n_e):
        cuts = np.sort(s[i, hit[i]])
        knots = np.concatenate([[0.0], cuts, [1.0]])
        knots = knots[np.concatenate([[True], np.diff(knots) > 1e-12])]
        knots[-1] = 1.0
        pts = a[i] + knots[:, None] * (b[i] - a[i])
        pts[-1] = b[i]
        pa_list.append(pts[:-1])
        pb_list.append(pts[1:])
    pa = np.concatenate(pa_list)
    pb = np.concatenate(pb_list)
    d = pb - pa
    seg_len = np.hypot(d[:, 0], d[:, 1])
    ok = seg_len > 1e-12 * scale
    pa, pb, d, seg_len = pa[ok], pb[ok], d[ok], seg_len[ok]
    right = np.column_stack([d[:, 1], -d[:, 0]]) / seg_len[:, None]
    probe = 0.5 * (pa + pb) + delta * right
    keep = core_distance(probe) > margin + 0.5 * delta
    if not hit.any() and keep.all():
        return _ccw(curve)
    pa, pb = pa[keep], pb[keep]
    if len(pa) < 3:
        return convex_hull_points(curve)
    tol = 1e-6 * scale
    # Prune dead ends (spurs left by near-tangent contacts): pieces without successor or
    # predecessor cannot be on a closed boundary.
    links = (
        np.hypot(pa[None, :, 0] - pb[:, None, 0], pa[None, :, 1] - pb[:, None, 1]) < tol
    )  # end k -> start j
    np.fill_diagonal(links, False)
    alive = np.ones(len(pa), dtype=bool)
    while True:
        ok = alive & (links[:, alive].any(axis=1)) & (links[alive, :].any(axis=0))
        if np.array_equal(ok, alive):
            break
        alive = ok
    pa, pb = pa[alive], pb[alive]
    if len(pa) < 3:
        return convex_hull_points(curve)
    used = np.zeros(len(pa), dtype=bool)
    loops: list[tuple[FloatArray, bool]] = []
    for first in range(len(pa)):
        if used[first]:
            continue
        used[first] = True
        chain = [pa[first]]
        cur = first
        for _ in range(len(pa)):
            gap = np.hypot(*(pa - pb[cur]).T)
            cand = np.flatnonzero((gap < tol) & ~used)
            if len(cand) == 0:
                break
            if len(cand) > 1:
                din = pb[cur] - pa[cur]
                dout = pb[cand] - pa[cand]
                turn = np.arctan2(din[0] * dout[:, 1] - din[1] * dout[:, 0], dout @ din)
                cand = cand[np.argsort(turn)]
            cur = int(cand[0])
            used[cur] = True
            chain.append(pa[cur])
        if len(chain) >= 3:
            closes = bool(np.hypot(*(pb[cur] - chain[0])) < tol)
            loops.append((np.array(chain), closes))
    closed = [lp for lp, ok in loops if ok]
    if not closed:
        return convex_hull_points(curve)  # degenerate arrangement: fall back to a safe superset
    best = max(closed, key=lambda lp: abs(polygon_area(lp)))
    return _ccw(clean_polygon(best))


def convex_hull_points(points: FloatArray) -> FloatArray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of points (P, 2)."""
    pts = np.unique(points, axis=0)
    if len(pts) < 3:
        return pts

    def half(seq: FloatArray) -> list[FloatArray]:
        out: list[FloatArray] = []
        for p in seq:
            while len(out) >= 2:
                o, a = out[-2], out[-1]
                if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) > 0.0:
                    break
                out.pop()
            out.append(p)
        return out

    lower = half(pts)
    upper = half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _ccw(poly: FloatArray) -> FloatArray:
    return poly if polygon_area(poly) > 0.0 else poly[::-1].copy()


def inflate_polygon(vertices: ArrayLike, margin: float, arc_step: float = math.pi / 8.0) -> FloatArray:
    """Outward offset of a simple polygon (convex or not, either orientation) by ``margin`` (m).

    Returns counter-clockwise vertices (V', 2) of a polygon that contains every point within
    ``margin`` of the input: edges shifted outward by ``margin``; convex corners rounded by
    arcs of radius ``margin`` sampled every ``arc_step`` rad as chords tangent to the circle
    (so at most ``margin / cos(arc_step / 2)`` out); concave corners joined by mitres (the
    shifted edges' intersection). Where the margin exceeds a feature (a cavity narrower than
    ``2 margin``, a concave corner between short edges), the self-crossings of the offset curve
    are cut and the parts inside the region removed; a cavity whose mouth closes is filled.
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
    raw = _offset_raw(poly, margin, arc_step)

    def core(x: FloatArray) -> FloatArray:
        return np.maximum(polygon_distance(x, poly), 0.0)

    return _clean_offset(raw, core, margin)


def swept_disk_polygon(points: ArrayLike, radius: float, arc_step: float = math.pi / 8.0) -> FloatArray:
    """Region swept by a disk of ``radius`` moving along a polyline (K, 2), as one simple polygon.

    The static virtual obstacle of docs/design.md §4.4: pass the obstacle's predicted positions over
    ``[t_i, t_f]`` and ``radius = eps``. The polyline is traversed forth and back and offset
    like :func:`inflate_polygon`: a "stadium" for a straight track, semicircular caps at the
    ends, arcs on the outside and mitres on the inside of bends; on a tight turn (turn radius
    below ``radius``) or a track crossing itself the inner offset folds and is cut away.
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
    raw = _offset_raw(loop, radius, arc_step)
    seg_a = pts[:-1]
    seg_b = pts[1:]

    def core(x: FloatArray) -> FloatArray:
        return point_segment_distance(x[:, None, :], seg_a[None], seg_b[None]).min(axis=1)

    return _clean_offset(raw, core, radius)
