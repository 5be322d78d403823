"""The last resort of the CAS controller (beyond the paper, docs/cas_additions.md, "Last
resort"): the trigger on the executed plan and the craft's actual motion, the escape (the
committed one of :mod:`baselines.cas_escape`, or the velocity obstacle's one-step choice of
:mod:`baselines.cas_emergency`) and the teammate guard (:mod:`baselines.cas_team_guard`).

:class:`LastResortMixin` holds these methods of :class:`~baselines.cas.CASController`; it uses the
controller's attributes and is not meant to be used alone.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.cas_state import CASInputs
from baselines.cas_team_guard import TeammateContact, teammate_contacts
from marine_cas_env.cas.prediction import ConflictPrediction, OwnPlan, may_conflict_within
from marine_cas_env.cas.static_conflict import bounding_circle
from marine_cas_env.guidance.los import los_course
from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]


class LastResortMixin:
    """The last-resort methods of :class:`~baselines.cas.CASController`."""

    def _close_mates(
        self, t: float, own: FloatArray, surge: float, inputs: CASInputs
    ) -> list[TeammateContact]:
        """Teammates with contact imminent on the motion about to be commanded at ``surge``
        (m/s) (:func:`~baselines.cas_team_guard.teammate_contacts`; none with ``team_emergency``
        or ``emergency`` off)."""
        if not (self.params.emergency and self.params.team_emergency) or not inputs.broadcasts:
            return []
        return teammate_contacts(
            own,
            self.mission.index,
            surge,
            t,
            inputs.broadcasts,
            self.mission.vessel.radius,
            self.params.team_emergency_horizon,
            self.params.team_emergency_margin,
        )

    def _motion_conflicts(
        self, t: float, own: FloatArray, tracks: list[TrackEstimate]
    ) -> list[ConflictPrediction]:
        """Conflicts of the craft's actual motion within half the emergency horizon, against the
        vessels within reach and the polygons.

        The plan's prediction assumes the craft follows its plan; while it turns onto a new plan,
        or when following lags it, the two differ, and only the actual motion tells that contact
        is seconds away. The actual motion is straight on at the current speed ``u`` and heading
        ``theta``; with ``motion_arc``, at the current yaw rate ``r`` too (the arc
        ``p(tau) = p_0 + (u / r)(sin(theta + r tau) - sin theta, cos theta - cos(theta + r tau))``):
        a craft turning onto a new plan at full rate is then not predicted straight into what
        it is turning away from.
        """
        speed = max(float(own[3]), 0.0)
        horizon = 0.5 * self.params.emergency_horizon
        reach = speed * horizon + 1.0
        theta = float(own[2])
        c, s = math.cos(theta), math.sin(theta)
        near = [tr for tr in tracks if math.hypot(*(np.asarray(tr.position) - own[:2])) < reach + 60.0]
        # Only the tracks that could meet the motion within the horizon (docs/architecture.md §5):
        # the others' predictions are dropped below anyway, and each track's is its own.
        radius = self.mission.vessel.radius
        near = [
            tr
            for tr in near
            if may_conflict_within(tr, own[:2], reach, t, horizon, radius, self.params.prediction)
        ]
        if not near and not self._polygons_within(own, reach):
            return []
        r = float(own[5]) if self.params.motion_arc else 0.0
        if abs(r) * horizon > math.radians(2.0) and speed > 0.05:
            tau = np.linspace(0.0, reach / speed, 13)
            arc = (speed / r) * np.stack([np.sin(theta + r * tau) - s, c - np.cos(theta + r * tau)], axis=1)
            line = SampledPath(own[:2] + arc)
        else:
            line = SampledPath(np.array([own[:2], own[:2] + reach * np.array([c, s])]))
        preds, _ = self._predict(OwnPlan(line, 0.0, speed), t, speed, near, [])
        return [
            p for p in preds if p.collision and p.t_collision is not None and p.t_collision - t <= horizon
        ]

    def _polygons_within(self, own: FloatArray, reach: float) -> bool:
        """Whether a known polygon may come within the conflict radius of a motion of length
        ``reach`` (m) from the craft: its bounding circle (centre ``c``, radius ``R``) within
        ``reach + R + R_vh + m`` (+1 m against rounding). Else no sample of the motion, all
        within ``reach`` of the craft, can collide with one, and the check has nothing to find."""
        limit = reach + self.mission.vessel.radius + self.params.prediction.safety_margin + 1.0
        x, y = float(own[0]), float(own[1])
        for vertices in self._raw_polygons.values():
            centre, radius = bounding_circle(vertices)
            if math.hypot(x - float(centre[0]), y - float(centre[1])) < limit + radius:
                return True
        return False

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
        plan is re-decided at the next step. Teammates' predicted tracks (``team``) are not a
        trigger: an escape triggered by them (often by both craft at once) steered into the
        other craft of the formation more often than it helped; imminent contact with a
        teammate on the actual motion has its own last resort, a stop
        (:mod:`baselines.cas_team_guard`, ``team_emergency``). The escape itself keeps clear of
        teammates.
        """
        horizon = self.params.emergency_horizon
        if self.in_emergency and self.params.escape_hysteresis:
            # Leave only once the plan is clear over the longer exit horizon (docs/cas_additions.md).
            horizon = max(horizon, self.params.escape_exit_horizon)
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
            if self._committed is not None:
                self._committed.release()
        if self.in_emergency:
            self.emergency_time += float(self.mission.decision_period)
        return self.in_emergency

    def _escape_command(
        self, own: FloatArray, t: float, tracks: list[TrackEstimate], inputs: CASInputs, mission_cmd: Any
    ) -> tuple[float, float]:
        """(surge m/s, yaw rate rad/s) of the last-resort escape: the committed escape
        (``escape_commit``, :mod:`baselines.cas_escape`) towards the mission velocity (the
        follower's surge on its LOS course), else the velocity obstacle's one-step choice."""
        if self._committed is not None:
            chi_d = los_course(mission_cmd.projection, self.params.follower.los.lookahead)
            return self._committed.command(
                own, t, tracks, inputs.broadcasts, inputs.statics, (mission_cmd.surge, chi_d)
            )
        assert self._escape is not None
        return self._escape.command(own, t, tracks, inputs.broadcasts, inputs.statics)
