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
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from baselines.cas_emergency import EmergencyEscape
from baselines.cas_escape import CommittedEscape
from baselines.cas_last_resort import LastResortMixin
from baselines.cas_params import (
    PAPER_SWITCHES_OFF,
    TEAMMATE_TRACK_OFFSET,
    CASParams,
    inflate_cached,
)
from baselines.cas_replan import ReplanMixin
from baselines.cas_reporting import ReportingMixin
from baselines.cas_state import CASInputs, Maneuver
from marine_cas_env.cas.prediction import (
    ConflictPrediction,
    OwnPlan,
    choose_action,
    predict_conflicts,
)
from marine_cas_env.cas.right_of_way import Encounter, classify_encounter, team_priority
from marine_cas_env.cas.speed_correction import SpeedCorrection
from marine_cas_env.cas.static_conflict import predict_static_conflicts, static_track_id
from marine_cas_env.cas.supervisor import Supervisor, SupervisorState, Transition, is_harmless
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.info import info_view
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.tracking.bank import BankTracker, IMMTrackerBank
from marine_cas_env.tracking.base import Tracker, TrackEstimate
from marine_cas_env.tracking.imm import IMMParams, IMMTracker

__all__ = [
    "PAPER_SWITCHES_OFF",
    "CASController",
    "CASParams",
    "CASPolicy",
    "cas_without",
    "make_cas",
    "make_cas_paper",
    "tracker_settings",
]
"""The public names; the parameters (baselines/cas_params.py) are re-exported here."""

FloatArray = NDArray[np.float64]


class CASController(ReplanMixin, ReportingMixin, LastResortMixin):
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
        self._polygon_arrays: dict[int, FloatArray] = {}
        self.team_yield: SpeedCorrection | None = None
        self._yield_to: int | None = None
        self._yield_waited = 0.0
        self._yield_skip: dict[int, float] = {}
        self._last_replan = -math.inf
        self._last_decision = -math.inf
        self.maneuver: Maneuver | None = None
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
            EmergencyEscape(
                mission,
                horizon=2.0 * self.params.emergency_horizon,
                static_hard_horizon=self.params.emergency_horizon if self.params.escape_static_hard else 0.0,
            )
            if self.params.emergency
            else None
        )
        self._committed = (
            CommittedEscape(mission, replace(self.params.escape, horizon=2.0 * self.params.emergency_horizon))
            if self.params.emergency and self.params.escape_commit
            else None
        )
        self._emergency_until = -math.inf
        self.in_emergency = False
        self._team_stop = False
        self.n_emergency = 0
        self.emergency_time = 0.0

    def reset(self, seed: int | None) -> None:
        """Forget tracks, maneuvers and the supervisor's history."""
        self.follower.reset()
        self.tracker.reset(np.random.default_rng(seed))
        self.supervisor.reset(0.0)
        self._inflated = {}
        self._raw_polygons = {}
        self._polygon_arrays = {}
        self.team_yield = None
        self._yield_to = None
        self._yield_waited = 0.0
        self._yield_skip = {}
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
        self._team_stop = False
        self.n_emergency = 0
        self.emergency_time = 0.0
        if self._escape is not None:
            self._escape.reset()
        if self._committed is not None:
            self._committed.reset()

    # ------------------------------------------------------------------ helpers

    @staticmethod
    def _unpack(info: Mapping[str, Any]) -> CASInputs:
        """The only place a decision reads the env's info dict (see :class:`CASInputs`), through
        :func:`~marine_cas_env.env.info.info_view` (the padded arrays decoded into objects)."""
        info = info_view(info)
        return CASInputs(
            time=float(info["time"]),
            own=np.asarray(info["own_state"], dtype=float),
            contacts=info["radar_contacts"],
            broadcasts=info["broadcasts"],
            statics=info["static_obstacles"],
        )

    def _stable_polygons(self, statics: Mapping[int, FloatArray]) -> dict[int, FloatArray]:
        """``statics`` with each polygon as the same read-only array from step to step.

        The info gives fresh views of its padded vertex table every step; the per-polygon
        caches of the predictions (bounding circles, keyed by the array) need one array per
        polygon. A polygon whose vertices changed gets a new array.
        """
        out: dict[int, FloatArray] = {}
        for oid, vertices in statics.items():
            kept = self._polygon_arrays.get(oid)
            if kept is None or kept.shape != vertices.shape or not np.array_equal(kept, vertices):
                kept = np.array(vertices, dtype=float)
                kept.flags.writeable = False
                self._polygon_arrays[oid] = kept
            out[oid] = kept
        return out

    def _known_polygons(self, statics: Mapping[int, FloatArray]) -> dict[int, FloatArray]:
        margin = self.mission.vessel.radius + self.params.static_margin
        for oid, vertices in statics.items():
            if oid not in self._inflated:
                self._inflated[oid] = inflate_cached(vertices, margin)
        return self._inflated

    def _teammate_tracks(
        self, broadcasts: Mapping[str, Any], own_state: FloatArray
    ) -> list[tuple[TrackEstimate, bool]]:
        """Every teammate as a track (constant velocity from its broadcast, no uncertainty), with
        whether this craft yields to it (:func:`~marine_cas_env.cas.right_of_way.team_priority`)."""
        out = []
        for agent, msg in broadcasts.items():
            yields = team_priority(
                own_state[:2], float(own_state[2]), np.array(msg.position), msg.heading
            )
            index = int(agent.rsplit("_", 1)[-1])
            track = TrackEstimate(
                track_id=TEAMMATE_TRACK_OFFSET + index,
                time=msg.time,
                position=np.array(msg.position),
                velocity=np.array([msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)]),
                position_cov=np.zeros((2, 2)),
                radius=self.mission.vessel.radius,
            )
            out.append((track, bool(yields)))
        return out

    @staticmethod
    def _local_s(m: Maneuver, position: FloatArray) -> float:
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
            collisions_only=True,  # decisions act on collisions alone (docs/architecture.md)
        )
        return predictions, team

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """One decision: track, predict, decide, act, supervise."""
        started = time.perf_counter()
        inputs = self._unpack(info)
        inputs = replace(inputs, statics=self._stable_polygons(inputs.statics))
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
        every_mate = self._teammate_tracks(inputs.broadcasts, own)
        mate_tracks = [tr for tr, yields in every_mate if yields]
        self._mates_now = mate_tracks
        self._all_mates_now = [tr for tr, _ in every_mate] if self.params.team_replan else []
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
            surge, yaw_rate = self._escape_command(own, t, tracks, inputs, mission_cmd)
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
        yaw_rate = cmd.yaw_rate
        contacts = self._close_mates(t, own, surge, inputs)
        if contacts and not self._team_stop:
            self.n_emergency += 1
        self._team_stop = bool(contacts)
        if contacts:
            # Contact with a teammate imminent on the motion about to be commanded: stop; a
            # craft that moves on round a stopped teammate turns away on the spot
            # (docs/cas_additions.md, "Last resort for teammates").
            surge = 0.0
            self.emergency_time += float(self.mission.decision_period)
            if all(c.go_round for c in contacts):
                nearest = min(contacts, key=lambda c: c.time)
                yaw_rate = -math.copysign(vessel.max_yaw_rate, nearest.bearing)
        self.decision_times.append(time.perf_counter() - started)
        return encode_action(vessel, surge, yaw_rate)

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
            elif self.params.yield_wait_limit and self._yield_timed_out(t, gamma):
                # A bounded wait (docs/cas_additions.md, "Bounded wait for a teammate"): the
                # craft goes on, the teammate guard keeps the two apart.
                assert self._yield_to is not None
                self._yield_skip[self._yield_to] = t + self.params.yield_skip_time
                self.team_yield = None
                self._yield_to = None
        if self.team_yield is None:
            skip = self._yield_skip
            conflicts = [
                p
                for p in predictions
                if p.collision
                and p.track_id >= TEAMMATE_TRACK_OFFSET
                and skip.get(p.track_id, -math.inf) <= t
                and not self._following(p.track_id, own, mate_tracks)
            ]
            self._yield_waited = 0.0
            if conflicts:
                first = min(conflicts, key=lambda p: p.t_i if p.t_i is not None else math.inf)
                self.team_yield = SpeedCorrection.from_prediction(
                    first, t, gamma, self.mission.vessel.max_speed, self.params.speed_correction
                )
                self._yield_to = first.track_id

    def _following(self, track_id: int, own: FloatArray, mate_tracks: list[TrackEstimate]) -> bool:
        """Whether the teammate ``track_id`` is one the craft follows (``team_follow``): ahead on
        nearly the same course (the craft overtakes it, COLREG rule 13's geometry). Its spacing is
        the coordination's business (docs/cas_additions.md, "Following a teammate")."""
        if not self.params.team_follow:
            return False
        mate = next((m for m in mate_tracks if m.track_id == track_id), None)
        if mate is None:
            return False
        enc = classify_encounter(own[:2], float(own[2]), mate.position, mate.course)
        return enc is Encounter.OVERTAKING

    def _yield_timed_out(self, t: float, gamma: float) -> bool:
        """Whether the teammate yield has held the craft below a quarter of the mission speed
        for more than ``yield_max_wait`` seconds in all (``yield_wait_limit``)."""
        assert self.team_yield is not None
        if self.team_yield.rate(t, gamma) < 0.25 * self.mission.mission_speed:
            self._yield_waited += float(self.mission.decision_period)
        return self._yield_waited > self.params.yield_max_wait

    # ------------------------------------------------------------------ reporting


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
