"""The harmonic field solve (docs/design.md §4.4, paper 4.1): the goal sink and the source panels
with the boundary condition of paper eq. (7), the convergence condition (8) and the leak
refinement. The theory is in the docstring of :mod:`marine_cas_env.cas.potential_field`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas import dense
from marine_cas_env.cas.field_params import FieldParams
from marine_cas_env.cas.panel_kernels import (
    INV_2PI,
    TINY_R2,
    PanelTerms,
    panel_terms_reusing,
    refined_sources,
)
from marine_cas_env.cas.panel_kernels import panel_terms as _panel_terms
from marine_cas_env.cas.panels import (
    Panels,
    build_panels,
    panel_potential_terms,
    panel_velocity,
    panels_from,
    subdivide_panels,
)
from marine_cas_env.cas.polygon_ops import (
    clean_polygon,
    next_vertices,
    segments_cross,
)
from marine_cas_env.core.geometry import (
    points_in_polygon,
    polygon_distance,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

CHUNK = 4096  # points per block in field evaluation (bounds the (P, N) temporaries)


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
        self.obstacles: tuple[FloatArray, ...] = tuple(clean_polygon(o) for o in obstacles)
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
            self._edge_b = np.concatenate([next_vertices(p) for p in self.obstacles])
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
            self.panels = panels_from(*subdivide_panels(pan.start, pan.end, pan.normal, pan.obstacle, counts))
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
        stretch = dist_from_end[None, :] * pan.length[:, None]  # (N, 6) the inflow length each probe stands for
        splittable = pan.length >= 2.0 * self.params.min_panel_length
        # Only a probe whose stretch exceeds the tolerance, on a panel long enough to halve, can
        # split its panel; the kernel terms of the others are not computed (their v . n is
        # never read; docs/architecture.md §5).
        needed = ((stretch > self.params.leak_tolerance) & splittable[:, None]).ravel()
        terms = panel_terms_reusing(probes, pan.start, pan.end, previous, rows, source, needed)
        vn = self._outer_normal_speed(probes, owner, terms).reshape(pan.count, n_frac)
        leak_len = np.where((vn <= 0.0) & needed.reshape(pan.count, n_frac), stretch, 0.0).max(axis=1)
        split = (leak_len > self.params.leak_tolerance) & splittable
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
        if len(p) <= CHUNK:
            return self._velocity(p)
        return np.concatenate([self._velocity(p[lo : lo + CHUNK]) for lo in range(0, len(p), CHUNK)])

    def _velocity(self, q: FloatArray) -> FloatArray:
        d = q - self.goal
        r2 = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], TINY_R2)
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
        for lo in range(0, len(p), CHUNK):
            q = p[lo : lo + CHUNK]
            d = q - self.goal
            r2 = np.maximum(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], TINY_R2)
            phi = INV_2PI * self.sink_strength * 0.5 * np.log(r2) + dense.dot2(q, self.stream)
            if pan.count:
                terms = panel_potential_terms(q, pan.start, pan.end, pan.tangent, pan.left_normal, pan.length)
                phi += INV_2PI * dense.matvec(terms, self.strengths)
            out[lo : lo + CHUNK] = phi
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
            out[near] = segments_cross(p[near], q[near], self._edge_a, self._edge_b)
        return out

    def inside_obstacle(self, points: ArrayLike) -> NDArray[np.bool_]:
        """True for points (P, 2) inside any obstacle polygon."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.zeros(len(p), dtype=bool)
        for poly in self.obstacles:
            inside |= points_in_polygon(p, poly)
        return inside
