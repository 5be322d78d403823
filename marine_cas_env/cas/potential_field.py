"""Path re-planning with a harmonic potential field built by the panel method (docs/design.md §4.4, paper 4.1).

Sign convention (docs/design.md §4.4; the paper's signs are not consistent): the velocity field is the
gradient of the potential, ``v = grad(phi)``; streamlines climb ``phi`` to the goal.

Field terms, with ``p`` a point, ``p_g`` the goal and ``1 / (2 pi)`` written ``k``:

* goal sink, strength ``lambda_g < 0``::

      phi_g(p) = k lambda_g ln|p - p_g|,     v_g(p) = k lambda_g (p - p_g) / |p - p_g|^2

* optional uniform stream (default ``U = 0``)::

      phi_u(p) = V_inf . p,     V_inf = U (cos alpha, sin alpha)

* constant-strength source panels from ``A`` to ``B`` (length ``L``, unit tangent
  ``t = (B - A) / L``, left normal ``n_L = (-t_y, t_x)``), per unit strength::

      v_panel(p) = k [ ln(|p - A| / |p - B|) t + beta n_L ],
      beta = atan2((p - A) x (p - B), (p - A) . (p - B))      (signed angle the panel subtends)
      phi_panel(p) = k [ (L - xi) ln|p - B| + xi ln|p - A| - L + eta beta ],
      xi = (p - A) . t,  eta = (p - A) . n_L

  (the closed forms of ``k int_0^L (p - s) / |p - s|^2 dl`` and ``k int_0^L ln|p - s| dl``).

Boundary condition (paper eq. 7) at each control point ``c_i`` (panel midpoint, outward unit
normal ``n_i``), all panels of all obstacles in one system::

    sum_j A_ij lambda_j = V_i - (v_g(c_i) + V_inf) . n_i,
    A_ii = 1/2,  A_ij = v_panel_j(c_i) . n_i  (i != j).

Automatic ``V_i`` (after Fahimi 2009, as the paper does): all ``V_i = c``. ``lambda`` is affine in
``c``: one factorisation of ``A`` (one ``solve`` with several right-hand sides) gives
``A x_1 = 1``, ``A x_g = b_g`` and ``A x_u = b_u``
(``b_g = v_g(c_i) . n_i / lambda_g``, ``b_u = V_inf . n_i``), so::

    lambda = c x_1 - lambda_g x_g - x_u,
    S = sum_j lambda_j L_j = c s_1 - lambda_g s_g - s_u      (s_* = L . x_*),
    c = ((-lambda_g) (kappa - s_g) + s_u) / s_1              gives S = kappa (-lambda_g),

which meets the convergence condition (paper eq. 8) ``0 < S < -lambda_g`` for ``0 < kappa < 1``.
``c`` must stay positive (with ``V_i = 0`` the boundary is a streamline and paths graze or cross
thin obstacles). If ``c`` would fall below the floor ``c_min = f kappa (-lambda_g) / s_1``
(``f = min_normal_speed_fraction``), the sink is strengthened to the ``lambda_g`` that gives
``c = c_min``: ``-lambda_g = -s_u / (kappa (1 - f) - s_g)``. When ``kappa (1 - f) <= s_g`` no sink
strength helps: the goal is enclosed by obstacles (``s_g ~ 1`` for a goal inside a polygon),
and the field refuses to build.

Panels. The union boundary of the obstacles is split into panels no longer than
``max_panel_length``; then, locally, every panel longer than ``thickness_factor`` times the
local size of the body is split again, the size being the shorter of two rays cast from the
panel midpoint along the normal: inwards (the body's thickness) and outwards (the gap to the
next boundary, e.g. across a U cavity or to a nearby obstacle), floored at
``min_panel_length``. A 0.2 m thick plate therefore gets 0.2 m panels. Outward normals come from
each polygon's signed area, so either vertex orientation works. Overlapping obstacles: edges
are cut where they cross other obstacles' edges and the pieces whose outer side lies inside
another obstacle are dropped, so the panels describe the boundary of the union (coincident
same-side pieces are kept once; a polygon inside another contributes nothing).

Leak refinement. Constant-strength panels induce ``(lambda_1 t_1 - lambda_2 t_2) ln(1/r) / (2 pi)``
next to a joint; where that points into the body (concave corners where ``lambda > 0``, convex
ones where ``lambda < 0``, typically on the side facing a close goal) the flow enters the body
over a stretch proportional to the panel length, although ``v . n = V_i`` holds at every
control point. After each solve the normal speed is probed along every panel and the panels
whose inflow stretch exceeds ``leak_tolerance`` are halved (``leak_refinements`` rounds).

Streamlines integrate ``dp/ds = v(p) / |v(p)|`` (unit speed in arc length ``s``) with the
midpoint (RK2) rule at a fixed step, halved locally (down to ``min_step_fraction``) where the
direction turns more than ``max_turn_per_step`` within a step or the step would cross an
obstacle edge, then resample the result by arc length.

What the method guarantees: ``phi`` is harmonic outside the obstacles, so it has no local
maximum except the goal, and condition (8) makes the far field a net sink: every streamline
ends at the goal unless it runs into a stagnation point (a saddle of ``phi``, met only from a
set of starts of measure zero, e.g. the dividing streamline in front of an obstacle); those are
detected (vanishing speed or a reversing direction) and the point is pushed to starboard. A
start inside a U's cavity flows out of the mouth and round to the goal, because the cavity
walls are sources (``V_i > 0``) and the only sink is outside. The discrete field meets
``V_i > 0`` exactly at the control points only: the panel-length rule and the leak refinement
keep the walls repelling elsewhere except in stretches shorter than ``leak_tolerance`` next to
joints, and the integrator never crosses an obstacle edge: a streamline that heads into such a
stretch (only starts hugging the wall next to a corner do) stops with ``reached=False`` and
reason ``"blocked: ..."``, which the local planner reports as a fallback.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas import dense
from marine_cas_env.cas.panel_kernels import PanelTerms, panel_terms_reusing, refined_sources
from marine_cas_env.cas.panel_kernels import panel_terms as _panel_terms
from marine_cas_env.core.geometry import (
    point_segment_distance,
    points_in_polygon,
    polygon_area,
    polygon_distance,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

INV_2PI = 1.0 / (2.0 * math.pi)
_TINY_R2 = 1e-300  # floor on squared distances before logs and divisions
_CHUNK = 4096  # points per block in field evaluation (bounds the (P, N) temporaries)

__all__ = [
    "FieldParams",
    "HarmonicField",
    "LocalPlan",
    "Panels",
    "Streamline",
    "build_panels",
    "fig5_scene",
    "inflate_polygon",
    "panel_potential",
    "panel_velocity",
    "plan_local_path",
    "plot_field",
    "streamline",
    "streamlines",
    "swept_disk_polygon",
]


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldParams:
    """Parameters of the harmonic field, its streamlines and the local planner (SI units).

    Field:
        sink_strength: ``lambda_g`` (m^2/s), < 0. Only ratios matter to the path; it may be
            strengthened automatically (see the module docstring).
        kappa: target ratio ``sum lambda_j L_j / (-lambda_g)`` in (0, 1); docs/design.md §4.4: 0.2 to 0.5.
        stream_speed: ``U`` (m/s) >= 0 of the optional uniform stream; keep 0 or small.
        stream_angle: ``alpha`` (rad, CCW from +x); None points the stream from the start to
            the goal (the start must then be given to the field).
        max_panel_length: longest panel (m).
        min_panel_length: floor (m) on the panel length that the thickness rule may ask for.
        thickness_factor: panels are no longer than this times the local body thickness / gap.
        max_panels: refuse to build systems larger than this (ValueError).
        leak_refinements: rounds of halving the panels where the solved field flows into the
            obstacle between control points (near panel joints); 0 disables.
        leak_tolerance: inflow stretches (m) shorter than this are accepted.
        min_normal_speed_fraction: ``f``, floor on ``c`` as a fraction of
            ``kappa (-lambda_g) / s_1`` (its value for a far goal and no stream).

    Streamlines:
        step: integration step (m), about 0.5 m (docs/design.md §4.4); also the default resampling spacing.
        min_step_fraction: smallest local step as a fraction of ``step``.
        max_turn_per_step: direction change (rad) within one step above which it is halved.
        length_budget_factor, length_budget_margin: a streamline may be at most
            ``factor |goal - start| + margin`` (m) long before it is declared unreachable.
        goal_tolerance: the goal is reached within this distance (m); at least ``step``.
        stagnation_speed_fraction: ``|v|`` below this times the sink speed at the start,
            ``|lambda_g| / (2 pi |start - goal|)``, counts as stagnation.
        stagnation_perturbation: sideways push (m) off a stagnation point (to starboard).
        max_perturbations: pushes allowed per streamline before giving up.
        resample_spacing: arc-length spacing (m) of the returned points; None: ``step``.

    Local planner:
        goal_clearance: a rejoin goal must be at least this far (m) outside every obstacle;
            otherwise it is moved further along the path.
        goal_search_step: arc-length step (m) of that search along the path.
        start_clearance: a start inside an obstacle is moved this far (m) outside its nearest
            boundary before integrating.
    """

    sink_strength: float = -10.0
    kappa: float = 0.3
    stream_speed: float = 0.0
    stream_angle: float | None = None
    max_panel_length: float = 2.0
    min_panel_length: float = 0.05
    thickness_factor: float = 1.0
    max_panels: int = 1500
    leak_refinements: int = 6
    leak_tolerance: float = 0.1
    min_normal_speed_fraction: float = 0.05
    step: float = 0.5
    min_step_fraction: float = 1.0 / 16.0
    max_turn_per_step: float = math.radians(30.0)
    length_budget_factor: float = 3.0
    length_budget_margin: float = 10.0
    goal_tolerance: float = 1.0
    stagnation_speed_fraction: float = 1e-3
    stagnation_perturbation: float = 1.0
    max_perturbations: int = 3
    resample_spacing: float | None = None
    goal_clearance: float = 1.0
    goal_search_step: float = 0.5
    start_clearance: float = 0.5

    def __post_init__(self) -> None:
        def finite(name: str) -> float:
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"FieldParams.{name} must be finite, got {value!r}")
            return value

        if finite("sink_strength") >= 0.0:
            raise ValueError("FieldParams.sink_strength (lambda_g) must be < 0 (a sink)")
        if not 0.0 < finite("kappa") < 1.0:
            raise ValueError("FieldParams.kappa must lie in (0, 1) for condition (8)")
        if finite("stream_speed") < 0.0:
            raise ValueError("FieldParams.stream_speed (U) must be >= 0")
        if self.stream_angle is not None:
            finite("stream_angle")
        positive = (
            "max_panel_length",
            "min_panel_length",
            "thickness_factor",
            "step",
            "max_turn_per_step",
            "length_budget_factor",
            "goal_tolerance",
            "stagnation_perturbation",
            "goal_search_step",
            "start_clearance",
            "leak_tolerance",
        )
        for name in positive:
            if finite(name) <= 0.0:
                raise ValueError(f"FieldParams.{name} must be > 0")
        if self.min_panel_length > self.max_panel_length:
            raise ValueError("FieldParams.min_panel_length must not exceed max_panel_length")
        if not 0.0 < finite("min_step_fraction") <= 1.0:
            raise ValueError("FieldParams.min_step_fraction must lie in (0, 1]")
        if not 0.0 < finite("min_normal_speed_fraction") < 1.0:
            raise ValueError("FieldParams.min_normal_speed_fraction must lie in (0, 1)")
        if not 0.0 < finite("stagnation_speed_fraction") < 1.0:
            raise ValueError("FieldParams.stagnation_speed_fraction must lie in (0, 1)")
        for name in ("length_budget_margin", "goal_clearance"):
            if finite(name) < 0.0:
                raise ValueError(f"FieldParams.{name} must be >= 0")
        if self.max_turn_per_step >= math.pi:
            raise ValueError("FieldParams.max_turn_per_step must be < pi")
        for name, least in (("max_panels", 1), ("max_perturbations", 0), ("leak_refinements", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
                raise ValueError(f"FieldParams.{name} must be an integer >= {least}")
        if self.resample_spacing is not None and finite("resample_spacing") <= 0.0:
            raise ValueError("FieldParams.resample_spacing must be > 0 or None")

    @property
    def spacing(self) -> float:
        """Arc-length spacing (m) of returned paths."""
        return self.step if self.resample_spacing is None else float(self.resample_spacing)


# --------------------------------------------------------------------------------------------
# Panel kernels
# --------------------------------------------------------------------------------------------


def _unit_and_left(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    t = d / length[:, None]
    n_left = np.column_stack([-t[:, 1], t[:, 0]])
    return t, n_left, length


def panel_velocity(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Velocity (P, N, 2) induced at points (P, 2) by unit-strength source panels A (N, 2) -> B.

    ``v_panel(p) = (1 / 2 pi) [ln(|p - A| / |p - B|) t + beta n_L]`` (docs/design.md §4.4). On the panel
    itself the normal part jumps by 1 (+1/2 on the left, -1/2 on the right).
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    t, n_left, _ = _unit_and_left(a, b)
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
    t, n_left, length = _unit_and_left(a, b)
    return INV_2PI * _panel_potential_terms(p, a, b, t, n_left, length)


def _panel_potential_terms(
    p: FloatArray, a: FloatArray, b: FloatArray, t: FloatArray, n_left: FloatArray, length: FloatArray
) -> FloatArray:
    ax = p[:, 0:1] - a[:, 0]
    ay = p[:, 1:2] - a[:, 1]
    bx = p[:, 0:1] - b[:, 0]
    by = p[:, 1:2] - b[:, 1]
    xi = ax * t[:, 0] + ay * t[:, 1]
    eta = ax * n_left[:, 0] + ay * n_left[:, 1]
    ln_a = 0.5 * np.log(np.maximum(ax * ax + ay * ay, _TINY_R2))
    ln_b = 0.5 * np.log(np.maximum(bx * bx + by * by, _TINY_R2))
    beta = np.arctan2(ax * by - ay * bx, ax * bx + ay * by)
    return (length - xi) * ln_b + xi * ln_a - length + eta * beta


# --------------------------------------------------------------------------------------------
# Panels
# --------------------------------------------------------------------------------------------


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


def _clean_polygon(vertices: ArrayLike, scale_tol: float = 1e-12) -> FloatArray:
    """Vertices (V, 2) without repeated consecutive points (nor a repeated closing point)."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
        raise ValueError("a polygon must be a finite (V, 2) array")
    scale = max(1.0, float(np.abs(v).max(initial=0.0)))
    d = _next_vertices(v) - v
    return v[np.hypot(d[:, 0], d[:, 1]) > scale_tol * scale]


def _next_vertices(v: FloatArray) -> FloatArray:
    """``v[i + 1]`` with wrap-around (a cheaper ``np.roll(v, -1, axis=0)``)."""
    return np.concatenate([v[1:], v[:1]]) if len(v) else v


def _polygon_edges(poly: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Edge starts, ends and outward unit normals of a simple polygon of either orientation."""
    area = polygon_area(poly)
    if len(poly) < 3 or abs(area) <= 1e-12 * max(1.0, float(np.ptp(poly, axis=0).max()) ** 2):
        raise ValueError("an obstacle polygon needs at least 3 vertices and a non-zero area")
    a = poly
    b = _next_vertices(poly)
    t, n_left, _ = _unit_and_left(a, b)
    normal = -n_left if area > 0.0 else n_left  # CCW: outward is the right-hand normal
    return a, b, normal


def _segment_intersections(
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


def _union_pieces(polys: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
    """Boundary pieces (start, end, outward normal, owner) of the union of the polygons."""
    starts, ends, normals, owners = [], [], [], []
    for k, poly in enumerate(polys):
        a, b, n = _polygon_edges(poly)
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
    s, _, hit = _segment_intersections(a, b, a, b)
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


def _ray_hits(origins: FloatArray, dirs: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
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


def _panels_from(a: FloatArray, b: FloatArray, normal: FloatArray, owner: IntArray) -> Panels:
    t, _, length = _unit_and_left(a, b)
    return Panels(
        start=a,
        end=b,
        control=0.5 * (a + b),
        tangent=t,
        normal=normal,
        length=length,
        obstacle=owner,
    )


def _check_count(n: int, params: FieldParams) -> None:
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
    polys = [_clean_polygon(o) for o in obstacles]
    if not polys:
        empty = np.zeros((0, 2))
        return Panels(empty, empty, empty, empty, empty, np.zeros(0), np.zeros(0, dtype=np.int64))
    a, b, n, o = _union_pieces(polys)
    length = np.hypot(*(b - a).T)
    counts = np.maximum(1, np.ceil(length / params.max_panel_length - 1e-9)).astype(np.int64)
    _check_count(int(counts.sum()), params)
    a, b, n, o = _subdivide(a, b, n, o, counts)
    floor = params.min_panel_length
    for _ in range(16):
        mid = 0.5 * (a + b)
        size = np.minimum(_ray_hits(mid, -n, a, b), _ray_hits(mid, n, a, b)) * params.thickness_factor
        length = np.hypot(*(b - a).T)
        target = np.maximum(size, floor)
        split = (length > target * (1.0 + 1e-9)) & (length > floor * (1.0 + 1e-9))
        if not split.any():
            break
        counts = np.ones(len(a), dtype=np.int64)
        counts[split] = np.minimum(np.ceil(length[split] / target[split] - 1e-9), 8).astype(np.int64)
        counts = np.maximum(counts, 1)
        _check_count(int(counts.sum()), params)
        a, b, n, o = _subdivide(a, b, n, o, counts)
    return _panels_from(a, b, n, o)


def _subdivide(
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


# --------------------------------------------------------------------------------------------
# The field
# --------------------------------------------------------------------------------------------


class HarmonicField:
    """Harmonic field of a goal sink, an optional uniform stream and obstacle source panels.

    Build it from obstacle polygons (list of (V, 2), already inflated) and a goal (2,). The
    panel strengths solve the boundary condition (paper eq. 7) with automatic uniform
    ``V_i = c`` that sets ``sum lambda_j L_j = kappa (-lambda_g)`` (condition 8); see the module
    docstring for the equations.

    Attributes:
        obstacles: the polygons (float copies).
        goal: ``p_g`` (2,).
        params: the :class:`FieldParams`.
        panels: the :class:`Panels`.
        strengths: ``lambda_j`` (N,).
        sink_strength: the ``lambda_g`` used (maybe strengthened from ``params.sink_strength``).
        normal_speed: ``c``, the uniform ``V_i``.
        stream: ``V_inf`` (2,).

    Raises:
        ValueError: goal inside an obstacle or enclosed by obstacles, too many panels, a
            degenerate polygon, or a stream without angle nor start.
        RuntimeError: condition (8) fails after the solve (numerically singular system).
    """

    def __init__(
        self,
        obstacles: Sequence[ArrayLike],
        goal: ArrayLike,
        params: FieldParams | None = None,
        start: ArrayLike | None = None,
        panels: Panels | None = None,
    ) -> None:
        self.params = FieldParams() if params is None else params
        self.obstacles: tuple[FloatArray, ...] = tuple(_clean_polygon(o) for o in obstacles)
        self.goal = np.asarray(goal, dtype=float).reshape(2).copy()
        if not np.all(np.isfinite(self.goal)):
            raise ValueError("goal must be finite")
        self._box_lo = np.array([p.min(axis=0) for p in self.obstacles]).reshape(-1, 2)
        self._box_hi = np.array([p.max(axis=0) for p in self.obstacles]).reshape(-1, 2)
        in_box = np.all((self._box_lo <= self.goal) & (self.goal <= self._box_hi), axis=1)
        for k in np.flatnonzero(in_box):
            if polygon_distance(self.goal[None], self.obstacles[k])[0] <= 0.0:
                raise ValueError(f"goal {self.goal.tolist()} is inside obstacle {k}")
        self.panels = build_panels(self.obstacles, self.params) if panels is None else panels
        self.stream = self._stream_vector(start)
        if self.obstacles:
            self._edge_a = np.concatenate(self.obstacles)
            self._edge_b = np.concatenate([_next_vertices(p) for p in self.obstacles])
        else:
            self._edge_a = np.zeros((0, 2))
            self._edge_b = np.zeros((0, 2))
        self._solve()
        # Plain-float and row copies for the one-point evaluations of a single streamline.
        self.goal_xy = (float(self.goal[0]), float(self.goal[1]))
        self.stream_xy = (float(self.stream[0]), float(self.stream[1]))
        pan = self.panels
        self.panel_rows: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = (
            tuple(
                np.ascontiguousarray(c)[None, :]
                for c in (pan.start[:, 0], pan.start[:, 1], pan.end[:, 0], pan.end[:, 1])
            )  # type: ignore[assignment]
            if pan.count
            else None
        )

    def _stream_vector(self, start: ArrayLike | None) -> FloatArray:
        u = self.params.stream_speed
        if u == 0.0:
            return np.zeros(2)
        alpha = self.params.stream_angle
        if alpha is None:
            if start is None:
                raise ValueError("a uniform stream with stream_angle=None needs the start point")
            d = self.goal - np.asarray(start, dtype=float).reshape(2)
            alpha = math.atan2(d[1], d[0])
        return u * np.array([math.cos(alpha), math.sin(alpha)])

    def _solve(self) -> None:
        """Solve, then halve leaking panels and solve again (``leak_refinements`` rounds).

        The kernel tables of the control points and of the leak probes are carried from one
        round to the next: entries of unsplit panels against unsplit panels are reused
        (:func:`~marine_cas_env.cas.panel_kernels.panel_terms_reusing`, bit-identical).
        """
        source: IntArray | None = None  # old index of each panel, -1 for new ones
        controls: PanelTerms | None = None
        probes: PanelTerms | None = None
        for round_ in range(int(self.params.leak_refinements) + 1):
            controls = self._solve_once(controls, source)
            if round_ == self.params.leak_refinements or self.panels.count == 0:
                break
            split, probes = self._leaking_panels(probes, source)
            if not split.any() or self.panels.count + int(split.sum()) > self.params.max_panels:
                break
            pan = self.panels
            counts = np.where(split, 2, 1).astype(np.int64)
            self.panels = _panels_from(*_subdivide(pan.start, pan.end, pan.normal, pan.obstacle, counts))
            source = refined_sources(counts)

    def _leaking_panels(
        self, previous: PanelTerms | None = None, source: IntArray | None = None
    ) -> tuple[NDArray[np.bool_], PanelTerms]:
        """Panels whose outer side has inflow (``v . n <= 0``) over more than ``leak_tolerance``.

        Constant-strength panels meet at joints with a log-singular velocity
        ``(lambda_1 t_1 - lambda_2 t_2) ln(1/r) / (2 pi)``; where its normal part points into the
        body (concave corners with ``lambda > 0``, convex ones with ``lambda < 0``) the boundary
        leaks over a length proportional to the panel length. Probes at 2 %, 10 % and 25 % of
        the panel from each end estimate that length; halving the panel shrinks it. Panels
        shorter than ``2 min_panel_length`` are left alone.

        ``previous`` are the probes' kernel tables of the panels before the last refinement and
        ``source`` the old index of each current panel (-1 if new), to reuse them; returns the
        split flags (N,) and the current tables.
        """
        pan = self.panels
        frac = np.array([0.02, 0.1, 0.25, 0.75, 0.9, 0.98])
        n_frac = len(frac)
        dist_from_end = np.minimum(frac, 1.0 - frac)
        probes = (pan.start[:, None, :] + frac[None, :, None] * (pan.end - pan.start)[:, None, :]).reshape(
            -1, 2
        )
        owner = np.repeat(np.arange(pan.count), n_frac)
        rows = None
        if source is not None:  # probe k of panel j was probe k of panel source[j]
            rows = np.where(source[:, None] >= 0, source[:, None] * n_frac + np.arange(n_frac), -1).ravel()
        terms = panel_terms_reusing(probes, pan.start, pan.end, previous, rows, source)
        vn = self._outer_normal_speed(probes, owner, terms).reshape(pan.count, n_frac)
        leak_len = np.where(vn <= 0.0, dist_from_end[None, :] * pan.length[:, None], 0.0).max(axis=1)
        split = (leak_len > self.params.leak_tolerance) & (pan.length >= 2.0 * self.params.min_panel_length)
        return split, terms

    def _outer_normal_speed(
        self, points: FloatArray, owner: IntArray, terms: PanelTerms | None = None
    ) -> FloatArray:
        """``v . n`` at points lying on panels ``owner`` (Q,), as the limit from the outer side.

        ``terms``: the kernel tables of ``points`` against the panels, when already at hand.
        """
        pan = self.panels
        nrm = pan.normal[owner]
        if terms is None:
            terms = PanelTerms(*_panel_terms(points, pan.start, pan.end))
        # kern = log_ratio (n . t_j) + beta (n . n_L,j), built in place (same operations).
        kern = dense.outer2(nrm, pan.tangent)
        kern *= terms.log_ratio
        normal_part = dense.outer2(nrm, pan.left_normal)
        normal_part *= terms.beta
        kern += normal_part
        q = np.arange(len(points))
        kern[q, owner] = 0.0
        vn = INV_2PI * dense.matvec(kern, self.strengths) + 0.5 * self.strengths[owner]
        d = points - self.goal
        vg = (INV_2PI * self.sink_strength / np.einsum("ij,ij->i", d, d))[:, None] * d + self.stream
        return vn + np.einsum("ij,ij->i", vg, nrm)

    def _solve_once(
        self, previous: PanelTerms | None = None, source: IntArray | None = None
    ) -> PanelTerms | None:
        """Solve the boundary condition for the current panels (module docstring).

        ``previous``: the control points' kernel tables before the last refinement, ``source``
        the old index of each panel (-1 if new), to reuse them. Returns the current tables.
        """
        pan = self.panels
        lam_g = float(self.params.sink_strength)
        n = pan.count
        if n == 0:
            self.strengths = np.zeros(0)
            self.sink_strength = lam_g
            self.normal_speed = 0.0
            self._lt = np.zeros((0, 2))
            self._ln = np.zeros((0, 2))
            return None
        c = pan.control
        terms = panel_terms_reusing(c, pan.start, pan.end, previous, source, source)
        nl = pan.left_normal
        # A_ij = (1 / 2 pi) [log_ratio_ij (n_i . t_j) + beta_ij (n_i . n_L,j)], built in place.
        matrix = dense.outer2(pan.normal, pan.tangent)
        matrix *= terms.log_ratio
        normal_part = dense.outer2(pan.normal, nl)
        normal_part *= terms.beta
        matrix += normal_part
        matrix *= INV_2PI
        np.fill_diagonal(matrix, 0.5)
        d = c - self.goal
        b_g = INV_2PI * np.einsum("ij,ij->i", d, pan.normal) / np.einsum("ij,ij->i", d, d)
        rhs = [np.ones(n), b_g]
        with_stream = bool(np.any(self.stream != 0.0))
        if with_stream:
            rhs.append(dense.dot2(pan.normal, self.stream))
        # LAPACK on one thread: the same bits whatever the thread settings (docs/reliability.md).
        sol = dense.solve(matrix, np.column_stack(rhs))
        x1, xg = sol[:, 0], sol[:, 1]
        xu = sol[:, 2] if with_stream else np.zeros(n)
        s1 = float(pan.length @ x1)
        sg = float(pan.length @ xg)
        su = float(pan.length @ xu)
        if not s1 > 0.0:
            raise RuntimeError("panel system is degenerate (sum L_j x_1j <= 0)")
        kappa = self.params.kappa
        frac = self.params.min_normal_speed_fraction
        c_speed = ((-lam_g) * (kappa - sg) + su) / s1
        c_floor = frac * kappa * (-lam_g) / s1
        if not c_speed > c_floor or c_speed <= 0.0:
            denom = kappa * (1.0 - frac) - sg
            if denom <= 0.0 or su >= 0.0:
                raise ValueError(
                    "goal enclosed by obstacles: no sink strength gives V_i > 0 with condition (8) "
                    f"(s_g = {sg:.3g} >= kappa (1 - f) = {kappa * (1.0 - frac):.3g})"
                )
            lam_g = su / denom  # -lambda_g = -s_u / denom > |lambda_g|
            c_speed = ((-lam_g) * (kappa - sg) + su) / s1
        lam = c_speed * x1 - lam_g * xg - xu
        flux = float(pan.length @ lam)
        if not (0.0 < flux < -lam_g and c_speed > 0.0):
            raise RuntimeError(
                f"condition (8) violated: sum lambda_j L_j = {flux:.6g}, -lambda_g = {-lam_g:.6g}"
            )
        self.strengths = lam
        self.sink_strength = lam_g
        self.normal_speed = float(c_speed)
        self._lt = INV_2PI * lam[:, None] * pan.tangent
        self._ln = INV_2PI * lam[:, None] * nl
        return terms

    # ---- evaluation -------------------------------------------------------------------------

    @property
    def source_flux(self) -> float:
        """``sum_j lambda_j L_j`` (m^2/s); condition (8): in (0, -lambda_g)."""
        return float(self.panels.length @ self.strengths) if self.panels.count else 0.0

    @property
    def normal_speeds(self) -> FloatArray:
        """``V_i`` (N,): the uniform outward normal speed ``c`` at each control point."""
        return np.full(self.panels.count, self.normal_speed)

    def velocity(self, points: ArrayLike) -> FloatArray:
        """``v = grad(phi)`` at points (P, 2) -> (P, 2) (or (2,) -> (2,)), vectorised."""
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            return self._velocity(p.reshape(1, 2))[0]
        if len(p) <= _CHUNK:
            return self._velocity(p)
        return np.concatenate([self._velocity(p[lo : lo + _CHUNK]) for lo in range(0, len(p), _CHUNK)])

    def _velocity(self, q: FloatArray) -> FloatArray:
        d = q - self.goal
        r2 = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], _TINY_R2)
        v = (INV_2PI * self.sink_strength / r2)[:, None] * d + self.stream
        if self.panels.count:
            log_ratio, beta = _panel_terms(q, self.panels.start, self.panels.end)
            v += dense.mat_n2(log_ratio, self._lt) + dense.mat_n2(beta, self._ln)
        return v

    def potential(self, points: ArrayLike) -> FloatArray:
        """``phi`` at points (P, 2) -> (P,): ``phi_g + V_inf . p + sum_j lambda_j phi_panel_j``."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.empty(len(p))
        pan = self.panels
        for lo in range(0, len(p), _CHUNK):
            q = p[lo : lo + _CHUNK]
            d = q - self.goal
            r2 = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], _TINY_R2)
            phi = INV_2PI * self.sink_strength * 0.5 * np.log(r2) + dense.dot2(q, self.stream)
            if pan.count:
                terms = _panel_potential_terms(
                    q, pan.start, pan.end, pan.tangent, pan.left_normal, pan.length
                )
                phi += INV_2PI * dense.matvec(terms, self.strengths)
            out[lo : lo + _CHUNK] = phi
        return out

    def boundary_residual(self) -> FloatArray:
        """``v(c_i) . n_i - V_i`` (N,) at the control points, evaluated on the outer side.

        Recomputed from :func:`panel_velocity` (not from the solved matrix): each panel's own
        normal contribution is its outer-side limit ``lambda_i / 2``, its own tangential one is
        0 at the midpoint.
        """
        pan = self.panels
        if pan.count == 0:
            return np.zeros(0)
        kernel = panel_velocity(pan.control, pan.start, pan.end)  # (N, N, 2)
        idx = np.arange(pan.count)
        kernel[idx, idx] = 0.5 * pan.normal
        v = np.einsum("ijk,j->ik", kernel, self.strengths)
        d = pan.control - self.goal
        v += (INV_2PI * self.sink_strength / np.einsum("ij,ij->i", d, d))[:, None] * d + self.stream
        return np.einsum("ij,ij->i", v, pan.normal) - self.normal_speed

    def sink_speed(self, distance: ArrayLike) -> FloatArray:
        """Speed ``|lambda_g| / (2 pi r)`` of the sink alone at distance r (the field's scale)."""
        r = np.maximum(np.asarray(distance, dtype=float), 1e-12)
        return INV_2PI * (-self.sink_strength) / r

    def edges(self) -> tuple[FloatArray, FloatArray]:
        """All obstacle edges (starts, ends), (E, 2) each."""
        return self._edge_a, self._edge_b

    def segments_hit(self, p: FloatArray, q: FloatArray, reach: FloatArray) -> NDArray[np.bool_]:
        """True (S,) where segment ``p -> q`` (S, 2), of length at most ``reach`` (S,), meets an edge.

        Only segments whose start is within ``reach`` of an obstacle's bounding box are tested.
        """
        if len(self._edge_a) == 0 or len(p) == 0:
            return np.zeros(len(p), dtype=bool)
        gap = np.maximum(
            np.maximum(self._box_lo[None] - p[:, None, :], p[:, None, :] - self._box_hi[None]), 0.0
        )
        near = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1) <= reach * (1.0 + 1e-9) + 1e-9
        out = np.zeros(len(p), dtype=bool)
        if near.any():
            out[near] = _crosses(p[near], q[near], self._edge_a, self._edge_b)
        return out

    def inside_obstacle(self, points: ArrayLike) -> NDArray[np.bool_]:
        """True for points (P, 2) inside any obstacle polygon."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.zeros(len(p), dtype=bool)
        for poly in self.obstacles:
            inside |= points_in_polygon(p, poly)
        return inside


# --------------------------------------------------------------------------------------------
# Streamlines
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Streamline:
    """A streamline path.

    Attributes:
        points: (P, 2) resampled by arc length (the first is the start, the last the goal if
            reached, else where integration stopped).
        reached: whether the goal was reached within the goal tolerance and the length budget.
        reason: what happened, in words.
        length: arc length (m) of the integrated path.
        perturbations: how many times it was pushed off a stagnation point.
    """

    points: FloatArray
    reached: bool
    reason: str
    length: float
    perturbations: int


def _crosses(p: FloatArray, q: FloatArray, ea: FloatArray, eb: FloatArray) -> NDArray[np.bool_]:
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


def _resample(points: FloatArray, spacing: float) -> FloatArray:
    """Polyline resampled at (nearly) uniform arc-length spacing, end points kept exactly."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    pts = points[keep]
    if len(pts) < 2:
        return pts.copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = max(1, int(math.ceil(s[-1] / spacing - 1e-9)))
    s_new = np.linspace(0.0, s[-1], n + 1)
    out = np.column_stack([np.interp(s_new, s, pts[:, 0]), np.interp(s_new, s, pts[:, 1])])
    out[0] = pts[0]
    out[-1] = pts[-1]
    return out


def streamlines(
    field: HarmonicField,
    starts: ArrayLike,
    goal: ArrayLike | None = None,
    params: FieldParams | None = None,
    headings: ArrayLike | None = None,
) -> list[Streamline]:
    """Integrate streamlines from many starts (S, 2) at once (one batch, vectorised).

    ``dp/ds = v(p) / |v(p)|`` by the midpoint rule: ``d_1 = v(p) / |v(p)|``,
    ``p_mid = p + (h/2) d_1``, ``p+ = p + h v(p_mid) / |v(p_mid)|`` with ``h = step``, halved
    while the direction turns by more than ``max_turn_per_step`` or ``p -> p_mid`` or
    ``p -> p+`` would cross an obstacle edge (down to ``min_step_fraction step``).
    Stops when ``|p - goal| <= goal_tolerance`` (the goal is appended) or when the length
    budget ``length_budget_factor |goal - start| + length_budget_margin`` is spent.

    Stagnation (``|v| < stagnation_speed_fraction * |lambda_g| / (2 pi |start - goal|)``, the
    direction still reversing at the smallest step, or a step turning back on the previous
    one, i.e. jumping over a saddle): the point is pushed
    ``stagnation_perturbation`` across the direction to the goal, to its right, unless the
    craft's starboard side is the other one: its heading ``headings`` (S,) on the first step
    when given, its last direction of travel later. If that push would cross an obstacle edge,
    a quarter of it, then the other side, are tried.

    ``goal`` must be the field's goal (it is the sink; default); ``params`` default to the
    field's.
    """
    params = field.params if params is None else params
    if goal is not None and not np.allclose(np.asarray(goal, dtype=float).reshape(2), field.goal, atol=1e-9):
        raise ValueError("streamlines lead to the field's goal: build the field with this goal")
    p0 = np.atleast_2d(np.asarray(starts, dtype=float)).copy()
    if len(p0) == 1:  # the same algorithm in plain floats (bit-identical, far less call overhead)
        from marine_cas_env.cas.streamline_one import streamline_one

        heading = None if headings is None else float(np.asarray(headings, dtype=float).reshape(-1)[0])
        return [streamline_one(field, p0[0], params, heading)]
    return _streamlines_batch(field, p0, params, headings)


def _streamlines_batch(
    field: HarmonicField, p0: FloatArray, params: FieldParams, headings: ArrayLike | None
) -> list[Streamline]:
    """:func:`streamlines` with array operations over the starts ``p0`` (S, 2)."""
    goal_xy = field.goal
    n_s = len(p0)
    head = None if headings is None else np.broadcast_to(np.asarray(headings, dtype=float), (n_s,))
    step = params.step
    n_levels = max(0, int(math.floor(math.log2(1.0 / params.min_step_fraction) + 1e-9)))
    cos_turn = math.cos(params.max_turn_per_step)
    tol = max(params.goal_tolerance, step)

    dist0 = np.hypot(*(goal_xy - p0).T)
    budget = params.length_budget_factor * dist0 + params.length_budget_margin
    stag_speed = params.stagnation_speed_fraction * field.sink_speed(np.maximum(dist0, step))

    pos = p0.copy()
    length = np.zeros(n_s)
    perturb = np.zeros(n_s, dtype=np.int64)
    reached = np.zeros(n_s, dtype=bool)
    reasons = [""] * n_s
    active = np.ones(n_s, dtype=bool)
    prev_pos = np.full((n_s, 2), np.nan)  # position before the last move (direction of travel)

    inside = field.inside_obstacle(p0) if n_s else np.zeros(0, dtype=bool)
    for i in np.flatnonzero(inside):
        active[i] = False
        reasons[i] = "start inside an obstacle"
    near = active & (dist0 <= tol)
    for i in np.flatnonzero(near):
        active[i] = False
        reached[i] = True
        reasons[i] = "start within the goal tolerance"

    rec_idx: list[IntArray] = []
    rec_pos: list[FloatArray] = []

    stopped_any = [False]

    def stop(i: int, ok: bool, why: str) -> None:
        stopped_any[0] = True
        active[i] = False
        reached[i] = ok
        reasons[i] = why

    def push(idx: IntArray, q: FloatArray) -> FloatArray:
        """Move stagnated points sideways; returns their new positions (stops failures)."""
        out = q.copy()
        for k, i in enumerate(idx):
            if perturb[i] >= params.max_perturbations:
                stop(int(i), False, f"stagnation: still stuck after {perturb[i]} perturbation(s)")
                continue
            to_goal = goal_xy - q[k]
            side = np.array([to_goal[1], -to_goal[0]]) / max(float(np.hypot(*to_goal)), 1e-12)
            if not np.isnan(prev_pos[i, 0]):
                ref = q[k] - prev_pos[i]  # last direction of travel
            elif head is not None:
                ref = np.array([math.cos(head[i]), math.sin(head[i])])  # heading, at the start
            else:
                ref = np.zeros(2)
            if float(side @ np.array([ref[1], -ref[0]])) < 0.0:
                side = -side  # the starboard side of the craft
            amount = params.stagnation_perturbation
            moved = False
            for cand_dir, cand_len in ((side, amount), (side, 0.25 * amount), (-side, amount)):
                cand = q[k] + cand_len * cand_dir
                if not field.segments_hit(q[k][None], cand[None], np.array([cand_len]))[0]:
                    out[k] = cand
                    length[i] += cand_len
                    perturb[i] += 1
                    moved = True
                    break
            if not moved:
                stop(int(i), False, "stagnation: every perturbation would enter an obstacle")
        return out

    max_iter = int(np.max(budget, initial=0.0) / (step * params.min_step_fraction)) + 4 * (
        params.max_perturbations + 2
    )
    act = np.flatnonzero(active)
    for _ in range(max_iter):
        if stopped_any[0]:
            act = np.flatnonzero(active)
            stopped_any[0] = False
        if len(act) == 0:
            break
        q = pos[act]
        stag_act = stag_speed[act]
        v1 = field.velocity(q)
        s1 = np.sqrt(v1[:, 0] ** 2 + v1[:, 1] ** 2)
        new = q.copy()
        stag = s1 < stag_act
        h = np.full(len(act), step)
        d1 = v1 / np.maximum(s1, 1e-300)[:, None]
        moved = stag.copy()
        pushed = stag.copy()
        if stag.any():
            sidx = np.flatnonzero(stag)
            new[sidx] = push(act[sidx], q[sidx])
            todo = np.flatnonzero(~stag)
        else:
            todo = np.arange(len(act))
        level = 0
        while len(todo):
            qs = q[todo]
            ht = h[todo, None]
            mid = qs + 0.5 * ht * d1[todo]
            v2 = field.velocity(mid)
            s2 = np.sqrt(v2[:, 0] ** 2 + v2[:, 1] ** 2)
            d2 = v2 / np.maximum(s2, 1e-300)[:, None]
            cand = qs + ht * d2
            cosang = d1[todo, 0] * d2[:, 0] + d1[todo, 1] * d2[:, 1]
            n_t = len(todo)
            hits = field.segments_hit(
                np.vstack([qs, qs]), np.vstack([cand, mid]), np.concatenate([ht[:, 0]] * 2)
            )
            blocked = hits[:n_t] | hits[n_t:]
            weak = s2 < stag_act[todo]
            bad = (cosang < cos_turn) | blocked | weak
            if not bad.any():
                new[todo] = cand
                moved[todo] = True
                length[act[todo]] += ht[:, 0]
                break
            good = ~bad
            new[todo[good]] = cand[good]
            moved[todo[good]] = True
            length[act[todo[good]]] += ht[good, 0]
            if level >= n_levels:
                last = todo[bad]
                rev = (cosang[bad] < 0.0) | weak[bad]
                blk = blocked[bad]
                turn_only = ~rev & ~blk
                new[last[turn_only]] = cand[bad][turn_only]
                moved[last[turn_only]] = True
                length[act[last[turn_only]]] += h[last[turn_only]]
                rev_idx = last[rev]
                if len(rev_idx):
                    new[rev_idx] = push(act[rev_idx], q[rev_idx])
                    moved[rev_idx] = True
                    pushed[rev_idx] = True
                for k in last[blk & ~rev]:
                    stop(int(act[k]), False, "blocked: the streamline would enter an obstacle")
                break
            todo = todo[bad]
            h[todo] *= 0.5
            level += 1
        # A step that turns back on the previous one has jumped over a saddle: push instead.
        stepped = np.flatnonzero(moved & ~pushed)
        if len(stepped):
            before = prev_pos[act[stepped]]
            fwd = new[stepped] - q[stepped]
            back = ((fwd * (q[stepped] - before)).sum(axis=1) < 0.0) & ~np.isnan(before[:, 0])
            if back.any():
                b_idx = stepped[back]
                length[act[b_idx]] -= np.hypot(fwd[back, 0], fwd[back, 1])
                new[b_idx] = push(act[b_idx], q[b_idx])
        moved_idx = act[moved]
        prev_pos[moved_idx] = q[moved]
        pos[moved_idx] = new[moved]
        rec_idx.append(moved_idx)
        rec_pos.append(new[moved])
        live = moved_idx[active[moved_idx]]
        dg = np.hypot(goal_xy[0] - pos[live, 0], goal_xy[1] - pos[live, 1])
        arrived = dg <= tol
        broke = ~arrived & (length[live] >= budget[live])
        if arrived.any() or broke.any():
            for i in live[arrived]:
                why = "reached the goal"
                if perturb[i]:
                    why += f" after {perturb[i]} stagnation perturbation(s) to starboard"
                stop(int(i), True, why)
            for i in live[broke]:
                stop(
                    int(i),
                    False,
                    f"goal not reached within the length budget ({length[i]:.1f} m of {budget[i]:.1f} m)",
                )
    for i in np.flatnonzero(active):
        stop(int(i), False, "iteration limit reached")

    if rec_idx:
        all_idx = np.concatenate(rec_idx)
        all_pos = np.concatenate(rec_pos)
    else:
        all_idx = np.zeros(0, dtype=np.int64)
        all_pos = np.zeros((0, 2))
    order = np.argsort(all_idx, kind="stable")
    all_idx = all_idx[order]
    all_pos = all_pos[order]
    bounds = np.searchsorted(all_idx, np.arange(n_s + 1))
    spacing = params.spacing
    result = []
    for i in range(n_s):
        pts = np.vstack([p0[i][None], all_pos[bounds[i] : bounds[i + 1]]])
        total = float(length[i])
        if reached[i]:
            total += math.hypot(goal_xy[0] - pts[-1, 0], goal_xy[1] - pts[-1, 1])
            pts = np.vstack([pts, goal_xy[None]])
        result.append(
            Streamline(
                points=_resample(pts, spacing),
                reached=bool(reached[i]),
                reason=reasons[i],
                length=total,
                perturbations=int(perturb[i]),
            )
        )
    return result


def streamline(
    field: HarmonicField,
    start: ArrayLike,
    goal: ArrayLike | None = None,
    params: FieldParams | None = None,
    heading: float | None = None,
) -> Streamline:
    """One streamline from ``start`` (2,) to the goal: :func:`streamlines` with one start.

    ``heading`` (rad), when given, sets the starboard side of a stagnation push at the start.
    """
    heads = None if heading is None else np.array([float(heading)])
    return streamlines(field, np.asarray(start, dtype=float).reshape(1, 2), goal, params, heads)[0]


# --------------------------------------------------------------------------------------------
# Obstacle preparation: inflation and swept disks
# --------------------------------------------------------------------------------------------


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
    curve = _clean_polygon(curve)
    a = curve
    b = np.roll(curve, -1, axis=0)
    n_e = len(a)
    s, _, hit = _segment_intersections(a, b, a, b)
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
        return _convex_hull(curve)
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
        return _convex_hull(curve)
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
        return _convex_hull(curve)  # degenerate arrangement: fall back to a safe superset
    best = max(closed, key=lambda lp: abs(polygon_area(lp)))
    return _ccw(_clean_polygon(best))


def _convex_hull(points: FloatArray) -> FloatArray:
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
    poly = _clean_polygon(vertices)
    if not math.isfinite(margin) or margin < 0.0:
        raise ValueError("margin must be finite and >= 0")
    if not 0.0 < arc_step <= math.pi / 2.0:
        raise ValueError("arc_step must lie in (0, pi/2]")
    _polygon_edges(poly)  # validates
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


# --------------------------------------------------------------------------------------------
# Local planner
# --------------------------------------------------------------------------------------------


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
    polys = [_clean_polygon(o) for o in obstacles]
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
    except ValueError as exc:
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


# --------------------------------------------------------------------------------------------
# Fig. 5
# --------------------------------------------------------------------------------------------


def fig5_scene(margin: float = 2.2) -> tuple[list[FloatArray], list[FloatArray], FloatArray, FloatArray]:
    """A cluttered environment in the spirit of the paper's Fig. 5.

    Returns (real obstacles, the same inflated by ``margin``, goal (2,), starts (S, 2)): a
    square, a triangle, a U-shaped pier open to the west, a thin breakwater and a pentagon.
    """
    ang = np.linspace(0.0, 2.0 * math.pi, 5, endpoint=False) + 0.3
    real = [
        np.array([[-30.0, 8.0], [-22.0, 8.0], [-22.0, 16.0], [-30.0, 16.0]]),
        np.array([[-20.0, -22.0], [-8.0, -18.0], [-16.0, -8.0]]),
        np.array(
            [
                [4.0, 0.0],
                [16.0, 0.0],
                [16.0, 14.0],
                [4.0, 14.0],
                [4.0, 11.0],
                [13.0, 11.0],
                [13.0, 3.0],
                [4.0, 3.0],
            ]
        ),
        np.array([[-4.0, -30.0], [-3.6, -30.0], [-3.6, -12.0], [-4.0, -12.0]]),
        np.column_stack([-8.0 + 5.0 * np.cos(ang), 24.0 + 5.0 * np.sin(ang)]),
    ]
    inflated = [inflate_polygon(p, margin) for p in real]
    goal = np.array([34.0, 4.0])
    starts = np.array([[-45.0, y] for y in (-26.0, -14.0, -2.0, 10.0, 22.0, 32.0)] + [[8.0, 7.0]])
    return real, inflated, goal, starts


def plot_field(
    field: HarmonicField,
    path_png: str | os.PathLike[str],
    obstacles: Sequence[ArrayLike],
    starts: ArrayLike | None = None,
    extent: tuple[float, float, float, float] | None = None,
    resolution: int = 160,
    title: str = "Harmonic potential field (panel method): streamlines to the goal",
) -> None:
    """Draw the field like the paper's Fig. 5 and write it to ``path_png`` (atomically).

    Background: streamlines of the field (``streamplot``, coloured by log speed) on a
    ``resolution`` grid over ``extent = (xmin, xmax, ymin, ymax)`` (default: around obstacles,
    goal and starts), masked inside obstacles; ``obstacles`` (the real ones) filled, the
    field's (inflated) polygons dashed, the goal marked, and the computed streamline paths
    from ``starts`` (S, 2) drawn bold (red where the goal was not reached).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as PolygonPatch

    real = [np.asarray(o, dtype=float) for o in obstacles]
    st = None if starts is None else np.atleast_2d(np.asarray(starts, dtype=float))
    lines = [] if st is None else streamlines(field, st)
    if extent is None:
        clouds = [field.goal[None]] + list(field.obstacles) + real + [ln.points for ln in lines]
        allp = np.vstack(clouds)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 0.05 * float(np.max(hi - lo)) + 2.0
        extent = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)
    x0, x1, y0, y1 = extent
    ratio = (y1 - y0) / (x1 - x0)
    nx = int(resolution)
    ny = max(20, int(round(resolution * ratio)))
    xs = np.linspace(x0, x1, nx)
    ys = np.linspace(y0, y1, ny)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    vel = field.velocity(grid)
    masked = field.inside_obstacle(grid)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    u = np.ma.array(vel[:, 0].reshape(ny, nx), mask=masked.reshape(ny, nx))
    v = np.ma.array(vel[:, 1].reshape(ny, nx), mask=masked.reshape(ny, nx))
    spd = np.ma.array(speed.reshape(ny, nx), mask=masked.reshape(ny, nx))

    fig = Figure(figsize=(10.0, 8.2 * ratio + 1.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    finite = speed[~masked & np.isfinite(speed) & (speed > 0)]
    vmin = float(np.percentile(finite, 2)) if finite.size else 1e-3
    vmax = float(np.percentile(finite, 98)) if finite.size else 1.0
    stream = ax.streamplot(
        xs,
        ys,
        u,
        v,
        density=1.6,
        color=spd,
        cmap="Blues",
        norm=LogNorm(vmin=vmin, vmax=max(vmax, vmin * 1.01)),
        linewidth=0.7,
        arrowsize=0.8,
    )
    for k, poly in enumerate(field.obstacles):
        ax.add_patch(
            PolygonPatch(
                poly,
                closed=True,
                facecolor="#f2e6c9",
                edgecolor="#8c6d31",
                lw=0.9,
                ls="--",
                zorder=2,
                label="inflated obstacle (panels)" if k == 0 else None,
            )
        )
    for k, poly in enumerate(real):
        ax.add_patch(
            PolygonPatch(
                poly,
                closed=True,
                facecolor="#6b5a3a",
                edgecolor="#3d3321",
                lw=1.0,
                zorder=3,
                label="obstacle" if k == 0 else None,
            )
        )
    for k, line in enumerate(lines):
        colour = "#e6550d" if line.reached else "#d62728"
        ax.plot(
            line.points[:, 0],
            line.points[:, 1],
            color=colour,
            lw=2.0,
            ls="-" if line.reached else ":",
            zorder=4,
            label="computed path" if k == 0 else None,
        )
        ax.plot(*line.points[0], "o", color=colour, ms=5, zorder=5)
    ax.plot(
        *field.goal, marker="*", color="#2ca02c", ms=16, mec="k", zorder=6, ls="none", label="goal (sink)"
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(title, fontsize=11)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    cbar = fig.colorbar(stream.lines, ax=ax, shrink=0.8, pad=0.02)
    cbar.set_label("|v| (field units)")
    ax.text(
        0.99,
        0.01,
        f"{field.panels.count} panels, $V_i$ = {field.normal_speed:.3g}, "
        rf"$\sum \lambda_j L_j / (-\lambda_g)$ = {field.source_flux / -field.sink_strength:.2f}",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=8,
        color="0.25",
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
        zorder=7,
    )
    target = os.fspath(path_png)
    directory = os.path.dirname(os.path.abspath(target))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".fig5-", suffix=".png", dir=directory)
    try:
        with os.fdopen(fd, "wb") as handle:
            fig.savefig(handle, format="png", bbox_inches="tight", pad_inches=0.1)
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
