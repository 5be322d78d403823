"""Encounter metrics: DCPA/TCPA formulas, encounter bookkeeping and COLREG compliance scoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.geometry import cpa
from marine_cas_env.encounters import EncounterLog, EncounterParams, segment_min_distance

DT = 1.0
R_CRAFT = 1.2
R_OBS = 5.0


def test_cpa_formula_matches_sampled_minimum() -> None:
    p_r = np.array([100.0, 30.0])
    v_r = np.array([-3.0, -0.5])
    tcpa, dcpa = cpa(p_r, v_r)
    ts = np.linspace(0.0, 100.0, 200001)
    d = np.linalg.norm(p_r[None, :] + ts[:, None] * v_r[None, :], axis=1)
    assert tcpa == pytest.approx(ts[np.argmin(d)], abs=1e-3)
    assert dcpa == pytest.approx(d.min(), abs=1e-6)
    # docs/design.md §6 closed forms.
    assert tcpa == pytest.approx(-(p_r @ v_r) / (v_r @ v_r))
    assert dcpa == pytest.approx(np.linalg.norm(p_r + v_r * tcpa))


def test_cpa_without_relative_motion_is_the_range() -> None:
    tcpa, dcpa = cpa(np.array([3.0, 4.0]), np.zeros(2))
    assert tcpa == 0.0 and dcpa == pytest.approx(5.0)


def test_segment_min_distance() -> None:
    d, s = segment_min_distance(np.array([[-1.0, 2.0]]), np.array([[3.0, 2.0]]))
    assert d[0] == pytest.approx(2.0) and s[0] == pytest.approx(0.25)
    d, s = segment_min_distance(np.array([[1.0, 0.0]]), np.array([[2.0, 0.0]]))
    assert d[0] == pytest.approx(1.0) and s[0] == 0.0


def run_log(
    own: np.ndarray,
    own_heading: float,
    target: np.ndarray,
    target_course: float,
    target_speed: float,
    cross_track: np.ndarray | None = None,
    params: EncounterParams | None = None,
) -> list[dict]:
    """Feed an EncounterLog with one craft at positions ``own`` (T, 2) and one target at
    ``target`` (T, 2) moving at ``target_course``/``target_speed``; the craft's path is y = 0
    (cross-track = own y) unless ``cross_track`` is given."""
    log = EncounterLog(
        ("asc_0",), np.array([R_CRAFT]), np.array([R_OBS]), params or EncounterParams(range_m=300.0)
    )
    vel = np.gradient(own, DT, axis=0)
    e = own[:, 1] if cross_track is None else cross_track
    for k in range(len(own)):
        state = np.array([[target[k, 0], target[k, 1], target_course, target_speed, 0.0]])
        log.record(
            k * DT,
            own[k : k + 1],
            np.array([own_heading]),
            vel[k : k + 1],
            state,
            e[k : k + 1],
            np.ones(1, bool),
        )
    log.finish()
    return log.encounters()


def straight(start: tuple[float, float], heading: float, speed: float, steps: int) -> np.ndarray:
    t = np.arange(steps) * DT
    return np.array(start)[None, :] + speed * t[:, None] * np.array([math.cos(heading), math.sin(heading)])


def test_head_on_passing_port_to_port_is_compliant() -> None:
    # Own craft sails east 10 m to starboard of the target's reciprocal track.
    own = straight((0.0, -10.0), 0.0, 1.5, 200)
    target = straight((400.0, 0.0), math.pi, 1.5, 200)
    [enc] = run_log(own, 0.0, target, math.pi, 1.5, cross_track=np.zeros(200))
    assert enc["class"] == "head_on" and enc["risk"] and enc["give_way"]
    assert enc["dcpa_open_m"] == pytest.approx(10.0, abs=1e-6)
    assert enc["dcpa_m"] == pytest.approx(10.0, abs=1e-6)
    assert enc["range_open_m"] <= 300.0 < enc["range_open_m"] + 3.0
    assert enc["tcpa_open_s"] == pytest.approx(400.0 / 3.0 - enc["t_open_s"], abs=1e-6)
    assert enc["clearance_m"] == pytest.approx(10.0 - R_CRAFT - R_OBS, abs=1e-6)
    assert enc["t_cpa_s"] == pytest.approx(400.0 / 3.0, abs=1e-6)
    assert enc["passed_port_side"] and enc["cpa_passed"]
    assert enc["colreg_compliant"] is True


def test_head_on_passing_starboard_to_starboard_is_not_compliant() -> None:
    own = straight((0.0, 10.0), 0.0, 1.5, 200)
    target = straight((400.0, 0.0), math.pi, 1.5, 200)
    [enc] = run_log(own, 0.0, target, math.pi, 1.5, cross_track=np.zeros(200))
    assert enc["class"] == "head_on"
    assert not enc["passed_port_side"]
    assert enc["colreg_compliant"] is False


def test_port_alteration_is_detected_in_a_crossing() -> None:
    # Target from starboard (south), crossing north at x = 200: own craft gives way.
    target = straight((200.0, -200.0), math.pi / 2, 1.5, 260)
    # Collision course at cruise; own craft slows to 0.3 m/s at t = 40 s and lets it pass
    # (stays on its path): passes astern, compliant.
    own_slow = straight((0.0, 0.0), 0.0, 1.5, 260)
    own_slow[41:, 0] = own_slow[40, 0] + 0.3 * np.arange(1, 220) * DT
    [enc] = run_log(own_slow, 0.0, target, math.pi / 2, 1.5)
    assert enc["class"] == "crossing_give_way" and enc["risk"]
    assert not enc["crossed_ahead"] and enc["colreg_compliant"] is True
    # Own craft swerves 15 m to port before the crossing and keeps its speed.
    own_port = straight((0.0, 0.0), 0.0, 1.5, 260)
    own_port[:, 1] = np.clip((own_port[:, 0] - 100.0) * 0.3, 0.0, 15.0)
    [enc] = run_log(own_port, 0.0, target, math.pi / 2, 1.5)
    assert enc["port_offset_at_cpa_m"] > EncounterParams().port_tolerance_m
    assert enc["colreg_compliant"] is False


def test_crossing_ahead_of_the_stand_on_vessel_is_not_compliant() -> None:
    # Target from starboard crossing north at x = 200 but still far south: own craft, fast,
    # crosses its course line ahead of it.
    target = straight((200.0, -80.0), math.pi / 2, 1.0, 200)
    own = straight((0.0, 0.0), 0.0, 3.0, 200)
    [enc] = run_log(own, 0.0, target, math.pi / 2, 1.0)
    assert enc["class"] == "crossing_give_way"
    assert enc["crossed_ahead"]
    assert enc["colreg_compliant"] is False


def test_overtaking_either_side_is_compliant_when_clear_and_contact_is_not() -> None:
    target = straight((50.0, 0.0), 0.0, 0.5, 200)
    for side in (-12.0, 12.0):
        own = straight((0.0, 0.0), 0.0, 1.5, 200)
        own[:, 1] = np.clip(own[:, 0] * 0.5, 0.0, abs(side)) * np.sign(side)
        [enc] = run_log(own, 0.0, target, 0.0, 0.5)
        assert enc["class"] == "overtaking"
        assert enc["colreg_compliant"] is True
    own = straight((0.0, 0.0), 0.0, 1.5, 200)
    [enc] = run_log(own, 0.0, target, 0.0, 0.5)
    assert enc["clearance_m"] <= 0.0 and enc["colreg_compliant"] is False


def test_stand_on_is_not_scored_and_diverging_traffic_is_not_an_encounter() -> None:
    # Target from port (north) crossing south: own craft stands on (not scored).
    target = straight((200.0, 200.0), -math.pi / 2, 1.5, 260)
    own = straight((0.0, 0.0), 0.0, 0.5, 260)
    [enc] = run_log(own, 0.0, target, -math.pi / 2, 1.5)
    assert enc["class"] == "crossing_stand_on" and enc["colreg_compliant"] is None
    # Moving apart from the start: never an encounter.
    away = straight((-50.0, 0.0), math.pi, 1.5, 100)
    assert run_log(straight((0.0, 0.0), 0.0, 1.5, 100), 0.0, away, math.pi, 1.5) == []


def test_far_passers_are_not_risk_encounters() -> None:
    own = straight((0.0, -60.0), 0.0, 1.5, 200)
    target = straight((400.0, 0.0), math.pi, 1.5, 200)
    [enc] = run_log(own, 0.0, target, math.pi, 1.5, cross_track=np.zeros(200))
    assert not enc["risk"] and enc["colreg_compliant"] is None


def test_encounter_cut_short_before_cpa_is_not_scored() -> None:
    own = straight((0.0, -10.0), 0.0, 1.5, 60)
    target = straight((400.0, 0.0), math.pi, 1.5, 60)
    [enc] = run_log(own, 0.0, target, math.pi, 1.5, cross_track=np.zeros(60))
    assert not enc["cpa_passed"] and enc["colreg_compliant"] is None


def test_summary_counts_and_is_repeatable() -> None:
    log = EncounterLog(("asc_0",), np.array([R_CRAFT]), np.array([R_OBS]), EncounterParams(range_m=300.0))
    own = straight((0.0, -10.0), 0.0, 1.5, 200)
    target = straight((400.0, 0.0), math.pi, 1.5, 200)
    vel = np.gradient(own, DT, axis=0)
    for k in range(200):
        state = np.array([[target[k, 0], target[k, 1], math.pi, 1.5, 0.0]])
        log.record(
            float(k), own[k : k + 1], np.zeros(1), vel[k : k + 1], state, np.zeros(1), np.ones(1, bool)
        )
    first = log.summary()
    assert first == log.summary()  # summary() does not consume the open encounters
    assert first["n_encounters"] == 1 and first["n_risk_encounters"] == 1
    assert first["colreg_give_way_encounters"] == 1 and first["colreg_compliant_encounters"] == 1
    assert first["min_dcpa_m"] == pytest.approx(10.0, abs=1e-6)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"range_m": -1.0},
        {"risk_dcpa_m": 0.0},
        {"port_tolerance_m": math.nan},
        {"close_factor": 0.5},
        {"range_m": 10.0, "risk_dcpa_m": 20.0},
    ],
)
def test_bad_params_are_rejected(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="EncounterParams"):
        EncounterParams(**kwargs)


def test_env_records_imazu_head_on_and_compliance() -> None:
    import marine_cas_env
    from baselines import make_policy

    outcomes = {}
    for policy_name in ("path_following", "velocity_obstacle"):
        env = marine_cas_env.parallel_env("imazu_01")
        policy = make_policy(policy_name, env)
        obs, infos = env.reset(seed=0)
        policy.reset(0)
        while env.agents:
            obs, _, _, _, infos = env.step(policy.act(obs, infos))
        summary = env.metrics.summary()
        [enc] = summary["encounters"]
        assert enc["class"] == "head_on" and enc["risk"]
        assert enc["dcpa_open_m"] < 1.0  # Imazu case 1: collision course
        outcomes[policy_name] = enc["colreg_compliant"]
        assert summary["min_dcpa_m"] == pytest.approx(enc["dcpa_m"])
    assert outcomes == {"path_following": False, "velocity_obstacle": True}
