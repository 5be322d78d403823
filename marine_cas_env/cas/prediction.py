"""Collision prediction with a time-varying dynamic window (TVDW), docs/design.md §4.2 and 4.3, paper section 3.

Symbols (docs/design.md §1 conventions: world x east, y north, angles counter-clockwise from +x):

* Window ``W = [t0, t0 + delta]``, ``delta = v0 / a + zeta`` (:func:`window_length`): ``v0`` the
  own speed at ``t0``, ``a`` the maximum braking deceleration, ``zeta`` a safety horizon.
* Obstacle prediction by the paper's model (1), ``x' = v cos(theta)``, ``y' = v sin(theta)``,
  ``theta' = omega``, with ``v``, ``omega`` constant over the window. Its exact solution is the
  arc (chord form, exact for ``omega = 0`` too; :func:`propagate_obstacle`)
  ``p(tau) = p0 + v tau sinc(omega tau / 2) (cos, sin)(theta0 + omega tau / 2)``,
  ``sinc(u) = sin(u) / u``.
* Own prediction along the plan (:class:`OwnPlan`): ``gamma(tau) = clip(gamma0 + gamma_rate tau,
  0, L)`` and ``P_v(tau) = path.point(gamma(tau))``.
* ``eps = R_vh + R_ob + m + k_sigma sigma``, ``sigma`` the track's position standard deviation
  (root of the largest eigenvalue of its covariance). ``d(t) = |P_v(t) - P_o(t)|``. No collision
  in ``W`` if ``d(t) >= eps`` for every sample ``t`` of ``W`` (the common, cheap case: a handful
  of vectorised numpy operations, no Python loop over time).
* Otherwise the conflict interval ``[t_i, t_f]``: the times during which the obstacle's disk of
  radius ``eps`` overlaps the band ``B_vh`` swept by the own planned path over ``W``, i.e.
  ``D(t) = dist(P_o(t), polyline of the own plan over W) < eps``; of the (possibly several) runs
  of such times the one containing the first predicted collision sample (first ``d(t) < eps``) is
  taken, its ends refined by linear interpolation of ``D(t) - eps`` between samples. If the
  obstacle is nearly static (estimated speed below ``static_speed``), ``t_f = t0 + delta``.
  ``Delta_t_ob = t_f - t_i``.
* ``gamma_i`` (the paper's ``gamma_g`` before the margin, ``P_v(t_i) = P_v(gamma_g)``) is the
  first own path parameter, over the window's band, whose path point is within ``eps`` of the
  obstacle's sweep over ``[t_i, t_f]`` (the polyline through its predicted positions); ``gamma_f``
  the last one. ``[gamma_i, gamma_f]`` is the stretch of the own path the obstacle occupies during
  the conflict: speed correction stops short of ``gamma_i``, a re-plan rejoins beyond ``gamma_f``.

Choice of the action (:func:`choose_action`), docs/design.md §4.3: the paper's section 4 sentence swaps its
actions i) and ii); its sections 4.2 and 5 and its rationale ("if the projected paths overlap for
a long period of time, the safest approach is to locally deform the vehicle path") give the rule
used here: ``Delta_t_ob < Delta_t_thr`` -> speed correction, ``Delta_t_ob >= Delta_t_thr`` -> path
re-planning around a static virtual obstacle (the obstacle's sweep over ``[t_i, t_f]``, inflated
by ``eps``). Default ``Delta_t_thr = 15 s``, the paper's value.

Modelling choices the paper leaves open: ``eps`` is constant over the window (the position
uncertainty is that of the estimate, not grown with the horizon: ``zeta`` bounds the horizon
instead); a stale estimate (``track.time < t0``) is propagated from its own time, so the
obstacle is predicted at the same absolute times as the own craft; the own prediction starts at
the plan's point ``path.point(gamma0)``, not at the measured position (the caller passes the plan
it is executing: mission path at the mission rate, corrected rate during a speed correction, or
the local re-planned path).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas import dense
from marine_cas_env.guidance.path import Path
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]

__all__ = [
    "PredictionParams",
    "OwnPlan",
    "ConflictPrediction",
    "window_length",
    "propagate_obstacle",
    "predict_conflict",
    "predict_conflicts",
    "may_conflict_within",
    "choose_action",
    "DEFAULT_THRESHOLD",
]

#: The paper's Delta_t_thr (s).
DEFAULT_THRESHOLD = 15.0

_TWO_PI = 2.0 * math.pi
_EMPTY2 = np.empty((0, 2))
_EMPTY2.setflags(write=False)
_EMPTY1 = np.empty(0)
_EMPTY1.setflags(write=False)


def _check(name: str, value: float, *, positive: bool = False) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if not positive and value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class PredictionParams:
    """Parameters of the TVDW collision prediction.

    Attributes:
        zeta: safety horizon ``zeta`` of ``delta = v0 / a + zeta`` (s, >= 0).
        time_step: sampling step of the window (s, > 0); the samples are ``linspace(t0, t0 +
            delta, n)`` with ``n = ceil(delta / time_step) + 1``, so the step is at most this.
        safety_margin: ``m`` added to ``eps`` (m, >= 0).
        k_sigma: multiplier of the track's position standard deviation in ``eps`` (>= 0).
        static_speed: an obstacle slower than this is nearly static (m/s, >= 0): ``t_f = t0 +
            delta``.
    """

    zeta: float = 60.0
    time_step: float = 0.5
    safety_margin: float = 2.0
    k_sigma: float = 2.0
    static_speed: float = 0.2

    def __post_init__(self) -> None:
        _check("PredictionParams.zeta", self.zeta)
        _check("PredictionParams.time_step", self.time_step, positive=True)
        _check("PredictionParams.safety_margin", self.safety_margin)
        _check("PredictionParams.k_sigma", self.k_sigma)
        _check("PredictionParams.static_speed", self.static_speed)


def window_length(own_speed: float, max_deceleration: float, zeta: float) -> float:
    """Window length ``delta = v0 / a + zeta`` (s): the time to stop from ``v0`` plus ``zeta``.

    ``v0 = |own_speed|`` (m/s), ``a = max_deceleration`` (m/s^2, > 0), ``zeta`` (s, >= 0).

    Raises:
        ValueError: non-finite input, ``a <= 0`` or ``zeta < 0``.
    """
    if not math.isfinite(own_speed):
        raise ValueError(f"own_speed must be finite, got {own_speed!r}")
    _check("max_deceleration", max_deceleration, positive=True)
    _check("zeta", zeta)
    return abs(float(own_speed)) / float(max_deceleration) + float(zeta)


def propagate_obstacle(
    position: ArrayLike, course: float, speed: float, turn_rate: float, times: ArrayLike
) -> FloatArray:
    """Positions of an obstacle moving by model (1) with constant ``v`` and ``omega``, shape (K, 2).

    ``p(tau) = p0 + v tau sinc(omega tau / 2) (cos, sin)(theta0 + omega tau / 2)``, the exact arc
    of radius ``v / |omega|`` (a straight line for ``omega = 0``), for ``tau`` = ``times`` (s since
    the state ``(p0, theta0 = course, v = speed, omega = turn_rate)``; any shape (K,)).
    """
    tau = np.asarray(times, dtype=float)
    p0 = np.asarray(position, dtype=float)
    phi = turn_rate * tau
    chord = speed * tau * np.sinc(phi / _TWO_PI)  # np.sinc(x) = sin(pi x) / (pi x)
    mid = course + 0.5 * phi
    out = np.empty(tau.shape + (2,))
    out[..., 0] = p0[0] + chord * np.cos(mid)
    out[..., 1] = p0[1] + chord * np.sin(mid)
    return out


@dataclass(frozen=True)
class OwnPlan:
    """The own craft's current plan: a path and a constant rate of its parameter.

    ``gamma(tau) = clip(gamma0 + gamma_rate tau, 0, L)`` and ``P_v(tau) = path.point(gamma(tau))``
    for ``tau`` the time from now (s); ``L = path.length``. ``gamma_rate`` is the planned
    ``gamma_dot`` (parameter units per second: m/s on arc-length paths; the surge speed is
    ``h(gamma) gamma_dot``).

    ``offset`` (m, (2,)) and ``offset_decay`` (s) describe a craft that is not on the path:
    ``P_v(tau) = path.point(gamma(tau)) + offset exp(-tau / offset_decay)``, the offset being
    the craft's position minus ``path.point(gamma0)`` and the decay the path follower's
    convergence time (about ``Delta / u`` for line-of-sight guidance of lookahead ``Delta``). The
    default (no offset) is the paper's prediction along the path itself.

    Raises:
        ValueError: non-finite ``gamma0`` or ``gamma_rate``, or ``gamma_rate < 0``.
    """

    path: Path
    gamma0: float
    gamma_rate: float
    offset: tuple[float, float] = (0.0, 0.0)
    offset_decay: float = math.inf

    def __post_init__(self) -> None:
        if not math.isfinite(self.gamma0):
            raise ValueError(f"OwnPlan.gamma0 must be finite, got {self.gamma0!r}")
        _check("OwnPlan.gamma_rate", self.gamma_rate)
        if not all(math.isfinite(v) for v in self.offset):
            raise ValueError(f"OwnPlan.offset must be finite, got {self.offset!r}")
        if not (self.offset_decay > 0.0):
            raise ValueError(f"OwnPlan.offset_decay must be > 0 (inf allowed), got {self.offset_decay!r}")

    def offset_at(self, tau: FloatArray) -> NDArray[np.complex128] | None:
        """``offset exp(-tau / offset_decay)`` as complex numbers (K,), or None without an offset."""
        if self.offset[0] == 0.0 and self.offset[1] == 0.0:
            return None
        z = complex(self.offset[0], self.offset[1])
        if math.isinf(self.offset_decay):
            return np.full(np.shape(tau), z, dtype=np.complex128)
        return z * np.exp(-np.asarray(tau, dtype=float) / self.offset_decay)

    def gamma_at(self, times_from_now: ArrayLike) -> FloatArray | float:
        """``gamma(tau) = clip(gamma0 + gamma_rate tau, 0, L)``; a float for a scalar ``tau``."""
        tau = np.asarray(times_from_now, dtype=float)
        g = np.clip(self.gamma0 + self.gamma_rate * tau, 0.0, self.path.length)
        return float(g) if g.ndim == 0 else g

    def positions(self, times_from_now: ArrayLike) -> FloatArray:
        """``P_v(tau)`` (path point plus the decaying offset), shape (K, 2) for ``tau`` of shape (K,)."""
        out = self.path.point(self.gamma_at(times_from_now))
        off = self.offset_at(np.asarray(times_from_now, dtype=float))
        if off is None:
            return out
        return out + np.stack([off.real, off.imag], axis=-1)


@dataclass(frozen=True)
class ConflictPrediction:
    """Result of one TVDW prediction of the own plan against one track.

    Arrays are read-only by convention. Conflict fields are ``None`` (and the sweep empty) when
    ``collision`` is False.

    Attributes:
        track_id: the track's id.
        collision: some sample of ``W`` has ``d(t) < eps``.
        eps: ``R_vh + R_ob + m + k_sigma sigma`` (m).
        t0: start of the window (s, absolute).
        delta: window length (s); ``W = [t0, t0 + delta]``.
        times: (K,) sample times (s, absolute).
        own_positions: (K, 2) predicted own positions ``P_v(t)`` (m).
        obstacle_positions: (K, 2) predicted obstacle positions ``P_o(t)`` (m).
        distances: (K,) ``d(t) = |P_v(t) - P_o(t)|`` (m).
        min_distance: ``min d(t)`` (m).
        t_min: time of ``min d(t)`` (s, absolute).
        nearly_static: the track's speed is below ``static_speed``.
        t_collision: first sample time with ``d(t) < eps`` (s, absolute).
        t_i: start of the conflict interval (s, absolute).
        t_f: end of the conflict interval (s, absolute; ``t0 + delta`` if nearly static).
        delta_t_ob: ``t_f - t_i`` (s).
        gamma_i: first own path parameter within ``eps`` of the obstacle's sweep over
            ``[t_i, t_f]`` (the paper's ``P_v(gamma_g)`` before the margin).
        gamma_f: last such parameter (over the window's band).
        conflict_obstacle_positions: (M, 2) the obstacle's predicted positions over
            ``[t_i, t_f]`` (end points included), the sweep that makes the static virtual obstacle.
        conflict_times: (M,) their times (s, absolute).
    """

    track_id: int
    collision: bool
    eps: float
    t0: float
    delta: float
    times: FloatArray
    own_positions: FloatArray
    obstacle_positions: FloatArray
    distances: FloatArray
    min_distance: float
    t_min: float
    nearly_static: bool
    t_collision: float | None = None
    t_i: float | None = None
    t_f: float | None = None
    delta_t_ob: float | None = None
    gamma_i: float | None = None
    gamma_f: float | None = None
    conflict_obstacle_positions: FloatArray = field(default_factory=lambda: _EMPTY2)
    conflict_times: FloatArray = field(default_factory=lambda: _EMPTY1)


def _position_std(cov: FloatArray) -> float:
    """``sqrt(lambda_max)`` of a 2x2 covariance in closed form (= ``TrackEstimate.position_std``).

    ``lambda_max = (a + c) / 2 + sqrt(((a - c) / 2)^2 + b^2)`` for ``[[a, b], [b, c]]`` (the
    symmetric part), clamped at 0.
    """
    a = float(cov[0, 0])
    c = float(cov[1, 1])
    b = 0.5 * (float(cov[0, 1]) + float(cov[1, 0]))
    lam = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
    return math.sqrt(max(lam, 0.0))


_ARANGE: FloatArray = np.arange(1024.0)
#: Turn rates below this (rad/s) are propagated as straight lines in the hot path: the arc
#: coefficient u / (i omega) loses precision as omega -> 0; at this value both errors are ~1e-6 m
#: (v = 2 m/s, 100 s).
_OMEGA_STRAIGHT = 1e-10
#: Parameter spacing of the cached path tables used for the own prediction (path units).
TABLE_SPACING = 0.25
#: Tolerance (m) of the simplified polyline of a path used as the own band ``B_vh``.
BAND_TOLERANCE = 0.01


class _PathTable:
    """Cached samplings of a path: dense ``(s, x, y)`` and, on first use, its simplified polyline.

    The simplification (Douglas-Peucker, the costlier part) is only needed by the conflict
    interval of a predicted collision (the band ``B_vh``), so it is computed lazily: most
    tables, such as the craft's actual-motion line built every decision, never need it.
    """

    __slots__ = ("s", "x", "y", "_points", "_simple")

    def __init__(self, s: FloatArray, points: FloatArray) -> None:
        self.s = np.ascontiguousarray(s)
        self.x = np.ascontiguousarray(points[:, 0])
        self.y = np.ascontiguousarray(points[:, 1])
        self._points = points
        self._simple: tuple[FloatArray, FloatArray] | None = None

    def _simplified(self) -> tuple[FloatArray, FloatArray]:
        if self._simple is None:
            keep = _simplify(self._points, BAND_TOLERANCE)
            self._simple = (self.s[keep].copy(), self._points[keep].copy())
            self._points = None  # type: ignore[assignment]
        return self._simple

    @property
    def simple_s(self) -> FloatArray:
        """Path parameters (m) of the simplified polyline's vertices."""
        return self._simplified()[0]

    @property
    def simple_xy(self) -> FloatArray:
        """The simplified polyline's vertices, (V, 2) (m)."""
        return self._simplified()[1]


_TABLES: weakref.WeakKeyDictionary[Path, _PathTable] = weakref.WeakKeyDictionary()


def _simplify(xy: FloatArray, tol: float) -> NDArray[np.intp]:
    """Douglas-Peucker: indices of the vertices kept so that no dropped one is ``> tol`` off."""
    n = len(xy)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a = xy[i]
        ab = xy[j] - a
        ap = xy[i + 1 : j] - a
        den = float(ab @ ab)
        t = np.clip(dense.matvec(ap, ab) / den, 0.0, 1.0) if den > 0.0 else np.zeros(len(ap))
        dev = np.hypot(ap[:, 0] - t * ab[0], ap[:, 1] - t * ab[1])
        k = int(dev.argmax())
        if dev[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep)


def _path_table(path: Path) -> _PathTable:
    """Cached dense sampling of an (immutable) path, breakpoints included, and its simplification.

    Own positions are linear interpolations in the dense table (spacing :data:`TABLE_SPACING`):
    exact on straight pieces, corners and
    :class:`~marine_cas_env.guidance.path.SampledPath` segments; on an arc of radius ``R`` the
    chord error is ``R (1 - cos(ds / 2R)) ~ ds^2 / 8R`` (under 1 mm for ``ds = 0.25``,
    ``R >= 8 m``). It replaces ``path.point`` (about 4x slower) on the hot path. The simplified
    polyline (Douglas-Peucker, :data:`BAND_TOLERANCE`) keeps straight legs as single segments,
    so distances to the band cost a few segments per leg.
    """
    try:
        table = _TABLES.get(path)
    except TypeError:  # an unhashable Path subclass: no caching
        table = None
    if table is None:
        pts, sv = path.resampled(TABLE_SPACING, include_breakpoints=True)
        table = _PathTable(sv, pts)
        try:
            _TABLES[path] = table
        except TypeError:
            pass
    return table


def _table_points(path: Path, gamma: FloatArray) -> FloatArray:
    """Path points at ``gamma`` (K,) interpolated in the cached table, shape (K, 2)."""
    return _table_complex(path, gamma).view(np.float64).reshape(-1, 2)


def _table_complex(path: Path, gamma: FloatArray) -> NDArray[np.complex128]:
    """Path points at ``gamma`` (K,) as complex numbers ``x + i y`` (the (K, 2) view is free)."""
    table = _path_table(path)
    out = np.empty(len(gamma), dtype=np.complex128)
    out.real = np.interp(gamma, table.s, table.x)
    out.imag = np.interp(gamma, table.s, table.y)
    return out


def _window_samples(
    plan: OwnPlan, delta: float, dt: float
) -> tuple[FloatArray, FloatArray, NDArray[np.complex128]]:
    """Relative sample times ``tau`` (K,), own parameters ``gamma(tau)`` (K,), own positions (K,).

    ``tau_k = k delta / (K - 1)``, ``K = max(2, ceil(delta / dt) + 1)``; positions as complex
    numbers ``x + i y``.
    """
    global _ARANGE
    n = max(2, math.ceil(delta / dt - 1e-9) + 1)
    if n > len(_ARANGE):
        _ARANGE = np.arange(float(2 * n))
    tau = _ARANGE[:n] * (delta / (n - 1))
    gamma = plan.gamma0 + plan.gamma_rate * tau
    length = plan.path.length
    if plan.gamma0 < 0.0 or plan.gamma0 + plan.gamma_rate * delta > length:
        np.minimum(np.maximum(gamma, 0.0, out=gamma), length, out=gamma)
    own = _table_complex(plan.path, gamma)
    off = plan.offset_at(tau)
    if off is not None:
        own = own + off
    return tau, gamma, own


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """``min_j dist(points_k, segment [a_j, b_j])`` for (K, 2) points and (S, 2) segments: (K,)."""
    abx = (b[:, 0] - a[:, 0])[None, :]
    aby = (b[:, 1] - a[:, 1])[None, :]
    apx = points[:, 0, None] - a[None, :, 0]
    apy = points[:, 1, None] - a[None, :, 1]
    den = abx * abx + aby * aby
    t = (apx * abx + apy * aby) / np.where(den > 0.0, den, 1.0)
    np.clip(t, 0.0, 1.0, out=t)
    ex = apx - t * abx
    ey = apy - t * aby
    return np.sqrt((ex * ex + ey * ey).min(axis=1))


def _polyline(points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Segment end points of a polyline (a single point gives one degenerate segment)."""
    if len(points) == 1:
        return points, points
    return points[:-1], points[1:]


def _crossing(x0: float, x1: float, f0: float, f1: float, level: float) -> float:
    """Linear interpolation of where ``f`` crosses ``level`` between ``(x0, f0)`` and ``(x1, f1)``."""
    den = f1 - f0
    if den == 0.0:
        return x0
    frac = min(max((level - f0) / den, 0.0), 1.0)
    return x0 + frac * (x1 - x0)


def _conflict(
    track: TrackEstimate,
    plan: OwnPlan,
    t0: float,
    delta: float,
    tau: FloatArray,
    gamma: FloatArray,
    own: FloatArray,
    obs: FloatArray,
    d: FloatArray,
    eps: float,
    tau_shift: float,
    params: PredictionParams,
) -> dict[str, object]:
    """The conflict interval, ``gamma_i``, ``gamma_f`` and the sweep (the rare, costlier case)."""
    times = t0 + tau
    # Band B_vh swept by the own plan over W: the simplified path polyline between the window's
    # first and last own parameters.
    g_lo, g_hi = float(gamma[0]), float(gamma[-1])
    table = _path_table(plan.path)
    inner = (table.simple_s > g_lo) & (table.simple_s < g_hi)
    band = np.concatenate([own[:1], table.simple_xy[inner], own[-1:]]) if g_hi > g_lo else own[:1]
    a, b = _polyline(band)
    dband = _segment_distance(obs, a, b)  # D(t)
    k_c = int(np.argmax(d < eps))  # first collision sample
    inside = dband < eps
    inside[k_c] = True  # d >= D, so this only guards against rounding
    n = len(tau)
    outside_before = np.flatnonzero(~inside[:k_c])
    s = int(outside_before[-1]) + 1 if len(outside_before) else 0
    outside_after = np.flatnonzero(~inside[k_c:])
    e = k_c + int(outside_after[0]) - 1 if len(outside_after) else n - 1
    t_i = float(times[0]) if s == 0 else _crossing(times[s - 1], times[s], dband[s - 1], dband[s], eps)
    if e == n - 1:
        t_f = float(times[-1])
    else:
        t_f = _crossing(times[e], times[e + 1], dband[e], dband[e + 1], eps)
    nearly_static = track.speed < params.static_speed
    if nearly_static:
        t_f = t0 + delta
    # The obstacle's sweep over [t_i, t_f].
    mid = times[(times > t_i) & (times < t_f)]
    sweep_t = np.concatenate([[t_i], mid, [t_f]])
    sweep = propagate_obstacle(
        track.position, track.course, track.speed, track.turn_rate, sweep_t - t0 + tau_shift
    )
    sa, sb = _polyline(sweep)
    # gamma_i, gamma_f on the own samples plus the band's vertices (corners), restricted to the
    # sweep's bounding box grown by eps (farther vertices have a distance >= eps) and one more
    # vertex each side for the interpolation.
    gb = np.unique(np.concatenate([gamma, table.simple_s[inner]]))
    pts = _table_points(plan.path, gb)
    lo = sweep.min(axis=0) - eps
    hi = sweep.max(axis=0) + eps
    near = np.all((pts >= lo) & (pts <= hi), axis=1)
    if not near.any():
        near[:] = True
    sel = near.copy()
    sel[1:] |= near[:-1]
    sel[:-1] |= near[1:]
    dv = np.full(len(gb), np.inf)
    dv[sel] = _segment_distance(pts[sel], sa, sb)  # distance of each vertex to the sweep
    hit = np.flatnonzero(dv < eps)
    if len(hit):
        j, last = int(hit[0]), int(hit[-1])
        gamma_i = float(gb[0]) if j == 0 else _crossing(gb[j - 1], gb[j], dv[j - 1], dv[j], eps)
        if last == len(gb) - 1:
            gamma_f = float(gb[-1])
        else:
            gamma_f = _crossing(gb[last], gb[last + 1], dv[last], dv[last + 1], eps)
    else:  # grazing between vertices: the closest one
        j = int(dv.argmin())
        gamma_i = gamma_f = float(gb[j])
    return {
        "t_collision": float(times[k_c]),
        "t_i": t_i,
        "t_f": t_f,
        "delta_t_ob": t_f - t_i,
        "gamma_i": gamma_i,
        "gamma_f": gamma_f,
        "conflict_obstacle_positions": sweep,
        "conflict_times": sweep_t,
    }


def predict_conflicts(
    tracks: Sequence[TrackEstimate],
    plan: OwnPlan,
    t0: float,
    own_speed: float,
    own_radius: float,
    max_deceleration: float,
    params: PredictionParams = PredictionParams(),
) -> list[ConflictPrediction]:
    """:func:`predict_conflict` for several tracks, sharing the window and the own prediction.

    The obstacles are propagated together, ``(T, K, 2)`` in one pass; only the tracks with a
    predicted collision go through the conflict-interval computation. Results in track order.
    """
    _check("own_radius", own_radius)
    delta = window_length(own_speed, max_deceleration, params.zeta)
    if not tracks:
        return []
    tau, gamma, own_c = _window_samples(plan, delta, params.time_step)
    own = own_c.view(np.float64).reshape(-1, 2)
    # Model (1) in complex form, z = x + i y, u = vx + i vy = v e^{i theta0}, tt the time since
    # the estimate: z(tt) = z0 + (u / (i omega)) (e^{i omega tt} - 1) for omega != 0 and
    # z0 + u tt for omega = 0; written z = A + B e^{R tt} + C tt with per-track coefficients
    # (collected as Python numbers, one array per coefficient).
    coef: list[list[complex]] = [[], [], [], []]  # A, B, R, C
    shift: list[float] = []
    eps: list[float] = []
    speed: list[float] = []
    base = own_radius + params.safety_margin
    for tr in tracks:
        z0 = complex(tr.position[0], tr.position[1])
        u = complex(tr.velocity[0], tr.velocity[1])
        w = float(tr.turn_rate)
        if abs(w) > _OMEGA_STRAIGHT:
            b = u / (1j * w)
            coef[0].append(z0 - b)
            coef[1].append(b)
            coef[2].append(1j * w)
            coef[3].append(0j)
        else:
            coef[0].append(z0)
            coef[1].append(0j)
            coef[2].append(0j)
            coef[3].append(u)
        shift.append(t0 - tr.time)
        speed.append(abs(u))
        eps.append(base + tr.radius + params.k_sigma * _position_std(tr.position_cov))
    c = np.array(coef, dtype=np.complex128)[..., None]  # (4, T, 1)
    tt = tau + np.array(shift)[:, None]  # (T, K)
    z = c[0] + c[1] * np.exp(c[2] * tt) + c[3] * tt
    dist = np.abs(own_c - z)
    kmin = dist.argmin(axis=1).tolist()
    times = t0 + tau
    for arr in (own_c, own, z, dist, times, gamma):
        arr.flags.writeable = False  # shared by the results (views)
    out: list[ConflictPrediction] = []
    for k, tr in enumerate(tracks):
        obs = z[k].view(np.float64).reshape(-1, 2)
        dk = dist[k]
        dmin = float(dk[kmin[k]])
        extra: dict[str, object] = {}
        if dmin < eps[k]:
            extra = _conflict(tr, plan, t0, delta, tau, gamma, own, obs, dk, eps[k], shift[k], params)
        out.append(
            ConflictPrediction(
                track_id=tr.track_id,
                collision=bool(extra),
                eps=eps[k],
                t0=float(t0),
                delta=delta,
                times=times,
                own_positions=own,
                obstacle_positions=obs,
                distances=dk,
                min_distance=dmin,
                t_min=float(times[kmin[k]]),
                nearly_static=speed[k] < params.static_speed,
                **extra,  # type: ignore[arg-type]
            )
        )
    return out


#: Metres added to the bound of :func:`may_conflict_within` against rounding: the complex form of
#: model (1) cancels terms of size ``|u| / |omega|`` (up to ~1e10 m at the smallest turn rate
#: propagated as an arc), which leaves errors of ~1e-5 m.
REACH_SLACK = 0.01


def may_conflict_within(
    track: TrackEstimate,
    centre: FloatArray,
    reach: float,
    t0: float,
    horizon: float,
    own_radius: float,
    params: PredictionParams = PredictionParams(),
) -> bool:
    """Whether :func:`predict_conflicts` could predict a collision with ``track`` at a sample
    time ``t <= t0 + horizon`` for an own plan that stays within ``reach`` (m) of ``centre``.

    False only when it cannot: the obstacle moves at most ``|u| |tt|`` from its estimate in a
    time ``tt`` (the arc of model (1) is at least its chord), ``|tt| <= |t0 - t_track| + horizon
    + time_step``, so it stays farther than ``eps`` (:func:`predict_conflicts`' radius) from
    every own position if ``|p_track - centre| - |u| |tt| - reach - slack >= eps``
    (docs/architecture.md §5).
    """
    dx = float(track.position[0]) - float(centre[0])
    dy = float(track.position[1]) - float(centre[1])
    speed = math.hypot(float(track.velocity[0]), float(track.velocity[1]))
    tt = abs(t0 - track.time) + horizon + params.time_step
    eps = own_radius + params.safety_margin + track.radius + params.k_sigma * _position_std(track.position_cov)
    return math.hypot(dx, dy) - speed * tt - reach - REACH_SLACK < eps


def predict_conflict(
    track: TrackEstimate,
    plan: OwnPlan,
    t0: float,
    own_speed: float,
    own_radius: float,
    max_deceleration: float,
    params: PredictionParams = PredictionParams(),
) -> ConflictPrediction:
    """TVDW collision prediction of the own ``plan`` against one ``track`` (see the module doc).

    Args:
        track: the obstacle estimate (position, velocity, covariance, radius, turn rate, time).
        plan: the own plan being executed, with ``plan.gamma0`` the own parameter at ``t0``.
        t0: current time (s), the start of the window.
        own_speed: ``v0`` (m/s) for the window length.
        own_radius: ``R_vh`` (m).
        max_deceleration: ``a`` (m/s^2, > 0).
        params: :class:`PredictionParams`.

    Returns:
        A :class:`ConflictPrediction`; ``collision`` False if ``d(t) >= eps`` on all of ``W``.
    """
    return predict_conflicts([track], plan, t0, own_speed, own_radius, max_deceleration, params)[0]


def choose_action(
    prediction: ConflictPrediction, threshold: float = DEFAULT_THRESHOLD
) -> Literal["speed", "replan"] | None:
    """The avoidance action for a prediction (docs/design.md §4.3, which resolves the paper's contradiction).

    ``None`` without a predicted collision; ``"speed"`` (speed correction, temporal
    deconfliction) if ``Delta_t_ob < Delta_t_thr``; ``"replan"`` (path re-planning around a
    static virtual obstacle, spatial deconfliction) if ``Delta_t_ob >= Delta_t_thr``. The
    paper's section 4 sentence states the opposite assignment; its sections 4.2 and 5 and its
    rationale (long overlaps call for deforming the path) fix this one.
    """
    if not prediction.collision or prediction.delta_t_ob is None:
        return None
    return "speed" if prediction.delta_t_ob < threshold else "replan"
