"""Windowed closest-point projections of many craft onto their paths at once.

:func:`project_many` gives, for craft ``i`` with path ``paths[i]``, position ``points[i]`` and
parameter hint ``hints[i]``, the values of ``paths[i].project(points[i], s_hint=hints[i],
window=window)`` as arrays, bit for bit. The sampled paths (polylines: formation paths) are
projected together: each craft's window of segments (:meth:`SampledPath.project`) is copied
into one padded (F, W) table, the per-segment closest points are computed for all rows in one
pass, and the winning segment's values follow in plain floats, as in the lone method. Paths of
other kinds (the nominal :class:`~marine_cas_env.guidance.path.WaypointPath` of lines and arcs)
are projected one by one.

The per-segment arithmetic is element-wise, padding segments are excluded with an infinite
distance, and the first minimum wins, so the result does not depend on which other craft share
the call: the env projects its own craft this way and the vector env all its envs' craft.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.guidance.path import Path, SampledPath, _finite_xy

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Projections:
    """Per-craft projection values, each (F,): see :class:`~marine_cas_env.guidance.path.PathProjection`."""

    s: FloatArray
    heading: FloatArray
    cross_track: FloatArray
    curvature: FloatArray
    speed_factor: FloatArray

    def rows(self, lo: int, hi: int) -> Projections:
        """The projections of craft ``lo .. hi - 1`` (views)."""
        return Projections(
            self.s[lo:hi], self.heading[lo:hi], self.cross_track[lo:hi], self.curvature[lo:hi], self.speed_factor[lo:hi]
        )


def project_many(paths: Sequence[Path], points: FloatArray, hints: FloatArray, window: float) -> Projections:
    """``paths[i].project(points[i], s_hint=hints[i], window=window)`` for every i, as arrays.

    Args:
        paths: the path of each craft (F).
        points: (F, 2) craft positions (m).
        hints: (F,) path-parameter hints (the craft's previous gamma).
        window: half-width of the search window in path parameter (m), >= 0.
    """
    f = len(paths)
    s = np.empty(f)
    heading = np.empty(f)
    cross = np.empty(f)
    curvature = np.empty(f)
    speed_factor = np.empty(f)
    sampled: list[tuple[int, SampledPath, float, float, float, float, int, int]] = []
    for i, path in enumerate(paths):
        if type(path) is not SampledPath:
            proj = path.project(points[i], s_hint=float(hints[i]), window=window)
            s[i], heading[i], cross[i] = proj.s, proj.heading, proj.cross_track
            curvature[i], speed_factor[i] = proj.curvature, proj.speed_factor
            continue
        px, py = _finite_xy(points[i])
        lo, hi = path._window(float(hints[i]), window)
        n = path._n
        s_list = path._s_list
        i0 = min(max(bisect.bisect_right(s_list, lo) - 1, 0), n - 1)
        i1 = min(max(bisect.bisect_left(s_list, hi), i0 + 1), n)
        sampled.append((i, path, px, py, lo, hi, i0, i1))
    if sampled:
        _project_sampled(sampled, s, heading, cross, curvature, speed_factor)
    return Projections(s, heading, cross, curvature, speed_factor)


def _project_sampled(
    queries: list[tuple[int, SampledPath, float, float, float, float, int, int]],
    s: FloatArray,
    heading: FloatArray,
    cross: FloatArray,
    curvature: FloatArray,
    speed_factor: FloatArray,
) -> None:
    """:meth:`SampledPath.project` of every query, the segment search batched (see the module docstring)."""
    rows = len(queries)
    width = max(i1 - i0 for *_, i0, i1 in queries)
    ax = np.zeros((rows, width))
    ay = np.zeros((rows, width))
    sx = np.zeros((rows, width))
    sy = np.zeros((rows, width))
    inv_l2 = np.zeros((rows, width))
    px = np.empty(rows)
    py = np.empty(rows)
    t_lo = np.empty(rows)
    t_hi = np.empty(rows)
    count = np.empty(rows, dtype=np.intp)
    for r, (_, path, x, y, lo, hi, i0, i1) in enumerate(queries):
        w = i1 - i0
        ax[r, :w] = path._ax[i0:i1]
        ay[r, :w] = path._ay[i0:i1]
        sx[r, :w] = path._dx[i0:i1]
        sy[r, :w] = path._dy[i0:i1]
        inv_l2[r, :w] = path._inv_l2[i0:i1]
        px[r] = x
        py[r] = y
        t_lo[r] = (lo - path._s_list[i0]) / path._ds_list[i0]
        t_hi[r] = (hi - path._s_list[i1 - 1]) / path._ds_list[i1 - 1]
        count[r] = w
    dx = px[:, None] - ax
    dy = py[:, None] - ay
    t = (dx * sx + dy * sy) * inv_l2
    np.clip(t, 0.0, 1.0, out=t)
    every = np.arange(rows)
    first = t[:, 0]
    np.maximum(first, t_lo, out=first)  # the window's first segment starts at lo
    last = count - 1
    t[every, last] = np.minimum(t[every, last], t_hi)  # ... and its last one ends at hi
    ex = dx - t * sx
    ey = dy - t * sy
    d2 = ex * ex + ey * ey
    d2[np.arange(width)[None, :] >= count[:, None]] = np.inf
    best = d2.argmin(axis=1)
    t_best = t[every, best].tolist()
    for r, (i, path, x, y, _, _, i0, _) in enumerate(queries):
        k = i0 + int(best[r])
        tk = t_best[r]
        n = path._n
        qx = path._ax_list[k] + tk * path._dx_list[k]
        qy = path._ay_list[k] + tk * path._dy_list[k]
        s[i] = path._s_list[k] + tk * path._ds_list[k]
        curvature[i] = path._kv_list[k] + tk * (path._kv_list[k + 1] - path._kv_list[k])
        kh = k + 1 if (tk >= 1.0 and k < n - 1) else k  # right-continuous heading at a vertex
        cross[i] = -path._sin_list[kh] * (x - qx) + path._cos_list[kh] * (y - qy)
        heading[i] = path._psi_list[kh]
        speed_factor[i] = path._h_list[kh]
