"""Constant-strength source panels (docs/design.md §4.4): their velocity and potential kernels
and the panelled union boundary of the obstacles. The theory (field terms, the panel-length
rule) is in the docstring of :mod:`marine_cas_env.cas.potential_field`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas.field_params import FieldParams
from marine_cas_env.cas.panel_kernels import INV_2PI, TINY_R2
from marine_cas_env.cas.panel_kernels import panel_terms as _panel_terms
from marine_cas_env.cas.polygon_ops import (
    clean_polygon,
    ray_hits,
    union_pieces,
    unit_and_left,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]



def panel_velocity(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Velocity (P, N, 2) induced at points (P, 2) by unit-strength source panels A (N, 2) -> B.

    ``v_panel(p) = (1 / 2 pi) [ln(|p - A| / |p - B|) t + beta n_L]`` (docs/design.md §4.4). On the panel
    itself the normal part jumps by 1 (+1/2 on the left, -1/2 on the right).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    t, n_left, _ = unit_and_left(a, b)
    log_ratio, beta = _panel_terms(p, a, b)
    return INV_2PI * (log_ratio[..., None] * t[None] + beta[..., None] * n_left[None])


def panel_potential(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Potential (P, N) of unit-strength source panels: ``(1 / 2 pi) int_0^L ln|p - s| dl``.

    Closed form ``(1 / 2 pi) [(L - xi) ln|p - B| + xi ln|p - A| - L + eta beta]`` with
    ``xi = (p - A) . t`` and ``eta = (p - A) . n_L``; its gradient is :func:`panel_velocity`.
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    t, n_left, length = unit_and_left(a, b)
    return INV_2PI * panel_potential_terms(p, a, b, t, n_left, length)


def panel_potential_terms(
    p: FloatArray, a: FloatArray, b: FloatArray, t: FloatArray, n_left: FloatArray, length: FloatArray
) -> FloatArray:
    ax = p[:, 0:1] - a[:, 0]
    ay = p[:, 1:2] - a[:, 1]
    bx = p[:, 0:1] - b[:, 0]
    by = p[:, 1:2] - b[:, 1]
    xi = ax * t[:, 0] + ay * t[:, 1]
    eta = ax * n_left[:, 0] + ay * n_left[:, 1]
    ln_a = 0.5 * np.log(np.maximum(ax * ax + ay * ay, TINY_R2))
    ln_b = 0.5 * np.log(np.maximum(bx * bx + by * by, TINY_R2))
    beta = np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
    return (length - xi) * ln_b + xi * ln_a - length + eta * beta


@dataclass(frozen=True)
class Panels:
    """Straight source panels of all obstacles (N of them).

    Attributes:
        start, end: end points ``A`` and ``B`` (N, 2).
        control: control points ``c`` (panel midpoints) (N, 2).
        tangent: unit tangents ``t = (B - A) / L`` (N, 2).
        normal: outward unit normals ``n`` (N, 2) (``+n_L`` or ``-n_L`` by orientation).
        length: ``L`` (N,).
        obstacle: index of the obstacle each panel belongs to (N,).
    """

    start: FloatArray
    end: FloatArray
    control: FloatArray
    tangent: FloatArray
    normal: FloatArray
    length: FloatArray
    obstacle: IntArray

    @property
    def count(self) -> int:
        """Number of panels N."""
        return int(self.length.shape[0])

    @property
    def left_normal(self) -> FloatArray:
        """``n_L = (-t_y, t_x)`` (N, 2)."""
        return np.column_stack([-self.tangent[:, 1], self.tangent[:, 0]])


def panels_from(a: FloatArray, b: FloatArray, normal: FloatArray, owner: IntArray) -> Panels:
    t, _, length = unit_and_left(a, b)
    return Panels(
        start=a,
        end=b,
        control=0.5 * (a + b),
        tangent=t,
        normal=normal,
        length=length,
        obstacle=owner,
    )


def check_panel_count(n: int, params: FieldParams) -> None:
    if n > params.max_panels:
        raise ValueError(
            f"obstacles need more than max_panels={params.max_panels} panels; "
            "coarsen them or raise FieldParams.max_panels"
        )


def build_panels(obstacles: Sequence[ArrayLike], params: FieldParams | None = None) -> Panels:
    """Split obstacle polygons (list of (V, 2), either orientation) into source panels.

    Pieces of the union boundary (see the module docstring) are first divided into equal
    panels no longer than ``max_panel_length``; then every panel longer than
    ``thickness_factor`` times its local size (the shorter of the inward thickness and the
    outward gap, measured by rays along the normal from its midpoint, floored at
    ``min_panel_length``) is split, locally, until none is (this grades the panels towards
    thin parts and narrow wedges). :class:`HarmonicField` refines further at panel joints where
    the solved field leaks (see there).
    """
    params = FieldParams() if params is None else params
    polys = [clean_polygon(o) for o in obstacles]
    if not polys:
        empty = np.zeros((0, 2))
        return Panels(empty, empty, empty, empty, empty, np.zeros(0), np.zeros(0, dtype=np.int64))
    a, b, n, o = union_pieces(polys)
    length = np.hypot(*(b - a).T)
    counts = np.maximum(1, np.ceil(length / params.max_panel_length - 1e-9)).astype(np.int64)
    check_panel_count(int(counts.sum()), params)
    a, b, n, o = subdivide_panels(a, b, n, o, counts)
    floor = params.min_panel_length
    for _ in range(16):
        mid = 0.5 * (a + b)
        size = np.minimum(ray_hits(mid, -n, a, b), ray_hits(mid, n, a, b)) * params.thickness_factor
        length = np.hypot(*(b - a).T)
        target = np.maximum(size, floor)
        split = (length > target * (1.0 + 1e-9)) & (length > floor * (1.0 + 1e-9))
        if not split.any():
            break
        counts = np.ones(len(a), dtype=np.int64)
        counts[split] = np.minimum(np.ceil(length[split] / target[split] - 1e-9), 8).astype(np.int64)
        counts = np.maximum(counts, 1)
        check_panel_count(int(counts.sum()), params)
        a, b, n, o = subdivide_panels(a, b, n, o, counts)
    return panels_from(a, b, n, o)


def subdivide_panels(
    pa: FloatArray, pb: FloatArray, pn: FloatArray, po: IntArray, counts: IntArray
) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """Split segment k into ``counts[k]`` equal parts (end points kept exactly)."""
    piece = np.repeat(np.arange(len(pa)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    j = np.arange(int(counts.sum())) - np.repeat(first, counts)
    frac0 = (j / counts[piece])[:, None]
    frac1 = ((j + 1) / counts[piece])[:, None]
    d = pb[piece] - pa[piece]
    a = np.where(frac0 <= 0.0, pa[piece], pa[piece] + frac0 * d)
    b = np.where(frac1 >= 1.0, pb[piece], pa[piece] + frac1 * d)
    return a, b, pn[piece], po[piece]
