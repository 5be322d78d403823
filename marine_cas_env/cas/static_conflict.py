"""Collision prediction against known static polygons (islands, piers, buoys).

The TVDW of :mod:`marine_cas_env.cas.prediction` treats obstacles as disks moving by model (1).
A static polygon is the nearly-static case of docs/design.md §4.2 with a polygonal shape: the own plan's
predicted positions ``P_v(t)``, ``t in W = [t0, t0 + delta]``, collide with polygon ``S`` when

    dist(P_v(t), S) < R_vh + m          (m: safety margin)

for some sample. The conflict interval starts at the first such sample ``t_i`` and, the
obstacle being static, ends at ``t_f = t0 + delta`` (docs/design.md §4.2's rule). A polygon never moves
out of the way, so no speed profile clears it: ``Delta_t_ob`` is reported as at least
``threshold`` (default the paper's 15 s) even when the conflict first shows near the end of the
window, and :func:`~marine_cas_env.cas.prediction.choose_action` picks path re-planning. ``gamma_i`` and
``gamma_f`` are the first and last own path parameters inside the margin. The result is a
:class:`~marine_cas_env.cas.prediction.ConflictPrediction` whose ``track_id`` is
:func:`static_track_id` of the polygon's id (negative, so it never clashes with radar ids).
"""

from __future__ import annotations

import bisect
import math
import weakref
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.cas.prediction import (
    DEFAULT_THRESHOLD,
    ConflictPrediction,
    OwnPlan,
    PredictionParams,
    window_length,
)
from marine_cas_env.core.geometry import point_segment_distance, polygon_distance
from marine_cas_env.guidance.path import Path, SampledPath

FloatArray = NDArray[np.float64]


_CIRCLES: dict[int, tuple[FloatArray, FloatArray, float]] = {}
"""Bounding circles by ``id`` of the vertex array (the array kept, to check the identity)."""


def bounding_circle(vertices: FloatArray) -> tuple[FloatArray, float]:
    """Centre ``c`` (the vertex mean) and radius ``max_k |v_k - c|`` (m) of a polygon, cached.

    The env's polygons are the same read-only arrays from step to step, so their circle is
    computed once; a writeable array (which could change in place) is never cached.
    """
    hit = _CIRCLES.get(id(vertices))
    if hit is not None and hit[0] is vertices:
        return hit[1], hit[2]
    centre = vertices.mean(axis=0)
    reach = float(np.sqrt(((vertices - centre) ** 2).sum(axis=1).max()))
    if vertices.flags.writeable:
        return centre, reach
    if len(_CIRCLES) > 1024:
        _CIRCLES.clear()
    _CIRCLES[id(vertices)] = (vertices, centre, reach)
    return centre, reach


CLEARANCE_SLACK = 1e-6
"""Metres taken off the segment lower bound against rounding (coordinates of ``1e4`` m round at
``~1e-12`` m): the shortcut of :func:`_plan_clear_of` is exact with a wide margin."""


SHORT_PATH = 32
"""Polylines with at most this many vertices are bounded segment by segment, without a table."""


class _SegmentClearance:
    """Per polyline: its vertex parameters as a list, and per bounding circle ``(c, R)`` the
    range-minimum table of ``m_k = dist(c, [x_k, x_{k+1}]) - R`` over its segments ``k``.

    ``levels[j][k] = min(m_k, ..., m_{k + 2^j - 1})`` (a sparse table), so the minimum over any
    segment range ``[lo, hi]`` is ``min(levels[j][lo], levels[j][hi - 2^j + 1])`` with
    ``2^j <= hi - lo + 1 < 2^{j+1}``: two look-ups, whatever the length of the range.
    """

    __slots__ = ("s", "xy", "tables")

    def __init__(self, path: SampledPath) -> None:
        self.s: list[float] = path.s_values.tolist()
        self.xy = path.points
        self.tables: dict[tuple[float, float, float], list[list[float]]] = {}

    def levels(self, centre: FloatArray, reach: float) -> list[list[float]]:
        key = (float(centre[0]), float(centre[1]), float(reach))
        hit = self.tables.get(key)
        if hit is None:
            m = point_segment_distance(centre, self.xy[:-1], self.xy[1:]) - reach
            hit = [m.tolist()]
            n_seg = len(m)
            width = 1
            while 2 * width <= n_seg:
                m = np.minimum(m[:-width], m[width:])
                hit.append(m.tolist())
                width *= 2
            if len(self.tables) > 64:
                self.tables.clear()
            self.tables[key] = hit
        return hit


_CLEARANCES: weakref.WeakKeyDictionary[Path, _SegmentClearance] = weakref.WeakKeyDictionary()


def _plan_clear_of(
    polygons: Mapping[int, FloatArray], plan: OwnPlan, delta: float, time_step: float, eps: float
) -> bool:
    """Whether no sample of ``plan`` over the window can come within ``eps`` of any polygon's
    bounding circle (then :func:`predict_static_conflicts` with ``collisions_only`` returns
    nothing), shown without sampling the plan (docs/architecture.md §5).

    On a polyline (:class:`~marine_cas_env.guidance.path.SampledPath`), ``P_v(tau) =
    p(gamma(tau)) + offset e^{-tau / T}`` with ``p(gamma)`` on the segments spanning
    ``[gamma(0), gamma(delta + time_step)]`` and the offset term no longer than ``|offset|``, so
    ``|P_v - c| - R >= min_k (dist(c, segment_k) - R) - |offset|``. False (no conclusion) for
    any other path.
    """
    path = plan.path
    if type(path) is not SampledPath:  # a subclass could sample differently
        return False
    margin = eps + math.hypot(plan.offset[0], plan.offset[1]) + CLEARANCE_SLACK
    reach_g = plan.gamma0 + plan.gamma_rate * (delta + time_step)
    if len(path.points) <= SHORT_PATH:
        # A short polyline (the craft's actual-motion line): every segment, no table to build.
        xy = path.points
        for vertices in polygons.values():
            centre, reach = bounding_circle(vertices)
            if float((point_segment_distance(centre, xy[:-1], xy[1:]) - reach).min()) < margin:
                return False
        return True
    table = _CLEARANCES.get(path)
    if table is None:
        table = _CLEARANCES[path] = _SegmentClearance(path)
    s = table.s
    length = s[-1]
    g_lo = min(max(plan.gamma0, 0.0), length)
    g_hi = min(max(reach_g, 0.0), length)
    # Segment k spans [s_k, s_{k+1}]; one more segment each side against ties.
    lo = max(bisect.bisect_right(s, g_lo) - 2, 0)
    hi = min(bisect.bisect_left(s, g_hi), len(s) - 2)
    j = (hi - lo + 1).bit_length() - 1
    for vertices in polygons.values():
        centre, reach = bounding_circle(vertices)
        level = table.levels(centre, reach)[j]
        if level[lo] < margin or level[hi - (1 << j) + 1] < margin:
            return False
    return True


def static_track_id(obstacle_id: int) -> int:
    """Track id used for static polygon ``obstacle_id``: ``-(obstacle_id + 1)``."""
    return -(int(obstacle_id) + 1)


def predict_static_conflicts(
    polygons: Mapping[int, FloatArray],
    plan: OwnPlan,
    t0: float,
    own_speed: float,
    own_radius: float,
    max_deceleration: float,
    params: PredictionParams | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    collisions_only: bool = False,
) -> list[ConflictPrediction]:
    """Predictions of the own plan against each known polygon (id -> (V, 2) vertices).

    With ``collisions_only`` only the polygons with a predicted collision get a prediction
    (those are the same objects as without it): a decision acts on collisions alone, and most
    polygons are shown clear by their bounding circle, with no exact distance or prediction
    object to build.
    """
    if not polygons:
        return []
    params = params or PredictionParams()
    delta = window_length(own_speed, max_deceleration, params.zeta)
    eps = own_radius + params.safety_margin
    if collisions_only and _plan_clear_of(polygons, plan, delta, params.time_step, eps):
        return []  # every polygon would be shown clear by its bounding circle below
    taus = np.arange(0.0, delta + 1e-9, params.time_step)
    times = t0 + taus
    # = plan.gamma_at(taus): clip(gamma0 + rate tau, 0, L) (gamma0 >= 0, so no -0.0 to keep)
    gammas = np.minimum(np.maximum(plan.gamma0 + plan.gamma_rate * taus, 0.0), plan.path.length)
    own = plan.path.point(gammas)  # = plan.positions(taus)
    off = plan.offset_at(taus)
    if off is not None:
        own = own + np.stack([off.real, off.imag], axis=-1)
    out: list[ConflictPrediction] = []
    for oid, vertices in polygons.items():
        centre, reach = bounding_circle(vertices)
        sq = own - centre
        sq *= sq
        d = np.sqrt(sq[:, 0] + sq[:, 1]) - reach  # a lower bound of the distance ...
        if np.minimum.reduce(d) < eps:
            if collisions_only:
                # Samples whose lower bound is at least eps (+ slack) cannot collide: the exact
                # distance of the others first, and of all only for a collision
                # (docs/architecture.md §5; the distance of a point is its own row).
                close = d < eps + CLEARANCE_SLACK
                if not np.logical_or.reduce(polygon_distance(own[close], vertices) < eps):
                    continue
            d = polygon_distance(own, vertices)  # ... replaced by the exact one only when it matters
        elif collisions_only:
            continue
        k = int(d.argmin())
        common = {
            "track_id": static_track_id(oid),
            "eps": eps,
            "t0": t0,
            "delta": delta,
            "times": times,
            "own_positions": own,
            "obstacle_positions": own[k : k + 1].repeat(len(taus), axis=0),
            "distances": d,
            "min_distance": float(d[k]),
            "t_min": float(times[k]),
            "nearly_static": True,
        }
        inside = d < eps
        if not np.logical_or.reduce(inside):
            if not collisions_only:
                out.append(ConflictPrediction(collision=False, **common))
            continue
        idx = np.flatnonzero(inside)
        t_i = float(times[idx[0]])
        t_f = float(t0 + delta)
        out.append(
            ConflictPrediction(
                collision=True,
                t_collision=t_i,
                t_i=t_i,
                t_f=t_f,
                delta_t_ob=max(t_f - t_i, threshold),
                gamma_i=float(gammas[idx[0]]),
                gamma_f=float(gammas[idx[-1]]),
                **common,
            )
        )
    return out
