"""The CAS supervisor: the paper's Petri net (Fig. 2) as an event-based state machine (docs/design.md §4.7).

States: ``MISSION`` (cooperative path following), ``AVOID_SPEED`` (speed correction, docs/design.md §4.5)
and ``AVOID_REPLAN`` (path re-planning around a static virtual obstacle, docs/design.md §4.4). Tracking
runs whenever a contact is in range, in every state (outside this class).

Each decision step the caller predicts conflicts
(:func:`~marine_cas_env.cas.prediction.predict_conflicts`) against the plan it is executing, for the vessels this craft gives way to
(all non-team vessels, :func:`~marine_cas_env.cas.right_of_way.gives_way_to_obstacle`;
teammates for which :func:`~marine_cas_env.cas.right_of_way.team_priority` is True), labels the
tracks harmless or not (:func:`is_harmless`), and calls :meth:`Supervisor.update`. Transitions:

* ``MISSION`` -> ``AVOID_SPEED`` / ``AVOID_REPLAN``: a collision is predicted; the state is
  chosen by :func:`~marine_cas_env.cas.prediction.choose_action` (docs/design.md §4.3: ``Delta_t_ob <
  Delta_t_thr`` -> speed, else re-plan) for the most urgent prediction (earliest predicted
  collision). Avoidance commands then override the mission commands ("self-preservation
  first").
* Inside an avoidance state a new maneuver starts (a transition, possibly to the same state,
  whose ``action`` tells the caller to build it) when: the current maneuver is complete but a
  collision is still predicted; a speed correction faces a conflict that needs a re-plan
  (escalation); or a collision is predicted with a track the current maneuver does not handle.
  A collision still predicted with the handled track(s) while the maneuver runs does not restart
  it (no chattering: the prediction against an executing maneuver may lag it).
* The caller may change the maneuver itself with :meth:`Supervisor.switch` (e.g. a re-plan
  that finds no path falls back to a speed correction or a stop, docs/design.md §4.4).
* Avoidance -> ``MISSION``: the maneuver is complete, no collision is predicted, and every track
  the maneuver handled is harmless (CPA passed and range opening, or far away) or no longer
  tracked.

Team coordination (gamma consensus, docs/design.md §3) keeps running in every state, in the caller:
while a craft avoids, the others slow or wait through the coordination term so that the
formation is restored after the maneuver (the paper's Fig. 7). Nothing here depends on the env
or on a policy: it is a pure state machine over the caller's inputs.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from marine_cas_env.cas.prediction import DEFAULT_THRESHOLD, ConflictPrediction, choose_action
from marine_cas_env.core.geometry import cpa
from marine_cas_env.tracking.base import TrackEstimate

__all__ = ["SupervisorState", "Transition", "Supervisor", "is_harmless", "DEFAULT_FAR_RANGE"]

#: Range (m) beyond which a track is harmless whatever its motion.
DEFAULT_FAR_RANGE = 150.0


class SupervisorState(enum.Enum):
    """The places of the paper's Petri net that hold the vehicle's token."""

    MISSION = "mission"
    AVOID_SPEED = "avoid_speed"
    AVOID_REPLAN = "avoid_replan"


_ACTION_STATE = {"speed": SupervisorState.AVOID_SPEED, "replan": SupervisorState.AVOID_REPLAN}


@dataclass(frozen=True)
class Transition:
    """One fired transition of the supervisor.

    Attributes:
        time: when it fired (s).
        from_state: state before.
        to_state: state after (equal to ``from_state`` for a new maneuver in the same state).
        reason: short human-readable cause.
        track_id: the track that caused it (``None`` for the return to the mission).
        action: the maneuver the caller must build now: ``"speed"`` (a
            :class:`~marine_cas_env.cas.speed_correction.SpeedCorrection`), ``"replan"`` (a static
            virtual obstacle and a local path), or ``None`` (resume the mission commands).
        prediction: the prediction that caused it (``None`` for the return to the mission).
    """

    time: float
    from_state: SupervisorState
    to_state: SupervisorState
    reason: str
    track_id: int | None
    action: Literal["speed", "replan"] | None
    prediction: ConflictPrediction | None = None

    def as_dict(self) -> dict[str, object]:
        """Plain-data form for infos and metrics logs."""
        return {
            "time": self.time,
            "from": self.from_state.value,
            "to": self.to_state.value,
            "reason": self.reason,
            "track_id": self.track_id,
            "action": self.action,
        }


def is_harmless(
    own_position: ArrayLike,
    own_velocity: ArrayLike,
    track: TrackEstimate,
    far_range: float = DEFAULT_FAR_RANGE,
) -> bool:
    """A track is harmless once its CPA has passed and the range is opening, or it is far.

    With ``p_r = p_t - p_o`` and ``v_r = v_t - v_o``: ``TCPA = -(p_r . v_r) / |v_r|^2 < 0`` and
    range rate ``(p_r . v_r) / |p_r| > 0`` (:func:`marine_cas_env.core.geometry.cpa`), or
    ``|p_r| > far_range``. A target at rest relative to own ship (``v_r = 0``, TCPA 0) is
    harmless only when far.
    """
    p_r = np.asarray(track.position, dtype=float) - np.asarray(own_position, dtype=float)
    v_r = np.asarray(track.velocity, dtype=float) - np.asarray(own_velocity, dtype=float)
    rng = math.hypot(float(p_r[0]), float(p_r[1]))
    if rng > far_range:
        return True
    tcpa, _ = cpa(p_r, v_r)
    range_rate = float(p_r @ v_r) / rng if rng > 0.0 else 0.0
    return bool(float(tcpa) < 0.0 and range_rate > 0.0)


def _urgency(p: ConflictPrediction) -> tuple[float, float, int]:
    t_c = p.t_collision if p.t_collision is not None else math.inf
    t_i = p.t_i if p.t_i is not None else math.inf
    return (t_c, t_i, p.track_id)


class Supervisor:
    """Event-based supervisor of one craft (see the module doc).

    Args:
        threshold: ``Delta_t_thr`` of :func:`~marine_cas_env.cas.prediction.choose_action` (s).
        t0: start time (s).

    Attributes:
        log: the fired transitions, in order.
        n_speed_corrections: speed-correction maneuvers started (incl. restarts).
        n_replans: re-planning maneuvers started (incl. restarts and escalations).
    """

    def __init__(self, threshold: float = DEFAULT_THRESHOLD, t0: float = 0.0) -> None:
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise ValueError(f"threshold must be a finite number > 0, got {threshold!r}")
        self.threshold = float(threshold)
        self.reset(t0)

    def reset(self, t0: float = 0.0) -> None:
        """Back to ``MISSION`` at ``t0`` with an empty log and zero counters."""
        self._state = SupervisorState.MISSION
        self._t_last = float(t0)
        self._time_in = dict.fromkeys(SupervisorState, 0.0)
        self._handled: set[int] = set()
        self.log: list[Transition] = []
        self.n_speed_corrections = 0
        self.n_replans = 0

    @property
    def state(self) -> SupervisorState:
        """The current state."""
        return self._state

    @property
    def avoiding(self) -> bool:
        """True in an avoidance state: its commands override the mission's."""
        return self._state is not SupervisorState.MISSION

    @property
    def handled_tracks(self) -> frozenset[int]:
        """Ids of the tracks the current maneuver avoids (empty in ``MISSION``)."""
        return frozenset(self._handled)

    @property
    def time_in_state(self) -> dict[SupervisorState, float]:
        """Time spent in each state (s), up to the last :meth:`update`."""
        return dict(self._time_in)

    def _action(self, pred: ConflictPrediction) -> Literal["speed", "replan"]:
        """The action for a prediction with a collision (:func:`choose_action`)."""
        return "speed" if choose_action(pred, self.threshold) == "speed" else "replan"

    def _fire(
        self,
        t: float,
        to: SupervisorState,
        reason: str,
        pred: ConflictPrediction | None,
        action: Literal["speed", "replan"] | None,
    ) -> Transition:
        tr = Transition(
            time=t,
            from_state=self._state,
            to_state=to,
            reason=reason,
            track_id=None if pred is None else pred.track_id,
            action=action,
            prediction=pred,
        )
        self._state = to
        if action == "speed":
            self.n_speed_corrections += 1
        elif action == "replan":
            self.n_replans += 1
        self.log.append(tr)
        return tr

    def update(
        self,
        t: float,
        predictions: Mapping[int, ConflictPrediction],
        harmless: Mapping[int, bool],
        maneuver_complete: bool,
    ) -> Transition | None:
        """Advance to time ``t``; fire at most one transition and return it (``None`` if none).

        Args:
            t: current time (s), not earlier than the previous update.
            predictions: track id -> prediction against the plan being executed, for the
                vessels this craft gives way to.
            harmless: track id -> harmless label (:func:`is_harmless`); a handled track missing
                here (no longer tracked) counts as harmless.
            maneuver_complete: the current maneuver is over (speed correction: ``finished(t)``;
                re-plan: the local path is done and the craft has rejoined its path). Ignored in
                ``MISSION``.

        Raises:
            ValueError: ``t`` earlier than the previous update, or not finite.
        """
        t = self._advance(t)
        active = [p for p in predictions.values() if p.collision]
        urgent = min(active, key=_urgency) if active else None

        if self._state is SupervisorState.MISSION:
            if urgent is None:
                return None
            action = self._action(urgent)
            self._handled = {p.track_id for p in active}
            return self._fire(t, _ACTION_STATE[action], "collision predicted", urgent, action)

        if urgent is not None:
            action = self._action(urgent)
            new_tracks = {p.track_id for p in active} - self._handled
            reason = None
            if maneuver_complete:
                reason = "collision still predicted after the maneuver"
            elif self._state is SupervisorState.AVOID_SPEED and action == "replan":
                reason = "conflict needs a re-plan (escalation)"
            elif new_tracks:
                reason = "collision predicted with another track"
                urgent = min((p for p in active if p.track_id in new_tracks), key=_urgency)
                action = self._action(urgent)
            if reason is None:
                return None
            self._handled |= {p.track_id for p in active}
            return self._fire(t, _ACTION_STATE[action], reason, urgent, action)

        if maneuver_complete and all(harmless.get(tid, True) for tid in self._handled):
            self._handled = set()
            return self._fire(t, SupervisorState.MISSION, "maneuver complete, obstacle harmless", None, None)
        return None

    def switch(
        self,
        t: float,
        action: Literal["speed", "replan"],
        reason: str,
        prediction: ConflictPrediction | None = None,
    ) -> Transition:
        """Caller-initiated change of maneuver, e.g. a re-plan that failed (goal unreachable
        within the length budget, docs/design.md §4.4) falling back to a speed correction / stop.

        Fires a transition to the state of ``action`` (counted like any other maneuver) and
        adds the prediction's track, if any, to the handled tracks.

        Raises:
            ValueError: an unknown action, or ``t`` earlier than the previous update.
        """
        if action not in _ACTION_STATE:
            raise ValueError(f"action must be 'speed' or 'replan', got {action!r}")
        t = self._advance(t)
        if prediction is not None:
            self._handled.add(prediction.track_id)
        return self._fire(t, _ACTION_STATE[action], reason, prediction, action)

    def _advance(self, t: float) -> float:
        """Account the time since the last call to the current state; return ``t`` as a float."""
        t = float(t)
        if not math.isfinite(t) or t < self._t_last:
            raise ValueError(f"update time {t} must be finite and not earlier than {self._t_last}")
        self._time_in[self._state] += t - self._t_last
        self._t_last = t
        return t

    def summary(self) -> dict[str, object]:
        """Counters and times for the metrics: state, time per state, maneuver counts, log."""
        return {
            "state": self._state.value,
            "time_in_state": {s.value: v for s, v in self._time_in.items()},
            "n_speed_corrections": self.n_speed_corrections,
            "n_replans": self.n_replans,
            "transitions": [tr.as_dict() for tr in self.log],
        }
