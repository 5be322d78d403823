"""The CAS supervisor state machine (docs/design.md §4.7, the paper's Petri net)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.prediction import ConflictPrediction, OwnPlan, predict_conflict, propagate_obstacle
from marine_cas_env.cas.supervisor import Supervisor, SupervisorState, Transition, is_harmless
from marine_cas_env.guidance.path import WaypointPath
from marine_cas_env.tracking.base import TrackEstimate

M, SPD, RPL = SupervisorState.MISSION, SupervisorState.AVOID_SPEED, SupervisorState.AVOID_REPLAN


def pred(tid: int, collision: bool, dt_ob: float = 5.0, t_col: float = 20.0) -> ConflictPrediction:
    """A minimal prediction: only the fields the supervisor reads matter."""
    z = np.zeros((2, 2))
    extra = {}
    if collision:
        extra = dict(
            t_collision=t_col,
            t_i=t_col - 1.0,
            t_f=t_col - 1.0 + dt_ob,
            delta_t_ob=dt_ob,
            gamma_i=10.0,
            gamma_f=20.0,
        )
    return ConflictPrediction(
        track_id=tid,
        collision=collision,
        eps=5.0,
        t0=0.0,
        delta=60.0,
        times=np.zeros(2),
        own_positions=z,
        obstacle_positions=z,
        distances=np.ones(2),
        min_distance=1.0,
        t_min=0.0,
        nearly_static=False,
        **extra,
    )


def track(pos, vel, tid=1) -> TrackEstimate:
    return TrackEstimate(tid, 0.0, np.array(pos, float), np.array(vel, float), np.eye(2), 2.0)


def test_mission_to_speed_and_back():
    sup = Supervisor(threshold=15.0)
    assert sup.state is M and not sup.avoiding
    assert sup.update(0.0, {1: pred(1, False)}, {1: False}, False) is None
    tr = sup.update(1.0, {1: pred(1, True, dt_ob=8.0)}, {1: False}, False)
    assert isinstance(tr, Transition)
    assert (tr.from_state, tr.to_state, tr.action, tr.track_id) == (M, SPD, "speed", 1)
    assert sup.state is SPD and sup.avoiding and sup.handled_tracks == {1}
    # While the maneuver runs, the same conflict does not restart it.
    assert sup.update(2.0, {1: pred(1, True, dt_ob=8.0)}, {1: False}, False) is None
    # Maneuver complete but the obstacle is not harmless yet: stay.
    assert sup.update(3.0, {1: pred(1, False)}, {1: False}, True) is None
    # Harmless but the maneuver is not complete: stay.
    assert sup.update(4.0, {1: pred(1, False)}, {1: True}, False) is None
    back = sup.update(6.0, {1: pred(1, False)}, {1: True}, True)
    assert (back.from_state, back.to_state, back.action, back.track_id) == (SPD, M, None, None)
    assert sup.state is M and sup.handled_tracks == frozenset()
    assert sup.n_speed_corrections == 1 and sup.n_replans == 0
    assert sup.time_in_state == {M: 1.0, SPD: 5.0, RPL: 0.0}
    assert [t.as_dict()["to"] for t in sup.log] == ["avoid_speed", "mission"]


def test_mission_to_replan_and_back():
    sup = Supervisor()
    tr = sup.update(0.0, {4: pred(4, True, dt_ob=30.0)}, {}, False)
    assert (tr.to_state, tr.action, tr.track_id) == (RPL, "replan", 4)
    assert tr.prediction is not None and tr.prediction.track_id == 4
    assert sup.update(5.0, {4: pred(4, False)}, {4: False}, False) is None
    back = sup.update(9.0, {4: pred(4, False)}, {4: True}, True)
    assert back.to_state is M
    assert sup.n_replans == 1 and sup.n_speed_corrections == 0
    assert sup.time_in_state[RPL] == pytest.approx(9.0)


def test_threshold_selects_the_state():
    assert Supervisor(threshold=15.0).update(0.0, {1: pred(1, True, 14.9)}, {}, False).to_state is SPD
    assert Supervisor(threshold=15.0).update(0.0, {1: pred(1, True, 15.0)}, {}, False).to_state is RPL
    assert Supervisor(threshold=20.0).update(0.0, {1: pred(1, True, 17.0)}, {}, False).to_state is SPD


def test_avoidance_is_not_left_while_a_collision_is_predicted():
    sup = Supervisor()
    sup.update(0.0, {1: pred(1, True)}, {1: False}, False)
    for k in range(1, 20):
        # Even complete and labelled harmless, a still-predicted collision keeps avoidance on.
        tr = sup.update(float(k), {1: pred(1, True)}, {1: True}, True)
        assert sup.state is not M
        assert tr is not None and tr.from_state is SPD and tr.to_state is SPD and tr.action == "speed"
    assert sup.n_speed_corrections == 20
    assert all(t.to_state is not M for t in sup.log)


def test_escalation_from_speed_to_replan():
    sup = Supervisor()
    sup.update(0.0, {1: pred(1, True, 5.0)}, {}, False)
    tr = sup.update(1.0, {1: pred(1, True, 25.0)}, {}, False)
    assert (tr.from_state, tr.to_state, tr.action) == (SPD, RPL, "replan")
    assert sup.n_speed_corrections == 1 and sup.n_replans == 1
    # In AVOID_REPLAN a short conflict with the handled track does not interrupt the re-plan.
    assert sup.update(2.0, {1: pred(1, True, 5.0)}, {}, False) is None


def test_new_track_starts_a_new_maneuver():
    sup = Supervisor()
    sup.update(0.0, {1: pred(1, True, 30.0)}, {}, False)
    tr = sup.update(1.0, {1: pred(1, True, 30.0), 2: pred(2, True, 5.0, t_col=40.0)}, {}, False)
    assert tr is not None and tr.track_id == 2 and tr.to_state is SPD
    assert sup.handled_tracks == {1, 2}
    # Back to the mission only when both handled tracks are harmless (or gone).
    assert sup.update(2.0, {}, {1: True, 2: False}, True) is None
    assert sup.update(3.0, {}, {1: True}, True).to_state is M  # track 2 no longer tracked


def test_most_urgent_prediction_decides():
    sup = Supervisor()
    preds = {1: pred(1, True, 30.0, t_col=50.0), 2: pred(2, True, 4.0, t_col=12.0), 3: pred(3, False)}
    tr = sup.update(0.0, preds, {}, False)
    assert tr.track_id == 2 and tr.to_state is SPD
    assert sup.handled_tracks == {1, 2}


def test_time_must_not_go_back_and_reset():
    sup = Supervisor(t0=5.0)
    sup.update(6.0, {1: pred(1, True)}, {}, False)
    with pytest.raises(ValueError):
        sup.update(5.5, {}, {}, False)
    summary = sup.summary()
    assert summary["state"] == "avoid_speed" and summary["n_speed_corrections"] == 1
    assert summary["time_in_state"]["mission"] == pytest.approx(1.0)
    assert len(summary["transitions"]) == 1
    sup.reset(0.0)
    assert sup.state is M and sup.log == [] and sup.n_speed_corrections == 0
    with pytest.raises(ValueError):
        Supervisor(threshold=0.0)


def test_is_harmless():
    own_p, own_v = np.array([0.0, 0.0]), np.array([1.5, 0.0])
    # Approaching head-on: not harmless.
    assert not is_harmless(own_p, own_v, track([50.0, 0.0], [-1.5, 0.0]))
    # CPA passed and the range opening: harmless.
    assert is_harmless(own_p, own_v, track([-10.0, 5.0], [-1.5, 0.0]))
    # Crossing ahead, not yet at CPA: not harmless.
    assert not is_harmless(own_p, own_v, track([30.0, -20.0], [0.0, 1.5]))
    # Same crossing after it passed: harmless.
    assert is_harmless(own_p, own_v, track([-5.0, 20.0], [0.0, 1.5]))
    # At rest relative to own ship, close: not harmless; far: harmless.
    assert not is_harmless(own_p, own_v, track([20.0, 0.0], [1.5, 0.0]))
    assert is_harmless(own_p, own_v, track([20.0, 0.0], [1.5, 0.0]), far_range=15.0)
    # Far beyond the range even if approaching.
    assert is_harmless(own_p, own_v, track([500.0, 0.0], [-1.5, 0.0]))


def test_with_real_predictions():
    """The supervisor driven by the real predictor: crossing -> speed, head-on turning -> replan."""
    plan = OwnPlan(WaypointPath([[0.0, 0.0], [500.0, 0.0]]), 0.0, 1.5)
    crossing = track([50.0, -40.0], [0.0, 1.5], tid=1)
    p = predict_conflict(crossing, plan, 0.0, 1.5, 1.2, 0.5)
    assert Supervisor().update(0.0, {1: p}, {}, False).to_state is SPD
    v, w = 1.5723, 0.0312
    th0 = math.pi - w * 30.0
    start = propagate_obstacle([45.0, 0.0], math.pi, v, w, [-30.0])[0]  # on the path at t = 30 s
    vel = np.array([v * math.cos(th0), v * math.sin(th0)])
    turning = TrackEstimate(2, 0.0, start, vel, np.eye(2), 2.0, turn_rate=w)
    q = predict_conflict(turning, plan, 0.0, 1.5, 1.2, 0.5)
    assert q.collision and q.delta_t_ob >= 15.0
    assert Supervisor().update(0.0, {2: q}, {}, False).to_state is RPL


def test_caller_fallback_switch():
    """A failed re-plan falls back to a speed correction (docs/design.md §4.4), logged and counted."""
    sup = Supervisor()
    sup.update(0.0, {1: pred(1, True, 30.0)}, {}, False)
    tr = sup.switch(2.0, "speed", "re-plan failed: goal unreachable", pred(1, True, 30.0))
    assert (tr.from_state, tr.to_state, tr.action, tr.track_id) == (RPL, SPD, "speed", 1)
    assert sup.n_replans == 1 and sup.n_speed_corrections == 1
    assert sup.time_in_state[RPL] == pytest.approx(2.0)
    assert sup.log[-1].reason.startswith("re-plan failed")
    with pytest.raises(ValueError):
        sup.switch(3.0, "stop", "bad")  # type: ignore[arg-type]
