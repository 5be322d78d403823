"""Building a maneuver for the CAS controller (docs/design.md §4.4, docs/cas_additions.md): the
local path around the vessels in conflict and the known polygons (harmonic field, overtaking
lane, COLREG barrier, virtual obstacles), or the speed correction, and the fallback.

:class:`ReplanMixin` holds these methods of :class:`~baselines.cas.CASController`; it uses the
controller's attributes and is not meant to be used alone.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from baselines.cas_state import Maneuver, thin_points
from marine_cas_env.cas.colreg_barrier import port_barrier
from marine_cas_env.cas.overtake import overtaking_lane
from marine_cas_env.cas.plan_check import static_clearance, tangential_rejoin
from marine_cas_env.cas.potential_field import (
    plan_local_path,
    swept_disk_polygon,
)
from marine_cas_env.cas.prediction import (
    ConflictPrediction,
    OwnPlan,
)
from marine_cas_env.cas.right_of_way import Encounter, classify_encounter
from marine_cas_env.cas.speed_correction import SpeedCorrection
from marine_cas_env.cas.static_conflict import predict_static_conflicts
from marine_cas_env.cas.supervisor import Transition
from marine_cas_env.guidance.path import SampledPath

FloatArray = NDArray[np.float64]


class ReplanMixin:
    """The maneuver-building methods of :class:`~baselines.cas.CASController`."""

    def _build(self, transition: Transition, t: float, gamma: float, own_state: FloatArray) -> None:
        pred = transition.prediction
        rate_max = self.mission.vessel.max_speed
        if transition.action == "speed" and pred is not None:
            self.maneuver = Maneuver(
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
        self.maneuver = Maneuver(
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
        mates = [
            replace(m, radius=m.radius + self.params.team_clearance)
            for m in self._all_mates_now or self._mates_now
        ]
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
            preds, team = self._predict(
                candidate, t, max(float(own_state[3]), 0.0), vessels, mates, statics=False
            )  # polygons: the static-safety check above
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
                    virtual.append(swept_disk_polygon(thin_points(sweep, 0.5 * p.eps), width))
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
            self.maneuver = Maneuver(
                "speed",
                speed=SpeedCorrection.from_prediction(pred, t, gamma, rate_max, self.params.speed_correction),
            )
        else:
            # Static obstacle and no path: stop and wait.
            self.maneuver = Maneuver("speed", speed=SpeedCorrection.stop(t, gamma, t + 10.0, rate_max))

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
