"""``cas``: the source paper's collision avoidance system as a decentralised scripted policy.

One :class:`CASController` per craft, reading only that craft's observation and info. Each
decision step (docs/design.md §4, "track -> predict -> decide -> act -> supervise"):

1. **Track.** The craft's own IMM fuses the raw radar contacts of ``info["radar_contacts"]``;
   teammates come from their broadcasts. Standalone, a controller builds an
   :class:`~marine_cas_env.tracking.imm.IMMTracker`; in the team policy (:class:`CASPolicy`)
   each controller's tracker is its own view of a filter bank shared by the team
   (:class:`~marine_cas_env.tracking.bank.BankTracker`: its own contacts in, its own tracks
   out, bit-identical numbers, one batched filter call per step for the whole team).
2. **Predict.** The plan being executed (formation path at the coordinated rate, the speed
   correction's virtual-vehicle rate, or the re-planned local path) is checked over the
   time-varying dynamic window against every track it gives way to
   (:func:`~marine_cas_env.cas.prediction.predict_conflicts`: all non-team vessels, and the
   teammates that :func:`~marine_cas_env.cas.right_of_way.team_priority` says it yields to), and
   against the known static polygons (:mod:`~marine_cas_env.cas.static_conflict`).
3. **Decide.** The :class:`~marine_cas_env.cas.supervisor.Supervisor` (the paper's Petri net)
   picks MISSION, AVOID_SPEED (``Delta_t_ob < 15 s``) or AVOID_REPLAN (``>= 15 s``, docs/design.md §4.3).
4. **Act.** Speed correction: the virtual vehicle on the path parameter
   (:class:`~marine_cas_env.cas.speed_correction.SpeedCorrection`). Re-planning: a static
   virtual obstacle (the obstacle's predicted sweep over ``[t_i, t_f]`` inflated by ``eps``),
   the known polygons inflated by ``R_vh`` + margin, and a streamline of the harmonic
   potential field (:func:`~marine_cas_env.cas.potential_field.plan_local_path`) to a rejoin
   point beyond the conflict; if no path is found, a speed correction (or a stop) instead.
5. **Supervise.** Back to MISSION once the maneuver is complete and the handled obstacles are
   harmless. Gamma coordination runs in every state, so teammates slow or wait and the
   formation is restored after a maneuver.

Overlays (tracks' predicted trajectories, virtual obstacle, re-planned path, state) are exposed
for rendering, and each controller reports its state in ``infos[agent]["cas"]`` (the policy
writes it into the info dict it was given).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from baselines.cas_emergency import EmergencyEscape
from marine_cas_env.cas.colreg_barrier import BarrierParams, port_barrier
from marine_cas_env.cas.overtake import overtaking_lane
from marine_cas_env.cas.plan_check import static_clearance, tangential_rejoin
from marine_cas_env.cas.potential_field import (
    FieldParams,
    inflate_polygon,
    plan_local_path,
    swept_disk_polygon,
)
from marine_cas_env.cas.prediction import (
    ConflictPrediction,
    OwnPlan,
    PredictionParams,
    choose_action,
    predict_conflicts,
)
from marine_cas_env.cas.right_of_way import Encounter, classify_encounter, team_priority
from marine_cas_env.cas.speed_correction import SpeedCorrection, SpeedCorrectionParams
from marine_cas_env.cas.static_conflict import predict_static_conflicts, static_track_id
from marine_cas_env.cas.supervisor import Supervisor, SupervisorState, Transition, is_harmless
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.info import info_view
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.follower import FollowerParams
from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.rendering.overlay import Overlay
from marine_cas_env.tracking.bank import BankTracker, IMMTrackerBank
from marine_cas_env.tracking.base import Tracker, TrackEstimate
from marine_cas_env.tracking.imm import IMMParams, IMMTracker

FloatArray = NDArray[np.float64]

TEAMMATE_TRACK_OFFSET = 1_000_000
"""Track ids of teammates in the supervisor: ``TEAMMATE_TRACK_OFFSET + index``."""

_INFLATED_CACHE: dict[tuple[bytes, float], FloatArray] = {}
"""Inflated polygons by (vertex bytes, margin): a pure function of its key, shared by controllers."""


def _inflate_cached(vertices: FloatArray, margin: float) -> FloatArray:
    key = (np.ascontiguousarray(vertices, dtype=float).tobytes(), float(margin))
    out = _INFLATED_CACHE.get(key)
    if out is None:
        if len(_INFLATED_CACHE) > 4096:
            _INFLATED_CACHE.clear()
        out = _INFLATED_CACHE[key] = inflate_polygon(vertices, margin)
    return out


@dataclass(frozen=True)
class CASParams:
    """Settings of the CAS policy.

    Attributes:
        prediction: TVDW settings (safety horizon zeta, margin, k_sigma, time step).
        threshold: Delta_t_thr (s): shorter conflicts get speed correction, longer re-planning.
        speed_correction: virtual-vehicle gain and margins.
        potential_field: harmonic potential field settings; panels of at most 4 m and a 1 m
            streamline step (coarser than the field's defaults: same paths on the paper
            scenarios, about 1.5x cheaper episodes).
        follower: path-following and coordination gains.
        imm: the craft's own IMM settings.
        static_margin: margin added to R_vh when inflating static polygons (m).
        rejoin_margin: how far beyond the conflict's end (gamma_f) the re-planned path rejoins (m).
        close_quarters: a craft stops while a teammate ahead of its beam is within this
            clearance (m) and closing (a last-resort rule beyond the paper, for re-planned paths
            that converge).
        imminent: while a re-planned path is followed, a collision with a moving obstacle
            predicted on it within this time (s) triggers a new re-plan ...
        replan_interval: ... at most once per this many seconds (s).
        sweep_margin: the static virtual obstacle covers the obstacle's predicted positions over
            ``[t_i - sweep_margin, t_f + sweep_margin]`` (s), within the window.
        max_replan_length: largest path length searched around obstacles (m).
        local_path_done: the re-planned path is complete within this distance of its end (m).
        colreg_bias: beyond the paper (docs/design.md §4.6 option): when re-planning for a head-on or a
            crossing give-way vessel, close the port side of its virtual obstacle with a barrier
            (:mod:`marine_cas_env.cas.colreg_barrier`) so that the craft passes to starboard
            (port to port, astern of the stand-on vessel).
        barrier: size of that barrier.

    Additions beyond the paper (``docs/cas_additions.md``; each a switch, all off in
    ``cas_paper``):

    Attributes:
        plan_validation: the plan being executed is predicted at the rate the craft really
            commands (a teammate yield or a close-quarters stop included) and, once a local path
            is complete, along the mission path again; a plan that stops being clear for any
            track, handled or not, triggers a new decision (at most every ``replan_interval``).
        multi_vessel: a new local path is checked against every track (vessels, and the
            teammates this craft yields to) and the known polygons before it is used; those it
            would meet get their own virtual obstacle and the path is planned again (up to
            ``replan_iterations`` times).
        static_safety: a local path whose clearance to a known polygon (not inflated) is below
            ``R_vh + static_clearance`` is rejected (a leaking streamline).
        overtake: a conflict that does not clear within the window (a slower vessel ahead on the
            same course) is resolved by re-planning, never by waiting behind it.
        overtake_reach: the virtual obstacle of a slower vessel ahead on the mission path
            reaches beyond the dynamic window to where the craft is clear ahead of it, and the
            local path rejoins there (:meth:`CASController._overtake_reach`): the craft passes it
            in one maneuver instead of rejoining beside it and re-planning again. That virtual
            obstacle is ``overtake_clearance`` (m) wider than ``eps``.
        overtake_lane: a slower vessel ahead on the mission path is passed in a lane parallel to
            the path (:func:`~marine_cas_env.cas.overtake.overtaking_lane`; COLREG rule 13, on
            the side the craft is already on), back on the path once ``eps + rejoin_margin``
            ahead of it, when that lane is clear of the polygons and of every other track; else
            the field's re-plan.
        continue_length: with ``plan_validation``, the prediction of a plan on a local path
            continues along the mission path this far (m) past the local path's end.
        tangential_rejoin: the local path rejoins the mission path ahead of the conflict with a
            lead-in of at most ``rejoin_max_angle`` to the path
            (:func:`~marine_cas_env.cas.plan_check.tangential_rejoin`).
        team_replan: a re-planned local path keeps clear of every teammate, not only of those
            this craft yields to: the new path is checked against all teammates' predicted
            tracks (with ``team_clearance``) and planned again around those it meets. The craft
            that leaves its lane is the one that knows it does; its teammates predict it along
            its broadcast velocity and cannot see the turn coming.
        emergency: when contact is predicted within ``emergency_horizon`` on the plan being
            executed (after any new decision of this step), the velocity-space escape of
            :mod:`baselines.cas_emergency` is commanded instead, for at least ``emergency_hold``.
        replan_iterations: see ``multi_vessel``.
        close_quarters_closing: the close-quarters stop needs the range to close faster than this
            (m/s); at 0 (the value of ``cas_paper``) two craft stopped nose to nose, their
            broadcast speeds not quite zero, keep each other stopped for good.
        team_clearance: extra clearance (m) to the teammates in that check: a local path that
            passes a teammate's predicted track closer than ``eps`` plus this is planned again
            around it (the teammate may slow down or turn while the path is followed).
        static_clearance: see ``static_safety`` (m).
        rejoin_max_angle: see ``tangential_rejoin`` (rad).
        rejoin_join_distance: the streamline is cut where it comes this close to the path (m).
        rejoin_lead: shortest lead-in along the path after the join (m).
        emergency_horizon: see ``emergency`` (s).
        emergency_hold: see ``emergency`` (s).
    """

    prediction: PredictionParams = field(default_factory=PredictionParams)
    threshold: float = 15.0
    speed_correction: SpeedCorrectionParams = field(default_factory=SpeedCorrectionParams)
    potential_field: FieldParams = dataclass_field(
        default_factory=lambda: FieldParams(max_panel_length=4.0, step=1.0)
    )
    follower: FollowerParams = field(default_factory=FollowerParams)
    imm: IMMParams = field(default_factory=IMMParams)
    static_margin: float = 4.0
    rejoin_margin: float = 15.0
    sweep_margin: float = 10.0
    close_quarters: float = 6.0
    imminent: float = 20.0
    replan_interval: float = 5.0
    local_path_done: float = 3.0
    colreg_bias: bool = True
    barrier: BarrierParams = field(default_factory=BarrierParams)
    plan_validation: bool = True
    multi_vessel: bool = True
    static_safety: bool = True
    overtake: bool = True
    tangential_rejoin: bool = True
    team_replan: bool = True
    overtake_reach: bool = True
    overtake_lane: bool = True
    overtake_clearance: float = 5.0
    continue_length: float = 300.0
    emergency: bool = True
    replan_iterations: int = 2
    team_clearance: float = 4.0
    close_quarters_closing: float = 0.05
    static_clearance: float = 0.5
    rejoin_max_angle: float = math.radians(30.0)
    rejoin_join_distance: float = 8.0
    rejoin_lead: float = 8.0
    emergency_horizon: float = 12.0
    emergency_hold: float = 3.0

    def __post_init__(self) -> None:
        positive = {
            "threshold": self.threshold,
            "rejoin_max_angle": self.rejoin_max_angle,
            "rejoin_join_distance": self.rejoin_join_distance,
            "rejoin_lead": self.rejoin_lead,
            "emergency_horizon": self.emergency_horizon,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"CASParams.{name} must be a finite number > 0, got {value!r}")
        for name in (
            "static_clearance",
            "emergency_hold",
            "replan_interval",
            "team_clearance",
            "overtake_clearance",
            "continue_length",
            "close_quarters_closing",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"CASParams.{name} must be a finite number >= 0, got {value!r}")
        if self.rejoin_max_angle >= 0.5 * math.pi:
            raise ValueError(f"CASParams.rejoin_max_angle must be below pi/2, got {self.rejoin_max_angle!r}")
        if int(self.replan_iterations) != self.replan_iterations or self.replan_iterations < 0:
            raise ValueError(
                f"CASParams.replan_iterations must be an integer >= 0, got {self.replan_iterations!r}"
            )


PAPER_SWITCHES_OFF: dict[str, Any] = {
    "colreg_bias": False,
    "plan_validation": False,
    "multi_vessel": False,
    "static_safety": False,
    "overtake": False,
    "tangential_rejoin": False,
    "team_replan": False,
    "overtake_reach": False,
    "overtake_lane": False,
    "emergency": False,
    "close_quarters_closing": 0.0,
}
"""The additions beyond the paper, all off: ``cas_paper`` is ``CASParams(**PAPER_SWITCHES_OFF)``."""


@dataclass(frozen=True)
class _Inputs:
    """What one decision reads from the env's info dict (:meth:`CASController._unpack`).

    Attributes:
        time: simulation time (s).
        own: own state ``[x, y, theta, u, v, r]``.
        contacts: this step's radar contacts (for the tracker).
        broadcasts: teammates' messages by agent name.
        statics: known polygons, id -> (V, 2) vertices.
    """

    time: float
    own: FloatArray
    contacts: Any
    broadcasts: Mapping[str, Any]
    statics: Mapping[int, FloatArray]


@dataclass
class _Maneuver:
    """The avoidance maneuver being executed."""

    kind: str  # "speed" or "replan"
    speed: SpeedCorrection | None = None
    local_path: SampledPath | None = None
    #: The local path continued along the mission path (plan validation): what the craft
    #: follows after the local path's end, for the prediction (same parameter on the local part).
    plan_path: SampledPath | None = None
    local_hint: float = 0.0
    rejoin_gamma: float = 0.0
    virtual_obstacles: list[FloatArray] = field(default_factory=list)
    #: What each of ``virtual_obstacles`` is: ``"sweep"`` (the paper's static virtual obstacle,
    #: the swept conflict) or ``"colreg_barrier"`` (the port-side barrier, beyond the paper).
    virtual_kinds: list[str] = field(default_factory=list)
    goal: FloatArray | None = None
    projection_memo: tuple[tuple[float, float, float], float] | None = None
    local_done: bool = False
    covered: frozenset[int] = frozenset()
    #: The vessel an overtaking lane passes (``overtake_lane``), or None, and its velocity
    #: when the lane was planned (m/s).
    lane_track: int | None = None
    lane_velocity: FloatArray | None = None


def _thin(points: FloatArray, spacing: float) -> FloatArray:
    """Keep polyline points at least ``spacing`` apart (the ends always kept).

    The swept-disk polygon of a sweep sampled every ``eps / 2`` differs from the exact sweep by
    less than ``eps (1 - cos(asin(1/4)))``, about 3 % of ``eps``, and is much cheaper to build.
    """
    if len(points) <= 2:
        return points
    keep = [0]
    for k in range(1, len(points) - 1):
        if np.hypot(*(points[k] - points[keep[-1]])) >= spacing:
            keep.append(k)
    keep.append(len(points) - 1)
    return points[keep]


class CASController:
    """The paper's CAS for one craft, acting through the env's action space."""

    def __init__(
        self, mission: MissionInfo, params: CASParams | None = None, tracker: Tracker | None = None
    ) -> None:
        self.mission = mission
        self.params = params or CASParams()
        self.follower = mission_follower(mission, self.params.follower)
        self.tracker: Tracker = (
            tracker if tracker is not None else IMMTracker(*tracker_settings(mission, self.params))
        )
        self.supervisor = Supervisor(threshold=self.params.threshold)
        self._path_points, self._path_gammas = mission.path.resampled(1.0)
        self._inflated: dict[int, FloatArray] = {}
        self._raw_polygons: Mapping[int, FloatArray] = {}
        self.team_yield: SpeedCorrection | None = None
        self._yield_to: int | None = None
        self._last_replan = -math.inf
        self._last_decision = -math.inf
        self.maneuver: _Maneuver | None = None
        self.last_predictions: list[ConflictPrediction] = []
        self._last_team_predictions: list[ConflictPrediction] = []
        self.last_transition: Transition | None = None
        self.decision_times: list[float] = []
        self._tracks_now: list[TrackEstimate] = []
        self._mates_now: list[TrackEstimate] = []
        self._all_mates_now: list[TrackEstimate] = []
        self._detour = 1.0
        self._overtook = False
        self._lane_track = -1
        self._lane_velocity = np.zeros(2)
        self._rate_now = 0.0
        self._escape = (
            EmergencyEscape(mission, horizon=2.0 * self.params.emergency_horizon)
            if self.params.emergency
            else None
        )
        self._emergency_until = -math.inf
        self.in_emergency = False
        self.n_emergency = 0
        self.emergency_time = 0.0

    def reset(self, seed: int | None) -> None:
        """Forget tracks, maneuvers and the supervisor's history."""
        self.follower.reset()
        self.tracker.reset(np.random.default_rng(seed))
        self.supervisor.reset(0.0)
        self._inflated = {}
        self._raw_polygons = {}
        self.team_yield = None
        self._yield_to = None
        self._last_replan = -math.inf
        self._last_decision = -math.inf
        self.maneuver = None
        self.last_predictions = []
        self._last_team_predictions = []
        self.last_transition = None
        self.decision_times = []
        self._tracks_now = []
        self._mates_now = []
        self._all_mates_now = []
        self._rate_now = 0.0
        self._emergency_until = -math.inf
        self.in_emergency = False
        self.n_emergency = 0
        self.emergency_time = 0.0
        if self._escape is not None:
            self._escape.reset()

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _unpack(info: Mapping[str, Any]) -> _Inputs:
        """The only place a decision reads the env's info dict (see :class:`_Inputs`), through
        :func:`~marine_cas_env.env.info.info_view` (the padded arrays decoded into objects)."""
        info = info_view(info)
        return _Inputs(
            time=float(info["time"]),
            own=np.asarray(info["own_state"], dtype=float),
            contacts=info["radar_contacts"],
            broadcasts=info["broadcasts"],
            statics=info["static_obstacles"],
        )

    def _known_polygons(self, statics: Mapping[int, FloatArray]) -> dict[int, FloatArray]:
        margin = self.mission.vessel.radius + self.params.static_margin
        for oid, vertices in statics.items():
            if oid not in self._inflated:
                self._inflated[oid] = _inflate_cached(vertices, margin)
        return self._inflated

    def _teammate_tracks(
        self, broadcasts: Mapping[str, Any], own_state: FloatArray, yield_only: bool = True
    ) -> list[TrackEstimate]:
        """Teammates as tracks (constant velocity from their broadcasts, no uncertainty): those
        this craft yields to (:func:`~marine_cas_env.cas.right_of_way.team_priority`), or all of
        them with ``yield_only=False``."""
        out = []
        for agent, msg in broadcasts.items():
            if yield_only and not team_priority(
                own_state[:2], float(own_state[2]), np.array(msg.position), msg.heading
            ):
                continue
            index = int(agent.rsplit("_", 1)[-1])
            out.append(
                TrackEstimate(
                    track_id=TEAMMATE_TRACK_OFFSET + index,
                    time=msg.time,
                    position=np.array(msg.position),
                    velocity=np.array([msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)]),
                    position_cov=np.zeros((2, 2)),
                    radius=self.mission.vessel.radius,
                )
            )
        return out

    @staticmethod
    def _local_s(m: _Maneuver, position: FloatArray) -> float:
        """Parameter of ``position`` projected on the re-planned path (hint ``m.local_hint``, 30 m window).

        A pure function of the path, the hint and the position: the last answer is kept on the
        maneuver, so the plan and the completion test of one decision project once.
        """
        assert m.local_path is not None
        key = (m.local_hint, float(position[0]), float(position[1]))
        if m.projection_memo is not None and m.projection_memo[0] == key:
            return m.projection_memo[1]
        s = m.local_path.project(position, s_hint=m.local_hint, window=30.0).s
        m.projection_memo = (key, s)
        return s

    def _plan(self, gamma: float, rate: float, position: FloatArray, cap: float = math.inf) -> OwnPlan:
        """The plan being executed; its rate at most ``cap`` (the rate the craft really commands)."""
        m = self.maneuver
        path, g0 = self.mission.path, gamma
        if m is not None and m.kind == "replan" and m.local_path is not None and not m.local_done:
            path, g0 = m.plan_path or m.local_path, self._local_s(m, position)
        elif m is not None and m.kind == "speed" and m.speed is not None:
            rate = m.speed.v_d
        rate = min(max(rate, 0.0), cap)
        if not self.params.plan_validation:
            return OwnPlan(path, g0, rate)
        # Start the prediction where the craft is, converging to the path at the follower's rate.
        foot = np.asarray(path.point(g0), dtype=float).reshape(2)
        offset = (float(position[0] - foot[0]), float(position[1] - foot[1]))
        decay = self.params.follower.los.lookahead / rate if rate > 1e-3 else math.inf
        return OwnPlan(path, g0, rate, offset=offset, offset_decay=decay)

    def _rate_cap(self, t: float, gamma: float, too_close: bool) -> float:
        """The highest path rate the craft commands now (plan validation): 0 in a close-quarters
        stop, the teammate yield's rate while it gives way to a teammate, else unbounded."""
        if not self.params.plan_validation:
            return math.inf
        if too_close:
            return 0.0
        if self.team_yield is not None:
            return max(self.team_yield.rate(t, gamma), 0.0)
        return math.inf

    def _check_local_done(self, position: FloatArray) -> None:
        """Mark a re-planned path as done once the craft reaches its end (plan validation):
        from then on the plan, the commands and the prediction follow the mission path."""
        m = self.maneuver
        if m is None or m.kind != "replan" or m.local_path is None or m.local_done:
            return
        s = self._local_s(m, position)
        m.local_hint = s
        if m.local_path.length - s <= self.params.local_path_done:
            m.local_done = True

    def _maneuver_complete(self, t: float, position: FloatArray) -> bool:
        m = self.maneuver
        if m is None:
            return True
        if m.kind == "speed" and m.speed is not None:
            return m.speed.finished(t)
        if m.local_done:
            return True
        if m.local_path is not None:
            s = self._local_s(m, position)
            m.local_hint = s
            return m.local_path.length - s <= self.params.local_path_done
        return True

    def _build(self, transition: Transition, t: float, gamma: float, own_state: FloatArray) -> None:
        pred = transition.prediction
        rate_max = self.mission.vessel.max_speed
        if transition.action == "speed" and pred is not None:
            self.maneuver = _Maneuver(
                "speed",
                speed=SpeedCorrection.from_prediction(pred, t, gamma, rate_max, self.params.speed_correction),
            )
            return
        if transition.action != "replan":
            self.maneuver = None
            return
        lane = self._overtake_lane(t, gamma, own_state) if self.params.overtake_lane else None
        if lane is not None:
            accepted, virtual, kinds, covered, reason = lane, [], [], {self._lane_track}, ""
        else:
            accepted, virtual, kinds, covered, reason = self._plan_around(t, gamma, own_state, 1.0)
        if lane is None and accepted is not None and self._overtook:
            # Overtaking: the detour makes the craft progress along the path slower than its
            # rate; plan once more with the measured ratio (path length over path progress).
            length = float(np.sum(np.linalg.norm(np.diff(accepted[0], axis=0), axis=1)))
            progress = accepted[1] - gamma
            detour = length / progress if progress > 1.0 else 1.0
            if detour > 1.02:
                again = self._plan_around(t, gamma, own_state, detour)
                if again[0] is not None:
                    accepted, virtual, kinds, covered, reason = again
        if accepted is None:
            self._fallback(t, gamma, pred, reason or "no path")
            return
        points, rejoin_gamma, goal = accepted
        self._last_replan = t
        self.maneuver = _Maneuver(
            "replan",
            local_path=SampledPath(points),
            plan_path=self._continued(points, rejoin_gamma) if self.params.plan_validation else None,
            rejoin_gamma=rejoin_gamma,
            virtual_obstacles=virtual,
            virtual_kinds=kinds,
            goal=goal,
            covered=frozenset(covered),
            lane_track=None if lane is None else self._lane_track,
            lane_velocity=None if lane is None else self._lane_velocity,
        )

    def _continued(self, points: FloatArray, rejoin_gamma: float) -> SampledPath:
        """The local path ``points`` followed by the mission path from its end's projection
        (hint ``rejoin_gamma``) on for ``continue_length`` metres: the prediction of a plan on a
        local path otherwise keeps the craft at the local path's end once there, and a vessel
        coming up from astern (one it has just overtaken) meets it there."""
        path = self.mission.path
        g_end = float(path.project(points[-1], s_hint=rejoin_gamma, window=50.0).s)
        sel = (self._path_gammas > g_end + 0.5) & (self._path_gammas <= g_end + self.params.continue_length)
        return SampledPath(np.vstack([points, self._path_points[sel]]))

    def _overtake_lane(
        self, t: float, gamma: float, own_state: FloatArray
    ) -> tuple[FloatArray, float, FloatArray] | None:
        """The overtaking lane (``overtake_lane``) past the most urgent vessel conflict, when that
        is a slower vessel ahead on the path whose conflict lasts to the end of the window
        (:func:`~marine_cas_env.cas.overtake.overtaking_lane`), and the lane is clear: of the
        known polygons by ``R_vh + static_margin``, of every other track's prediction (vessels,
        and teammates with ``team_clearance``). ``(vertices, rejoin parameter, goal)`` or None
        (the field's re-plan is used instead)."""
        step = self.params.prediction.time_step
        long_ = [
            p
            for p in self.last_predictions
            if p.collision
            and p.track_id >= 0
            and not p.nearly_static
            and p.t_f is not None
            and p.t_f >= p.t0 + p.delta - step
        ]
        if not long_:
            return None
        p = min(long_, key=lambda q: (q.t_collision if q.t_collision is not None else math.inf, q.track_id))
        tr = next((tr for tr in self._tracks_now if tr.track_id == p.track_id), None)
        speed = max(self._rate_now, 0.5 * self.mission.mission_speed)
        if tr is None or speed <= 0.0:
            return None
        lane = overtaking_lane(
            self.mission.path,
            gamma,
            own_state[:2],
            tr.position,
            tr.velocity,
            speed,
            p.eps,
            self.params.overtake_clearance,
            p.eps + self.params.rejoin_margin,
            self.params.rejoin_max_angle,
            self.params.rejoin_lead,
        )
        if lane is None:
            return None
        points, rejoin_gamma = lane
        vessel = self.mission.vessel
        if static_clearance(points, self._raw_polygons.values()) < vessel.radius + self.params.static_margin:
            return None
        others = [tr for tr in self._tracks_now if tr.track_id != p.track_id]
        mates = [replace(m, radius=m.radius + self.params.team_clearance) for m in self._all_mates_now or self._mates_now]
        candidate = OwnPlan(SampledPath(points), 0.0, speed)
        held = replace(tr, turn_rate=0.0)  # it stands on (see _held_course)
        preds, team = self._predict(candidate, t, max(float(own_state[3]), 0.0), others + [held], mates)
        if any(q.collision for q in preds + team):
            return None
        self._lane_track = p.track_id
        self._lane_velocity = np.array(tr.velocity, dtype=float)
        return points, rejoin_gamma, points[-1]

    def _plan_around(
        self, t: float, gamma: float, own_state: FloatArray, detour: float
    ) -> tuple[tuple[FloatArray, float, FloatArray] | None, list[FloatArray], list[str], set[int], str]:
        """A local path around the conflicts: ``(accepted, virtual, kinds, covered, reason)``,
        ``accepted`` = (vertices, rejoin parameter, goal) or None (``reason`` says why).
        ``detour`` (>= 1): path length per unit of path progress assumed for an overtaking
        maneuver (:meth:`_overtake_reach`)."""
        self._detour = detour
        self._overtook = False
        obstacles = list(self._inflated.values())
        virtual: list[FloatArray] = []
        kinds: list[str] = []
        rejoin = gamma + self.params.rejoin_margin
        # Rejoin beyond every polygon that blocks the formation path ahead, whatever plan is executing.
        vessel = self.mission.vessel
        mission_plan = OwnPlan(self.mission.path, gamma, self.mission.mission_speed)
        blocking = predict_static_conflicts(
            self._raw_polygons,
            mission_plan,
            t,
            vessel.cruise_speed,
            vessel.radius,
            vessel.max_deceleration,
            self.params.prediction,
        )
        covered: set[int] = set()
        # Teammates (team_replan) get virtual obstacles only in the validation below: the first
        # path avoids the vessels and polygons alone, and is kept when no path also clears the
        # teammates (a teammate abreast sweeps the whole path and can leave no rejoin point).
        rejoin = self._add_virtual(
            blocking + self.last_predictions, own_state, gamma, virtual, covered, rejoin, kinds
        )
        validate = self.params.multi_vessel or self.params.team_replan
        iterations = self.params.replan_iterations if validate else 0
        accepted: tuple[FloatArray, float, FloatArray] | None = None
        reason = ""
        for _ in range(iterations + 1):
            plan = plan_local_path(
                own_state[:2],
                float(own_state[2]),
                self._path_points,
                self._path_gammas,
                min(rejoin, self.mission.path.length),
                obstacles + virtual,
                self.params.potential_field,
            )
            if plan.fallback or not plan.reached or len(plan.points) < 2:
                reason = plan.reason
                break
            points, rejoin_gamma = self._local_points(
                plan.points, plan.rejoin_gamma, rejoin, obstacles + virtual
            )
            if self.params.static_safety:
                clear = static_clearance(points, self._raw_polygons.values())
                if clear < vessel.radius + self.params.static_clearance:
                    reason = f"local path leaks into a known polygon (clearance {clear:.2f} m)"
                    accepted = None
                    break
            accepted = (points, rejoin_gamma, np.asarray(plan.goal))
            if not validate:
                break
            # Validate the new path against every track: what it meets gets a virtual obstacle too
            # (multi_vessel: the vessels and the teammates it yields to; team_replan: all teammates).
            candidate = OwnPlan(SampledPath(points), 0.0, max(self._rate_now, 0.0))
            mates = [
                replace(m, radius=m.radius + self.params.team_clearance)
                for m in (self._all_mates_now if self.params.team_replan else self._mates_now)
            ]
            vessels = self._tracks_now if self.params.multi_vessel else []
            preds, team = self._predict(candidate, t, max(float(own_state[3]), 0.0), vessels, mates)
            if not self.params.multi_vessel:
                preds = []
            team = [replace(p, gamma_i=None, gamma_f=None) for p in team]
            missed = [
                p for p in preds + team if p.collision and p.track_id >= 0 and p.track_id not in covered
            ]
            if not missed:
                break
            rejoin = self._add_virtual(missed, own_state, gamma, virtual, covered, rejoin, kinds)
        return accepted, virtual, kinds, covered, reason

    def _add_virtual(
        self,
        predictions: list[ConflictPrediction],
        own_state: FloatArray,
        gamma: float,
        virtual: list[FloatArray],
        covered: set[int],
        rejoin: float,
        kinds: list[str],
    ) -> float:
        """Append the static virtual obstacle (and COLREG barrier) of each moving obstacle in
        conflict to ``virtual`` (what each is to ``kinds``: ``"sweep"`` or ``"colreg_barrier"``),
        its id to ``covered``; return the rejoin parameter pushed beyond every conflict's
        ``gamma_f``."""
        for p in predictions:
            if not p.collision:
                continue
            if p.track_id >= 0 and p.t_i is not None and p.t_f is not None and p.track_id not in covered:
                margin = self.params.sweep_margin
                sel = (p.times >= p.t_i - margin) & (p.times <= p.t_f + margin)
                sweep = np.asarray(p.obstacle_positions)[sel]
                ahead = self._overtake_reach(p, gamma)
                if ahead is not None:
                    # A slower vessel ahead on the path: the sweep and the rejoin reach beyond
                    # the window, to where the craft is clear ahead of it.
                    sweep = np.vstack([sweep, ahead[0]]) if sweep.shape[0] else ahead[0]
                    rejoin = max(rejoin, ahead[1])
                if sweep.shape[0] >= 1:
                    covered.add(p.track_id)
                    # Beside a vessel it overtakes the craft runs for a long time: a path along
                    # the sweep's edge (where the streamline runs) would be at eps all along.
                    width = p.eps + (self.params.overtake_clearance if ahead is not None else 0.0)
                    virtual.append(swept_disk_polygon(_thin(sweep, 0.5 * p.eps), width))
                    kinds.append("sweep")
                    barrier = self._colreg_barrier(p, own_state, gamma, virtual[-1])
                    if barrier is not None:
                        virtual.append(barrier)
                        kinds.append("colreg_barrier")
            if p.gamma_f is not None:
                rejoin = max(rejoin, p.gamma_f + self.params.rejoin_margin)
        return rejoin

    def _overtake_reach(self, p: ConflictPrediction, gamma: float) -> tuple[FloatArray, float] | None:
        """Where an overtaking maneuver ends (``overtake_reach``; None when it does not apply).

        The conflict must last to the end of the window with a vessel ahead on the mission path
        (its projection ``s_v0 > gamma``) that moves along it (``v_a = v . T(s_v0) > 0``) slower
        than the craft's progress ``u`` along it (the mission speed over the detour ratio, path
        length per path progress, of the maneuver: :meth:`_build` measures it on a first local
        path and plans again). The craft is clear ahead of it by
        ``lead = eps + rejoin_margin`` after ``t_p = (s_v0 - gamma + lead) / (u - v_a)``, at
        ``gamma_p = gamma + u t_p`` (docs/cas_additions.md, "Overtaking a slower vessel"). The
        window (``v0 / a + zeta``) is far shorter than ``t_p`` at small speed differences, so
        the paper's virtual obstacle ends, and the local path rejoins, beside the vessel; the
        next decision then sees it again and re-plans, often to the other side.

        Returns:
            the vessel's positions at constant velocity from the end of the window to
            ``t_p + sweep_margin`` (every ``eps / 2`` m, (M, 2)), and ``gamma_p``; None if the
            vessel is not such a vessel or ``gamma_p`` lies beyond the path's end (no rejoin
            point past it: the paper's maneuver is kept).
        """
        if not self.params.overtake_reach or p.nearly_static or p.t_f is None:
            return None
        if p.t_f < p.t0 + p.delta - self.params.prediction.time_step:
            return None
        tr = next((tr for tr in self._tracks_now if tr.track_id == p.track_id), None)
        if tr is None:
            return None
        path = self.mission.path
        pos, vel = np.asarray(tr.position, dtype=float), np.asarray(tr.velocity, dtype=float)
        s_v0 = float(path.project(pos).s)
        v_a = float(np.dot(vel, np.asarray(path.tangent(s_v0), dtype=float).reshape(2)))
        u = float(self.mission.mission_speed) / max(self._detour, 1.0)
        if s_v0 <= gamma or v_a <= 0.0 or u - v_a < 0.05 * u:
            return None
        lead = p.eps + self.params.rejoin_margin
        t_pass = (s_v0 - gamma + lead) / (u - v_a)
        gamma_pass = gamma + u * t_pass
        if gamma_pass >= path.length:
            return None
        t_end = p.t0 + p.delta
        t_stop = p.t0 + t_pass + self.params.sweep_margin
        if t_stop <= t_end:
            return None
        speed = max(float(np.hypot(*vel)), 1e-6)
        n = int(math.ceil((t_stop - t_end) * speed / (0.5 * p.eps))) + 1
        times = np.linspace(t_end, t_stop, n)
        points = pos[None, :] + (times - float(tr.time))[:, None] * vel[None, :]
        self._overtook = True
        return points, gamma_pass

    def _local_points(
        self, streamline: FloatArray, rejoin_gamma: float, conflict_end: float, obstacles: list[FloatArray]
    ) -> tuple[FloatArray, float]:
        """The local path's vertices from a streamline ending at ``P(rejoin_gamma)``, and its rejoin
        parameter: with ``tangential_rejoin``, cut where it first comes back to the path beyond the
        conflict and joined with a lead-in of at most ``rejoin_max_angle``."""
        points = np.asarray(streamline)
        rejoin_point = self.mission.path.point(rejoin_gamma)
        if np.linalg.norm(points[-1] - rejoin_point) > 1e-6:
            points = np.vstack([points, rejoin_point])
        if self.params.tangential_rejoin:
            points, rejoin_gamma = tangential_rejoin(
                points,
                self.mission.path,
                gamma_min=conflict_end - self.params.rejoin_margin,
                gamma_max=rejoin_gamma,
                join_distance=self.params.rejoin_join_distance,
                max_angle=self.params.rejoin_max_angle,
                lead_min=self.params.rejoin_lead,
                obstacles=obstacles,
            )
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6])
        return points[keep], rejoin_gamma

    def _fallback(self, t: float, gamma: float, pred: ConflictPrediction | None, reason: str) -> None:
        """No usable local path: a speed correction for a moving obstacle, else stop and wait (docs/design.md §4.4)."""
        rate_max = self.mission.vessel.max_speed
        if pred is not None and pred.track_id >= 0:
            tr = self.supervisor.switch(t, "speed", f"re-plan failed ({reason}): speed correction", pred)
            self.last_transition = tr
            self.maneuver = _Maneuver(
                "speed",
                speed=SpeedCorrection.from_prediction(pred, t, gamma, rate_max, self.params.speed_correction),
            )
        else:
            # Static obstacle and no path: stop and wait.
            self.maneuver = _Maneuver("speed", speed=SpeedCorrection.stop(t, gamma, t + 10.0, rate_max))

    def _colreg_barrier(
        self, p: ConflictPrediction, own_state: FloatArray, gamma: float, sweep_polygon: FloatArray
    ) -> FloatArray | None:
        """The port-side barrier for a head-on or crossing give-way conflict (None otherwise).

        The class comes from the prediction itself: the obstacle's predicted position now and
        its course over the first predicted step; own heading from ``own_state``.
        """
        if not self.params.colreg_bias or p.nearly_static or len(p.obstacle_positions) < 2:
            return None
        obs = np.asarray(p.obstacle_positions)
        step = obs[1] - obs[0]
        if float(np.hypot(*step)) < 1e-9:
            return None
        course = math.atan2(float(step[1]), float(step[0]))
        enc = classify_encounter(own_state[:2], float(own_state[2]), obs[0], course)
        if enc not in (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY):
            return None
        lo = gamma if p.gamma_i is None else p.gamma_i
        hi = lo if p.gamma_f is None else p.gamma_f
        s_c = min(max(0.5 * (lo + hi), 0.0), self.mission.path.length)
        path = self.mission.path
        return port_barrier(sweep_polygon, path.point(s_c), path.tangent(s_c), self.params.barrier)

    # ------------------------------------------------------------------ decision
    def _predict(
        self,
        plan: OwnPlan,
        t: float,
        speed: float,
        tracks: list[TrackEstimate],
        mate_tracks: list[TrackEstimate],
        statics: bool = True,
    ) -> tuple[list[ConflictPrediction], list[ConflictPrediction]]:
        """Predictions of ``plan`` over the window: (vessels and known polygons, teammates)."""
        vessel = self.mission.vessel
        predictions = predict_conflicts(
            tracks + mate_tracks,
            plan,
            t,
            speed,
            vessel.radius,
            vessel.max_deceleration,
            self.params.prediction,
        )
        team = [p for p in predictions if p.track_id >= TEAMMATE_TRACK_OFFSET]
        predictions = [p for p in predictions if p.track_id < TEAMMATE_TRACK_OFFSET]
        if not statics:
            return predictions, team
        m = self.maneuver
        if m is not None and m.plan_path is not None and plan.path is m.plan_path:
            # Polygons are checked on the local path itself: the mission path beyond it may
            # cross a polygon that a later decision re-plans around (docs/cas_additions.md).
            plan = replace(plan, path=m.local_path)
        predictions += predict_static_conflicts(
            self._raw_polygons,
            plan,
            t,
            speed,
            vessel.radius,
            vessel.max_deceleration,
            self.params.prediction,
            self.params.threshold,
        )
        return predictions, team

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """One decision: track, predict, decide, act, supervise."""
        started = time.perf_counter()
        inputs = self._unpack(info)
        t, own = inputs.time, inputs.own
        position = own[:2]
        vessel = self.mission.vessel
        self.tracker.update(t, inputs.contacts, position)
        tracks = self.tracker.tracks()
        self._tracks_now = tracks
        mates = [b.gamma for b in inputs.broadcasts.values()]
        mission_cmd = self.follower.command(own, mates)
        gamma = mission_cmd.projection.s
        rate = self.mission.mission_speed + mission_cmd.coordination_speed
        self._rate_now = rate
        too_close = self._teammate_too_close(inputs.broadcasts, own)
        if self.params.plan_validation:
            self._check_local_done(position)
        polygons = self._known_polygons(inputs.statics)
        self._raw_polygons = inputs.statics
        cap = self._rate_cap(t, gamma, too_close)
        plan = self._plan(gamma, rate, position, cap)
        speed = max(float(own[3]), 0.0)
        mate_tracks = self._teammate_tracks(inputs.broadcasts, own)
        self._mates_now = mate_tracks
        self._all_mates_now = (
            self._teammate_tracks(inputs.broadcasts, own, yield_only=False) if self.params.team_replan else []
        )
        if math.isinf(cap):
            predictions, team = self._predict(plan, t, speed, self._held_course(tracks), mate_tracks)
        else:
            # The teammate yield is decided on the plan without the yield's own slow-down.
            predictions, _ = self._predict(plan, t, speed, self._held_course(tracks), [])
            _, team = self._predict(
                self._plan(gamma, rate, position), t, speed, [], mate_tracks, statics=False
            )
        self._update_team_yield(t, gamma, team, mate_tracks, position, own)
        self._last_team_predictions = team
        predictions = self._encounter_aware(predictions, tracks, own)
        self.last_predictions = predictions
        velocity = np.array([own[3] * math.cos(own[2]), own[3] * math.sin(own[2])])
        by_id = {p.track_id: p for p in predictions if p.collision}
        harmless = {tr.track_id: is_harmless(position, velocity, tr) for tr in tracks}
        for oid in polygons:
            sid = static_track_id(oid)
            harmless[sid] = sid not in by_id
        transition = self.supervisor.update(t, by_id, harmless, self._maneuver_complete(t, position))
        if transition is None:
            if self.params.plan_validation:
                transition = self._revalidate(t, by_id)
            else:
                transition = self._replan_if_imminent(t, by_id)
        now_vs, now_team = self.last_predictions, self._last_team_predictions
        if transition is not None:
            self.last_transition = transition
            self._build(transition, t, gamma, own)
            self._last_decision = t
            if self.params.emergency:
                # The emergency test below needs the predictions against the new plan.
                plan = self._plan(gamma, rate, position, self._rate_cap(t, gamma, too_close))
                now_vs, now_team = self._predict(plan, t, speed, self._held_course(tracks), mate_tracks)
        if self.params.emergency:
            now_vs = now_vs + self._motion_conflicts(t, own, tracks)
        if self.params.emergency and self._emergency_needed(t, now_vs, now_team, too_close):
            assert self._escape is not None
            surge, yaw_rate = self._escape.command(own, t, tracks, inputs.broadcasts, inputs.statics)
            self.decision_times.append(time.perf_counter() - started)
            return encode_action(vessel, surge, yaw_rate)
        state = self.supervisor.state
        m = self.maneuver
        if state is SupervisorState.AVOID_SPEED and m is not None and m.speed is not None:
            h = float(self.mission.path.speed_factor(gamma))
            cmd = self.follower.command(own, mates, speed_override=h * m.speed.rate(t, gamma))
        elif (
            state is SupervisorState.AVOID_REPLAN
            and m is not None
            and m.local_path is not None
            and not m.local_done
        ):
            cmd = self.follower.command(own, mates, local_path=m.local_path, local_hint=m.local_hint)
            m.local_hint = cmd.projection.s
        else:
            if state is SupervisorState.MISSION:
                self.maneuver = None
            cmd = mission_cmd
        surge = cmd.surge
        if too_close:
            surge = 0.0
        if self.team_yield is not None:
            h = float(self.mission.path.speed_factor(gamma))
            surge = min(surge, h * self.team_yield.rate(t, gamma))
        self.decision_times.append(time.perf_counter() - started)
        return encode_action(vessel, surge, cmd.yaw_rate)

    def _held_course(self, tracks: list[TrackEstimate]) -> list[TrackEstimate]:
        """``tracks`` with the vessel being overtaken in a lane (``overtake_lane``) predicted on
        the course and speed it had when the lane was planned (turn rate 0): the overtaken
        vessel stands on (COLREG rule 17, course and speed kept), while the IMM's estimates of
        a vessel on a straight course a few metres abeam swing by tens of degrees and a few
        hundredths of rad/s, of either sign, which carries its prediction across the lane a
        minute ahead. Its position stays the tracked one, so a vessel that really turns
        towards the lane shows in the prediction as it closes, and in the craft's
        actual-motion check."""
        m = self.maneuver
        if m is None or m.lane_track is None or m.local_done:
            return tracks
        out = []
        for tr in tracks:
            if tr.track_id == m.lane_track:
                velocity = tr.velocity if m.lane_velocity is None else m.lane_velocity
                tr = replace(tr, turn_rate=0.0, velocity=np.array(velocity, dtype=float))
            out.append(tr)
        return out

    def _revalidate(self, t: float, conflicts: Mapping[int, ConflictPrediction]) -> Transition | None:
        """A new decision when the plan being executed is no longer clear (plan validation).

        The supervisor does not restart a maneuver for a track it already handles (no
        chattering); but a plan built from one prediction can meet that vessel after all (it
        changed course or speed) or another one. A collision predicted on the executed plan with
        a known polygon, or with a vessel within ``imminent`` seconds (further ahead the
        prediction of a maneuvering plan is too uncertain to chase: re-planning on it flips the
        passing side), starts the maneuver its most urgent conflict calls for
        (:func:`~marine_cas_env.cas.prediction.choose_action`), at most every
        ``replan_interval`` seconds.
        """
        if self.maneuver is None or t - self._last_decision < self.params.replan_interval:
            return None
        soon = self.params.imminent
        active = [
            p
            for p in conflicts.values()
            if p.collision and p.t_collision is not None and (p.track_id < 0 or p.t_collision - t <= soon)
        ]

        if not active:
            return None
        first = min(active, key=lambda p: (p.t_collision, p.track_id))
        action = "speed" if choose_action(first, self.params.threshold) == "speed" else "replan"
        return self.supervisor.switch(t, action, "plan no longer clear", first)

    def _motion_conflicts(
        self, t: float, own: FloatArray, tracks: list[TrackEstimate]
    ) -> list[ConflictPrediction]:
        """Conflicts of the craft's actual motion (straight on at its current speed and heading)
        within half the emergency horizon, against the vessels within reach and the polygons.

        The plan's prediction assumes the craft follows its plan; while it turns onto a new plan,
        or when following lags it, the two differ, and only the actual motion tells that contact
        is seconds away.
        """
        speed = max(float(own[3]), 0.0)
        horizon = 0.5 * self.params.emergency_horizon
        reach = speed * horizon + 1.0
        c, s = math.cos(float(own[2])), math.sin(float(own[2]))
        near = [tr for tr in tracks if math.hypot(*(np.asarray(tr.position) - own[:2])) < reach + 60.0]
        if not near and not self._raw_polygons:
            return []
        line = SampledPath(np.array([own[:2], own[:2] + reach * np.array([c, s])]))
        preds, _ = self._predict(OwnPlan(line, 0.0, speed), t, speed, near, [])
        return [
            p for p in preds if p.collision and p.t_collision is not None and p.t_collision - t <= horizon
        ]

    def _emergency_needed(
        self,
        t: float,
        predictions: list[ConflictPrediction],
        team: list[ConflictPrediction],
        too_close: bool = False,
    ) -> bool:
        """Contact predicted within ``emergency_horizon`` on the executed plan (last resort).

        Counts the vessels and polygons of ``predictions`` (against the plan executed from now
        on, i.e. after this step's decision, and the craft's actual motion). Once on, the escape
        holds for ``emergency_hold`` seconds after the last such prediction; when it ends the
        plan is re-decided at the next step. Teammates (``team``) are not a trigger: the teammate
        yield and the close-quarters stop handle them, and an escape triggered by a teammate's
        predicted track (often by both craft at once) steered into the other craft of the
        formation more often than it helped. The escape itself keeps clear of teammates.
        """
        horizon = self.params.emergency_horizon
        soon = any(
            p.collision and p.t_collision is not None and p.t_collision - t <= horizon for p in predictions
        )
        del team
        if soon:
            if not self.in_emergency:
                self.n_emergency += 1
            self.in_emergency = True
            self._emergency_until = t + self.params.emergency_hold
        elif self.in_emergency and t >= self._emergency_until:
            self.in_emergency = False
            self._last_decision = -math.inf
        if self.in_emergency:
            self.emergency_time += float(self.mission.decision_period)
        return self.in_emergency

    def _replan_if_imminent(self, t: float, conflicts: Mapping[int, ConflictPrediction]) -> Transition | None:
        """Re-plan again when the path being followed still meets a moving obstacle soon.

        The supervisor does not restart a maneuver for the track it handles (no chattering);
        but a re-planned path is built from one prediction, and a vessel that changes course or
        speed (or a prediction made against the previous plan) can leave it on a collision
        course. Then, at most every ``replan_interval`` seconds, a new path is planned.
        """
        m = self.maneuver
        if m is None or m.kind != "replan" or t - self._last_replan < self.params.replan_interval:
            return None
        urgent = [
            p
            for p in conflicts.values()
            if p.track_id >= 0 and p.t_collision is not None and p.t_collision - t < self.params.imminent
        ]
        if not urgent:
            return None
        first = min(urgent, key=lambda p: p.t_collision)
        return self.supervisor.switch(t, "replan", "imminent collision on the re-planned path", first)

    def _teammate_too_close(self, broadcasts: Mapping[str, Any], own: FloatArray) -> bool:
        """Close quarters: a teammate ahead of the beam, closer than the margin and closing."""
        limit = 2.0 * self.mission.vessel.radius + self.params.close_quarters
        c, s = math.cos(own[2]), math.sin(own[2])
        v_own = np.array([own[3] * c, own[3] * s])
        for msg in broadcasts.values():
            rel = np.array(msg.position) - own[:2]
            dist = math.hypot(rel[0], rel[1])
            if dist > limit or rel[0] * c + rel[1] * s <= 0.0:
                continue
            v_rel = np.array([msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)]) - v_own
            if float(rel @ v_rel) < -self.params.close_quarters_closing * dist:
                return True
        return False

    def _encounter_aware(
        self, predictions: list[ConflictPrediction], tracks: list[TrackEstimate], own: FloatArray
    ) -> list[ConflictPrediction]:
        """Send head-on and overtaking-from-astern conflicts to re-planning (docs/design.md §4.6's option).

        Slowing down cannot clear a vessel that comes along the own track, from ahead (head-on)
        or from astern (the target overtakes): whatever the speed, the two meet. Such conflicts
        are treated as long (``Delta_t_ob`` raised to the threshold) so the supervisor deforms
        the path instead; crossing conflicts keep the paper's rule. With ``overtake`` on, so is
        a short conflict that lasts to the end of the window (it does not clear within it).
        """
        by_id = {t.track_id: t for t in tracks}
        step = self.params.prediction.time_step
        out = []
        for p in predictions:
            tr = by_id.get(p.track_id)
            if (
                p.collision
                and tr is not None
                and p.delta_t_ob is not None
                and p.delta_t_ob < self.params.threshold
            ):
                enc = classify_encounter(own[:2], float(own[2]), tr.position, tr.course)
                if enc in (Encounter.HEAD_ON, Encounter.OVERTAKEN):
                    p = replace(p, delta_t_ob=self.params.threshold)
                elif self.params.overtake and p.t_f is not None and p.t_f >= p.t0 + p.delta - step:
                    # The conflict does not clear within the window (a slower vessel ahead on
                    # the same course): waiting behind it has no end, overtake by re-planning.
                    p = replace(p, delta_t_ob=self.params.threshold)
            out.append(p)
        return out

    def _update_team_yield(
        self,
        t: float,
        gamma: float,
        predictions: list[ConflictPrediction],
        mate_tracks: list[TrackEstimate],
        position: FloatArray,
        own: FloatArray,
    ) -> None:
        """Velocity control between team members (the paper's Fig. 7 bottleneck, docs/design.md §4.6).

        A craft that must give way to a teammate (the one on its starboard side has priority)
        slows down along its path with a speed correction timed on the teammate's passage,
        whatever its supervisor state; re-planning is kept for non-team obstacles.
        """
        velocity = np.array([own[3] * math.cos(own[2]), own[3] * math.sin(own[2])])
        if self.team_yield is not None:
            mate = next((m for m in mate_tracks if m.track_id == self._yield_to), None)
            if mate is None or is_harmless(position, velocity, mate) or self.team_yield.finished(t):
                self.team_yield = None
                self._yield_to = None
        if self.team_yield is None:
            conflicts = [p for p in predictions if p.collision and p.track_id >= TEAMMATE_TRACK_OFFSET]
            if conflicts:
                first = min(conflicts, key=lambda p: p.t_i if p.t_i is not None else math.inf)
                self.team_yield = SpeedCorrection.from_prediction(
                    first, t, gamma, self.mission.vessel.max_speed, self.params.speed_correction
                )
                self._yield_to = first.track_id

    # ------------------------------------------------------------------ reporting
    def report(self) -> dict[str, Any]:
        """State for ``infos[agent]["cas"]``: supervisor state, last transition, maneuver."""
        tr = self.last_transition
        return {
            "state": self.supervisor.state.value,
            "last_transition": None if tr is None else tr.as_dict(),
            "n_replans": self.supervisor.n_replans,
            "n_speed_corrections": self.supervisor.n_speed_corrections,
            "emergency": self.in_emergency,
            "n_emergency": self.n_emergency,
            "conflicts": [p.track_id for p in self.last_predictions if p.collision],
            "yielding_to_teammate": None
            if self._yield_to is None
            else self._yield_to - TEAMMATE_TRACK_OFFSET,
        }

    def diagnostics(self) -> dict[str, Any]:
        """What the controller knew at its last decision, for a collision record.

        Keys: ``state`` (supervisor state), ``maneuver`` (``"speed"``, ``"replan"``,
        ``"emergency"`` or None), ``last_transition`` (its plain-data form, or None),
        ``yielding_to_teammate`` (index or None), and ``conflicts``: the predictions with a
        collision against the plan then executed, each ``{"track_id", "kind"`` (``"vessel"``,
        ``"static"`` or ``"teammate"``), ``"id"`` (radar contact id, polygon id or teammate
        index), ``"t_collision_s"``, ``"t_i_s"``, ``"t_f_s"``, ``"delta_t_ob_s"``,
        ``"min_distance_m"``, ``"eps_m"}`` (absolute times, s).
        """
        m = self.maneuver
        conflicts = []
        for p in self.last_predictions + self._last_team_predictions:
            if not p.collision:
                continue
            if p.track_id >= TEAMMATE_TRACK_OFFSET:
                kind, ident = "teammate", p.track_id - TEAMMATE_TRACK_OFFSET
            elif p.track_id < 0:
                kind, ident = "static", -p.track_id - 1
            else:
                kind, ident = "vessel", p.track_id
            conflicts.append(
                {
                    "track_id": int(p.track_id),
                    "kind": kind,
                    "id": int(ident),
                    "t_collision_s": p.t_collision,
                    "t_i_s": p.t_i,
                    "t_f_s": p.t_f,
                    "delta_t_ob_s": p.delta_t_ob,
                    "min_distance_m": float(p.min_distance),
                    "eps_m": float(p.eps),
                }
            )
        tr = self.last_transition
        return {
            "state": self.supervisor.state.value,
            "maneuver": "emergency" if self.in_emergency else (None if m is None else m.kind),
            "last_transition": None if tr is None else tr.as_dict(),
            "yielding_to_teammate": None
            if self._yield_to is None
            else self._yield_to - TEAMMATE_TRACK_OFFSET,
            "conflicts": conflicts,
        }

    def summary(self) -> dict[str, Any]:
        """Episode counters: time per state, maneuver counts, decision cost."""
        out = self.supervisor.summary()
        out.pop("transitions", None)
        out["n_emergency"] = self.n_emergency
        out["emergency_time_s"] = self.emergency_time
        times = np.array(self.decision_times) * 1e3
        out["decision_ms_median"] = float(np.median(times)) if times.size else 0.0
        out["decision_ms_p95"] = float(np.percentile(times, 95)) if times.size else 0.0
        return out

    def overlay(self) -> Overlay:
        """Drawings for the renderer: predictions, virtual obstacles, re-planned path, state."""
        ov = Overlay(label=self.supervisor.state.value.upper().replace("_", " "))
        for p in self.last_predictions:
            if p.track_id < 0:
                continue
            ov.polylines.append((np.asarray(p.obstacle_positions), "predicted"))
            if p.collision:
                ov.polylines.append((np.asarray(p.own_positions), "plan"))
        m = self.maneuver
        if m is not None:
            for poly in m.virtual_obstacles:
                ov.polygons.append((poly, "virtual_obstacle"))
            if m.local_path is not None:
                ov.polylines.append((m.local_path.points, "replanned"))
            if m.goal is not None:
                ov.points.append((m.goal.reshape(1, 2), "goal"))
        return ov


def tracker_settings(mission: MissionInfo, params: CASParams) -> tuple[float, float, IMMParams]:
    """``(sensor_range, measurement_sigma, imm)`` of a controller's own IMM: the craft's radar
    range (m), its noise sigma floored at 0.1 m, and ``params.imm``."""
    return mission.sensor_range, max(mission.sensor_sigma, 0.1), params.imm


class CASPolicy(Policy):
    """The team of :class:`CASController`; writes each controller's report to ``infos[a]["cas"]``.

    Each controller has its own IMM (a :class:`~marine_cas_env.tracking.bank.BankTracker`),
    fed only with its own craft's radar contacts. The controllers with the same tracker
    settings keep their tracks in one :class:`~marine_cas_env.tracking.bank.IMMTrackerBank`,
    and :meth:`act` runs their coming updates as one batched filter cycle before they decide
    (:meth:`IMMTrackerBank.prefetch`): the same numbers as separate trackers, bit for bit, at
    about the cost of one.
    """

    def __init__(self, params: CASParams | None = None, env: object = None, name: str = "cas") -> None:
        super().__init__(self._new_controller, name=name, env=env)
        self.params = params
        self._banks: dict[tuple[float, float, IMMParams], IMMTrackerBank] = {}

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: controllers (and their track bank) are rebuilt from the next infos."""
        super().reset(seed)
        self._banks = {}

    def _new_controller(self, agent: str, info: Mapping[str, Any]) -> CASController:
        del agent
        mission = info["mission"]
        params = self.params or CASParams()
        key = tracker_settings(mission, params)
        bank = self._banks.get(key)
        if bank is None:
            bank = self._banks[key] = IMMTrackerBank(0, *key)
        return CASController(mission, params, tracker=bank.view(bank.add_craft()))

    def _prefetch_tracks(
        self, observations: Mapping[str, NDArray[np.float32]], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        """Batch the coming tracker updates of the controllers that share a bank (same inputs)."""
        live = None if self._env is None else set(self._env.agents)
        requests: dict[int, tuple[IMMTrackerBank, dict[int, Any]]] = {}
        for agent in observations:
            ctrl = self._controllers.get(agent)
            if (live is not None and agent not in live) or not isinstance(ctrl, CASController):
                continue
            tracker = ctrl.tracker
            if isinstance(tracker, BankTracker):
                info = infos[agent]
                own = np.asarray(info["own_state"], dtype=float)[:2]
                entry = requests.setdefault(id(tracker.bank), (tracker.bank, {}))
                entry[1][tracker.craft] = (float(info["time"]), info["radar_contacts"], own)
        for bank, req in requests.values():
            if len(req) > 1:
                bank.prefetch(req)

    def act(
        self, observations: Mapping[str, NDArray[np.float32]], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, Action]:
        """Actions for every live agent; also annotates the given infos with the CAS state."""
        views = {a: info_view(i) for a, i in infos.items()}
        self._prefetch_tracks(observations, views)
        actions = super().act(observations, views)
        for agent in actions:
            ctrl = self.controller(agent)
            info = infos[agent]
            if ctrl is not None and isinstance(info, dict):
                info["cas"] = ctrl.report()
        return actions

    def summary(self) -> dict[str, Any]:
        """Per-agent CAS counters, for the episode metrics."""
        return {a: c.summary() for a, c in self._controllers.items() if hasattr(c, "summary")}


def make_cas(env: object, params: CASParams | None = None) -> CASPolicy:
    """The ``cas`` team policy (with the COLREG side bias, :attr:`CASParams.colreg_bias`)."""
    return CASPolicy(params, env=env)


def make_cas_paper(env: object) -> CASPolicy:
    """The ``cas_paper`` team policy: the paper's CAS as published, with every addition of
    :data:`PAPER_SWITCHES_OFF` off (no COLREG side bias: the re-plan passes the virtual obstacle
    on whichever side the harmonic field takes)."""
    return CASPolicy(CASParams(**PAPER_SWITCHES_OFF), env=env, name="cas_paper")


def cas_without(argument: str, env: object) -> CASPolicy:
    """The ``cas_without:SWITCH[,SWITCH...]`` policy: ``cas`` with the named additions off (the
    ablation of ``docs/cas_additions.md``; switches are the boolean keys of
    :data:`PAPER_SWITCHES_OFF`). Registered as a policy prefix in ``training/evaluate.py``.

    Raises:
        ValueError: an empty list or an unknown switch (the message lists the valid ones).
    """
    allowed = sorted(k for k, v in PAPER_SWITCHES_OFF.items() if isinstance(v, bool))
    names = [n.strip() for n in argument.split(",") if n.strip()]
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise ValueError(
            f"cas_without: expected a comma-separated list of switches from {', '.join(allowed)}; got {argument!r}"
        )
    params = CASParams(**dict.fromkeys(names, False))
    return CASPolicy(params, env=env, name=f"cas_without:{','.join(names)}")
