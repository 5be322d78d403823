"""Geometric kernels of constant-strength source panels, and their reuse across panel refinements.

For points ``p`` (P, 2) and panels from ``A`` to ``B`` (N, 2 each), the panel method of
:mod:`marine_cas_env.cas.potential_field` needs two (P, N) tables::

    log_ratio = ln(|p - A| / |p - B|) = (1/2) ln(|p - A|^2 / |p - B|^2)
    beta      = atan2((p - A) x (p - B), (p - A) . (p - B))   (signed angle the panel subtends, rad)

(squared distances floored at ``1e-300`` m^2 before the log). Every entry depends only on its
point and its panel, so after a refinement that halves some panels and leaves the others
exactly as they were (:func:`~marine_cas_env.cas.panels.subdivide_panels` keeps the end
points of an unsplit panel bit for bit), the entries of unchanged points against unchanged
panels are the old ones: :func:`panel_terms_reusing` copies them and computes only the rows of
new points and the columns of new panels. The result is bit-identical to :func:`panel_terms`
of the whole table (the same element-wise operations on the same numbers), at a fraction of its
cost: the log and atan2 of the full (P, N) table dominate the leak refinement of a field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

TINY_R2 = 1e-300
"""Floor on squared distances (m^2) before logs and divisions."""

INV_2PI = 1.0 / (2.0 * math.pi)
"""``1 / (2 pi)``, the factor of every 2-D source and sink term."""


def panel_terms(points: FloatArray, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``ln(|p - A| / |p - B|)`` and ``beta`` for points (P, 2) and panels (N, 2): two (P, N).

    With ``(ax, ay) = p - A`` and ``(bx, by) = p - B``: ``log_ratio = 0.5 ln(max(ax^2 + ay^2,
    tiny) / max(bx^2 + by^2, tiny))`` and ``beta = atan2(ax by - ay bx, ax bx + ay by)``. The
    tables can be large (a few thousand probes by a few hundred panels), so the operations
    write into a few work arrays instead of allocating one temporary each (same operations,
    same order: the same numbers).
    """
    px = points[:, 0:1]
    py = points[:, 1:2]
    ax = px - a[:, 0]
    ay = py - a[:, 1]
    bx = px - b[:, 0]
    by = py - b[:, 1]
    log_ratio = ax * ax  # ra2 = max(ax^2 + ay^2, tiny)
    tmp = ay * ay
    log_ratio += tmp
    np.maximum(log_ratio, TINY_R2, out=log_ratio)
    rb2 = bx * bx
    np.multiply(by, by, out=tmp)
    rb2 += tmp
    np.maximum(rb2, TINY_R2, out=rb2)
    np.divide(log_ratio, rb2, out=log_ratio)  # 0.5 ln(ra2 / rb2)
    np.log(log_ratio, out=log_ratio)
    log_ratio *= 0.5
    beta = ax * by  # atan2(ax by - ay bx, ax bx + ay by)
    np.multiply(ay, bx, out=tmp)
    beta -= tmp
    np.multiply(ax, bx, out=ax)
    np.multiply(ay, by, out=ay)
    ax += ay
    np.arctan2(beta, ax, out=beta)
    return log_ratio, beta


def panel_terms_rows(
    px: float, py: float, ax0: FloatArray, ay0: FloatArray, bx0: FloatArray, by0: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """:func:`panel_terms` of the single point ``(px, py)``, panels given as coordinate rows.

    ``ax0, ay0, bx0, by0`` are the (1, N) contiguous rows ``A_x, A_y, B_x, B_y``; the result,
    two (1, N) tables, is bit-identical to ``panel_terms(np.array([[px, py]]), a, b)``.
    """
    ax = px - ax0
    ay = py - ay0
    bx = px - bx0
    by = py - by0
    ra2 = np.maximum(ax * ax + ay * ay, TINY_R2)
    rb2 = np.maximum(bx * bx + by * by, TINY_R2)
    log_ratio = 0.5 * np.log(ra2 / rb2)
    beta = np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
    return log_ratio, beta


@dataclass(frozen=True)
class PanelTerms:
    """The tables of :func:`panel_terms` for some points against all panels of a field.

    Attributes:
        log_ratio: ``ln(|p - A| / |p - B|)`` (P, N).
        beta: subtended angle (P, N), rad.
        rows: which rows hold computed entries (P,) bool; ``None``: all of them. The other rows
            are placeholders (finite, meaningless) for a caller that reads only these rows
            (:func:`panel_terms_reusing`'s ``needed``).
    """

    log_ratio: FloatArray
    beta: FloatArray
    rows: NDArray[np.bool_] | None = None


def panel_terms_reusing(
    points: FloatArray,
    a: FloatArray,
    b: FloatArray,
    previous: PanelTerms | None = None,
    row_source: IntArray | None = None,
    col_source: IntArray | None = None,
    needed: NDArray[np.bool_] | None = None,
) -> PanelTerms:
    """:func:`panel_terms` of ``points`` (P, 2) against panels ``a -> b`` (N, 2), reusing ``previous``.

    ``row_source[i]`` is the row of ``previous`` computed for exactly the point ``points[i]``
    (-1 for a new point), ``col_source[j]`` the column computed for exactly the panel
    ``(a[j], b[j])`` (-1 for a new panel). Entries with both sources are copied; the rows of
    new points and the columns of new panels are computed. Without ``previous`` (or sources)
    the whole table is computed.

    ``needed`` (P,) bool, optional: only these rows are wanted. The others are left as
    placeholders (zeros, or whatever was copied: finite numbers) and the result's ``rows`` says
    which rows are real; a row whose source in ``previous`` was a placeholder is computed anew.
    The full (P, N) shape is kept on purpose: the caller's BLAS products on the table give
    each row the same bits only at the same row position (docs/architecture.md §5).
    """
    if needed is not None and bool(needed.all()):
        needed = None
    if previous is None or row_source is None or col_source is None:
        return _fresh(points, a, b, needed)
    new_cols = np.flatnonzero(col_source < 0)
    stale = row_source < 0
    if previous.rows is not None:
        stale = stale | ~previous.rows[np.maximum(row_source, 0)]
    if needed is not None:
        stale &= needed
    new_rows = np.flatnonzero(stale)
    n_wanted = len(points) if needed is None else int(needed.sum())
    if len(new_rows) == n_wanted or len(new_cols) == len(a):
        return _fresh(points, a, b, needed)
    rows = np.maximum(row_source, 0)  # new rows are overwritten below
    cols = np.maximum(col_source, 0)
    log_ratio = previous.log_ratio.take(rows, axis=0).take(cols, axis=1)
    beta = previous.beta.take(rows, axis=0).take(cols, axis=1)
    if len(new_cols):
        if needed is None:
            lr, bt = panel_terms(points, a[new_cols], b[new_cols])
            log_ratio[:, new_cols] = lr
            beta[:, new_cols] = bt
        else:
            want = np.flatnonzero(needed)
            lr, bt = panel_terms(points[want], a[new_cols], b[new_cols])
            block = np.ix_(want, new_cols)
            log_ratio[block] = lr
            beta[block] = bt
    if len(new_rows):
        lr, bt = panel_terms(points[new_rows], a, b)
        log_ratio[new_rows] = lr
        beta[new_rows] = bt
    return PanelTerms(log_ratio, beta, needed)


def _fresh(points: FloatArray, a: FloatArray, b: FloatArray, needed: NDArray[np.bool_] | None) -> PanelTerms:
    """The whole table (``needed`` None), or only the ``needed`` rows with zeros elsewhere."""
    if needed is None:
        return PanelTerms(*panel_terms(points, a, b))
    want = np.flatnonzero(needed)
    log_ratio = np.zeros((len(points), len(a)))
    beta = np.zeros((len(points), len(a)))
    if len(want):
        lr, bt = panel_terms(points[want], a, b)
        log_ratio[want] = lr
        beta[want] = bt
    return PanelTerms(log_ratio, beta, needed)


def refined_sources(counts: IntArray) -> IntArray:
    """For a subdivision of panels into ``counts`` (N_old,) parts each: the old index of each
    new panel that is an unsplit old one (``counts == 1``), -1 for the pieces of split ones."""
    piece = np.repeat(np.arange(len(counts)), counts)
    return np.where(counts[piece] == 1, piece, -1)


__all__ = [
    "TINY_R2",
    "PanelTerms",
    "panel_terms",
    "panel_terms_reusing",
    "panel_terms_rows",
    "refined_sources",
]
