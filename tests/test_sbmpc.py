"""SB-MPC reference policy (baselines/sbmpc.py, docs/sbmpc.md): cost terms on hand cases,
bad input, end-to-end outcomes and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

import marine_cas_env
from baselines import list_policies, make_policy
from baselines.sbmpc import SBMPCController, SBMPCParams, read_info, segment_min_distance
from marine_cas_env.env.info import info_view
from marine_cas_env.scenarios.imazu import imazu_scenario
from marine_cas_env.tracking.base import TrackEstimate


@pytest.fixture(scope="module")
def mission():
    """A straight path due north from (0, -450) to (0, 450), cruise 1.5 m/s (Imazu case 1's own ship)."""
    env = marine_cas_env.parallel_env(imazu_scenario(1))
    _, infos = env.reset(seed=0)
    return info_view(infos["asc_0"])["mission"]


def _track(track_id: int, position, velocity, radius: float = 5.0) -> TrackEstimate:
    return TrackEstimate(
        track_id=track_id,
        time=0.0,
        position=np.asarray(position, dtype=float),
        velocity=np.asarray(velocity, dtype=float),
        position_cov=np.eye(2) * 1.0,
        radius=radius,
    )


def _info(tracks=(), polygons=None, state=(0.0, -450.0, math.pi / 2, 1.5, 0.0, 0.0)):
    return {
        "time": 0.0,
        "own_state": np.asarray(state, dtype=float),
        "tracks": list(tracks),
        "broadcasts": {},
        "static_obstacles": polygons or {},
    }


def _decide(mission, info, params=None):
    ctrl = SBMPCController(mission, params)
    ctrl.reset(None)
    ctrl.decide(info)
    assert ctrl.last_decision is not None
    return ctrl, ctrl.last_decision


def _offset_index(params: SBMPCParams, deg: float) -> int:
    return list(params.course_offsets_deg).index(deg)


def test_registered():
    assert "sbmpc" in list_policies()


def test_no_conflict_is_path_following(mission):
    _, d = _decide(mission, _info())
    assert d.offset == 0.0 and d.speed_factor == 1.0
    assert np.all(d.collision == 0.0) and np.all(d.grounding == 0.0)


def test_head_on_turns_to_starboard(mission):
    """A vessel dead ahead on the reciprocal course, 250 m away: the least-cost behaviour alters
    to starboard, port alterations carry the COLREG penalty and the straight run collides."""
    params = SBMPCParams()
    info = _info([_track(1, (0.0, -200.0), (0.0, -1.5))])
    _, d = _decide(mission, info, params)
    assert d.offset > 0.0, "head-on must be resolved by a starboard alteration"
    zero = _offset_index(params, 0.0)
    assert d.collision[zero, 0] > 10.0 * d.costs.min()  # straight on at full speed: high risk
    for deg in (-45.0, -30.0, -15.0):
        assert d.colreg[_offset_index(params, deg), 0] == pytest.approx(params.colreg_penalty)
    assert d.colreg[_offset_index(params, 45.0), 0] == 0.0


def test_crossing_from_starboard_passes_astern(mission):
    """A vessel crossing from starboard (from the east, heading west) on a collision course:
    the chosen behaviour does not alter to port and is not penalised (it passes astern)."""
    params = SBMPCParams()
    # Collision point (0, -300) reached by both after 100 s at 1.5 m/s.
    info = _info([_track(2, (150.0, -300.0), (-1.5, 0.0))])
    ctrl, d = _decide(mission, info, params)
    assert d.offset >= 0.0
    k = d.index
    assert d.colreg.ravel()[k] == 0.0
    # Its predicted track crosses the vessel's course line (y = -300) behind the vessel.
    own_pos, _, _ = ctrl.predict_own(info["own_state"], 0.0, 0.0, 1.5)
    times = np.concatenate([[0.0], ctrl._times])
    path = own_pos[k]
    i = int(np.argmax(path[:, 1] >= -300.0))
    assert path[i, 1] >= -300.0, "the chosen behaviour should still cross the vessel's course line"
    vessel_x = 150.0 - 1.5 * times[i]
    assert path[i, 0] > vessel_x, "crossing the course line ahead of the stand-on vessel"
    # Going straight on at full speed would be both risky and a crossing ahead.
    zero = _offset_index(params, 0.0) * len(params.speed_factors)
    assert d.collision.ravel()[zero] > d.costs.ravel()[k]


def test_polygon_dead_ahead_is_avoided(mission):
    """An island across the path 60 m ahead: straight on grounds, the chosen behaviour does not."""
    params = SBMPCParams()
    island = np.array([[-30.0, -380.0], [30.0, -380.0], [30.0, -340.0], [-30.0, -340.0]])
    ctrl, d = _decide(mission, _info(polygons={0: island}), params)
    zero = _offset_index(params, 0.0)
    assert d.grounding[zero, 0] > 100.0
    assert d.offset != 0.0
    k = d.index
    assert d.grounding.ravel()[k] < 1.0
    own_pos, _, _ = ctrl.predict_own(_info()["own_state"], 0.0, 0.0, 1.5)
    n_g = ctrl._n_ground
    x, y = own_pos[k, : n_g + 1, 0], own_pos[k, : n_g + 1, 1]
    inside = (np.abs(x) < 30.0 + 1.2) & (y > -380.0 - 1.2) & (y < -340.0 + 1.2)
    assert not inside.any()


def test_segment_min_distance_analytic():
    a = np.array([[-10.0, 5.0], [3.0, 4.0], [1.0, 1.0]])
    b = np.array([[10.0, 5.0], [6.0, 8.0], [1.0, 1.0]])
    np.testing.assert_allclose(segment_min_distance(a, b), [5.0, 5.0, math.sqrt(2.0)])


def test_read_info_extrapolates_broadcasts(mission):
    from marine_cas_env.core.comms import Broadcast

    info = _info()
    info["time"] = 2.0
    info["broadcasts"] = {"asc_1": Broadcast(1, 1.0, 10.0, 1.0, (5.0, 0.0), 0.0, 2.0)}
    per = read_info(info)
    np.testing.assert_allclose(per.mate_position, [[7.0, 0.0]])
    assert per.track_position.shape == (0, 2) and per.mate_gamma.tolist() == [10.0]


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"horizon": -1.0}, "horizon"),
        ({"course_offsets_deg": (-30.0, 30.0)}, "course_offsets_deg"),
        ({"speed_factors": (0.5, 0.0)}, "speed_factors"),
        ({"colreg_penalty": float("nan")}, "colreg_penalty"),
        ({"grounding_horizon": 500.0}, "grounding_horizon"),
        ({"time_step": 10.0, "near_horizon": 5.0}, "time_step"),
        ({"teammate_radius": 0.0}, "teammate_radius"),
    ],
)
def test_bad_params(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SBMPCParams(**kwargs)


def _episode(scenario, seed: int):
    env = marine_cas_env.parallel_env(scenario)
    observations, infos = env.reset(seed=seed)
    policy = make_policy("sbmpc", env)
    policy.reset(seed)
    actions_log = []
    while env.agents:
        actions = policy.act(observations, infos)
        actions_log.append({a: v.tobytes() for a, v in actions.items()})
        observations, _, _, _, infos = env.step(actions)
    return env.metrics.summary(), actions_log


def test_paper_fig1_end_to_end():
    summary, _ = _episode("paper_fig1", 0)
    assert summary["collisions"] == 0
    assert summary["mission_completed"]


@pytest.mark.parametrize("case", [1, 2, 5, 13])
def test_imazu_end_to_end(case):
    summary, _ = _episode(imazu_scenario(case), 0)
    assert summary["collisions"] == 0
    assert summary["mission_completed"]
    scored = [e for e in summary["encounters"] if e["colreg_compliant"] is not None]
    if case in (1, 2):  # head-on, crossing give-way: one encounter, compliant
        assert scored and all(e["colreg_compliant"] for e in scored)


def test_deterministic():
    a, log_a = _episode(imazu_scenario(6), 3)
    b, log_b = _episode(imazu_scenario(6), 3)
    assert log_a == log_b
    assert a["min_separation_m"] == b["min_separation_m"]


def test_standstill_turns_on_the_spot(mission):
    """At a standstill a large course change is turned on the spot before getting under way
    (so a stopped craft facing a wall can turn away); under way it is not."""
    params = SBMPCParams()
    ctrl = SBMPCController(mission, params)
    k = params.course_offsets_deg.index(90.0) * len(params.speed_factors)  # +90 deg, P = 1
    stopped = (0.0, -446.0, math.pi / 2, 0.0, 0.0, 0.0)
    pos, _, _ = ctrl.predict_own(np.asarray(stopped), 4.0, 0.0, 1.5)
    turn_time = (math.pi / 2 - params.standstill_turn_angle) / mission.vessel.max_yaw_rate  # 7 s
    times = np.concatenate([[0.0], ctrl._times])
    still = times < turn_time - 1e-9
    np.testing.assert_allclose(pos[k, still], np.broadcast_to([0.0, -446.0], pos[k, still].shape), atol=1e-9)
    assert np.hypot(*(pos[k, -1] - [0.0, -446.0])) > 100.0
    moving = (0.0, -446.0, math.pi / 2, 1.5, 0.0, 0.0)
    pos_m, _, _ = ctrl.predict_own(np.asarray(moving), 4.0, 0.0, 1.5)
    assert np.hypot(*(pos_m[k, 1] - [0.0, -446.0])) > 2.0
    # The action agrees with the prediction: no surge while turning on the spot.
    ctrl.reset(None)
    ctrl._held = (math.radians(90.0), 1.0)
    ctrl._next_decision = math.inf
    ctrl._known_tracks = frozenset()
    u_ref, r_ref = ctrl.decide(_info(state=stopped))
    assert u_ref == 0.0 and r_ref < 0.0  # starboard = clockwise = negative yaw rate
