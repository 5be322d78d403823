"""The committed last-resort escape of the ``cas`` policy (``escape_commit``, beyond the paper).

docs/cas_additions.md, "Committed escape". The escape of :mod:`baselines.cas_emergency` is the
velocity obstacle's one-step choice: each step it picks a velocity among candidates laid out
about the current heading, and among several vessels the choice flips from one side to the
other as the craft turns (the candidates turn with it) and as the tracks' velocities swing. This
escape instead:

1. **Scores whole manoeuvres over a horizon against every track.** A candidate is a world-frame
   course ``chi`` and a speed ``u_c``. It is flown from the current state ``(p_0, theta_0, u_0,
   r_0)`` as the craft flies the escape's command: the yaw-rate reference
   ``sat(k wrap(chi - theta), r_max)`` and the surge reference ``u_c`` through the craft's
   first-order lags (``T_r r_dot = r_ref - r``, ``T_u u_dot = u_ref - u``,
   :func:`manoeuvre_samples`), sampled every ``dt`` up to the horizon ``T``: a craft turning
   one way first has to stop that turn. Every track ``j`` (all vessels, whatever the plan
   handles, and every teammate from its broadcast) moves at constant velocity,
   ``q_j(t) = q_j + v_j (t + t_now - t_j)``. Its margin radius is ``R_j = R_vh + R_j,ob + m +
   k_sigma sigma_j`` (``sigma_j`` the largest standard deviation of its position; teammates
   ``2 R_vh + m_t``), its contact radius ``C_j = R_vh + R_j,ob`` (teammates ``2 R_vh``). When the
   craft is already inside ``R_j`` the margin is shrunk to just below the present range (never
   below ``C_j``), so that only closing further counts. Per candidate: the time ``tau`` to enter
   a margin, the time ``tau_c`` to contact (first sample with ``|p(t_k) - q_j(t_k)| < C_j``;
   ``inf`` when none within ``T``) and the least distance to contact ``d_c = min_{j,k}
   (|p(t_k) - q_j(t_k)| - C_j)``; *free* when ``tau >= T``.
2. **Never enters a known polygon.** A candidate whose samples within ``T_s`` come closer than
   ``R_vh + m_s + u_0^2 / (2 a)`` (the run-out of a stop) to an edge of a known polygon is
   excluded; the stop (``u_c = 0``, straight on) never is.
3. **Chooses by safety first.** With free candidates, the one of least cost
   ``J = |v_c - v_des| + w_u max(0, u_d - u_c) + w_d max(0, d_pref - d_c) + b_port [D > 0]``
   (m/s; ``v_des`` the mission velocity, ``u_d`` its speed, ``D`` the course change, the
   port-turn term a small COLREG preference for starboard turns). Without, the latest contact
   ``tau_c`` (within ``tau_tol``), then the widest ``d_c`` (within ``d_tol``), then ``J``: a run
   across a vessel's course that grazes its margin beats a stop that it runs over.
4. **Commits.** The chosen ``(chi, u_c)`` is kept, in the world frame, for at least ``hold``
   seconds while it stays safe: free, or clear of contact over ``T`` with a ``d_c`` within
   ``d_tol`` of the best free one's (hysteresis: a free choice is needed to start, not to
   stay), or, with none free,
   within ``tau_tol`` of the latest contact; after ``hold``, while it is free and its cost is
   within ``switch_margin`` of the best, or, with none free, among the safest. It is re-chosen
   at once when it stops being safe.

Command: surge ``u_c``, yaw rate ``sat(k wrap(chi - theta), r_max)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EscapeParams:
    """Settings of the committed escape (see the module docstring for the symbols).

    Attributes:
        horizon: ``T`` (s), the scoring horizon against the tracks.
        time_step: ``dt`` (s) of the manoeuvre samples.
        n_courses: courses evenly spaced over the full circle about the current heading (the
            mission course and the committed course are added).
        speed_fractions: candidate speeds as fractions of ``u_max`` (0, the stop, is added).
        margin: ``m`` (m), added to the radii of the vessels.
        teammate_margin: ``m_t`` (m), added to the radii of the teammates.
        k_sigma: multiple of a track's position standard deviation added to its radius.
        static_horizon: ``T_s`` (s), horizon of the polygons' hard constraint.
        static_margin: ``m_s`` (m), see the module docstring.
        speed_keep_weight: ``w_u`` (-).
        clearance_weight: ``w_d`` (1/s), cost per metre of clearance below ``d_pref``.
        preferred_clearance: ``d_pref`` (m).
        port_turn_cost: ``b_port`` (m/s).
        hold: minimum time (s) a choice is kept while it stays safe.
        tau_tolerance: ``tau_tol`` (s).
        clearance_tolerance: ``d_tol`` (m).
        switch_margin: cost (m/s) another free candidate must gain over the committed one
            after ``hold``.
        yaw_gain: ``k`` (1/s).
    """

    horizon: float = 24.0
    time_step: float = 0.5
    n_courses: int = 36
    speed_fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    margin: float = 3.0
    teammate_margin: float = 2.0
    k_sigma: float = 2.0
    static_horizon: float = 12.0
    static_margin: float = 0.5
    speed_keep_weight: float = 1.0
    clearance_weight: float = 0.05
    preferred_clearance: float = 10.0
    port_turn_cost: float = 0.2
    hold: float = 6.0
    tau_tolerance: float = 1.0
    clearance_tolerance: float = 2.0
    switch_margin: float = 0.5
    yaw_gain: float = 0.8

    def __post_init__(self) -> None:
        for name in ("horizon", "time_step", "static_horizon", "yaw_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"EscapeParams.{name} must be a finite number > 0, got {value!r}")
        for name in (
            "margin",
            "teammate_margin",
            "k_sigma",
            "static_margin",
            "speed_keep_weight",
            "clearance_weight",
            "preferred_clearance",
            "port_turn_cost",
            "hold",
            "tau_tolerance",
            "clearance_tolerance",
            "switch_margin",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"EscapeParams.{name} must be a finite number >= 0, got {value!r}")
        if self.n_courses < 4:
            raise ValueError(f"EscapeParams.n_courses must be >= 4, got {self.n_courses!r}")
        if not self.speed_fractions or any(not (0.0 < f <= 1.0) for f in self.speed_fractions):
            raise ValueError(
                f"EscapeParams.speed_fractions must be fractions in (0, 1], got {self.speed_fractions!r}"
            )


@dataclass(frozen=True)
class EscapeChoice:
    """What the escape chose this step (for inspection and tests).

    Attributes:
        course: committed world-frame course ``chi`` (rad).
        speed: committed speed ``u_c`` (m/s).
        tau: its time to collision (s; ``inf`` when free over the horizon).
        clearance: its least clearance over the horizon (m).
        free: whether it is free over the horizon.
        kept: whether the previous commitment was kept.
    """

    course: float
    speed: float
    tau: float
    clearance: float
    free: bool
    kept: bool


def _first_time(hit: NDArray[np.bool_], times: FloatArray) -> FloatArray:
    """(C,) first time of ``times`` (K,) at which ``hit`` (C, K) holds; ``inf`` when never."""
    return np.where(np.any(hit, axis=1), times[np.argmax(hit, axis=1)], np.inf)


def _largest_sigma(cov: FloatArray) -> float:
    half_trace, half_diff = 0.5 * (cov[0, 0] + cov[1, 1]), 0.5 * (cov[0, 0] - cov[1, 1])
    return math.sqrt(max(half_trace + math.hypot(half_diff, cov[0, 1]), 0.0))


def manoeuvre_samples(
    position: FloatArray,
    heading: float,
    speed: float,
    yaw_rate: float,
    courses: FloatArray,
    speeds: FloatArray,
    max_yaw_rate: float,
    yaw_gain: float,
    surge_time_constant: float,
    yaw_time_constant: float,
    time_step: float,
    n_steps: int,
    substeps: int = 2,
) -> FloatArray:
    """(C, K + 1, 2) positions (m) of each candidate manoeuvre at ``t_k = k dt``, ``k = 0..K``.

    The craft flies the escape's own command law towards each candidate (course ``chi`` rad,
    speed ``u_c`` m/s): the yaw-rate reference ``r_ref = sat(k wrap(chi - theta), r_max)`` and
    the surge reference ``u_c``, through the first-order lags of the craft
    (``T_r r_dot = r_ref - r``, ``T_u u_dot = u_ref - u``, integrated exactly over each of
    ``substeps`` sub-steps of a sample step, the references held), from the current heading,
    speed and yaw rate ``r_0``: a craft turning one way first has to stop that turn.
    """
    chi = np.asarray(courses, dtype=float)
    target = np.asarray(speeds, dtype=float)
    n_c = chi.shape[0]
    h = time_step / substeps
    a_u = 1.0 - math.exp(-h / max(surge_time_constant, 1e-9))
    a_r = 1.0 - math.exp(-h / max(yaw_time_constant, 1e-9))
    theta = np.full(n_c, float(heading))
    u = np.full(n_c, float(speed))
    r = np.full(n_c, float(yaw_rate))
    p = np.tile(np.asarray(position, dtype=float), (n_c, 1))
    out = np.empty((n_c, n_steps + 1, 2))
    out[:, 0, :] = p
    for k in range(n_steps):
        for _ in range(substeps):
            err = np.asarray(wrap_angle(chi - theta), dtype=float)
            r_ref = np.clip(yaw_gain * err, -max_yaw_rate, max_yaw_rate)
            u_old, th_old = u, theta
            r = r + a_r * (r_ref - r)
            u = u + a_u * (target - u)
            theta = theta + r * h
            um, thm = 0.5 * (u + u_old), 0.5 * (theta + th_old)
            p = p + h * np.stack([um * np.cos(thm), um * np.sin(thm)], axis=1)
        out[:, k + 1, :] = p
    return out


def segment_distances(points: FloatArray, seg_a: FloatArray, seg_b: FloatArray) -> FloatArray:
    """(...,) least distance (m) of each point of ``points`` (..., 2) to the segments A-B (E, 2)."""
    ab = seg_b - seg_a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    rel = points[..., None, :] - seg_a
    s = np.clip(np.einsum("...ej,ej->...e", rel, ab) / denom, 0.0, 1.0)
    near = rel - s[..., None] * ab
    return np.sqrt(np.min(np.einsum("...ej,...ej->...e", near, near), axis=-1))


class CommittedEscape:
    """The committed escape of one craft (see the module docstring).

    Args:
        mission: the craft's mission (vessel limits).
        params: settings.
    """

    def __init__(self, mission: MissionInfo, params: EscapeParams | None = None) -> None:
        self.mission = mission
        self.params = params or EscapeParams()
        self._commit: tuple[float, float] | None = None
        self._hold_until = -math.inf
        self.last_choice: EscapeChoice | None = None

    def reset(self) -> None:
        """Forget the commitment."""
        self._commit = None
        self._hold_until = -math.inf
        self.last_choice = None

    def release(self) -> None:
        """The escape has ended: the next one chooses afresh."""
        self._commit = None
        self._hold_until = -math.inf

    def _obstacles(
        self, time: float, tracks: Sequence[TrackEstimate], broadcasts: Mapping[str, Any]
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Positions now (O, 2), velocities (O, 2), radii (O,) and contact radii (O,) (m)."""
        p = self.params
        own_r = self.mission.vessel.radius
        rows: list[tuple[float, float, float, float, float, float]] = []
        for tr in tracks:
            pos = np.asarray(tr.position, dtype=float) + np.asarray(tr.velocity, dtype=float) * (
                time - tr.time
            )
            contact = own_r + float(tr.radius)
            sigma = _largest_sigma(np.asarray(tr.position_cov, dtype=float))
            rows.append(
                (
                    pos[0],
                    pos[1],
                    tr.velocity[0],
                    tr.velocity[1],
                    contact + p.margin + p.k_sigma * sigma,
                    contact,
                )
            )
        for msg in broadcasts.values():
            v = (msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading))
            dt = max(time - msg.time, 0.0)
            contact = 2.0 * own_r
            rows.append(
                (
                    msg.position[0] + v[0] * dt,
                    msg.position[1] + v[1] * dt,
                    v[0],
                    v[1],
                    contact + p.teammate_margin,
                    contact,
                )
            )
        if not rows:
            empty = np.zeros((0, 2))
            return empty, empty, np.zeros(0), np.zeros(0)
        a = np.asarray(rows, dtype=float)
        return a[:, 0:2], a[:, 2:4], a[:, 4], a[:, 5]

    def _static_blocked(
        self, samples: FloatArray, own: FloatArray, statics: Mapping[int, Any], k_static: int
    ) -> NDArray[np.bool_]:
        """(C,) candidates whose samples up to ``k_static`` come within the hard radius of a polygon."""
        vessel = self.mission.vessel
        u_0 = max(float(own[3]), 0.0)
        r_hard = vessel.radius + self.params.static_margin + u_0**2 / (2.0 * vessel.max_deceleration)
        reach = float(np.max(np.linalg.norm(samples[:, k_static, :] - own[None, :2], axis=1))) + r_hard + 1.0
        starts, ends = [], []
        for vertices in statics.values():
            v = np.asarray(vertices, dtype=float)
            a, b = v, np.roll(v, -1, axis=0)
            ab = b - a
            s = np.clip(
                np.einsum("ij,ij->i", own[None, :2] - a, ab)
                / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12),
                0.0,
                1.0,
            )
            near = np.linalg.norm(a + s[:, None] * ab - own[None, :2], axis=1) < reach
            if np.any(near):
                starts.append(a[near])
                ends.append(b[near])
        if not starts:
            return np.zeros(samples.shape[0], dtype=bool)
        dist = segment_distances(
            samples[:, 1 : k_static + 1, :], np.concatenate(starts), np.concatenate(ends)
        )
        return np.any(dist < r_hard, axis=1)

    def command(
        self,
        own_state: FloatArray,
        time: float,
        tracks: Sequence[TrackEstimate],
        broadcasts: Mapping[str, Any],
        static_obstacles: Mapping[int, Any],
        desired: tuple[float, float],
    ) -> tuple[float, float]:
        """(surge reference m/s, yaw-rate reference rad/s) of the escape at ``time`` (s).

        ``own_state`` is ``[x, y, theta, u, v, r]``; ``desired`` the mission velocity as
        ``(speed m/s, course rad)``.
        """
        p = self.params
        vessel = self.mission.vessel
        own = np.asarray(own_state, dtype=float)
        heading, u_0 = float(own[2]), max(float(own[3]), 0.0)
        u_d, chi_d = float(desired[0]), float(desired[1])
        base = heading + np.linspace(-math.pi, math.pi, p.n_courses, endpoint=False)
        grid_c, grid_u = np.meshgrid(base, vessel.max_speed * np.asarray(p.speed_fractions), indexing="ij")
        courses = [grid_c.ravel(), [heading, chi_d]]
        speeds = [grid_u.ravel(), [0.0, min(max(u_d, 0.0), vessel.max_speed)]]
        if self._commit is not None:
            courses.append([self._commit[0]])
            speeds.append([self._commit[1]])
        course = np.concatenate(courses)
        speed = np.concatenate(speeds)
        n_steps = int(math.ceil(p.horizon / p.time_step))
        samples = manoeuvre_samples(
            own[:2],
            heading,
            u_0,
            float(own[5]),
            course,
            speed,
            vessel.max_yaw_rate,
            p.yaw_gain,
            vessel.surge_time_constant,
            vessel.yaw_time_constant,
            p.time_step,
            n_steps,
        )
        times = np.arange(n_steps + 1) * p.time_step
        n_c = course.shape[0]
        tau = np.full(n_c, np.inf)
        tau_contact = np.full(n_c, np.inf)
        clearance = np.full(n_c, np.inf)
        pos, vel, radius, contact = self._obstacles(time, tracks, broadcasts)
        if pos.shape[0]:
            range_now = np.linalg.norm(pos - own[None, :2], axis=1)
            radius = np.maximum(np.minimum(radius, range_now - 0.25), np.minimum(contact, radius))
            q = pos[None, :, :] + times[:, None, None] * vel[None, :, :]  # (K+1, O, 2)
            dist = np.linalg.norm(samples[:, 1:, None, :] - q[None, 1:], axis=3)  # (C, K, O)
            tau = _first_time(np.any(dist < radius[None, None, :], axis=2), times[1:])
            tau_contact = _first_time(np.any(dist < contact[None, None, :], axis=2), times[1:])
            clearance = (dist - contact[None, None, :]).min(axis=(1, 2))
        blocked = np.zeros(n_c, dtype=bool)
        if static_obstacles:
            k_static = min(int(math.ceil(p.static_horizon / p.time_step)), n_steps)
            blocked = self._static_blocked(samples, own, static_obstacles, k_static)
            blocked &= speed > 0.0
        offset = np.asarray(wrap_angle(course - heading), dtype=float)
        vx, vy = speed * np.cos(course), speed * np.sin(course)
        cost = np.hypot(vx - u_d * math.cos(chi_d), vy - u_d * math.sin(chi_d))
        cost += p.speed_keep_weight * np.maximum(u_d - speed, 0.0)
        cost += p.clearance_weight * np.maximum(p.preferred_clearance - np.minimum(clearance, 1e9), 0.0)
        cost += p.port_turn_cost * (offset > 1e-6)
        free = (tau >= p.horizon) & ~blocked
        # Without a free candidate: the latest contact first, then the widest clearance.
        t_key = np.where(blocked, -np.inf, np.minimum(tau_contact, p.horizon))
        best_t = float(np.max(t_key))
        near_t = t_key >= best_t - p.tau_tolerance
        best_clear = float(np.max(np.where(near_t, clearance, -np.inf)))
        safest = near_t & (clearance >= best_clear - p.clearance_tolerance)
        best = int(np.argmin(np.where(free if np.any(free) else safest, cost, np.inf)))
        choice, kept = best, False
        if self._commit is not None:
            c = n_c - 1  # the committed candidate
            holding = time < self._hold_until
            if free[c]:
                kept = holding or cost[c] <= cost[best] + p.switch_margin
            elif np.any(free):
                # Hysteresis: while held, a choice still clear of contact over the horizon, with
                # a clearance within d_tol of the best free one's, stays.
                kept = (
                    holding
                    and not blocked[c]
                    and tau_contact[c] >= p.horizon
                    and clearance[c] >= clearance[best] - p.clearance_tolerance
                )
            else:
                kept = bool(safest[c]) or (holding and bool(near_t[c]))
            if kept:
                choice = c
        if not kept:
            self._hold_until = time + p.hold
        chi, u_c = float(course[choice]), float(speed[choice])
        if u_c <= 0.0:
            chi = heading
        self._commit = (chi, u_c)
        self.last_choice = EscapeChoice(
            chi, u_c, float(tau[choice]), float(clearance[choice]), bool(free[choice]), kept
        )
        yaw = p.yaw_gain * float(wrap_angle(chi - heading))
        yaw = min(max(yaw, -vessel.max_yaw_rate), vessel.max_yaw_rate)
        return u_c, yaw
