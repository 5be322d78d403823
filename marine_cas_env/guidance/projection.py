"""Windowed closest-point projections of many craft onto their paths at once.

:func:`project_many` gives, for craft ``i`` with path ``paths[i]``, position ``points[i]`` and
parameter hint ``hints[i]``, the values of ``paths[i].project(points[i], s_hint=hints[i],
window=window)`` as arrays, bit for bit. The sampled paths (polylines: formation paths) are
projected together: each craft's window of segments (:meth:`SampledPath.project`) is one
slice of its path's cached segment table, copied into one padded (F, W) array; the per-segment
closest points and the winning segment's values are computed for all rows in one pass. Paths of
other kinds (the nominal :class:`~marine_cas_env.guidance.path.WaypointPath` of lines and arcs)
are projected one by one.

The per-segment arithmetic is element-wise, padding segments are excluded with an infinite
distance, and the first minimum wins, so the result does not depend on which other craft share
the call: the env projects its own craft this way and the vector env all its envs' craft.
"""

from __future__ import annotations

import weakref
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
    if f <= ONE_BY_ONE:
        return _project_each(paths, points, hints, window)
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
        lo, hi, i0, i1 = path._window_segments(float(hints[i]), window)
        sampled.append((i, path, px, py, lo, hi, i0, i1))
    if sampled:
        _project_sampled(sampled, s, heading, cross, curvature, speed_factor)
    return Projections(s, heading, cross, curvature, speed_factor)


_FIELDS = ("ax", "ay", "dx", "dy", "inv_l2", "s", "ds", "kv", "psi", "cos", "sin", "h")
_AX, _AY, _DX, _DY, _INV, _S, _DS, _KV, _PSI, _COS, _SIN, _H = range(len(_FIELDS))
_TABLES: weakref.WeakKeyDictionary[SampledPath, FloatArray] = weakref.WeakKeyDictionary()


def _segment_table(path: SampledPath) -> FloatArray:
    """(12, n + 1) per-segment values of a sampled path, one row per :data:`_FIELDS` entry.

    Column k holds segment k's start ``x_k``, direction ``D_k``, ``1 / l_k^2``, ``s_k``,
    ``ds_k``, vertex curvature ``kappa_k``, heading ``psi_k`` with its cosine and sine, and
    ``h_k`` (the values :meth:`SampledPath.project` reads); the extra last column carries
    ``s`` and ``kappa`` of the end vertex (and zeros elsewhere). Built once per path (cached
    while the path lives), so a craft's search window is one slice of it.
    """
    table = _TABLES.get(path)
    if table is None:
        n = path._n
        table = np.zeros((len(_FIELDS), n + 1))
        table[_AX, :n] = path._ax
        table[_AY, :n] = path._ay
        table[_DX, :n] = path._dx
        table[_DY, :n] = path._dy
        table[_INV, :n] = path._inv_l2
        table[_S] = path._s_list[: n + 1]
        table[_DS, :n] = path._ds_list[:n]
        table[_KV] = path._kv_list[: n + 1]
        table[_PSI, :n] = path._psi_list[:n]
        table[_COS, :n] = path._cos_list[:n]
        table[_SIN, :n] = path._sin_list[:n]
        table[_H, :n] = path._h_list[:n]
        table.flags.writeable = False
        _TABLES[path] = table
    return table


ONE_BY_ONE = 4
"""Up to this many craft (a lone env's team) the projections are made one by one: the batched
pass has a fixed cost of a few dozen array operations that only pays off for more craft."""


def _project_each(paths: Sequence[Path], points: FloatArray, hints: FloatArray, window: float) -> Projections:
    """:func:`project_many` as one :meth:`Path.project` call per craft."""
    out = [p.project(points[i], s_hint=float(hints[i]), window=window) for i, p in enumerate(paths)]
    return Projections(
        np.array([q.s for q in out]),
        np.array([q.heading for q in out]),
        np.array([q.cross_track for q in out]),
        np.array([q.curvature for q in out]),
        np.array([q.speed_factor for q in out]),
    )


def _project_sampled(
    queries: list[tuple[int, SampledPath, float, float, float, float, int, int]],
    s: FloatArray,
    heading: FloatArray,
    cross: FloatArray,
    curvature: FloatArray,
    speed_factor: FloatArray,
) -> None:
    """:meth:`SampledPath.project` of every query, batched (see the module docstring).

    Each query's window of segments ``i0 .. i1 - 1`` (plus the next column, for the end
    vertex and the right-continuous heading) is one slice of its path's segment table; the
    rest is array arithmetic with the same operations, in the same order, as the lone method.
    """
    rows = len(queries)
    width = max(i1 - i0 for *_, i0, i1 in queries)
    win = np.zeros((len(_FIELDS), rows, width + 1))
    px = np.empty(rows)
    py = np.empty(rows)
    lo = np.empty(rows)
    hi = np.empty(rows)
    count = np.empty(rows, dtype=np.intp)
    last_segment = np.empty(rows, dtype=np.intp)  # n - 1 - i0: the path's last segment, window-relative
    target = np.empty(rows, dtype=np.intp)
    for r, (i, path, x, y, w_lo, w_hi, i0, i1) in enumerate(queries):
        win[:, r, : i1 - i0 + 1] = _segment_table(path)[:, i0 : i1 + 1]
        px[r] = x
        py[r] = y
        lo[r] = w_lo
        hi[r] = w_hi
        count[r] = i1 - i0
        last_segment[r] = path._n - 1 - i0
        target[r] = i
    every = np.arange(rows)
    last = count - 1
    seg = win[:, :, :width]
    t_lo = (lo - seg[_S, :, 0]) / seg[_DS, :, 0]
    t_hi = (hi - seg[_S][every, last]) / seg[_DS][every, last]
    dx = px[:, None] - seg[_AX]
    dy = py[:, None] - seg[_AY]
    sx = seg[_DX]
    sy = seg[_DY]
    t = (dx * sx + dy * sy) * seg[_INV]
    np.clip(t, 0.0, 1.0, out=t)
    first = t[:, 0]
    np.maximum(first, t_lo, out=first)  # the window's first segment starts at lo
    t[every, last] = np.minimum(t[every, last], t_hi)  # ... and its last one ends at hi
    ex = dx - t * sx
    ey = dy - t * sy
    d2 = ex * ex + ey * ey
    d2[np.arange(width)[None, :] >= count[:, None]] = np.inf
    j = d2.argmin(axis=1)  # window-relative segment k - i0
    tk = t[every, j]
    qx = win[_AX][every, j] + tk * win[_DX][every, j]
    qy = win[_AY][every, j] + tk * win[_DY][every, j]
    kv = win[_KV][every, j]
    jh = np.where((tk >= 1.0) & (j < last_segment), j + 1, j)  # right-continuous heading at a vertex
    s[target] = win[_S][every, j] + tk * win[_DS][every, j]
    curvature[target] = kv + tk * (win[_KV][every, j + 1] - kv)
    cross[target] = -win[_SIN][every, jh] * (px - qx) + win[_COS][every, jh] * (py - qy)
    heading[target] = win[_PSI][every, jh]
    speed_factor[target] = win[_H][every, jh]


def project_points(
    path: SampledPath, points: FloatArray, s_hint: float | None, window: float | None
) -> tuple[FloatArray, FloatArray]:
    """``s`` and ``distance`` of ``path.project(q, s_hint=s_hint, window=window)`` for every row
    ``q`` of ``points`` (P, 2), as two (P,) arrays, bit for bit.

    All the points share the search window, so its segments ``i0 .. i1 - 1`` are one slice of
    the path's segment table, and the per-segment arithmetic of :meth:`SampledPath.project`
    runs on a (P, W) table with the same operations in the same order (element-wise; the first
    minimum wins). Used by the rejoin scan of a re-plan, which projects a streamline's points.

    Raises:
        ValueError: ``points`` not (P, 2) or not finite; a bad hint or window (as ``project``).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (P, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    if len(pts) == 0:
        return np.empty(0), np.empty(0)
    lo, hi, i0, i1 = path._window_segments(s_hint, window)
    s_list = path._s_list
    seg = _segment_table(path)[:, i0:i1]
    dx = pts[:, 0:1] - seg[_AX]
    dy = pts[:, 1:2] - seg[_AY]
    sx = seg[_DX]
    sy = seg[_DY]
    t = (dx * sx + dy * sy) * seg[_INV]
    np.clip(t, 0.0, 1.0, out=t)
    t_lo = (lo - s_list[i0]) / path._ds_list[i0]
    first = t[:, 0]
    np.maximum(first, t_lo, out=first)  # the window's first segment starts at lo
    t_hi = (hi - s_list[i1 - 1]) / path._ds_list[i1 - 1]
    last = t[:, -1]
    np.minimum(last, t_hi, out=last)  # ... and its last one ends at hi
    ex = dx - t * sx
    ey = dy - t * sy
    d2 = ex * ex + ey * ey
    j = d2.argmin(axis=1)
    rows = np.arange(len(pts))
    tk = t[rows, j]
    s = seg[_S, j] + tk * seg[_DS, j]
    return s, np.sqrt(d2[rows, j])
