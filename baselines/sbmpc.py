"""``sbmpc``: scenario-based model predictive control (Johansen, Perez & Cristofaro, IEEE T-ITS 2016).

The field's standard scripted reference ("Ship collision avoidance and COLREGS compliance using
simulation-based control behavior selection with predictive hazard assessment"). One
controller per craft reads only its own info (own state and plan, its tracker's tracks, its
teammates' broadcasts, the polygons seen so far; all read in :func:`read_info`) and, every
``T_dec`` seconds, picks one *control behaviour* ``k`` out of a finite set, then holds it until
the next decision. The equations, units and choices are in ``docs/sbmpc.md``; in short:

1. **Behaviours.** Course offsets ``chi_ca`` (rad; default -90..+90 deg in 15 deg steps,
   positive = starboard) x propulsion factors ``P`` (default 1, 0.5, 0), applied to the
   craft's cooperative path-following guidance: the surge reference is ``P u_d`` (``u_d`` the
   coordinated speed) and the course command is ``chi_c = psi_P - atan(e / Delta) - chi_ca``
   (project frame, counter-clockwise; a starboard offset lowers the course). With an offset the
   LOS lookahead is ``Delta_ca`` instead of the follower's ``Delta``, so the offset moves the craft
   onto a lane parallel to its path at ``e* = -Delta_ca tan(chi_ca)`` (docs/sbmpc.md, section 2).
2. **Prediction.** Every behaviour is simulated over the horizon ``T`` in steps of ``dt`` by the
   craft's kinematic model with its limits: path-frame coordinates ``(s, e)`` along the craft's
   own path (tabulated once), heading turned towards ``chi_c`` at most ``r_max dt`` per step,
   surge lag ``T_u`` and braking at most ``a_max``. Tracks go forward at constant velocity
   (position extrapolated from the track time, velocity low-passed per track), teammates at
   their broadcast heading and speed.
3. **Cost** (the paper's eq. for ``H^k``), all behaviours x samples x obstacles in one array:
   ``H^k = max_i max_t [C_i^k(t) R_i^k(t)] + kappa max_i mu_i^k + K_g max_t R_g^k(t) + f^k``

   * ``R_i^k(t) = (1 / t^p) ((d_safe,i - R_i) / (d_i^k(t) - R_i))^q`` when ``d_i^k(t) <= d_safe,i``,
     else 0, on clearances (``R_i = R_vh + R_ob`` the contact distance; the paper's ratio of
     centre distances makes a contact with a large vessel cheap)
     (``d`` the least distance over the sample interval, exact for the straight relative motion
     in it), ``C_i^k(t) = K_coll max(|v_0^k(t) - v_i|, v_min)^2`` (the floor ``v_min`` is ours:
     1 m/s for vessels, 3 m/s for teammates);
   * ``mu_i^k`` = 1 (COLREG violation) for a vessel met head-on or crossing from starboard
     (``marine_cas_env.cas.right_of_way.classify_encounter``, fixed at the first decision that
     sees it closing) that the behaviour brings within ``d_cl`` if the behaviour alters to port
     (a port offset, or a cross-track error at the closest approach more than ``port_tolerance``
     to port of the one at the onset), or passes the vessel on its wrong side: starboard to
     starboard in head-on, ahead of its bow in a crossing;
   * ``R_g^k(t) = (1 / t^p) ((d_g - R_vh) / (g^k(t) - R_vh))^q`` when ``g^k(t) <= d_g = R_vh + m_g``, with ``g`` the
     distance to the nearest seen polygon (0 inside), over ``T_g <= T``;
   * ``f^k = k_P (1 - P) + k_chi(chi_ca) chi_ca^2 + Delta_P |P - P_last| + Delta_chi(dchi) dchi^2``
     with ``dchi = chi_ca - chi_last``, the port weights larger than the starboard ones (the
     transitional costs that keep the choice from switching back and forth).
4. **Teammates** are weighed under the team rule of the ``cas``
   (``marine_cas_env.cas.right_of_way.team_priority``: the craft that sees its mate on its
   starboard side gives way): a mate given way to counts with the safety distance
   ``R_vh + R_mate + m_t``, a stand-on mate only with the near-contact distance
   ``R_vh + R_mate + m_s`` (so it reacts only when the give-way craft fails to).
5. **Action.** ``u_ref = P u_d``; ``r_ref`` the LOS law towards ``chi_c`` with the curvature
   feed-forward (with ``chi_ca = 0`` exactly the cooperative path follower's command), encoded
   with :func:`~marine_cas_env.env.actions.encode_action`.

Known limits: the own path is followed in path coordinates ``(s, e)`` without the ``1 - kappa e``
factor (exact on straight legs), the prediction holds the coordinated speed ``u_d`` of the
decision time, vessels go straight (a turning vessel is re-predicted at each decision), and
the behaviour set is coarse (13 x 3): in tight clutter the least-cost behaviour may still be
poor until the next decision.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from baselines.sbmpc_info import Perception, read_info
from marine_cas_env.cas.right_of_way import Encounter, classify_encounter, team_priority
from marine_cas_env.core.geometry import cpa, next_vertices, points_in_polygon, wrap_angle
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.follower import FollowerParams
from marine_cas_env.guidance.los import los_course

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]

_EPS = 1e-9

try:  # the C routine behind np.interp, without its Python argument checks (same results)
    from numpy._core.multiarray import interp as _interp
except ImportError:  # pragma: no cover - older numpy
    _interp = np.interp

#: Encounter classes in which a behaviour can violate COLREG (rules 14 and 15).
_COLREG_CLASSES = (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY)
_HEAD_ON, _CROSSING, _OTHER = 1, 2, 0


@dataclass(frozen=True)
class SBMPCParams:
    """Settings of the SB-MPC (symbols of Johansen, Perez & Cristofaro 2016; docs/sbmpc.md).

    Attributes:
        course_offsets_deg: the course offsets ``chi_ca`` (deg, positive = starboard); must hold 0.
        speed_factors: the propulsion factors ``P`` (fraction of the coordinated speed); must hold 1.
        horizon: ``T``, prediction horizon (s).
        time_step: ``dt``, prediction step over the first ``near_horizon`` seconds (s).
        far_time_step: ``dt_far``, prediction step beyond ``near_horizon`` (s).
        near_horizon: ``T_near`` (s): where the step grows from ``dt`` to ``dt_far``.
        min_relative_speed: ``v_min`` (m/s), floor of ``|v_0 - v_i|`` in the collision cost, so a
            slow overtaking or a stopped craft is not free to brush past (not in the paper).
        teammate_min_relative_speed: the same floor for teammates (m/s): a contact inside the
            team costs as much as a head-on contact with a vessel.
        decision_interval: ``T_dec``, time between decisions (s); a new track or polygon also
            triggers one.
        urgent_range: a tracked vessel closer than this (centre to centre, m) that is closing to a
            CPA inside its safety distance, or a collision risk left in every behaviour, makes
            the controller re-decide every ``urgent_interval`` instead (close quarters).
        urgent_risk: the residual collision risk (least collision term over the behaviours) above
            which the next decision is also urgent.
        urgent_interval: time between decisions in close quarters (s).
        turn_in_place_angle: ``alpha_turn`` (rad): a course change larger than this is turned on
            the spot (surge reference 0) before the craft gets under way.
        standstill_speed: below this surge (m/s) the craft counts as at a standstill.
        standstill_turn_angle: ``alpha_0`` (rad): at a standstill, a course change larger than this
            is turned on the spot first (a stopped craft pointing at a wall can get out).
        avoid_lookahead: ``Delta_ca``, LOS lookahead while an offset is applied (m).
        safety_margin: vessels: ``d_safe = R_vh + R_ob + margin + k_sigma sigma`` (m).
        k_sigma: multiple of the track's position standard deviation added to ``d_safe``.
        close_range: ``d_cl``, range within which the COLREG rules are enforced (m).
        port_tolerance: a behaviour further to port of the path at the closest approach than at
            the encounter's onset by more than this (m) counts as a port alteration.
        teammate_margin: ``m_t``, margin to a mate given way to (m).
        standon_margin: ``m_s``, margin to a stand-on mate (m): contact avoidance only.
        time_exponent: ``p``, exponent of the time discount ``1 / t^p``.
        distance_exponent: ``q``, exponent of ``(d_safe / d)^q``.
        collision_cost: ``K_coll`` (s^2/m^2), ``C = K_coll |v_0 - v_i|^2``.
        colreg_penalty: ``kappa``, cost of a COLREG violation.
        grounding_cost: ``K_g``, weight of the grounding risk.
        static_margin: ``m_g``, inflation of the polygons beyond ``R_vh`` (m).
        grounding_tolerance: inside the band, closing in by less than this is not counted (m).
        grounding_horizon: ``T_g``, horizon of the grounding cost (s), at most ``T``.
        min_distance: floor of ``d`` and ``g`` in the risk ratios (m), so a contact has a finite cost.
        k_speed: ``k_P``, cost of ``1 - P`` (slowing down).
        k_chi_starboard: ``k_chi`` for starboard offsets (1/rad^2).
        k_chi_port: ``k_chi`` for port offsets (1/rad^2).
        delta_speed: ``Delta_P``, cost of ``|P - P_last|``.
        delta_chi_starboard: ``Delta_chi`` (1/rad^2) for a change of offset to starboard.
        delta_chi_port: ``Delta_chi`` (1/rad^2) for a change of offset to port.
        velocity_smoothing: ``T_v`` (s), time constant of the per-track low-pass of the track
            velocities (0: raw tracker velocities).
        teammate_radius: collision radius assumed for teammates (m); None = the own radius.
        follower: gains of the cooperative path follower (the nominal guidance).
    """

    course_offsets_deg: tuple[float, ...] = tuple(float(a) for a in range(-90, 91, 15))
    speed_factors: tuple[float, ...] = (1.0, 0.5, 0.0)
    horizon: float = 150.0
    time_step: float = 2.5
    far_time_step: float = 5.0
    near_horizon: float = 30.0
    min_relative_speed: float = 1.0
    teammate_min_relative_speed: float = 3.0
    decision_interval: float = 5.0
    urgent_range: float = 60.0
    urgent_interval: float = 1.0
    urgent_risk: float = 0.5
    turn_in_place_angle: float = math.radians(90.0)
    standstill_speed: float = 0.3
    standstill_turn_angle: float = math.radians(20.0)
    avoid_lookahead: float = 40.0
    safety_margin: float = 12.0
    k_sigma: float = 2.0
    close_range: float = 60.0
    port_tolerance: float = 1.0
    teammate_margin: float = 5.0
    standon_margin: float = 2.0
    time_exponent: float = 1.0
    distance_exponent: float = 4.0
    collision_cost: float = 1.0
    colreg_penalty: float = 3.0
    grounding_cost: float = 10.0
    static_margin: float = 3.0
    grounding_horizon: float = 90.0
    grounding_tolerance: float = 0.5
    min_distance: float = 0.5
    k_speed: float = 6.0
    k_chi_starboard: float = 1.0
    k_chi_port: float = 2.5
    delta_speed: float = 0.5
    delta_chi_starboard: float = 0.5
    delta_chi_port: float = 1.0
    velocity_smoothing: float = 5.0
    teammate_radius: float | None = None
    follower: FollowerParams = field(default_factory=FollowerParams)

    def __post_init__(self) -> None:
        positive = (
            "horizon",
            "time_step",
            "far_time_step",
            "near_horizon",
            "decision_interval",
            "urgent_interval",
            "avoid_lookahead",
            "turn_in_place_angle",
            "standstill_speed",
            "standstill_turn_angle",
            "close_range",
            "time_exponent",
            "distance_exponent",
            "grounding_horizon",
            "min_distance",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"SBMPCParams.{name} must be a finite number > 0, got {value!r}")
        non_negative = (
            "safety_margin",
            "port_tolerance",
            "urgent_range",
            "urgent_risk",
            "k_sigma",
            "teammate_margin",
            "standon_margin",
            "collision_cost",
            "min_relative_speed",
            "teammate_min_relative_speed",
            "colreg_penalty",
            "grounding_cost",
            "static_margin",
            "grounding_tolerance",
            "k_speed",
            "k_chi_starboard",
            "k_chi_port",
            "delta_speed",
            "delta_chi_starboard",
            "delta_chi_port",
            "velocity_smoothing",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SBMPCParams.{name} must be a finite number >= 0, got {value!r}")
        offsets, factors = self.course_offsets_deg, self.speed_factors
        if not offsets or 0.0 not in offsets or any(not (-180.0 < a < 180.0) for a in offsets):
            raise ValueError(
                f"SBMPCParams.course_offsets_deg must hold 0 and lie in (-180, 180) deg, got {offsets!r}"
            )
        if not factors or 1.0 not in factors or any(not (0.0 <= f <= 1.0) for f in factors):
            raise ValueError(f"SBMPCParams.speed_factors must hold 1 and lie in [0, 1], got {factors!r}")
        if not (self.time_step <= self.near_horizon <= self.horizon and self.time_step <= self.far_time_step):
            raise ValueError(
                "SBMPCParams needs time_step <= near_horizon <= horizon and time_step <= far_time_step, "
                f"got {self.time_step}, {self.near_horizon}, {self.horizon}, {self.far_time_step}"
            )
        if self.grounding_horizon > self.horizon:
            raise ValueError(
                f"SBMPCParams.grounding_horizon ({self.grounding_horizon}) must not exceed horizon "
                f"({self.horizon})"
            )
        if self.teammate_radius is not None and not (self.teammate_radius > 0.0):
            raise ValueError(f"SBMPCParams.teammate_radius must be > 0 or None, got {self.teammate_radius!r}")


@dataclass(frozen=True)
class SBMPCDecision:
    """The last decision (kept for inspection and tests).

    Attributes:
        time: decision time (s).
        index: the chosen behaviour, an index into the flattened cost arrays (offset-major).
        offset: chosen course offset ``chi_ca`` (rad, positive = starboard).
        speed_factor: chosen ``P``.
        costs: ``H^k`` of every behaviour, shape (n_offsets, n_speed_factors).
        collision: the collision term ``max_i max_t C R`` per behaviour, same shape.
        colreg: ``kappa max_i mu`` per behaviour, same shape.
        grounding: ``K_g max_t R_g`` per behaviour, same shape.
        n_obstacles: vessels, teammates and polygon edges considered.
    """

    time: float
    index: int
    offset: float
    speed_factor: float
    costs: FloatArray
    collision: FloatArray
    colreg: FloatArray
    grounding: FloatArray
    n_obstacles: int


def segment_min_distance(rel_start: FloatArray, rel_end: FloatArray) -> FloatArray:
    """Least ``|a + s (b - a)|`` over ``s`` in [0, 1] (m): the closest approach over a sample
    interval of a relative position moving straight from ``a`` to ``b``. Shapes (..., 2)."""
    d = rel_end - rel_start
    dd = d[..., 0] ** 2 + d[..., 1] ** 2
    s = np.clip(-(rel_start[..., 0] * d[..., 0] + rel_start[..., 1] * d[..., 1]) / np.maximum(dd, _EPS), 0.0, 1.0)
    return np.hypot(rel_start[..., 0] + s * d[..., 0], rel_start[..., 1] + s * d[..., 1])


def points_to_edges_distance(points: FloatArray, seg_a: FloatArray, seg_b: FloatArray) -> FloatArray:
    """Least distance (m) from each point (..., 2) to a set of segments A-B (E, 2): shape (...)."""
    ab = seg_b - seg_a
    ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), _EPS)
    ap = points[..., None, :] - seg_a  # (..., E, 2)
    t = np.clip((ap[..., 0] * ab[:, 0] + ap[..., 1] * ab[:, 1]) / ab2, 0.0, 1.0)
    dx = ap[..., 0] - t * ab[:, 0]
    dy = ap[..., 1] - t * ab[:, 1]
    return np.sqrt(np.min(dx * dx + dy * dy, axis=-1))


class SBMPCController:
    """One craft's SB-MPC (see the module docstring and docs/sbmpc.md)."""

    def __init__(self, mission: MissionInfo, params: SBMPCParams | None = None) -> None:
        self.mission = mission
        self.params = p = params or SBMPCParams()
        vessel = mission.vessel
        self.follower = mission_follower(mission, p.follower)
        offsets = np.radians(np.asarray(p.course_offsets_deg, dtype=float))
        factors = np.asarray(p.speed_factors, dtype=float)
        grid_o, grid_p = np.meshgrid(offsets, factors, indexing="ij")
        self._offsets = grid_o.ravel()  # (K,) behaviours, offset-major
        self._factors = grid_p.ravel()
        self._shape = grid_o.shape
        n_near = int(math.ceil(p.near_horizon / p.time_step - 1e-9))
        near = p.time_step * np.arange(1, n_near + 1)
        n_far = int(math.ceil((p.horizon - near[-1]) / p.far_time_step - 1e-9))
        far = near[-1] + p.far_time_step * np.arange(1, n_far + 1)
        self._times = np.concatenate([near, far])  # (N,) sample times after t_0 (s)
        self._steps = np.diff(np.concatenate([[0.0], self._times]))  # (N,) step lengths (s)
        self._n_ground = int(np.count_nonzero(self._times <= p.grounding_horizon + 1e-9))
        self._discount = self._times ** (-p.time_exponent)
        # Path tables for the (s, e) prediction: points, left normals, unwrapped tangent headings.
        path = mission.path
        s_tab = path.parameter_grid(2.0)
        self._s_tab = s_tab
        self._p_tab = np.asarray(path.point(s_tab), dtype=float)
        self._psi_tab = np.unwrap(np.asarray(path.heading(s_tab), dtype=float))
        self._h_tab = np.asarray(path.speed_factor(s_tab), dtype=float)
        self._team_radius = vessel.radius if p.teammate_radius is None else p.teammate_radius
        self.reset(None)

    def reset(self, seed: int | None) -> None:
        """Start an episode: forget the held behaviour, the encounter classes and the filters."""
        del seed  # deterministic: nothing is drawn
        self.follower.reset()
        self._held = (0.0, 1.0)
        self._next_decision = -math.inf
        self._known_tracks: frozenset[int] = frozenset()
        self._known_polygons: frozenset[int] = frozenset()
        self._classes: dict[int, tuple[int, float]] = {}
        self._velocities: dict[int, tuple[float, FloatArray]] = {}
        self._edges: tuple[tuple[int, ...], FloatArray, FloatArray, IntArray] | None = None
        self.last_decision: SBMPCDecision | None = None
        self.n_decisions = 0  # behaviour evaluations this episode (for the cost benchmark)

    # ------------------------------------------------------------------ perception helpers
    def _smoothed_velocities(self, ids: IntArray, velocities: FloatArray, now: float) -> FloatArray:
        """Track velocities low-passed per id: ``v_s <- v_s + dt / (T_v + dt) (v - v_s)`` (m/s)."""
        t_v = self.params.velocity_smoothing
        out = velocities.copy()
        memory: dict[int, tuple[float, FloatArray]] = {}
        for j, track_id in enumerate(ids.tolist()):
            previous = self._velocities.get(track_id)
            if previous is not None and t_v > 0.0:
                dt = max(now - previous[0], 0.0)
                out[j] = previous[1] + dt / (t_v + dt) * (out[j] - previous[1])
            memory[track_id] = (now, out[j].copy())
        self._velocities = memory
        return out

    def _polygon_edges(self, polygons: Mapping[int, FloatArray]) -> tuple[FloatArray, FloatArray, IntArray]:
        """Edges of the polygons seen so far: starts (E, 2), ends (E, 2) and the index of each
        edge's polygon in ``sorted(polygons)`` (E,); cached per id set."""
        keys = tuple(sorted(polygons))
        if self._edges is not None and self._edges[0] == keys:
            return self._edges[1], self._edges[2], self._edges[3]
        starts = [polygons[k] for k in keys]
        seg_a = np.concatenate(starts) if starts else np.empty((0, 2))
        seg_b = np.concatenate([next_vertices(v) for v in starts]) if starts else np.empty((0, 2))
        owner = np.concatenate([np.full(len(v), j, dtype=int) for j, v in enumerate(starts)]) if starts else np.empty(0, dtype=int)
        self._edges = (keys, seg_a, seg_b, owner)
        return seg_a, seg_b, owner

    # ------------------------------------------------------------------ prediction
    def predict_own(
        self, state: FloatArray, s0: float, e0: float, surge: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions (K, N + 1, 2), velocities (K, N + 1, 2) and cross-track errors (K, N + 1) of
        every behaviour at ``t_0`` and the sample times (m, m/s, m; ``e`` positive to port).

        Surge ``u(t) = max(u_c + (u_0 - u_c) exp(-t / T_u), u_0 - a_max t)`` with ``u_c = P u_d``
        (the lag ``T_u``, braking at most ``a_max``); path-frame kinematics per step ``dt``:
        ``chi_c = psi_P(s) - atan(e / Delta_k) - chi_ca``,
        ``theta += clip(wrap(chi_c - theta), +-r_max dt)``, ``s += l cos(theta_m - psi_P) / h``,
        ``e += l sin(theta_m - psi_P)`` with ``l`` the distance sailed in the step (trapezoid of
        ``u``) and ``theta_m`` the mid-step heading; world positions ``p(s) + e n(s)``.
        """
        p = self.params
        vessel = self.mission.vessel
        k = self._offsets.shape[0]
        n = self._times.shape[0]
        inv_lookahead = 1.0 / np.where(self._offsets == 0.0, p.follower.los.lookahead, p.avoid_lookahead)
        # Surge in closed form, u_c = P u_d: a course change beyond alpha_turn is first turned on
        # the spot (for t < t_turn = (|wrap(chi_c(t_0) - theta_0)| - alpha_turn) / r_max, braking
        # at a_max), then u(t) = max(u_c + (u_1 - u_c) exp(-(t - t_turn) / T_u), u_1 - a_max (t - t_turn)).
        t_all = self._times_with_zero()[:, None]
        target_u = (self._factors * surge)[None, :]
        u0 = float(state[3])
        psi_now = float(np.interp(s0, self._s_tab, self._psi_tab))
        err0 = wrap_angle(psi_now - np.arctan(e0 * inv_lookahead) - self._offsets - float(state[2]))
        alpha = self._turn_angle(u0)
        t_turn = (np.maximum(np.abs(err0) - alpha, 0.0) / vessel.max_yaw_rate)[None, :]
        u1 = np.maximum(u0 - vessel.max_deceleration * t_turn, 0.0)
        tau = np.maximum(t_all - t_turn, 0.0)
        u_h = np.where(
            t_all < t_turn,
            np.maximum(u0 - vessel.max_deceleration * t_all, 0.0),
            np.maximum(
                target_u + (u1 - target_u) * np.exp(-tau / max(vessel.surge_time_constant, _EPS)),
                u1 - vessel.max_deceleration * tau,
            ),
        )  # (N + 1, K)
        sailed = 0.5 * self._steps[:, None] * (u_h[:-1] + u_h[1:])  # (N, K) distance per step (m)
        max_turn = vessel.max_yaw_rate * self._steps
        interp = _interp
        s_tab, psi_tab, h_tab = self._s_tab, self._psi_tab, self._h_tab
        s_end = float(s_tab[-1])
        unit_h = bool(np.all(h_tab == 1.0))
        hist = np.empty((3, n + 1, k))  # s, e, theta per sample (time-major: contiguous rows)
        psi0 = float(interp(s0, s_tab, psi_tab))
        hist[0, 0], hist[1, 0] = s0, e0
        hist[2, 0] = psi0 + float(wrap_angle(float(state[2]) - psi0))  # on the branch of the psi table
        s, e, theta = hist[0, 0], hist[1, 0], hist[2, 0]
        offsets = self._offsets
        two_pi, pi = 2.0 * math.pi, math.pi
        for i in range(n):
            psi = interp(s, s_tab, psi_tab)
            err = np.mod(psi - np.arctan(e * inv_lookahead) - offsets - theta + pi, two_pi) - pi
            turn = np.minimum(np.maximum(err, -max_turn[i]), max_turn[i])
            rel = theta + 0.5 * turn - psi  # mid-step heading relative to the path
            along = sailed[i] * np.cos(rel)
            if not unit_h:
                along /= interp(s, s_tab, h_tab)
            s = np.minimum(s + along, s_end, out=hist[0, i + 1])
            e = np.add(e, sailed[i] * np.sin(rel), out=hist[1, i + 1])
            theta = np.add(theta, turn, out=hist[2, i + 1])
        s_h, e_h, th_h, u_h = hist[0].T, hist[1].T, hist[2].T, u_h.T  # (K, N + 1)
        psi_h = interp(s_h, s_tab, psi_tab)
        px = interp(s_h, s_tab, self._p_tab[:, 0]) - e_h * np.sin(psi_h)
        py = interp(s_h, s_tab, self._p_tab[:, 1]) + e_h * np.cos(psi_h)
        pos = np.stack([px, py], axis=-1)
        vel = np.stack([u_h * np.cos(th_h), u_h * np.sin(th_h)], axis=-1)
        return pos, vel, e_h

    def _turn_angle(self, speed: float) -> float:
        """``alpha_turn``, or ``alpha_0`` when the craft is (nearly) at a standstill (rad)."""
        p = self.params
        return p.standstill_turn_angle if speed < p.standstill_speed else p.turn_in_place_angle

    def _times_with_zero(self) -> FloatArray:
        return np.concatenate([[0.0], self._times])

    # ------------------------------------------------------------------ cost terms
    def collision_terms(
        self,
        own_pos: FloatArray,
        own_vel: FloatArray,
        obs_pos: FloatArray,
        obs_vel: FloatArray,
        d_safe: FloatArray,
        classes: IntArray,
        own_e: FloatArray | None = None,
        onset_e: FloatArray | None = None,
        v_floor: FloatArray | None = None,
        contact: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """``max_i max_t C_i R_i`` and ``max_i mu_i`` per behaviour (K,), (K,).

        Args:
            own_pos, own_vel: (K, N + 1, 2) predicted own positions and velocities.
            obs_pos, obs_vel: (O, 2) obstacle positions at ``t_0`` and constant velocities.
            d_safe: (O,) safety distances ``d_safe,i`` (m).
            classes: (O,) ``_HEAD_ON``, ``_CROSSING`` (give way, from starboard) or ``_OTHER``.
            own_e: (K, N + 1) predicted cross-track errors (m, positive to port); with ``onset_e``
                (O,), the cross-track error when each encounter began, a behaviour that is more
                than ``port_tolerance`` further to port at the closest approach than at the onset
                is a port alteration too (measured against the path, as the metrics do).
            v_floor: (O,) floors ``v_min`` of the relative speed in ``C`` (m/s); default
                ``min_relative_speed`` for all.
            contact: (O,) contact distances ``R_vh + R_i`` (m); the distance ratio is taken on
                the clearances, ``(d_safe - R) / max(d - R, d_min)`` (default 0: centre distances).
        """
        p = self.params
        k = own_pos.shape[0]
        if obs_pos.shape[0] == 0:
            return np.zeros(k), np.zeros(k)
        t_all = self._times_with_zero()
        track = obs_pos[None, :, :] + t_all[:, None, None] * obs_vel[None, :, :]  # (N + 1, O, 2)
        rel = track[None] - own_pos[:, :, None, :]  # (K, N + 1, O, 2): obstacle relative to own
        dist = segment_min_distance(rel[:, :-1], rel[:, 1:])  # (K, N, O)
        dv = own_vel[:, 1:, None, :] - obs_vel[None, None, :, :]
        floor = np.full(obs_pos.shape[0], p.min_relative_speed) if v_floor is None else v_floor
        c = p.collision_cost * np.maximum(dv[..., 0] ** 2 + dv[..., 1] ** 2, floor[None, None, :] ** 2)
        r_c = np.zeros(obs_pos.shape[0]) if contact is None else contact
        ratio = (d_safe - r_c)[None, None, :] / np.maximum(dist - r_c[None, None, :], p.min_distance)
        risk = np.where(dist <= d_safe[None, None, :], self._discount[None, :, None] * ratio**p.distance_exponent, 0.0)
        coll = (c * risk).max(axis=(1, 2))
        mu = np.zeros(k)
        judged = classes != _OTHER
        if np.any(judged):
            rel_j, dist_j = rel[:, 1:, judged], dist[:, :, judged]  # (K, N, J, 2), (K, N, J)
            close = dist_j.min(axis=1) <= p.close_range  # (K, J)
            i_cpa = np.argmin(np.hypot(rel_j[..., 0], rel_j[..., 1]), axis=1)  # (K, J)
            kk = np.arange(k)[:, None]
            jj = np.arange(rel_j.shape[2])[None, :]
            r_cpa = rel_j[kk, i_cpa, jj]  # (K, J, 2) obstacle relative to own at the CPA
            v_own = own_vel[:, 1:][kk, i_cpa]  # (K, J, 2)
            v_obs = obs_vel[judged][None, :, :]
            # Obstacle on own starboard side: own velocity x relative position < 0 (CCW frame).
            starboard = v_own[..., 0] * r_cpa[..., 1] - v_own[..., 1] * r_cpa[..., 0] < 0.0
            # Own ship ahead of the obstacle's bow: (p_own - p_obs) . v_obs > 0.
            ahead = -(r_cpa[..., 0] * v_obs[..., 0] + r_cpa[..., 1] * v_obs[..., 1]) > 0.0
            cls = classes[judged][None, :]
            wrong_side = np.where(cls == _HEAD_ON, starboard, ahead & starboard)
            port = np.broadcast_to((self._offsets < 0.0)[:, None], close.shape)
            if own_e is not None and onset_e is not None:
                e_cpa = own_e[kk, i_cpa + 1]  # (K, J)
                port = port | (e_cpa > onset_e[judged][None, :] + p.port_tolerance)
            mu = (close & (port | wrong_side)).any(axis=1).astype(float)
        return coll, mu

    def grounding_term(self, own_pos: FloatArray, polygons: Mapping[int, FloatArray]) -> tuple[FloatArray, int]:
        """``max_t R_g`` per behaviour (K,) over ``T_g``, and the number of edges considered."""
        p = self.params
        k = own_pos.shape[0]
        seg_a, seg_b, owner = self._polygon_edges(polygons)
        if seg_a.shape[0] == 0:
            return np.zeros(k), 0
        vessel = self.mission.vessel
        d_g = vessel.radius + p.static_margin
        here = own_pos[0, 0]
        # Only edges whose box, grown by d_g, meets the box of the predicted points can come
        # within d_g of them (a polygon entered has an edge crossing that box too).
        lo = own_pos[:, : self._n_ground + 1].min(axis=(0, 1)) - d_g
        hi = own_pos[:, : self._n_ground + 1].max(axis=(0, 1)) + d_g
        close_edges = (
            (np.maximum(seg_a[:, 0], seg_b[:, 0]) >= lo[0])
            & (np.minimum(seg_a[:, 0], seg_b[:, 0]) <= hi[0])
            & (np.maximum(seg_a[:, 1], seg_b[:, 1]) >= lo[1])
            & (np.minimum(seg_a[:, 1], seg_b[:, 1]) <= hi[1])
        )
        n_edges = int(np.count_nonzero(close_edges))
        if n_edges == 0:
            return np.zeros(k), 0
        pts = own_pos[:, 1 : self._n_ground + 1]  # (K, N_g, 2)
        mids = 0.5 * (own_pos[:, : self._n_ground] + pts)
        both = points_to_edges_distance(np.concatenate([pts, mids], axis=1), seg_a[close_edges], seg_b[close_edges])
        g = np.minimum(both[:, : self._n_ground], both[:, self._n_ground :])
        inside = np.zeros(g.shape, dtype=bool)
        flat = pts.reshape(-1, 2)
        keys = sorted(polygons)
        for j in np.unique(owner[close_edges]).tolist():
            inside |= points_in_polygon(flat, polygons[keys[j]]).reshape(g.shape)
        g = np.where(inside, 0.0, g)
        # Already inside the band (g_0 < d_g): only closing in further counts, so the craft may
        # always keep its clearance or back out (a stop is then free, not forced).
        g_now = float(points_to_edges_distance(here, seg_a[close_edges], seg_b[close_edges]))
        d_eff = min(d_g, g_now)
        ratio = (d_eff - vessel.radius) / np.maximum(g - vessel.radius, p.min_distance)
        risk = np.where(g < d_eff - p.grounding_tolerance, self._discount[None, : self._n_ground] * ratio**p.distance_exponent, 0.0)
        return risk.max(axis=1), n_edges

    def behaviour_cost(self) -> FloatArray:
        """``f^k``: the cost of each behaviour itself and of leaving the held one (K,)."""
        p = self.params
        chi, factor = self._offsets, self._factors
        last_chi, last_p = self._held
        k_chi = np.where(chi > 0.0, p.k_chi_starboard, p.k_chi_port)
        dchi = chi - last_chi
        d_chi = np.where(dchi > 0.0, p.delta_chi_starboard, p.delta_chi_port)
        return p.k_speed * (1.0 - factor) + k_chi * chi**2 + p.delta_speed * np.abs(factor - last_p) + d_chi * dchi**2

    # ------------------------------------------------------------------ decision
    def _encounter_classes(
        self, per: Perception, pos: FloatArray, vel: FloatArray, e0: float
    ) -> tuple[IntArray, FloatArray]:
        """Per track, ``_HEAD_ON`` / ``_CROSSING`` / ``_OTHER`` and the own cross-track error at
        the onset (m), fixed at the first decision that sees the track closing and kept while it
        closes."""
        state = per.own_state
        heading, speed = float(state[2]), float(state[3])
        out = np.full(per.track_ids.shape[0], _OTHER, dtype=int)
        onset = np.full(per.track_ids.shape[0], np.nan)
        kept: dict[int, tuple[int, float]] = {}
        for j, track_id in enumerate(per.track_ids.tolist()):
            rel, rel_v = pos[j] - state[:2], vel[j] - speed * np.array([math.cos(heading), math.sin(heading)])
            if float(rel @ rel_v) >= 0.0:
                continue  # opening: the encounter is over (or not begun)
            entry = self._classes.get(track_id)
            if entry is None:
                enc = classify_encounter(
                    state[:2],
                    heading,
                    pos[j],
                    math.atan2(vel[j, 1], vel[j, 0]),
                    own_speed=max(speed, 0.0),
                    target_speed=float(np.hypot(*vel[j])),
                )
                cls = _HEAD_ON if enc is Encounter.HEAD_ON else _CROSSING if enc is Encounter.CROSSING_GIVE_WAY else _OTHER
                entry = (cls, e0)
            kept[track_id] = entry
            out[j], onset[j] = entry
        self._classes = kept
        return out, onset

    def _obstacles(
        self, per: Perception, e0: float
    ) -> tuple[FloatArray, FloatArray, FloatArray, IntArray, FloatArray, FloatArray]:
        """Vessels then teammates: positions at ``t_0`` (O, 2), velocities (O, 2), ``d_safe`` (O,),
        COLREG classes (O,), onset cross-track errors (O,) and contact distances (O,)."""
        p = self.params
        radius = self.mission.vessel.radius
        now = per.time
        vel = self._smoothed_velocities(per.track_ids, per.track_velocity, now)
        pos = per.track_position + per.track_velocity * (now - per.track_time)[:, None]
        d_track = radius + per.track_radius + p.safety_margin + p.k_sigma * per.track_sigma
        classes, onset = self._encounter_classes(per, pos, vel, e0)
        state = per.own_state
        m = per.mate_position.shape[0]
        m_vel = per.mate_speed[:, None] * np.stack([np.cos(per.mate_heading), np.sin(per.mate_heading)], axis=1)
        d_mate = np.empty(m)
        for j in range(m):
            gives_way = team_priority(state[:2], float(state[2]), per.mate_position[j], float(per.mate_heading[j]))
            margin = p.teammate_margin if gives_way else p.standon_margin
            d_mate[j] = radius + self._team_radius + margin
        return (
            np.concatenate([pos, per.mate_position]),
            np.concatenate([vel, m_vel]),
            np.concatenate([d_track, d_mate]),
            np.concatenate([classes, np.full(m, _OTHER, dtype=int)]),
            np.concatenate([onset, np.full(m, np.nan)]),
            np.concatenate([radius + per.track_radius, np.full(m, radius + self._team_radius)]),
        )

    def decide_behaviour(self, per: Perception, s0: float, e0: float, surge: float) -> SBMPCDecision:
        """Evaluate every behaviour and pick the one of least ``H^k`` (see the module docstring)."""
        p = self.params
        own_pos, own_vel, own_e = self.predict_own(per.own_state, s0, e0, surge)
        obs_pos, obs_vel, d_safe, classes, onset, contact = self._obstacles(per, e0)
        n_mates = per.mate_position.shape[0]
        v_floor = np.full(obs_pos.shape[0], p.min_relative_speed)
        v_floor[obs_pos.shape[0] - n_mates :] = p.teammate_min_relative_speed
        coll, mu = self.collision_terms(
            own_pos, own_vel, obs_pos, obs_vel, d_safe, classes, own_e, onset, v_floor, contact
        )
        ground, n_edges = self.grounding_term(own_pos, per.polygons)
        colreg = p.colreg_penalty * mu
        grounding = p.grounding_cost * ground
        cost = coll + colreg + grounding + self.behaviour_cost()
        best = int(np.argmin(cost))
        self.n_decisions += 1
        self._held = (float(self._offsets[best]), float(self._factors[best]))
        decision = SBMPCDecision(
            time=per.time,
            index=best,
            offset=self._held[0],
            speed_factor=self._held[1],
            costs=cost.reshape(self._shape),
            collision=coll.reshape(self._shape),
            colreg=colreg.reshape(self._shape),
            grounding=grounding.reshape(self._shape),
            n_obstacles=int(obs_pos.shape[0]) + n_edges,
        )
        self.last_decision = decision
        return decision

    def _close_quarters(self, per: Perception) -> bool:
        """Whether a tracked vessel or a teammate is within ``urgent_range`` and, at the present
        velocities, closing to a CPA inside its safety distance (``DCPA < d_safe``, ``TCPA > 0``;
        a teammate's ``d_safe`` is ``R_vh + R_mate + m_t`` whichever craft has the right of way)."""
        p = self.params
        state = per.own_state
        heading, speed = float(state[2]), float(state[3])
        radius = self.mission.vessel.radius
        rel_p = np.concatenate(
            [per.track_position + per.track_velocity * (per.time - per.track_time)[:, None], per.mate_position]
        ) - state[:2]
        if rel_p.shape[0] == 0:
            return False
        m_vel = per.mate_speed[:, None] * np.stack([np.cos(per.mate_heading), np.sin(per.mate_heading)], axis=1)
        rel_v = np.concatenate([per.track_velocity, m_vel]) - speed * np.array([math.cos(heading), math.sin(heading)])
        tcpa, dcpa = cpa(rel_p, rel_v)
        d_safe = np.concatenate(
            [
                radius + per.track_radius + p.safety_margin + p.k_sigma * per.track_sigma,
                np.full(per.mate_position.shape[0], radius + self._team_radius + p.teammate_margin),
            ]
        )
        near = np.hypot(rel_p[:, 0], rel_p[:, 1]) < p.urgent_range
        return bool(np.any(near & (tcpa > 0.0) & (dcpa < d_safe)))

    def decide(self, info: Mapping[str, Any]) -> tuple[float, float]:
        """(surge reference m/s, yaw-rate reference rad/s) from this craft's info only."""
        p = self.params
        vessel = self.mission.vessel
        per = read_info(info, full=False)
        state = per.own_state
        cmd = self.follower.command(state, per.mate_gamma.tolist())
        proj = cmd.projection
        tracks = frozenset(per.track_ids.tolist())
        polys = frozenset(per.polygons)
        news = not (tracks <= self._known_tracks and polys <= self._known_polygons)
        if per.time >= self._next_decision - 1e-9 or news:
            per = read_info(info)
            decision = self.decide_behaviour(per, proj.s, proj.cross_track, cmd.surge)
            urgent = bool(decision.collision.min() > p.urgent_risk) or self._close_quarters(per)
            self._next_decision = per.time + (p.urgent_interval if urgent else p.decision_interval)
            # Ids seen once stay known: a contact that flickers at the edge of radar range is
            # not news every time it comes back (the regular decisions cover it).
            self._known_tracks |= tracks
            self._known_polygons |= polys
        offset, factor = self._held
        if offset == 0.0:
            chi = los_course(proj, p.follower.los.lookahead)
            r = cmd.yaw_rate
        else:
            chi = proj.heading - math.atan(proj.cross_track / p.avoid_lookahead) - offset
            r = p.follower.los.heading_gain * float(wrap_angle(chi - float(state[2])))
            if p.follower.los.curvature_feedforward:
                r += float(state[3]) * proj.curvature
            r = min(max(r, -vessel.max_yaw_rate), vessel.max_yaw_rate)
        turning = abs(float(wrap_angle(chi - float(state[2])))) > self._turn_angle(float(state[3]))
        return (0.0 if turning else factor * cmd.surge), r

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Normalised action: the held behaviour applied to the guidance."""
        u_ref, r_ref = self.decide(info)
        return encode_action(self.mission.vessel, u_ref, r_ref)


def make_sbmpc(env: object, params: SBMPCParams | None = None) -> Policy:
    """The ``sbmpc`` team policy: one :class:`SBMPCController` per craft."""
    return Policy(lambda agent, info: SBMPCController(info["mission"], params), name="sbmpc", env=env)
