"""``velocity_obstacle``: a reactive velocity-obstacle avoider around cooperative path following.

A reference avoider for the benchmark (issue 4, item 3): it shows what a purely reactive,
one-step method achieves against the paper's predictive CAS. One controller per craft reads
only its own info (own state and plan, its tracker's tracks, its teammates' broadcasts and the
static polygons it has seen), every decision step:

1. **Desired velocity.** The :class:`~marine_cas_env.guidance.follower.CooperativePathFollower`
   gives the coordinated surge ``u_d = clip(h (v_L + v_c), 0, u_max)`` (m/s) and the LOS course
   ``chi_d = psi_P - atan(e / Delta)`` (rad): ``v_des = u_d (cos chi_d, sin chi_d)``.
2. **Candidates.** The zero velocity, ``n_speeds - 1`` speeds in ``(0, u_max]`` times ``n_courses``
   courses in the window ``theta +- min(pi, r_max T_turn)`` about the current heading (what the
   craft can reach within ``T_turn`` seconds), and ``v_des`` itself when it lies in that window.
3. **Time to collision of a manoeuvre.** A candidate of course change ``D = wrap(chi - theta)`` is
   flown as a turn at ``r_max`` for ``t_D = |D| / r_max`` (s), which moves the craft along the
   chord ``s_D = 2 (u_0 / r_max) sin(|D| / 2)`` (m) in the direction ``theta + D / 2`` (``u_0`` the
   current speed), then a straight run at the candidate velocity ``v``. With the time to
   collision ``tau(p, w)`` of a point leaving the origin at velocity ``w`` towards a disk at ``p``,
   ``tau = (p.w - sqrt((p.w)^2 - |w|^2 (|p|^2 - R^2))) / |w|^2`` (s; ``inf`` when the discriminant
   is negative or ``p.w <= 0``), the manoeuvre collides at
   ``tau_turn = tau(p, s_D / t_D - v_o)`` if that is ``<= t_D``, else at
   ``t_D + tau(p + v_o t_D - s_D, v - v_o)``. ``v`` is inside the obstacle's velocity obstacle
   (Fiorini & Shiller 1998) when that time is ``<= T``, the horizon. All candidates and
   obstacles are evaluated in one numpy pass.

   * tracked vessels (``info["tracks"]``, position extrapolated from the track time, velocity
     low-passed per track, see :meth:`VelocityObstacleController._smoothed_velocities`):
     ``R = R_vh + R_ob + margin + k_sigma sigma_pos`` (m), horizon ``T_d``;
   * teammates (``info["broadcasts"]``, position extrapolated from the broadcast time at the
     broadcast heading and speed ``v_B``): reciprocal VO (van den Berg et al. 2008), each side
     taking half of the avoidance: the own velocity ``v`` is replaced by ``2 v - v_A`` (``v_A`` the
     current own velocity), and the own displacement ``s`` by ``2 s - v_A t``; plain VO with
     ``reciprocal=False``; ``R = R_vh + R_team + margin``, horizon ``T_t``;
   * static polygons (``info["static_obstacles"]``) as zero-velocity edges inflated into capsules
     of radius ``R = R_vh + margin`` (the exact Minkowski sum of a segment and a disk): the time
     to enter a capsule is the least of the entry times into its two end disks (the formula
     above) and into its two side strips, ``t = (sign(d0) R - d0) / (n.v)`` with ``d0`` the signed
     distance of the craft to the edge line (kept when the entry point projects inside the
     edge), the vertex disks shared by adjacent edges being evaluated once
     (:func:`polygon_time_to_collision`); only edges within ``u_max T_s + R`` are considered;
     horizon ``T_s``.

   A craft already inside an inflated region (margin violated) counts a candidate as colliding
   (``tau = 0``) only if it closes the distance, so it may always back out.
4. **Choice.** Among the candidates outside every VO, the one of least cost (m/s)
   ``J(v) = |v - v_des| + w_u max(0, u_d - |v|) + w_s |v - v_prev| + b_stbd n_stbd(v) + b_c n_c(v)``:
   the speed-keeping term (plain nearest-velocity choice creeps to a halt in front of a polygon
   the LOS course points into), a smoothness term towards the previous choice (``w_s < 1`` keeps
   ``v_des`` the optimum once it is free), ``n_stbd(v)`` the contacts in the COLREG give-way
   sector (relative bearing in ``[-10, 112.5]`` deg, clockwise from the bow: head-on or crossing
   from starboard) that ``v`` passes closely leaving them to starboard (``p x w < 0``): a small
   bias towards the COLREG starboard turn (rules 14, 15); and ``n_c(v)`` the committed vessels
   ``v`` would pass on the other side. **Commitment** (hysteresis): when a vessel's VO first
   contains ``v_des``, the side on which the chosen velocity passes it is kept; a head-on vessel
   (each sees the other within ``head_on_sector`` of its bow) is committed to the starboard
   pass until its CPA at the current velocity is behind, any other until ``v_des`` leaves its
   VO. With no free candidate the penalty fallback ``J(v) + w_tau / min_o tau_o(v)`` picks the
   least bad one.
5. **Action.** ``u_ref = |v*|``, ``r_ref = sat(k wrap(chi* - theta), r_max)`` with ``chi*`` the
   chosen course; when the chosen velocity is ``v_des`` itself the follower's own LOS yaw rate
   (with its curvature feed-forward) is used, so with no conflict the avoider *is* cooperative
   path following. The heading stands for the course over ground (no sideslip in the kinematic
   model). Encoded with :func:`~marine_cas_env.env.actions.encode_action`.

Known limits (what the comparison is meant to show): constant-velocity prediction (a turning
vessel such as ``paper_fig6``'s is mis-predicted), a one-step greedy choice with no notion of
a conflict's duration, and no path re-planning: a polygon that blocks the path is skirted only
as far as the velocity space allows, and a concave pocket can hold a craft whose LOS course
points into it. In clutter the outcome is sensitive to the settings: on ``paper_fig1`` the
defaults clear the island and its pocket, but with a coarser grid (``n_speeds=7``) or the
speed-keeping weight 1 instead of 2 the wing craft are drawn into the pocket and meet there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.info import info_view
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.follower import FollowerParams
from marine_cas_env.guidance.los import los_course
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_EPS = 1e-9

#: Side codes of a committed vessel: pass leaving it to port, to starboard, head-on (starboard pass).
_TO_PORT, _TO_STARBOARD, _HEAD_ON = 1, -1, 2


@dataclass(frozen=True)
class VOParams:
    """Settings of the velocity-obstacle avoider.

    Attributes:
        dynamic_horizon: ``T_d``, VO time horizon for tracked vessels (s).
        teammate_horizon: ``T_t``, VO time horizon for teammates (s).
        static_horizon: ``T_s``, VO time horizon for static polygons (s).
        safety_margin: added to ``R_vh + R_ob`` for tracked vessels (m).
        teammate_margin: added to ``R_vh + R_team`` for teammates (m).
        static_margin: added to ``R_vh`` for static polygons (m).
        k_sigma: multiple of the track's position standard deviation added to its radius.
        velocity_smoothing: ``T_v`` (s), time constant of the per-track low-pass of the track
            velocities (0: raw tracker velocities).
        teammate_radius: collision radius assumed for teammates (m); None = the own radius
            (broadcasts carry no radius).
        reciprocal: reciprocal half-responsibility (RVO) with teammates, who also avoid;
            False treats them as non-reacting (plain VO).
        n_speeds: number of candidate speeds, evenly spaced in ``[0, u_max]``.
        n_courses: number of candidate courses, evenly spaced over the window.
        turn_time: ``T_turn`` (s): the course window is ``theta +- min(pi, r_max T_turn)``.
        speed_keep_weight: ``w_u``, cost per m/s of speed below the desired speed.
        smoothness_weight: ``w_s`` (< 1), cost per m/s of change from the previous choice.
        starboard_bias: ``b_stbd`` (m/s), cost of passing a give-way-sector contact leaving it
            to starboard.
        commit_penalty: ``b_c`` (m/s), cost of passing a committed vessel on the other side.
        colreg_sector: relative bearings (rad, clockwise from the bow) of the contacts the
            starboard bias applies to: head-on and crossing from starboard.
        colreg_clearance: the starboard bias applies to passes with ``DCPA < R + colreg_clearance`` (m).
        head_on_sector: half-width (rad) of the bow sectors of the head-on test.
        ttc_weight: ``w_tau`` (m), weight of ``1 / tau`` in the no-free-candidate fallback.
        static_hard_horizon: ``T_h`` (s): a candidate whose manoeuvre enters a polygon inflated
            by ``R_hard = R_vh + static_hard_margin + u_0^2 / (2 a)`` (``u_0`` the current speed,
            ``a`` the braking deceleration: the run-out of a stop) within ``T_h`` is excluded,
            also from the no-free-candidate fallback, which otherwise trades a polygon's time
            to collision against the desired velocity; the zero velocity is never excluded
            (the craft stops rather than enter). 0 (the default of ``velocity_obstacle``): off.
        static_hard_margin: see ``static_hard_horizon`` (m).
        yaw_gain: ``k`` (1/s), gain from the course error to the yaw-rate reference.
        follower: gains of the cooperative path follower that gives the desired velocity.
    """

    dynamic_horizon: float = 60.0
    teammate_horizon: float = 10.0
    static_horizon: float = 20.0
    safety_margin: float = 3.0
    teammate_margin: float = 2.0
    static_margin: float = 2.5
    k_sigma: float = 2.0
    velocity_smoothing: float = 5.0
    teammate_radius: float | None = None
    reciprocal: bool = True
    n_speeds: int = 9
    n_courses: int = 37
    turn_time: float = 9.0
    speed_keep_weight: float = 2.0
    smoothness_weight: float = 0.5
    starboard_bias: float = 0.4
    commit_penalty: float = 1.5
    colreg_sector: tuple[float, float] = (math.radians(-10.0), math.radians(112.5))
    colreg_clearance: float = 20.0
    head_on_sector: float = math.radians(10.0)
    ttc_weight: float = 10.0
    static_hard_horizon: float = 0.0
    static_hard_margin: float = 0.5
    yaw_gain: float = 0.8
    follower: FollowerParams = field(default_factory=FollowerParams)

    def __post_init__(self) -> None:
        positive = ("dynamic_horizon", "teammate_horizon", "static_horizon", "turn_time", "yaw_gain")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"VOParams.{name} must be a finite number > 0, got {value!r}")
        non_negative = (
            "safety_margin",
            "teammate_margin",
            "static_margin",
            "k_sigma",
            "velocity_smoothing",
            "speed_keep_weight",
            "smoothness_weight",
            "starboard_bias",
            "commit_penalty",
            "colreg_clearance",
            "head_on_sector",
            "ttc_weight",
            "static_hard_horizon",
            "static_hard_margin",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"VOParams.{name} must be a finite number >= 0, got {value!r}")
        if self.n_speeds < 2 or self.n_courses < 3:
            raise ValueError(
                f"VOParams needs n_speeds >= 2 and n_courses >= 3, got {self.n_speeds}, {self.n_courses}"
            )
        if self.static_hard_horizon > self.static_horizon:
            raise ValueError(
                f"VOParams.static_hard_horizon ({self.static_hard_horizon}) must not exceed "
                f"static_horizon ({self.static_horizon})"
            )
        if self.teammate_radius is not None and not (self.teammate_radius > 0.0):
            raise ValueError(f"VOParams.teammate_radius must be > 0 or None, got {self.teammate_radius!r}")


def disc_time_to_collision(
    rel_position: FloatArray, rel_velocity: FloatArray, radius: FloatArray
) -> FloatArray:
    """Time (s) until a point leaving the origin at ``rel_velocity`` enters disks.

    Args:
        rel_position: disk centres relative to the point, ``p`` (m): (..., 2), broadcast
            against ``rel_velocity`` (e.g. (O, 2) or (C, O, 2)).
        rel_velocity: velocities of the point relative to each disk, ``w`` (m/s): (..., 2).
        radius: combined radii ``R`` (m), broadcast against the leading shape (e.g. (O,)).

    Returns:
        The broadcast leading shape: ``tau = (p.w - sqrt((p.w)^2 - |w|^2 (|p|^2 - R^2))) / |w|^2``
        when the ray meets the disk ahead, ``inf`` otherwise; inside a disk (``|p| <= R``) ``0``
        when ``p.w > 0`` (closing), ``inf`` when opening.
    """
    p = np.asarray(rel_position, dtype=float)
    w = np.asarray(rel_velocity, dtype=float)
    pw = p[..., 0] * w[..., 0] + p[..., 1] * w[..., 1]
    ww = w[..., 0] ** 2 + w[..., 1] ** 2
    c = p[..., 0] ** 2 + p[..., 1] ** 2 - np.asarray(radius, dtype=float) ** 2
    disc = pw**2 - ww * c
    hit = (disc >= 0.0) & (pw > 0.0) & (ww > _EPS)
    tau = np.where(hit, (pw - np.sqrt(np.maximum(disc, 0.0))) / np.where(ww > _EPS, ww, 1.0), np.inf)
    return np.where(c <= 0.0, np.where(pw > 0.0, 0.0, np.inf), tau)


def _strip_entry(
    v: FloatArray, a: FloatArray, seg_b: FloatArray, radius: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Side-strip entry times of inflated segments, shared by the capsule and polygon tests.

    ``t = (sign(d0) R - d0) / (n.v)`` with ``d0 = -n.A`` (see :func:`capsule_time_to_collision`),
    ``inf`` where the strip is not entered. Returns ``(t, d0, along0, length, tx, ty)``.
    """
    ab = np.asarray(seg_b, dtype=float) - a
    length = np.hypot(ab[..., 0], ab[..., 1])
    tx = ab[..., 0] / np.maximum(length, _EPS)
    ty = ab[..., 1] / np.maximum(length, _EPS)
    d0 = ty * a[..., 0] - tx * a[..., 1]  # n = (-ty, tx); d0 = n.(0 - A)
    along0 = -(tx * a[..., 0] + ty * a[..., 1])  # the point's coordinate along A->B
    rate = -ty * v[..., 0] + tx * v[..., 1]  # n.v
    along_rate = tx * v[..., 0] + ty * v[..., 1]
    sign = np.where(d0 >= 0.0, 1.0, -1.0)
    moving = np.abs(rate) > _EPS
    t_line = (sign * radius - d0) / np.where(moving, rate, 1.0)
    s_hit = along0 + along_rate * t_line
    ok = (
        moving
        & (np.abs(d0) > radius)
        & (rate * sign < 0.0)
        & (t_line >= 0.0)
        & (s_hit >= 0.0)
        & (s_hit <= length)
    )
    return np.where(ok, t_line, np.inf), d0, along0, length, tx, ty


def capsule_time_to_collision(
    velocities: FloatArray, seg_a: FloatArray, seg_b: FloatArray, radius: float
) -> FloatArray:
    """Time (s) until a point leaving the origin at ``velocities`` enters inflated static segments.

    Each segment A-B (relative to the point, m) inflated by ``radius`` is a capsule: a rectangle
    of half-width ``R`` along it plus disks of radius ``R`` at A and B. The entry time is the least
    of the disk entry times (:func:`disc_time_to_collision`) and the side-strip entry time
    ``t = (sign(d0) R - d0) / (n.v)`` (``d0 = -n.A`` the signed distance of the point to the
    segment's line, ``n`` its unit normal; kept when ``|d0| > R``, ``t >= 0``, the point
    approaches the line and the entry point projects inside ``[0, L]`` along the segment).

    Args:
        velocities: (C, 2) velocities (m/s).
        seg_a: segment starts relative to the point (m): (E, 2), or (C, E, 2) per velocity.
        seg_b: segment ends, same shape as ``seg_a`` (m).
        radius: inflation ``R`` (m).

    Returns:
        (C, E) entry times; inside a capsule already, ``0`` for velocities that close on the
        segment's nearest point and ``inf`` for those that open.
    """
    v = np.asarray(velocities, dtype=float)[:, None, :]  # (C, 1, 2)
    a = np.asarray(seg_a, dtype=float)
    b = np.asarray(seg_b, dtype=float)
    tau = np.minimum(disc_time_to_collision(a, v, radius), disc_time_to_collision(b, v, radius))
    t_strip, _, along0, length, tx, ty = _strip_entry(v, a, b, radius)
    tau = np.minimum(tau, t_strip)
    # Inside the capsule already (margin violated): only closing velocities collide.
    s_near = np.clip(along0, 0.0, length)
    near_x = a[..., 0] + s_near * tx
    near_y = a[..., 1] + s_near * ty
    inside = np.hypot(near_x, near_y) <= radius
    closing = v[..., 0] * near_x + v[..., 1] * near_y > 0.0
    return np.where(inside, np.where(closing, 0.0, np.inf), tau)


def polygon_time_to_collision(
    velocities: FloatArray, vertices: FloatArray, seg_a: FloatArray, seg_b: FloatArray, radius: float
) -> FloatArray:
    """Least time (s) until a point leaving the origin at ``velocities`` enters any inflated edge.

    The same union of capsules as :func:`capsule_time_to_collision` reduced over the edges, but
    with each vertex disk evaluated once (edges share their end vertices): the minimum of the
    vertex-disk entry times (:func:`disc_time_to_collision`) and the side-strip entry times;
    ``0`` for velocities that close on an edge whose capsule already contains the point.

    Args:
        velocities: (C, 2) velocities (m/s).
        vertices: vertices relative to the point (m): (V, 2), or (C, V, 2) per velocity.
        seg_a: edge starts relative to the point (m): (E, 2), or (C, E, 2).
        seg_b: edge ends, same shape as ``seg_a`` (m).
        radius: inflation ``R`` (m).

    Returns:
        (C,) least entry time. Unlike :func:`capsule_time_to_collision`, a point already inside an
        edge's strip that opens from the edge may still be reported to enter one of its end
        disks later (conservative).
    """
    v = np.asarray(velocities, dtype=float)[:, None, :]
    tau = disc_time_to_collision(vertices, v, radius).min(axis=1)
    a = np.asarray(seg_a, dtype=float)
    t_strip, d0, along0, length, tx, ty = _strip_entry(v, a, seg_b, radius)
    tau = np.minimum(tau, t_strip.min(axis=1))
    inside = (np.abs(d0) <= radius) & (along0 >= 0.0) & (along0 <= length)
    if np.any(inside):
        near_x = a[..., 0] + along0 * tx
        near_y = a[..., 1] + along0 * ty
        closing = inside & (v[..., 0] * near_x + v[..., 1] * near_y > 0.0)
        tau = np.where(np.any(closing, axis=1), 0.0, tau)
    return tau


def manoeuvre_time(tau_turn: FloatArray, tau_after: FloatArray, t_turn: FloatArray) -> FloatArray:
    """Time to collision of a turn of ``t_turn`` (s) followed by a straight run.

    ``tau = tau_turn`` if the turn itself collides (``tau_turn <= t_turn``), else
    ``t_turn + tau_after``; shapes (C, O), (C, O) and (C,).
    """
    t = t_turn[:, None]
    return np.where((t > 0.0) & (tau_turn <= t), tau_turn, t + tau_after)


def arc_polygon_time(
    heading: float,
    speed: float,
    yaw_rate: float,
    offsets: FloatArray,
    velocities: FloatArray,
    vertices: FloatArray,
    seg_a: FloatArray,
    seg_b: FloatArray,
    radius: float,
    pieces: int = 6,
) -> FloatArray:
    """(C,) time (s) until each manoeuvre, flown on its true arc, enters the inflated polygons.

    The turn of ``D = offsets`` (rad) at ``r = yaw_rate`` (rad/s, > 0) and ``u_0 = speed`` (m/s)
    from ``heading`` follows ``p(t) = (u_0 / r) sigma (sin(theta + sigma r t) - sin theta,
    cos theta - cos(theta + sigma r t))``, ``sigma = sign(D)``, for ``t_D = |D| / r``; it is cut
    into ``pieces`` chords (a chord of the whole turn, as in the velocity obstacles, misses the
    arc by up to its sagitta ``(u_0 / r)(1 - cos(D / 2))``, 3 m for a 90 deg turn at 1.8 m/s and
    10 deg/s), then the straight run at ``velocities``. Polygon geometry relative to the craft
    (m), as in :func:`polygon_time_to_collision`.
    """
    d = np.asarray(offsets, dtype=float)
    sigma = np.where(d >= 0.0, 1.0, -1.0)
    t_turn = np.abs(d) / yaw_rate
    rho = speed / yaw_rate
    tau = np.full(d.shape[0], np.inf)
    start = np.zeros((d.shape[0], 2))
    for k in range(1, pieces + 1):
        t_k = t_turn * k / pieces
        ang = heading + sigma * yaw_rate * t_k
        end = rho * sigma[:, None] * np.stack(
            [np.sin(ang) - math.sin(heading), math.cos(heading) - np.cos(ang)], axis=1
        )
        dt = t_turn / pieces
        w = (end - start) / np.maximum(dt, _EPS)[:, None]
        sh = start[:, None, :]
        hit = polygon_time_to_collision(w, vertices[None] - sh, seg_a[None] - sh, seg_b[None] - sh, radius)
        t0 = t_turn * (k - 1) / pieces
        tau = np.where(np.isinf(tau) & (dt > 0.0) & (hit <= dt), t0 + hit, tau)
        start = end
    sh = start[:, None, :]
    after = polygon_time_to_collision(
        np.asarray(velocities, dtype=float), vertices[None] - sh, seg_a[None] - sh, seg_b[None] - sh, radius
    )
    return np.where(np.isinf(tau), t_turn + after, tau)


@dataclass(frozen=True)
class VODecision:
    """What the avoider decided this step (kept for inspection and tests).

    Attributes:
        desired_velocity: ``v_des`` (m/s, world frame).
        chosen_velocity: ``v*`` (m/s, world frame).
        free: whether ``v*`` lies outside every VO (False: penalty fallback).
        desired_free: whether ``v_des`` itself was free (and inside the course window).
        n_obstacles: number of disks and capsules considered.
    """

    desired_velocity: FloatArray
    chosen_velocity: FloatArray
    free: bool
    desired_free: bool
    n_obstacles: int


class VelocityObstacleController:
    """One craft's velocity-obstacle avoider (see the module docstring for the method).

    Args:
        mission: the craft's mission (own path, vessel parameters, mission speed).
        params: avoider settings.
    """

    def __init__(self, mission: MissionInfo, params: VOParams | None = None) -> None:
        self.mission = mission
        self.params = params or VOParams()
        vessel = mission.vessel
        self.follower = mission_follower(mission, self.params.follower)
        p = self.params
        self._speeds = np.linspace(0.0, vessel.max_speed, p.n_speeds)
        self._half_window = min(math.pi, vessel.max_yaw_rate * p.turn_time)
        offsets = np.linspace(-self._half_window, self._half_window, p.n_courses)
        if self._half_window >= math.pi:
            offsets = offsets[:-1]  # -pi and +pi are the same course
        speed_grid, offset_grid = np.meshgrid(self._speeds[1:], offsets, indexing="ij")
        # Candidate grid: the zero velocity, speeds x course offsets, and a slot for v_des.
        self._grid_speeds = np.concatenate([[0.0], speed_grid.ravel(), [0.0]])
        self._grid_offsets = np.concatenate([[0.0], offset_grid.ravel(), [0.0]])
        self._team_radius = vessel.radius if p.teammate_radius is None else p.teammate_radius
        self._edges: tuple[tuple[int, ...], FloatArray, FloatArray, NDArray[np.int_]] | None = None
        self._sides: dict[int, int] = {}
        self._velocities: dict[int, tuple[float, FloatArray]] = {}
        self._previous: FloatArray | None = None
        self.last_decision: VODecision | None = None

    def reset(self, seed: int | None) -> None:
        """Start an episode: forget the projection hint, cached edges, commitments and filters."""
        self.follower.reset()
        self._edges = None
        self._sides = {}
        self._velocities = {}
        self._previous = None
        self.last_decision = None

    # ------------------------------------------------------------------ pieces
    def _candidates(self, heading: float, v_des: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(C, 2) candidate velocities, their speeds and course changes; the last one is ``v_des``."""
        u_des = math.hypot(v_des[0], v_des[1])
        speeds = self._grid_speeds.copy()
        offsets = self._grid_offsets.copy()
        speeds[-1] = u_des
        offsets[-1] = float(wrap_angle(math.atan2(v_des[1], v_des[0]) - heading)) if u_des > _EPS else 0.0
        course = heading + offsets
        vel = np.empty((speeds.shape[0], 2))
        vel[:, 0] = speeds * np.cos(course)
        vel[:, 1] = speeds * np.sin(course)
        return vel, speeds, offsets

    def _polygon_edges(
        self, static_obstacles: Mapping[int, Any]
    ) -> tuple[FloatArray, FloatArray, NDArray[np.int_]]:
        """Edges of the polygons seen so far: starts (E, 2), ends (E, 2) and, for each edge, the
        index of the edge ending at its start (so a vertex is listed once). Cached per id set."""
        keys = tuple(sorted(int(k) for k in static_obstacles))
        if self._edges is not None and self._edges[0] == keys:
            return self._edges[1], self._edges[2], self._edges[3]
        starts, ends, previous = [], [], []
        offset = 0
        for key in keys:
            v = np.asarray(static_obstacles[key], dtype=float)
            starts.append(v)
            ends.append(np.roll(v, -1, axis=0))
            previous.append(offset + np.roll(np.arange(len(v)), 1))
            offset += len(v)
        if not starts:
            self._edges = (keys, np.empty((0, 2)), np.empty((0, 2)), np.empty(0, dtype=int))
        else:
            self._edges = (keys, np.concatenate(starts), np.concatenate(ends), np.concatenate(previous))
        return self._edges[1], self._edges[2], self._edges[3]

    def _smoothed_velocities(self, tracks: Sequence[TrackEstimate], now: float) -> FloatArray:
        """(O, 2) track velocities low-passed per track id (m/s).

        ``v_s <- v_s + a (v_track - v_s)``, ``a = dt / (T_v + dt)`` with ``dt`` the time since the
        track's last smoothing step and ``T_v`` = ``velocity_smoothing`` (0: raw velocities). The
        KF's velocity noise (a few tenths of m/s at 1 Hz fixes) would otherwise swing the VO
        cones of distant vessels by tens of metres over the horizon.
        """
        t_v = self.params.velocity_smoothing
        out = np.empty((len(tracks), 2))
        memory: dict[int, tuple[float, FloatArray]] = {}
        for j, track in enumerate(tracks):
            v = np.asarray(track.velocity, dtype=float)
            previous = self._velocities.get(track.track_id)
            if previous is not None and t_v > 0.0:
                dt = max(now - previous[0], 0.0)
                v = previous[1] + dt / (t_v + dt) * (v - previous[1])
            memory[track.track_id] = (now, v)
            out[j] = v
        self._velocities = memory
        return out

    def _in_colreg_sector(self, rel_position: FloatArray, heading: float) -> BoolArray:
        """(O,) contacts whose relative bearing (clockwise from the bow) is in the give-way sector."""
        bearing = -np.asarray(wrap_angle(np.arctan2(rel_position[:, 1], rel_position[:, 0]) - heading))
        lo, hi = self.params.colreg_sector
        return (bearing >= lo) & (bearing <= hi)

    def _head_on(self, rel_position: FloatArray, velocity: FloatArray, heading: float) -> BoolArray:
        """(O,) head-on contacts: each side sees the other within ``head_on_sector`` of its bow.

        The own bearing is ``wrap(atan2(p) - theta)``, the contact's ``wrap(atan2(-p) - course_o)``
        with ``course_o`` its track course (contacts slower than 0.2 m/s are never head-on).
        """
        lim = self.params.head_on_sector
        own = np.abs(np.asarray(wrap_angle(np.arctan2(rel_position[:, 1], rel_position[:, 0]) - heading)))
        course = np.arctan2(velocity[:, 1], velocity[:, 0])
        theirs = np.abs(np.asarray(wrap_angle(np.arctan2(-rel_position[:, 1], -rel_position[:, 0]) - course)))
        moving = np.hypot(velocity[:, 0], velocity[:, 1]) > 0.2
        return (own <= lim) & (theirs <= lim) & moving

    def _passes(
        self,
        rel_position: FloatArray,
        rel_velocity: FloatArray,
        radius: FloatArray,
        horizon: FloatArray | float,
    ) -> tuple[BoolArray, BoolArray, BoolArray]:
        """How each candidate passes each contact.

        With ``w`` (C, O, 2) the own velocity relative to a contact at ``p`` (O, 2):
        ``TCPA = p.w / |w|^2`` (s) and ``DCPA = |p x w| / |w|`` (m). Returns, each (C, O): ``ahead``
        (``0 < TCPA < horizon``, the horizon a scalar or (O,)), ``close`` (``ahead`` and ``DCPA < R + colreg_clearance``) and
        ``to_port`` (``p x w = w_x p_y - w_y p_x > 0``: the contact lies left of the relative
        track, i.e. it is left to port, the starboard-side pass of COLREG rules 14 and 15).
        """
        p = rel_position[None, :, :]
        w = rel_velocity
        ww = np.maximum(w[..., 0] ** 2 + w[..., 1] ** 2, _EPS)
        tcpa = (p[..., 0] * w[..., 0] + p[..., 1] * w[..., 1]) / ww
        cross = w[..., 0] * p[..., 1] - w[..., 1] * p[..., 0]
        dcpa = np.abs(cross) / np.sqrt(ww)
        ahead = (tcpa > 0.0) & (tcpa < horizon)
        close = ahead & (dcpa < radius[None, :] + self.params.colreg_clearance)
        return ahead, close, cross > 0.0

    def _commitments(
        self,
        tracks: Sequence[TrackEstimate],
        tau_desired: FloatArray,
        head_on: BoolArray,
        ahead_now: BoolArray,
    ) -> tuple[NDArray[np.int_], list[tuple[int, int]]]:
        """Update the committed passing sides; return (O,) side codes (0 = none) and undecided ones.

        A vessel becomes committed when ``v_des`` enters its VO (``tau_desired <= T_d``): head-on
        ones to the starboard pass at once, others to the side of this step's choice (returned
        as undecided, settled by :meth:`decide`). Head-on commitments last while the vessel's CPA
        at the current velocity is ahead (``ahead_now``), others while ``v_des`` stays in its VO.
        """
        horizon = self.params.dynamic_horizon
        sides = np.zeros(len(tracks), dtype=int)
        kept: dict[int, int] = {}
        undecided: list[tuple[int, int]] = []
        for j, track in enumerate(tracks):
            threat = bool(tau_desired[j] <= horizon)
            side = self._sides.get(track.track_id)
            if side is None and threat:
                side = _HEAD_ON if head_on[j] else 0
            if side is None or not (ahead_now[j] and (threat or side == _HEAD_ON)):
                continue
            kept[track.track_id] = side
            sides[j] = side
            if side == 0:
                undecided.append((track.track_id, j))
        self._sides = kept
        return sides, undecided

    # ------------------------------------------------------------------ decision
    def _disc_obstacles(
        self, info: Mapping[str, Any], pos: FloatArray, now: float
    ) -> tuple[list[TrackEstimate], FloatArray, FloatArray, FloatArray, FloatArray, BoolArray]:
        """Tracked vessels then teammates as disks.

        Returns the tracks and, over the O = tracks + teammates disks: relative positions (O, 2)
        (m), velocities (O, 2) (m/s), combined radii (O,) (m), horizons (O,) (s) and whether each
        disk is a reciprocating teammate (O,).
        """
        p = self.params
        radius = self.mission.vessel.radius
        tracks = list(info.get("tracks", ()))
        msgs = list(info.get("broadcasts", {}).values())
        n_t, n_b = len(tracks), len(msgs)
        positions = np.empty((n_t + n_b, 2))
        velocities = np.empty((n_t + n_b, 2))
        radii = np.empty(n_t + n_b)
        if n_t:
            velocities[:n_t] = self._smoothed_velocities(tracks, now)
            for j, t in enumerate(tracks):
                positions[j] = t.position + t.velocity * (now - t.time)
                cov = t.position_cov
                half_trace, half_diff = 0.5 * (cov[0, 0] + cov[1, 1]), 0.5 * (cov[0, 0] - cov[1, 1])
                sigma = math.sqrt(
                    max(half_trace + math.hypot(half_diff, cov[0, 1]), 0.0)
                )  # largest eigenvalue
                radii[j] = radius + t.radius + p.safety_margin + p.k_sigma * sigma
        for j, b in enumerate(msgs, start=n_t):
            velocities[j] = (b.speed * math.cos(b.heading), b.speed * math.sin(b.heading))
            positions[j] = np.asarray(b.position, dtype=float) + velocities[j] * max(now - b.time, 0.0)
            radii[j] = radius + self._team_radius + p.teammate_margin
        horizons = np.concatenate([np.full(n_t, p.dynamic_horizon), np.full(n_b, p.teammate_horizon)])
        reciprocal = np.concatenate([np.zeros(n_t, dtype=bool), np.full(n_b, p.reciprocal)])
        return tracks, positions - pos, velocities, radii, horizons, reciprocal

    def decide(self, info: Mapping[str, Any]) -> tuple[float, float]:
        """(surge reference m/s, yaw-rate reference rad/s) from this craft's info only."""
        p = self.params
        vessel = self.mission.vessel
        state = np.asarray(info["own_state"], dtype=float)
        pos = state[:2]
        heading = float(state[2])
        now = float(info.get("time", 0.0))
        broadcasts = info.get("broadcasts", {})
        cmd = self.follower.command(state, [b.gamma for b in broadcasts.values()])
        chi_des = los_course(cmd.projection, p.follower.los.lookahead)
        v_des = cmd.surge * np.array([math.cos(chi_des), math.sin(chi_des)])
        c, s = math.cos(heading), math.sin(heading)
        v_own = np.array([c * state[3] - s * state[4], s * state[3] + c * state[4]])

        vel, speeds, offsets = self._candidates(heading, v_des)
        n_c = vel.shape[0]
        # The manoeuvre: a turn at r_max along the chord s_D, then the straight run at v.
        t_turn = np.abs(offsets) / vessel.max_yaw_rate
        chord = 2.0 * math.hypot(v_own[0], v_own[1]) / vessel.max_yaw_rate * np.sin(0.5 * np.abs(offsets))
        mid = heading + 0.5 * offsets
        shift = np.stack([chord * np.cos(mid), chord * np.sin(mid)], axis=1)
        v_turn = shift / np.maximum(t_turn, _EPS)[:, None]

        free = np.ones(n_c, dtype=bool)
        tau_min = np.full(n_c, np.inf)
        cost = np.hypot(vel[:, 0] - v_des[0], vel[:, 1] - v_des[1])
        cost += p.speed_keep_weight * np.maximum(cmd.surge - speeds, 0.0)
        if self._previous is not None:
            cost += p.smoothness_weight * np.hypot(
                vel[:, 0] - self._previous[0], vel[:, 1] - self._previous[1]
            )
        pending: tuple[list[tuple[int, int]], BoolArray, BoolArray] | None = None

        # Vessels (VO) and teammates (RVO: own motion m -> 2 m - v_A t), one pass over all disks.
        tracks, d_pos, d_vel, d_rad, d_hor, recip = self._disc_obstacles(info, pos, now)
        n_t, n_d = len(tracks), d_pos.shape[0]
        if n_d:
            k = np.where(recip, 2.0, 1.0)[None, :, None]
            own_a = np.where(recip, 1.0, 0.0)[None, :, None] * v_own  # v_A for teammates, 0 for vessels
            w = k * vel[:, None, :] - own_a - d_vel[None]
            w_turn = k * v_turn[:, None, :] - own_a - d_vel[None]
            own_shift = k * shift[:, None, :] - own_a * t_turn[:, None, None]
            after = d_pos[None] + d_vel[None] * t_turn[:, None, None] - own_shift
            tau = manoeuvre_time(
                disc_time_to_collision(d_pos[None], w_turn, d_rad),
                disc_time_to_collision(after, w, d_rad),
                t_turn,
            )
            free &= np.all(tau > d_hor[None, :], axis=1)
            tau_min = np.minimum(tau_min, tau.min(axis=1))
            ahead, close, to_port = self._passes(d_pos, w, d_rad, d_hor)
            sector = self._in_colreg_sector(d_pos, heading)
            cost += p.starboard_bias * np.count_nonzero(close & ~to_port & sector[None, :], axis=1)
            if n_t:
                t_pos, t_vel = d_pos[:n_t], d_vel[:n_t]
                ahead_now, _, _ = self._passes(t_pos, (v_own - t_vel)[None, :, :], d_rad[:n_t], np.inf)
                sides, undecided = self._commitments(
                    tracks, tau[-1, :n_t], self._head_on(t_pos, t_vel, heading), ahead_now[0]
                )
                wants_port = (sides == _TO_PORT) | (sides == _HEAD_ON)
                t_ahead, t_port = ahead[:, :n_t], to_port[:, :n_t]
                wrong = t_ahead & np.where(wants_port[None, :], ~t_port, t_port) & (sides != 0)[None, :]
                cost += p.commit_penalty * np.count_nonzero(wrong, axis=1)
                pending = (undecided, t_port, t_ahead)

        # Static polygons: zero-velocity capsules around the edges within reach of the horizon.
        n_edges = 0
        blocked = np.zeros(n_c, dtype=bool)
        seg_a, seg_b, prev_edge = self._polygon_edges(info.get("static_obstacles", {}))
        if seg_a.shape[0]:
            r_static = vessel.radius + p.static_margin
            reach = vessel.max_speed * p.static_horizon + r_static
            a_rel, b_rel = seg_a - pos, seg_b - pos
            ab = b_rel - a_rel
            t = np.clip(
                -np.einsum("ij,ij->i", a_rel, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), _EPS), 0.0, 1.0
            )
            near = np.hypot(*(a_rel + t[:, None] * ab).T) < reach
            n_edges = int(np.count_nonzero(near))
            if n_edges:
                a_n, b_n = a_rel[near], b_rel[near]
                verts = a_rel[near | near[prev_edge]]  # the end vertices of the near edges, once
                tau_turn = polygon_time_to_collision(v_turn, verts, a_n, b_n, r_static)
                sh = shift[:, None, :]
                tau_after = polygon_time_to_collision(
                    vel, verts[None] - sh, a_n[None] - sh, b_n[None] - sh, r_static
                )
                tau = manoeuvre_time(tau_turn[:, None], tau_after[:, None], t_turn)[:, 0]
                free &= tau > p.static_horizon
                tau_min = np.minimum(tau_min, tau)
                if p.static_hard_horizon > 0.0:
                    run_out = state[3] ** 2 / (2.0 * vessel.max_deceleration) if state[3] > 0.0 else 0.0
                    r_hard = vessel.radius + p.static_hard_margin + run_out
                    u_0 = math.hypot(v_own[0], v_own[1])
                    hard = arc_polygon_time(
                        heading, u_0, vessel.max_yaw_rate, offsets, vel, verts, a_n, b_n, r_hard
                    )
                    blocked = (hard <= p.static_hard_horizon) & (speeds > 0.0)

        desired_in_window = abs(offsets[-1]) <= self._half_window + 1e-9
        desired_free = bool(free[-1] and desired_in_window)
        if not desired_in_window:
            free[-1] = False
            cost[-1] = np.inf
        free &= ~blocked
        if np.any(free):
            idx = int(np.argmin(np.where(free, cost, np.inf)))
        else:
            fallback = cost + p.ttc_weight / np.maximum(tau_min, 1e-3)
            idx = int(np.argmin(np.where(blocked, np.inf, fallback)))
        chosen = vel[idx]
        self._previous = chosen
        if pending is not None:
            undecided, t_port, t_ahead = pending
            for track_id, j in undecided:
                if t_ahead[idx, j]:
                    self._sides[track_id] = _TO_PORT if t_port[idx, j] else _TO_STARBOARD
        self.last_decision = VODecision(
            desired_velocity=v_des,
            chosen_velocity=chosen,
            free=bool(free[idx]),
            desired_free=desired_free,
            n_obstacles=n_d + n_edges,
        )
        if idx == n_c - 1:
            return cmd.surge, cmd.yaw_rate
        r = p.yaw_gain * float(offsets[idx])
        r = min(max(r, -vessel.max_yaw_rate), vessel.max_yaw_rate)
        return float(speeds[idx]), r

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Normalised action: the chosen velocity as (surge, yaw-rate) references."""
        u_ref, r_ref = self.decide(info_view(info))
        return encode_action(self.mission.vessel, u_ref, r_ref)


def make_velocity_obstacle(env: object, params: VOParams | None = None) -> Policy:
    """The ``velocity_obstacle`` team policy: one :class:`VelocityObstacleController` per craft."""
    return Policy(
        lambda agent, info: VelocityObstacleController(info["mission"], params),
        name="velocity_obstacle",
        env=env,
    )
