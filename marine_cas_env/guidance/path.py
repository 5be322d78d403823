"""Paths parameterised by a scalar s (the path parameter gamma of docs/design.md §3).

Conventions (docs/design.md §1): world x east, y north; headings counter-clockwise from +x,
wrapped to (-pi, pi]. The path frame at s has the unit tangent ``t = (cos psi, sin psi)`` and
the left (port) normal ``n = (-sin psi, cos psi)``. A query point ``p`` with closest path point
``q`` has the signed cross-track error ``e = n . (p - q)``: positive when ``p`` lies to the
LEFT (port) of the path direction. Curvature ``kappa = dpsi/dl`` (l the arc length) is positive
for a path turning left.

Every path has the parameter range ``[0, length]``. Queries outside it are clamped to it.

* :class:`WaypointPath`: straight legs joined by circular fillets, parameterised by exact arc
  length (``s`` = arc length, ``h = |dp/ds| = 1``). Point, heading, curvature and projection are
  analytic.
* :class:`SampledPath`: a polyline whose vertices carry parameter values (strictly increasing);
  linear interpolation in ``s``. Used for formation-offset paths (``s`` = gamma of the nominal
  path) and re-planned local paths (``s`` = arc length, e.g. streamlines).
* :func:`formation_path`: the shifted path ``p_i(gamma) = p0(gamma) + R(psi0(gamma)) [m_i, d_i]``.

All evaluations are vectorised over ``s`` (shape ``(...,)`` in, ``(...,)`` or ``(..., 2)``
out; a Python scalar in gives a float or a ``(2,)`` array out). :meth:`Path.project` is the
per-step hot path: it works on per-segment arrays precomputed at construction.
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import wrap_angle

FloatArray = NDArray[np.float64]

__all__ = [
    "PathProjection",
    "Path",
    "WaypointPath",
    "SampledPath",
    "formation_path",
]

_TWO_PI = 2.0 * math.pi
#: Segments shorter than this (m) are dropped when a WaypointPath is built (e.g. the zero-length
#: arc of a fillet at a collinear waypoint, or a leg fully consumed by its fillets).
_MIN_SEGMENT = 1e-9
#: Breakpoints / grid parameters closer than this are merged when a path is resampled.
_MERGE_TOL = 1e-6
#: WaypointPath.project loops over at most this many segments in plain floats, else uses numpy.
_SCALAR_SEGMENTS = 6
#: Turns this close to pi (rad) are reversals.
_REVERSAL_TOL = 1e-6


@dataclass(frozen=True)
class PathProjection:
    """The closest point of a path to a query point, and the path frame there.

    Attributes:
        s: path parameter of the closest point, in ``[0, length]``.
        point: the closest path point ``q = p(s)``, shape (2,) (m, world frame).
        heading: path tangent direction ``psi_P`` at ``s`` (rad, CCW from +x, in (-pi, pi]).
        cross_track: signed cross-track error ``e = n . (p - q)`` (m), ``n`` the left normal:
            positive when the query point is to the LEFT (port) of the path direction. It equals
            ``+-distance`` wherever the foot lies inside a smooth piece; at a sharp corner or
            beyond a path end it is the lateral offset from the tangent line at ``q``.
        curvature: path curvature ``kappa`` at ``s`` (1/m, positive turning left).
        speed_factor: ``h = |dp/ds|`` at ``s`` (m per unit of s; 1 for arc-length paths).
        distance: Euclidean distance ``|p - q|`` (m).
    """

    s: float
    point: FloatArray
    heading: float
    cross_track: float
    curvature: float
    speed_factor: float
    distance: float


def _finite_xy(p: ArrayLike) -> tuple[float, float]:
    """Query point as two Python floats; raises on a wrong shape or a non-finite value."""
    try:
        if len(p) != 2:  # type: ignore[arg-type]
            raise ValueError(f"query point must have shape (2,), got {np.shape(p)}")
        px = float(p[0])  # type: ignore[index]
        py = float(p[1])  # type: ignore[index]
    except (TypeError, IndexError) as exc:
        raise ValueError(f"query point must be a sequence [x, y] of two numbers, got {p!r}") from exc
    if not (math.isfinite(px) and math.isfinite(py)):
        raise ValueError(f"query point must be finite, got ({px}, {py})")
    return px, py


def _scalar_or_array(values: FloatArray, scalar: bool) -> FloatArray | float:
    return float(values) if scalar else values


class Path(ABC):
    """A planar path ``p(s)``, ``s`` in ``[0, length]``.

    Subclasses provide the geometry; this base provides tangents, parameter grids and
    resampling. Parameters outside ``[0, length]`` are clamped.
    """

    @property
    @abstractmethod
    def length(self) -> float:
        """End of the parameter range ``s_max`` (the range is ``[0, length]``)."""

    @property
    @abstractmethod
    def arc_length(self) -> float:
        """Geometric length of the path (m): ``integral_0^length h(s) ds``."""

    @abstractmethod
    def point(self, s: ArrayLike) -> FloatArray:
        """Path point ``p(s)`` (m), shape ``(..., 2)`` for ``s`` of shape ``(...,)``."""

    @abstractmethod
    def heading(self, s: ArrayLike) -> FloatArray | float:
        """Tangent direction ``psi(s)`` (rad, CCW from +x, in (-pi, pi]), shape ``(...,)``."""

    @abstractmethod
    def curvature(self, s: ArrayLike) -> FloatArray | float:
        """Curvature ``kappa(s) = dpsi/dl`` (1/m, positive turning left), shape ``(...,)``."""

    @abstractmethod
    def speed_factor(self, s: ArrayLike) -> FloatArray | float:
        """``h(s) = |dp/ds|`` (m per unit of s), shape ``(...,)``."""

    @abstractmethod
    def project(
        self, p: ArrayLike, s_hint: float | None = None, window: float | None = None
    ) -> PathProjection:
        """Closest point of the path to ``p`` (shape (2,), m).

        Args:
            p: query point [x, y] (m).
            s_hint: the parameter found last time (e.g. the craft's previous projection).
            window: with ``s_hint``, search only ``|s - s_hint| <= window`` (parameter units;
                both clamped to the path range), so a craft never jumps to another leg of the
                path that passes close by. Without ``s_hint`` (or with ``window=None``) the
                whole path is searched.

        Raises:
            ValueError: ``p`` not a finite (2,) point, or a negative / non-finite window.
        """

    def breakpoints(self) -> FloatArray:
        """Parameters where the geometry changes piece (segment ends), sorted, incl. 0 and length."""
        return np.array([0.0, self.length])

    def heading_jumps(self) -> tuple[FloatArray, FloatArray]:
        """Sharp corners: the parameters ``s`` where the heading jumps, and the jumps (rad).

        A :class:`WaypointPath` without a fillet at a corner has one; smooth paths and
        :class:`SampledPath` (whose vertex heading steps stand for a sampled smooth curve) have none.
        """
        return np.empty(0), np.empty(0)

    def tangent(self, s: ArrayLike) -> FloatArray:
        """Unit tangent ``(cos psi(s), sin psi(s))``, shape ``(..., 2)``."""
        psi = np.asarray(self.heading(s), dtype=float)
        return np.stack([np.cos(psi), np.sin(psi)], axis=-1)

    def parameter_grid(self, spacing: float, include_breakpoints: bool = True) -> FloatArray:
        """Parameters ``0 = s_0 < s_1 < ... < s_P = length`` no further apart than ``spacing``.

        The grid is uniform (``ceil(length / spacing)`` intervals). With ``include_breakpoints``
        the :meth:`breakpoints` are added (so corners and fillet tangent points are kept
        exactly) and uniform points closer than ``spacing / 20`` to a breakpoint are dropped.

        Raises:
            ValueError: ``spacing`` not a finite number > 0.
        """
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
        n = max(1, math.ceil(self.length / spacing - 1e-9))
        grid = np.linspace(0.0, self.length, n + 1)
        if not include_breakpoints:
            return grid
        bps = np.asarray(self.breakpoints(), dtype=float)
        keep = np.concatenate([[True], np.diff(bps) > _MERGE_TOL])
        bps = bps[keep]
        idx = np.clip(np.searchsorted(bps, grid), 1, len(bps) - 1)
        nearest = np.minimum(np.abs(grid - bps[idx - 1]), np.abs(grid - bps[idx]))
        grid = grid[nearest > max(spacing / 20.0, _MERGE_TOL)]
        return np.sort(np.concatenate([bps, grid]))

    def resampled(self, spacing: float, include_breakpoints: bool = True) -> tuple[FloatArray, FloatArray]:
        """Sample the path: ``(points (P, 2), s (P,))`` on :meth:`parameter_grid`.

        ``SampledPath(*path.resampled(ds))`` approximates ``path`` with the same parameter.
        """
        s = self.parameter_grid(spacing, include_breakpoints)
        return self.point(s), s

    def _window(self, s_hint: float | None, window: float | None) -> tuple[float, float]:
        """Parameter interval ``[lo, hi]`` searched by :meth:`project`."""
        if s_hint is None or window is None:
            return 0.0, self.length
        s_hint = float(s_hint)
        window = float(window)
        if not math.isfinite(s_hint):
            raise ValueError(f"s_hint must be finite, got {s_hint}")
        if not (math.isfinite(window) and window >= 0.0):
            raise ValueError(f"window must be a finite number >= 0, got {window}")
        s_hint = min(max(s_hint, 0.0), self.length)
        return max(s_hint - window, 0.0), min(s_hint + window, self.length)


class WaypointPath(Path):
    """Straight legs between waypoints, joined by circular fillets; ``s`` is exact arc length.

    At interior waypoint ``k`` the path turns by ``phi_k = wrap(psi_k - psi_{k-1})`` (psi_k the
    direction of leg k, from waypoint k to k+1; positive = left). A fillet of radius ``R_k``
    replaces the corner by the arc tangent to both legs: it starts ``T_k = R_k tan(|phi_k| / 2)``
    before the waypoint on the incoming leg, ends ``T_k`` after it on the outgoing leg, has
    centre ``w_k - T_k t_{k-1} + sign(phi_k) R_k n_{k-1}`` and length ``R_k |phi_k|``. So
    ``length = sum_k |leg_k| - 2 sum_k T_k + sum_k R_k |phi_k|``.

    ``R_k = 0`` keeps a sharp corner: the heading jumps there (``heading`` is right-continuous:
    at the corner it is the outgoing leg's), and its curvature (a Dirac impulse) is reported as 0.

    Every piece is a constant-curvature segment (start point ``P0``, start heading ``psi0``,
    curvature ``kappa``, 0 on lines): at local arc length ``sigma``, ``psi = psi0 + kappa sigma``
    and ``p = P0 + sigma sinc(kappa sigma / 2) (cos, sin)(psi0 + kappa sigma / 2)`` (the chord
    formula, exact for lines and arcs alike; ``sinc(x) = sin(x) / x``).

    Args:
        waypoints: (W, 2) waypoints (m), W >= 2, no two consecutive equal.
        fillet_radius: one radius (m, >= 0) for every interior waypoint, or a sequence of W - 2.

    Raises:
        ValueError: fewer than 2 waypoints, a wrong shape, NaN / inf, repeated consecutive
            waypoints, a negative radius, a fillet at a reversal (turn of ~180 deg), or a fillet
            whose tangent length ``T_k`` exceeds the length available on an adjacent leg (half
            the leg, or the whole leg for the first and last legs, whose outer end has no fillet).
    """

    def __init__(self, waypoints: ArrayLike, fillet_radius: float | Sequence[float] = 0.0) -> None:
        wp = np.array(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2:
            raise ValueError(f"waypoints must have shape (W, 2), got {wp.shape}")
        if wp.shape[0] < 2:
            raise ValueError(f"a WaypointPath needs at least 2 waypoints, got {wp.shape[0]}")
        if not np.all(np.isfinite(wp)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(wp), axis=1))[0])
            raise ValueError(f"waypoint {bad} is not finite: {wp[bad].tolist()}")
        legs = np.diff(wp, axis=0)
        leg_len = np.hypot(legs[:, 0], legs[:, 1])
        if np.any(leg_len <= _MIN_SEGMENT):
            k = int(np.flatnonzero(leg_len <= _MIN_SEGMENT)[0])
            raise ValueError(f"waypoints {k} and {k + 1} coincide ({wp[k].tolist()}): remove the repeat")
        n_corners = wp.shape[0] - 2
        radii = np.array(fillet_radius, dtype=float)
        if radii.ndim == 0:
            radii = np.full(n_corners, float(radii))
        if radii.shape != (n_corners,):
            raise ValueError(
                f"fillet_radius must be a scalar or a sequence of {n_corners} radii (one per interior "
                f"waypoint), got shape {radii.shape}"
            )
        if not np.all(np.isfinite(radii)) or np.any(radii < 0.0):
            raise ValueError(f"fillet radii must be finite and >= 0, got {radii.tolist()}")

        psi = np.arctan2(legs[:, 1], legs[:, 0])
        turns = np.asarray(wrap_angle(np.diff(psi)), dtype=float).reshape(n_corners)
        tangent_len = radii * np.tan(np.abs(turns) / 2.0)
        for c in range(n_corners):
            k = c + 1  # waypoint index of this corner
            if radii[c] == 0.0:
                continue
            if abs(turns[c]) >= math.pi - _REVERSAL_TOL:
                raise ValueError(
                    f"waypoint {k} {wp[k].tolist()} is a reversal (turn of "
                    f"{math.degrees(turns[c]):.1f} deg): a fillet cannot be fitted; use fillet radius 0 "
                    "there or add a waypoint to split the turn"
                )
            for leg in (c, c + 1):
                end_leg = leg == 0 or leg == len(leg_len) - 1
                avail = leg_len[leg] if end_leg else 0.5 * leg_len[leg]
                if tangent_len[c] > avail * (1.0 + 1e-12):
                    max_r = min(
                        leg_len[i] if (i == 0 or i == len(leg_len) - 1) else 0.5 * leg_len[i]
                        for i in (c, c + 1)
                    ) / math.tan(abs(turns[c]) / 2.0)
                    which = "the whole leg" if end_leg else "half the leg"
                    raise ValueError(
                        f"fillet at waypoint {k} {wp[k].tolist()} (turn {math.degrees(turns[c]):.1f} deg, "
                        f"radius {radii[c]:g} m): its tangent length R tan(|turn|/2) = "
                        f"{tangent_len[c]:.3f} m "
                        f"exceeds the {avail:.3f} m available on leg {leg}-{leg + 1} ({which}); "
                        f"the largest radius that fits at this corner is {max_r:.3f} m"
                    )

        # Build the constant-curvature segments.
        t_in = np.concatenate([[0.0], tangent_len])  # trimmed at the start of leg i
        t_out = np.concatenate([tangent_len, [0.0]])  # trimmed at the end of leg i
        unit = legs / leg_len[:, None]
        seg_p0: list[tuple[float, float]] = []
        seg_psi0: list[float] = []
        seg_kappa: list[float] = []
        seg_len: list[float] = []
        seg_end_count: list[int] = []
        for i in range(len(leg_len)):
            line_len = leg_len[i] - t_in[i] - t_out[i]
            if line_len > _MIN_SEGMENT:
                start = wp[i] + t_in[i] * unit[i]
                seg_p0.append((float(start[0]), float(start[1])))
                seg_psi0.append(float(psi[i]))
                seg_kappa.append(0.0)
                seg_len.append(float(line_len))
            if i < n_corners:
                seg_end_count.append(len(seg_len))  # segments before waypoint i + 1
            if i < n_corners and radii[i] > 0.0:
                arc_len = radii[i] * abs(turns[i])
                if arc_len > _MIN_SEGMENT:
                    start = wp[i + 1] - t_out[i] * unit[i]
                    seg_p0.append((float(start[0]), float(start[1])))
                    seg_psi0.append(float(psi[i]))
                    seg_kappa.append(float(math.copysign(1.0 / radii[i], turns[i])))
                    seg_len.append(float(arc_len))

        self._waypoints = wp
        self._waypoints.flags.writeable = False
        self._radii = radii
        self._radii.flags.writeable = False
        self._turns = turns
        self._turns.flags.writeable = False
        self._p0 = np.array(seg_p0, dtype=float)
        self._psi0 = np.array(seg_psi0, dtype=float)
        self._kappa = np.array(seg_kappa, dtype=float)
        self._len = np.array(seg_len, dtype=float)
        self._s0 = np.concatenate([[0.0], np.cumsum(self._len)[:-1]])
        self._length = float(np.sum(self._len))
        self._n = len(seg_len)

        # Sharp corners (fillet radius 0 and a non-zero turn): the heading jumps at the waypoint,
        # whose arc length is the sum of the segments before it.
        sharp = np.flatnonzero((radii == 0.0) & (np.abs(turns) > 1e-12))
        self._jump_s = np.array([sum(seg_len[: seg_end_count[c]]) for c in sharp], dtype=float)
        self._jump_turn = turns[sharp]

        # Per-group arrays for the projection hot path.
        is_arc = self._kappa != 0.0
        self._line_idx = np.flatnonzero(~is_arc)
        self._arc_idx = np.flatnonzero(is_arc)
        li = self._line_idx
        self._l_ax = self._p0[li, 0].copy()
        self._l_ay = self._p0[li, 1].copy()
        self._l_ux = np.cos(self._psi0[li])
        self._l_uy = np.sin(self._psi0[li])
        self._l_s0 = self._s0[li].copy()
        self._l_len = self._len[li].copy()
        ai = self._arc_idx
        a_kappa = self._kappa[ai]
        self._a_r = 1.0 / np.abs(a_kappa)
        self._a_sgn = np.sign(a_kappa)
        # centre = P0 + (1 / kappa) n(psi0)
        self._a_cx = self._p0[ai, 0] - np.sin(self._psi0[ai]) / a_kappa
        self._a_cy = self._p0[ai, 1] + np.cos(self._psi0[ai]) / a_kappa
        self._a_alpha = np.arctan2(self._p0[ai, 1] - self._a_cy, self._p0[ai, 0] - self._a_cx)
        self._a_s0 = self._s0[ai].copy()
        self._a_len = self._len[ai].copy()
        self._a_theta = self._a_len / self._a_r  # swept angle of each arc
        self._l_s0_list = self._l_s0.tolist()
        seg_end = np.concatenate([self._s0[1:], [self._length]])
        self._l_end_list = seg_end[li].tolist()
        self._a_s0_list = self._a_s0.tolist()
        self._a_end_list = seg_end[ai].tolist()
        # Per-segment scalars for the few-segment (windowed) case.
        kap = np.where(is_arc, self._kappa, 1.0)
        # Segment ends as the next segment's start, so that the window lookup has no gaps.
        self._seg_end_list = np.concatenate([self._s0[1:], [self._length]]).tolist()
        self._p0x_list = self._p0[:, 0].tolist()
        self._p0y_list = self._p0[:, 1].tolist()
        self._cos0_list = np.cos(self._psi0).tolist()
        self._sin0_list = np.sin(self._psi0).tolist()
        self._r_list = np.where(is_arc, 1.0 / np.abs(kap), 0.0).tolist()
        self._sgn_list = np.sign(self._kappa).tolist()
        cx = np.where(is_arc, self._p0[:, 0] - np.sin(self._psi0) / kap, 0.0)
        cy = np.where(is_arc, self._p0[:, 1] + np.cos(self._psi0) / kap, 0.0)
        self._cx_list = cx.tolist()
        self._cy_list = cy.tolist()
        self._alpha_list = np.arctan2(self._p0[:, 1] - cy, self._p0[:, 0] - cx).tolist()
        self._s0_list = self._s0.tolist()
        self._psi0_list = self._psi0.tolist()
        self._kappa_list = self._kappa.tolist()
        self._len_list = self._len.tolist()

    # ----------------------------------------------------------------------------------------
    @property
    def waypoints(self) -> FloatArray:
        """The (W, 2) waypoints (m), read-only."""
        return self._waypoints

    @property
    def fillet_radii(self) -> FloatArray:
        """Fillet radius (m) at each interior waypoint, shape (W - 2,), read-only."""
        return self._radii

    @property
    def turn_angles(self) -> FloatArray:
        """Signed turn ``phi_k`` (rad, positive left) at each interior waypoint, shape (W - 2,)."""
        return self._turns

    @property
    def length(self) -> float:
        """Total arc length (m), also the end of the parameter range."""
        return self._length

    @property
    def arc_length(self) -> float:
        """Geometric length (m); equal to :attr:`length` since ``s`` is arc length."""
        return self._length

    @property
    def fillet_centres(self) -> FloatArray:
        """Centres (m) of the fillet arcs, in path order, shape (number of arcs, 2)."""
        return np.stack([self._a_cx, self._a_cy], axis=-1)

    def breakpoints(self) -> FloatArray:
        """Segment boundaries (line/arc tangent points and sharp corners), incl. 0 and length."""
        return np.concatenate([self._s0, [self._length]])

    def heading_jumps(self) -> tuple[FloatArray, FloatArray]:
        """Arc lengths of the sharp corners (fillet radius 0) and their signed turns (rad)."""
        return self._jump_s.copy(), self._jump_turn.copy()

    def _locate(self, s: ArrayLike) -> tuple[FloatArray, NDArray[np.intp], FloatArray, bool]:
        s_arr = np.asarray(s, dtype=float)
        scalar = s_arr.ndim == 0
        sc = np.clip(s_arr, 0.0, self._length)
        idx = np.clip(np.searchsorted(self._s0, sc, side="right") - 1, 0, self._n - 1)
        sigma = sc - self._s0[idx]
        return sc, idx, sigma, scalar

    def point(self, s: ArrayLike) -> FloatArray:
        """``p(s) = P0 + sigma sinc(kappa sigma / 2) (cos, sin)(psi0 + kappa sigma / 2)`` (m)."""
        _, idx, sigma, _ = self._locate(s)
        phi = self._kappa[idx] * sigma
        chord = sigma * np.sinc(phi / _TWO_PI)  # np.sinc(x) = sin(pi x) / (pi x)
        mid = self._psi0[idx] + 0.5 * phi
        return self._p0[idx] + chord[..., None] * np.stack([np.cos(mid), np.sin(mid)], axis=-1)

    def heading(self, s: ArrayLike) -> FloatArray | float:
        """``psi(s) = wrap(psi0 + kappa sigma)`` (rad); right-continuous at sharp corners."""
        _, idx, sigma, scalar = self._locate(s)
        psi = np.asarray(wrap_angle(self._psi0[idx] + self._kappa[idx] * sigma), dtype=float)
        return _scalar_or_array(psi, scalar)

    def curvature(self, s: ArrayLike) -> FloatArray | float:
        """``kappa(s)``: ``+-1/R`` on fillets (positive left), 0 on legs and at sharp corners (1/m)."""
        _, idx, _, scalar = self._locate(s)
        return _scalar_or_array(self._kappa[idx], scalar)

    def speed_factor(self, s: ArrayLike) -> FloatArray | float:
        """``h = |dp/ds| = 1`` everywhere (arc-length parameter)."""
        s_arr = np.asarray(s, dtype=float)
        return _scalar_or_array(np.ones_like(s_arr), s_arr.ndim == 0)

    def project(
        self, p: ArrayLike, s_hint: float | None = None, window: float | None = None
    ) -> PathProjection:
        """Exact closest point over the line and arc segments overlapping the search window.

        Lines: ``sigma = clip((p - P0) . t, a, b)``. Arcs (centre C, radius r, start angle alpha,
        turning sense ``sgn``): the angle of ``p`` about C measured from alpha in the turning
        sense, wrapped about the middle of the allowed sub-arc and clipped to it (the distance
        to a circle point grows with the angular separation, so this is the exact minimiser).
        ``[a, b]`` is the segment's part inside the window; only segments overlapping the window
        (a contiguous index range, found by bisection) are searched.
        See :meth:`Path.project` for the arguments.
        """
        px, py = _finite_xy(p)
        whole = s_hint is None or window is None
        lo, hi = self._window(s_hint, window)
        if whole:
            k0, k1 = 0, self._n
        else:
            k0 = bisect.bisect_left(self._seg_end_list, lo)
            k1 = bisect.bisect_right(self._s0_list, hi)
        if k1 - k0 <= _SCALAR_SEGMENTS:
            best_d2, best_seg, best_sigma, best_q = self._project_scalar(px, py, lo, hi, k0, k1)
        else:
            best_d2, best_seg, best_sigma, best_q = self._project_vector(px, py, lo, hi, whole)
        if best_d2 == math.inf:  # pragma: no cover - the window always meets a segment
            raise RuntimeError("projection window met no segment")
        k = best_seg
        sigma = best_sigma
        if sigma >= self._len_list[k] and k < self._n - 1:
            k += 1  # right-continuous: the end of a segment belongs to the next one
            sigma = 0.0
        s = self._s0_list[k] + sigma
        kappa = self._kappa_list[k]
        psi = self._psi0_list[k] + kappa * sigma
        psi = psi - _TWO_PI * math.ceil((psi - math.pi) / _TWO_PI)
        qx, qy = best_q
        e = -math.sin(psi) * (px - qx) + math.cos(psi) * (py - qy)
        return PathProjection(
            s=min(max(s, 0.0), self._length),
            point=np.array(best_q),
            heading=psi,
            cross_track=e,
            curvature=kappa,
            speed_factor=1.0,
            distance=math.sqrt(best_d2),
        )

    def _project_scalar(
        self, px: float, py: float, lo: float, hi: float, k0: int, k1: int
    ) -> tuple[float, int, float, tuple[float, float]]:
        """Closest point over segments ``k0 <= k < k1`` in plain floats (few segments)."""
        best_d2 = math.inf
        best_seg = k0
        best_sigma = 0.0
        best_q = (0.0, 0.0)
        for k in range(k0, k1):
            s0 = self._s0_list[k]
            a = min(max(lo - s0, 0.0), self._len_list[k])
            b = min(hi - s0, self._len_list[k])
            if a > b:
                continue
            if self._kappa_list[k] == 0.0:
                ux = self._cos0_list[k]
                uy = self._sin0_list[k]
                dx = px - self._p0x_list[k]
                dy = py - self._p0y_list[k]
                sigma = min(max(dx * ux + dy * uy, a), b)
                qx = self._p0x_list[k] + sigma * ux
                qy = self._p0y_list[k] + sigma * uy
            else:
                r = self._r_list[k]
                sgn = self._sgn_list[k]
                alpha = self._alpha_list[k]
                cx = self._cx_list[k]
                cy = self._cy_list[k]
                a /= r
                b /= r
                mid = 0.5 * (a + b)
                x = sgn * (math.atan2(py - cy, px - cx) - alpha) - mid
                x -= _TWO_PI * math.floor((x + math.pi) / _TWO_PI)
                delta = min(max(x + mid, a), b)
                th = alpha + sgn * delta
                qx = cx + r * math.cos(th)
                qy = cy + r * math.sin(th)
                sigma = delta * r
            d2 = (px - qx) ** 2 + (py - qy) ** 2
            if d2 < best_d2:
                best_d2, best_seg, best_sigma, best_q = d2, k, sigma, (qx, qy)
        return best_d2, best_seg, best_sigma, best_q

    def _project_vector(
        self, px: float, py: float, lo: float, hi: float, whole: bool
    ) -> tuple[float, int, float, tuple[float, float]]:
        """Closest point over the segments overlapping ``[lo, hi]``, vectorised per group."""
        best_d2 = math.inf
        best_seg = 0
        best_sigma = 0.0
        best_q = (0.0, 0.0)
        # Segments of each group overlapping [lo, hi] form a contiguous index range [j0, j1).
        if whole:
            j0, j1 = 0, len(self._l_s0_list)
        else:
            j0 = bisect.bisect_left(self._l_end_list, lo)
            j1 = bisect.bisect_right(self._l_s0_list, hi)
        if j1 > j0:
            if whole:
                a = 0.0
                b = self._l_len
            else:
                a = np.minimum(np.maximum(lo - self._l_s0[j0:j1], 0.0), self._l_len[j0:j1])
                b = np.minimum(hi - self._l_s0[j0:j1], self._l_len[j0:j1])
            ux = self._l_ux[j0:j1]
            uy = self._l_uy[j0:j1]
            dx = px - self._l_ax[j0:j1]
            dy = py - self._l_ay[j0:j1]
            t = np.minimum(np.maximum(dx * ux + dy * uy, a), b)
            ex = dx - t * ux
            ey = dy - t * uy
            d2 = ex * ex + ey * ey
            j = int(d2.argmin())
            best_d2 = float(d2[j])
            best_seg = int(self._line_idx[j0 + j])
            best_sigma = float(t[j])
            best_q = (px - float(ex[j]), py - float(ey[j]))
        if whole:
            j0, j1 = 0, len(self._a_s0_list)
        else:
            j0 = bisect.bisect_left(self._a_end_list, lo)
            j1 = bisect.bisect_right(self._a_s0_list, hi)
        if j1 > j0:
            r = self._a_r[j0:j1]
            sgn = self._a_sgn[j0:j1]
            alpha = self._a_alpha[j0:j1]
            cx = self._a_cx[j0:j1]
            cy = self._a_cy[j0:j1]
            if whole:
                a = 0.0
                b = self._a_theta[j0:j1]
            else:
                a = np.minimum(np.maximum(lo - self._a_s0[j0:j1], 0.0), self._a_len[j0:j1]) / r
                b = np.minimum(hi - self._a_s0[j0:j1], self._a_len[j0:j1]) / r
            mid = 0.5 * (a + b)
            x = sgn * (np.arctan2(py - cy, px - cx) - alpha) - mid
            x -= _TWO_PI * np.floor((x + math.pi) / _TWO_PI)
            delta = np.minimum(np.maximum(x + mid, a), b)
            th = alpha + sgn * delta
            ex = px - cx - r * np.cos(th)
            ey = py - cy - r * np.sin(th)
            d2 = ex * ex + ey * ey
            j = int(d2.argmin())
            seg = int(self._arc_idx[j0 + j])
            # Ties (a line end meeting an arc start) go to the lower s.
            if d2[j] < best_d2 or (d2[j] == best_d2 and seg < best_seg):
                best_d2 = float(d2[j])
                best_seg = seg
                best_sigma = float(delta[j] * r[j])
                best_q = (px - float(ex[j]), py - float(ey[j]))
        return best_d2, best_seg, best_sigma, best_q


class SampledPath(Path):
    """A polyline through vertices ``x_k`` carrying parameters ``s_k`` (strictly increasing, ``s_0 = 0``).

    With ``ds_k = s_{k+1} - s_k``, segment vector ``D_k = x_{k+1} - x_k``, length ``l_k = |D_k|``
    and direction ``psi_k = atan2(D_k)``:

    * ``p(s) = x_k + (s - s_k) / ds_k D_k`` on ``[s_k, s_{k+1}]`` (linear in s);
    * ``heading(s) = psi_k`` of the containing segment (right-continuous at vertices);
    * ``speed_factor(s) = h_k = l_k / ds_k`` (piecewise constant);
    * curvature: at interior vertex k the heading change over the neighbouring segments per unit
      length, ``kappa_k = wrap(psi_k - psi_{k-1}) / ((l_{k-1} + l_k) / 2)``; at the end vertices the
      neighbouring interior value (0 for a single segment); ``kappa(s)`` interpolates the vertex
      values linearly in s. For a circle of radius R sampled with chord c this gives
      ``2 asin(c / 2R) / c ~ 1/R (1 + c^2 / 24 R^2)``. A path that knows its curvature exactly
      (:func:`formation_path`) passes it as ``curvature`` instead.

    Args:
        points: (P, 2) vertices (m), P >= 2, finite, no two consecutive equal.
        s: (P,) parameters, strictly increasing from 0; default the cumulative chord length
            (then ``h = 1``).
        curvature: optional (P,) curvature at the vertices (1/m), used instead of the estimate.

    Raises:
        ValueError: wrong shapes, fewer than 2 points, NaN / inf, repeated consecutive points,
            ``s`` not strictly increasing or not starting at 0.
    """

    def __init__(
        self, points: ArrayLike, s: ArrayLike | None = None, curvature: ArrayLike | None = None
    ) -> None:
        xy = np.array(points, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"points must have shape (P, 2), got {xy.shape}")
        if xy.shape[0] < 2:
            raise ValueError(f"a SampledPath needs at least 2 points, got {xy.shape[0]}")
        if not np.all(np.isfinite(xy)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(xy), axis=1))[0])
            raise ValueError(f"point {bad} is not finite: {xy[bad].tolist()}")
        d = np.diff(xy, axis=0)
        seg_len = np.hypot(d[:, 0], d[:, 1])
        if np.any(seg_len <= 1e-12):
            k = int(np.flatnonzero(seg_len <= 1e-12)[0])
            raise ValueError(f"points {k} and {k + 1} coincide ({xy[k].tolist()}): remove the repeat")
        if s is None:
            sv = np.concatenate([[0.0], np.cumsum(seg_len)])
        else:
            sv = np.array(s, dtype=float)
            if sv.shape != (xy.shape[0],):
                raise ValueError(f"s must have shape ({xy.shape[0]},) like the points, got {sv.shape}")
            if not np.all(np.isfinite(sv)):
                raise ValueError("s must be finite")
            if sv[0] != 0.0:
                raise ValueError(
                    f"s must start at 0 (the parameter range is [0, length]), got s[0] = {sv[0]}"
                )
            if np.any(np.diff(sv) <= 0.0):
                k = int(np.flatnonzero(np.diff(sv) <= 0.0)[0])
                raise ValueError(
                    f"s must be strictly increasing: s[{k}] = {sv[k]} >= s[{k + 1}] = {sv[k + 1]}"
                )
        ds = np.diff(sv)
        psi = np.arctan2(d[:, 1], d[:, 0])
        n_seg = len(ds)
        kv = np.zeros(xy.shape[0])
        if n_seg >= 2:
            dpsi = np.asarray(wrap_angle(np.diff(psi)), dtype=float).reshape(n_seg - 1)
            kv[1:-1] = dpsi / (0.5 * (seg_len[:-1] + seg_len[1:]))
            kv[0] = kv[1]
            kv[-1] = kv[-2]
        if curvature is not None:
            kv = np.array(curvature, dtype=float)
            if kv.shape != (xy.shape[0],) or not np.all(np.isfinite(kv)):
                raise ValueError(f"curvature must be ({xy.shape[0]},) finite values like the points")

        self._xy = xy
        self._xy.flags.writeable = False
        self._s = sv
        self._s.flags.writeable = False
        self._ds = ds
        self._seg_len = seg_len
        self._psi = psi
        self._h = seg_len / ds
        self._kv = kv
        self._n = n_seg
        self._length = float(sv[-1])
        self._arc_length = float(np.sum(seg_len))
        self._d = d

    # Hot-path arrays and lists of point() and project(), built together on first use: many
    # paths (the craft's actual-motion lines, escape candidates) are sampled but never
    # projected on. Plain attributes once built, so later reads cost nothing extra.
    _LAZY_TABLES = frozenset(
        {"_x", "_y", "_ax", "_ay", "_dx", "_dy", "_inv_l2", "_s_list", "_ds_list", "_psi_list"}
        | {"_cos_list", "_sin_list", "_h_list", "_kv_list", "_ax_list", "_ay_list", "_dx_list", "_dy_list"}
    )

    def __getattr__(self, name: str) -> Any:
        if name in SampledPath._LAZY_TABLES and "_xy" in self.__dict__:
            self._build_tables()
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _build_tables(self) -> None:
        xy, d = self._xy, self._d
        self._x = xy[:, 0].copy()
        self._y = xy[:, 1].copy()
        self._ax = xy[:-1, 0].copy()
        self._ay = xy[:-1, 1].copy()
        self._dx = d[:, 0].copy()
        self._dy = d[:, 1].copy()
        self._inv_l2 = 1.0 / (self._seg_len * self._seg_len)
        self._s_list = self._s.tolist()
        self._ds_list = self._ds.tolist()
        self._psi_list = self._psi.tolist()
        self._cos_list = np.cos(self._psi).tolist()
        self._sin_list = np.sin(self._psi).tolist()
        self._h_list = self._h.tolist()
        self._kv_list = self._kv.tolist()
        self._ax_list = self._ax.tolist()
        self._ay_list = self._ay.tolist()
        self._dx_list = self._dx.tolist()
        self._dy_list = self._dy.tolist()

    @property
    def points(self) -> FloatArray:
        """The (P, 2) vertices (m), read-only."""
        return self._xy

    @property
    def s_values(self) -> FloatArray:
        """The (P,) vertex parameters, read-only."""
        return self._s

    @property
    def length(self) -> float:
        """End of the parameter range ``s_{P-1}``."""
        return self._length

    @property
    def arc_length(self) -> float:
        """Geometric length ``sum_k l_k`` (m)."""
        return self._arc_length

    def breakpoints(self) -> FloatArray:
        """The vertex parameters ``s_k``."""
        return self._s.copy()

    def _segment(self, s: ArrayLike) -> tuple[NDArray[np.intp], bool]:
        s_arr = np.asarray(s, dtype=float)
        idx = np.clip(np.searchsorted(self._s, s_arr, side="right") - 1, 0, self._n - 1)
        return idx, s_arr.ndim == 0

    def point(self, s: ArrayLike) -> FloatArray:
        """Linear interpolation of the vertices in s (m), shape ``(..., 2)``."""
        s_arr = np.asarray(s, dtype=float)
        return np.stack([np.interp(s_arr, self._s, self._x), np.interp(s_arr, self._s, self._y)], axis=-1)

    def heading(self, s: ArrayLike) -> FloatArray | float:
        """Direction ``psi_k`` (rad) of the containing segment."""
        idx, scalar = self._segment(s)
        return _scalar_or_array(self._psi[idx], scalar)

    def curvature(self, s: ArrayLike) -> FloatArray | float:
        """Vertex curvature estimates ``kappa_k`` interpolated linearly in s (1/m)."""
        s_arr = np.asarray(s, dtype=float)
        return _scalar_or_array(np.interp(s_arr, self._s, self._kv), s_arr.ndim == 0)

    def speed_factor(self, s: ArrayLike) -> FloatArray | float:
        """``h_k = l_k / ds_k`` of the containing segment."""
        idx, scalar = self._segment(s)
        return _scalar_or_array(self._h[idx], scalar)

    def _window_segments(self, s_hint: float | None, window: float | None) -> tuple[float, float, int, int]:
        """The search window ``[lo, hi]`` of :meth:`project` and its segments ``i0 .. i1 - 1``.

        ``i0`` is the segment containing ``lo`` and ``i1 - 1`` the one containing ``hi`` (at
        least one segment). Shared by :meth:`project` and the batched projections of
        ``marine_cas_env/guidance/projection.py``, which must search the same segments.
        """
        lo, hi = self._window(s_hint, window)
        n = self._n
        s_list = self._s_list
        i0 = min(max(bisect.bisect_right(s_list, lo) - 1, 0), n - 1)
        i1 = min(max(bisect.bisect_left(s_list, hi), i0 + 1), n)
        return lo, hi, i0, i1

    def project(
        self, p: ArrayLike, s_hint: float | None = None, window: float | None = None
    ) -> PathProjection:
        """Closest point of the polyline over the segments overlapping the search window.

        For segment k: ``t = clip((p - x_k) . D_k / l_k^2, 0, 1)``, further clipped on the first
        and last segment of the window to the window's part; foot ``x_k + t D_k``; the smallest
        distance wins (lowest s on ties). Cost: a dozen numpy operations on the window's segments.
        See :meth:`Path.project` for the arguments.
        """
        px, py = _finite_xy(p)
        lo, hi, i0, i1 = self._window_segments(s_hint, window)
        n = self._n
        s_list = self._s_list
        dx = px - self._ax[i0:i1]
        dy = py - self._ay[i0:i1]
        sx = self._dx[i0:i1]
        sy = self._dy[i0:i1]
        t = (dx * sx + dy * sy) * self._inv_l2[i0:i1]
        np.clip(t, 0.0, 1.0, out=t)
        t_lo = (lo - s_list[i0]) / self._ds_list[i0]
        if t[0] < t_lo:
            t[0] = t_lo
        t_hi = (hi - s_list[i1 - 1]) / self._ds_list[i1 - 1]
        if t[-1] > t_hi:
            t[-1] = t_hi
        ex = dx - t * sx
        ey = dy - t * sy
        d2 = ex * ex + ey * ey
        j = int(d2.argmin())
        k = i0 + j
        tk = float(t[j])
        qx = self._ax_list[k] + tk * self._dx_list[k]
        qy = self._ay_list[k] + tk * self._dy_list[k]
        s = s_list[k] + tk * self._ds_list[k]
        kappa = self._kv_list[k] + tk * (self._kv_list[k + 1] - self._kv_list[k])
        kh = k + 1 if (tk >= 1.0 and k < n - 1) else k  # right-continuous heading at a vertex
        e = -self._sin_list[kh] * (px - qx) + self._cos_list[kh] * (py - qy)
        return PathProjection(
            s=s,
            point=np.array((qx, qy)),
            heading=self._psi_list[kh],
            cross_track=e,
            curvature=kappa,
            speed_factor=self._h_list[kh],
            distance=math.sqrt(float(d2[j])),
        )


def formation_path(
    base: Path, along_offset: float, lateral_offset: float, spacing: float = 0.5
) -> SampledPath:
    """The formation path of one craft (docs/design.md §3), sampled with ``s = gamma``.

    ``p_i(gamma) = p0(gamma) + R(psi0(gamma)) [m_i, d_i] = p0 + m_i t0 + d_i n0``, with ``m_i``
    the along-track offset (m, positive ahead) and ``d_i`` the lateral offset (m, positive to
    port/left), ``t0``, ``n0`` the base tangent and left normal. Since ``dt0/dgamma = kappa h0 n0``
    and ``dn0/dgamma = -kappa h0 t0``, for an arc-length base (``h0 = 1``)
    ``dp_i/dgamma = (1 - d_i kappa) t0 + m_i kappa n0`` and
    ``h_i = |dp_i/dgamma| = sqrt((1 - d_i kappa)^2 + (m_i kappa)^2)`` (1 on straight legs). The
    returned path estimates it per segment as chord length / delta gamma.

    Curvature (docs/reliability.md, "Formation-path curvature"): on a piece of the base with
    constant ``kappa`` the offset curve turns at ``dpsi_i/dgamma = kappa`` while moving
    ``h_i`` metres per unit gamma, so its curvature is exactly ``kappa_i = kappa / h_i``; this is
    what :meth:`SampledPath.curvature` returns (not a finite-difference estimate). Where the base
    curvature jumps (a fillet's tangent points), an along-track offset ``m_i != 0`` gives the
    offset curve a corner: its direction turns by ``atan2(m_i kappa, 1 - d_i kappa)`` at that
    point (the rotating offset ``m_i t0`` starts to swing). That corner is a heading step of the
    path, not a curvature: ``|kappa_i| <= max |kappa| / (1 - d_i kappa)`` holds everywhere, the
    curvature of the inner parallel curve, finite because of the fold check below.

    All craft share the parameter gamma; the formation holds when all gammas are equal.

    Args:
        base: the nominal path ``p0``.
        along_offset: ``m_i`` (m).
        lateral_offset: ``d_i`` (m).
        spacing: gamma step of the samples (the base's breakpoints are added, so fillet tangent
            points are kept exactly).

    Raises:
        ValueError: non-finite offsets or spacing; ``1 - d_i kappa(gamma) <= 0`` somewhere (the
            lateral offset lies on the inside of a turn tighter than ``|d_i|``: the offset path
            folds); a non-zero offset on a base with sharp corners (the offset path would jump:
            give the corners fillets of radius > |d_i|).
    """
    m = float(along_offset)
    d = float(lateral_offset)
    if not (math.isfinite(m) and math.isfinite(d)):
        raise ValueError(f"formation offsets must be finite, got along={m}, lateral={d}")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
    if m != 0.0 or d != 0.0:
        jump_s, jump_turn = base.heading_jumps()
        if len(jump_s):
            raise ValueError(
                f"the base path has a sharp corner at gamma = {float(jump_s[0]):.3f} "
                f"(turn {math.degrees(float(jump_turn[0])):.1f} deg): a formation offset "
                f"[{m:g}, {d:g}] m would jump there; give the corners fillets of radius > |d| = {abs(d):g} m"
            )
    gamma = base.parameter_grid(spacing, include_breakpoints=True)
    kappa = np.asarray(base.curvature(gamma), dtype=float)
    fold = 1.0 - d * kappa
    if np.any(fold <= 1e-6):
        k = int(np.argmin(fold))
        raise ValueError(
            f"lateral offset d = {d:g} m folds the formation path at gamma = {gamma[k]:.3f}: "
            f"1 - d kappa = {fold[k]:.4f} <= 0 (curvature {kappa[k]:.4f} 1/m, turn radius "
            f"{1.0 / abs(kappa[k]):.3f} m on the offset's side); use a fillet radius larger than |d|"
        )
    psi = np.asarray(base.heading(gamma), dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    p0 = base.point(gamma)
    pts = np.stack([p0[:, 0] + m * c - d * s, p0[:, 1] + m * s + d * c], axis=-1)
    # kappa_i = (dpsi_i / dgamma) / |dp_i / dgamma| = kappa h0 / (h0 h) = kappa / h.
    h = np.hypot(fold, m * kappa)
    return SampledPath(pts, gamma, curvature=kappa / h)
