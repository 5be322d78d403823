"""Collision prediction with the time-varying dynamic window (docs/design.md §4.2) and the action rule (4.3)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marine_cas_env.cas.prediction import (
    OwnPlan,
    PredictionParams,
    choose_action,
    predict_conflict,
    predict_conflicts,
    propagate_obstacle,
    window_length,
)
from marine_cas_env.guidance.path import SampledPath, WaypointPath
from marine_cas_env.tracking.base import TrackEstimate

R_VH = 1.2  # own radius (m)
A_MAX = 0.5  # braking deceleration (m/s^2)
V_OWN = 1.5  # own speed (m/s)


def track(pos, vel, omega=0.0, std=1.0, radius=2.0, time=0.0, tid=7) -> TrackEstimate:
    return TrackEstimate(
        track_id=tid,
        time=time,
        position=np.array(pos, dtype=float),
        velocity=np.array(vel, dtype=float),
        position_cov=np.eye(2) * std**2,
        radius=radius,
        turn_rate=omega,
    )


@pytest.fixture
def east_plan() -> OwnPlan:
    """Own craft at the origin, on a straight path due east at 1.5 m/s (gamma = x)."""
    return OwnPlan(WaypointPath([[0.0, 0.0], [500.0, 0.0]]), gamma0=0.0, gamma_rate=V_OWN)


def eps_of(tr: TrackEstimate, params: PredictionParams | None = None) -> float:
    params = params or PredictionParams()
    return R_VH + tr.radius + params.safety_margin + params.k_sigma * tr.position_std


def rk4_model1(x, y, th, v, w, t_end, h=1e-2):
    """Fine numerical integration of the paper's model (1)."""
    n = round(t_end / h)

    def f(s):
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w])

    s = np.array([x, y, th], dtype=float)
    for _ in range(n):
        k1 = f(s)
        k2 = f(s + 0.5 * h * k1)
        k3 = f(s + 0.5 * h * k2)
        k4 = f(s + h * k3)
        s = s + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s[:2]


# --------------------------------------------------------------------------------------------
def test_window_length_formula():
    assert window_length(1.5, 0.5, 60.0) == pytest.approx(63.0)
    assert window_length(0.0, 0.5, 60.0) == pytest.approx(60.0)
    assert window_length(2.0, 0.25, 10.0) == pytest.approx(18.0)
    assert window_length(-2.0, 0.25, 10.0) == pytest.approx(18.0)  # speed magnitude
    with pytest.raises(ValueError):
        window_length(1.0, 0.0, 60.0)
    with pytest.raises(ValueError):
        window_length(1.0, 0.5, -1.0)


def test_prediction_uses_the_window(east_plan):
    params = PredictionParams(zeta=40.0, time_step=0.5)
    p = predict_conflict(track([0, 300], [0, 0.5]), east_plan, 10.0, 2.0, R_VH, 0.4, params)
    assert p.delta == pytest.approx(2.0 / 0.4 + 40.0)
    assert p.times[0] == pytest.approx(10.0)
    assert p.times[-1] == pytest.approx(10.0 + p.delta)
    assert np.max(np.diff(p.times)) <= 0.5 + 1e-12
    # The own prediction follows the plan: P_v(t) = path.point(gamma0 + rate (t - t0)).
    expected = east_plan.path.point(np.clip(V_OWN * (p.times - 10.0), 0.0, 500.0))
    np.testing.assert_allclose(p.own_positions, expected, atol=1e-9)


@pytest.mark.parametrize("omega", [0.0312, -0.05, 0.0, 1e-7])
def test_propagate_obstacle_matches_numerical_integration(omega):
    x0, y0, th0, v = 10.0, -20.0, 0.7, 1.5723
    times = np.array([0.0, 5.0, 17.3, 40.0, 63.0])
    got = propagate_obstacle([x0, y0], th0, v, omega, times)
    assert got.shape == (5, 2)
    for t, p in zip(times, got, strict=True):
        np.testing.assert_allclose(p, rk4_model1(x0, y0, th0, v, omega, t), atol=1e-7)


def test_hot_path_matches_propagate_obstacle_for_stale_tracks(east_plan):
    """The batched predictor propagates each track from its own estimate time."""
    tr = track([40, -30], [0.3, 1.4], omega=0.0312, time=7.0)
    t0 = 9.5
    p = predict_conflict(tr, east_plan, t0, V_OWN, R_VH, A_MAX)
    expected = propagate_obstacle(tr.position, tr.course, tr.speed, tr.turn_rate, p.times - tr.time)
    np.testing.assert_allclose(p.obstacle_positions, expected, atol=1e-9)
    np.testing.assert_allclose(
        p.distances, np.linalg.norm(p.own_positions - p.obstacle_positions, axis=1), atol=1e-12
    )


@pytest.mark.parametrize(
    "pos, vel",
    [
        ([-20.0, -5.0], [-1.5, -0.2]),  # astern, opening
        ([30.0, 0.0], [3.0, 0.0]),  # ahead on the path, faster, opening
        ([0.0, 30.0], [0.0, 1.5]),  # abeam to port, moving away
        ([80.0, 40.0], [1.0, 1.0]),  # ahead to port, moving away from the path
        ([200.0, 20.0], [-1.5, 0.0]),  # reciprocal course offset by 20 m: passes clear
    ],
)
def test_no_false_alarm_for_diverging_traffic(east_plan, pos, vel):
    tr = track(pos, vel)
    p = predict_conflict(tr, east_plan, 0.0, V_OWN, R_VH, A_MAX)
    assert not p.collision
    assert p.min_distance >= p.eps
    assert choose_action(p) is None
    assert p.t_i is None and p.t_f is None and p.delta_t_ob is None and p.gamma_i is None
    assert p.conflict_obstacle_positions.shape == (0, 2)


def test_short_crossing_conflict_gives_speed_correction(east_plan):
    # Crossing from starboard at 1.5 m/s through x = 50 (own there at t = 33 s).
    tr = track([50.0, -40.0], [0.0, 1.5])
    p = predict_conflict(tr, east_plan, 0.0, V_OWN, R_VH, A_MAX)
    eps = eps_of(tr)
    assert p.collision
    assert p.eps == pytest.approx(eps)
    # The obstacle is within eps of the path band while |y| < eps: y = -40 + 1.5 t.
    assert p.t_i == pytest.approx((40.0 - eps) / 1.5, abs=1e-9)
    assert p.t_f == pytest.approx((40.0 + eps) / 1.5, abs=1e-9)
    assert p.delta_t_ob == pytest.approx(2 * eps / 1.5)
    assert p.delta_t_ob < 15.0
    assert choose_action(p) == "speed"
    assert not p.nearly_static
    assert p.t_collision is not None and p.t_i <= p.t_collision <= p.t_f
    # The sweep over [t_i, t_f] runs from y = -eps to y = +eps along x = 50.
    sweep = p.conflict_obstacle_positions
    np.testing.assert_allclose(sweep[:, 0], 50.0)
    assert sweep[0, 1] == pytest.approx(-eps) and sweep[-1, 1] == pytest.approx(eps)
    assert p.conflict_times[0] == pytest.approx(p.t_i) and p.conflict_times[-1] == pytest.approx(p.t_f)


def test_head_on_turning_target_gives_replan(east_plan):
    """Paper Fig. 6: a target at v = 1.5723 m/s, omega = 0.0312 rad/s running along the path."""
    v, w, t_meet = 1.5723, 0.0312, 30.0
    x_meet = V_OWN * t_meet
    # The target is tangent to the path at (x_meet, 0), heading west, at t_meet.
    p0 = propagate_obstacle([x_meet, 0.0], math.pi, v, w, [-t_meet])[0]
    th0 = math.pi - w * t_meet
    tr = track(p0, [v * math.cos(th0), v * math.sin(th0)], omega=w)
    p = predict_conflict(tr, east_plan, 0.0, V_OWN, R_VH, A_MAX)
    assert p.collision
    assert p.t_min == pytest.approx(t_meet, abs=0.5)
    assert p.min_distance < 0.5
    # In the band while R (1 - cos(w tau)) < eps, tau measured from the tangent point.
    radius = v / w
    half = math.acos(1.0 - p.eps / radius) / w
    assert p.t_i == pytest.approx(t_meet - half, abs=0.05)
    assert p.t_f == pytest.approx(t_meet + half, abs=0.05)
    assert p.delta_t_ob >= 15.0
    assert choose_action(p) == "replan"
    # The conflict stretch of the own path covers the meeting point.
    assert p.gamma_i < x_meet < p.gamma_f


def test_threshold_rule_branches(east_plan):
    p = predict_conflict(track([50.0, -40.0], [0.0, 1.5]), east_plan, 0.0, V_OWN, R_VH, A_MAX)
    assert choose_action(dataclasses.replace(p, delta_t_ob=14.999)) == "speed"
    assert choose_action(dataclasses.replace(p, delta_t_ob=15.0)) == "replan"
    assert choose_action(p, threshold=p.delta_t_ob) == "replan"
    assert choose_action(p, threshold=p.delta_t_ob + 0.1) == "speed"


def test_nearly_static_rule_sets_tf_to_window_end(east_plan):
    # A slow obstacle (0.15 m/s) creeping across the path: it would leave the band at ~24.7 s.
    params = PredictionParams(safety_margin=0.0, k_sigma=0.0)
    tr = track([30.0, -2.0], [0.0, 0.15], radius=0.5, time=5.0)
    static = predict_conflict(tr, east_plan, 5.0, V_OWN, R_VH, A_MAX, params)
    assert static.collision and static.nearly_static
    assert static.t_f == pytest.approx(5.0 + static.delta)
    assert static.delta_t_ob == pytest.approx(static.t_f - static.t_i)
    moving_params = dataclasses.replace(params, static_speed=0.1)
    moving = predict_conflict(tr, east_plan, 5.0, V_OWN, R_VH, A_MAX, moving_params)
    assert moving.collision and not moving.nearly_static
    eps = R_VH + 0.5
    assert moving.t_f == pytest.approx(5.0 + (2.0 + eps) / 0.15, abs=1e-6)
    assert moving.t_i == pytest.approx(static.t_i)
    # A genuinely static obstacle on the path: the whole rest of the window, re-plan.
    rock = predict_conflict(track([60.0, 1.0], [0.0, 0.0]), east_plan, 0.0, V_OWN, R_VH, A_MAX)
    assert rock.nearly_static and rock.t_i == pytest.approx(0.0) and rock.t_f == pytest.approx(rock.delta)
    assert choose_action(rock) == "replan"
    assert rock.gamma_i == pytest.approx(60.0 - math.sqrt(rock.eps**2 - 1.0), abs=0.05)


def test_eps_includes_k_sigma_times_position_std(east_plan):
    cov = np.array([[9.0, 0.0], [0.0, 4.0]])  # std 3 m along x, 2 m along y
    tr = dataclasses.replace(track([60.0, -30.0], [0.0, 1.0], radius=2.0), position_cov=cov)
    params = PredictionParams(safety_margin=1.5, k_sigma=2.5)
    p = predict_conflict(tr, east_plan, 0.0, V_OWN, R_VH, A_MAX, params)
    assert p.eps == pytest.approx(R_VH + 2.0 + 1.5 + 2.5 * 3.0)
    # A target whose closest approach is 6.66 m (own (1.5 t, 0), target (60, t - 32): minimum at
    # t = 244 / 6.5): clear of eps = 2.2 m, in conflict once eps gains 3 sigma = 6 m.
    passing = track([60.0, -32.0], [0.0, 1.0], std=2.0, radius=1.0)
    bare = PredictionParams(safety_margin=0.0, k_sigma=0.0)
    assert not predict_conflict(passing, east_plan, 0.0, V_OWN, R_VH, A_MAX, bare).collision
    wide = PredictionParams(safety_margin=0.0, k_sigma=3.0)
    assert predict_conflict(passing, east_plan, 0.0, V_OWN, R_VH, A_MAX, wide).collision


@pytest.mark.parametrize("angle_deg", [90.0, 45.0, 120.0])
def test_gamma_i_on_a_straight_path(angle_deg):
    # Path starting at x = -20 (gamma = x + 20); own craft at gamma0 = 10 (x = -10).
    path = WaypointPath([[-20.0, 0.0], [480.0, 0.0]])
    plan = OwnPlan(path, gamma0=10.0, gamma_rate=V_OWN)
    x_cross, t_cross = 50.0, 40.0  # the target crosses the path at x = 50 at t = 40 s
    a = math.radians(angle_deg)
    vel = 1.5 * np.array([math.cos(a), math.sin(a)])
    tr = track(np.array([x_cross, 0.0]) - vel * t_cross, vel)
    p = predict_conflict(tr, plan, 0.0, V_OWN, R_VH, A_MAX)
    assert p.collision
    # Distance from the path point (x, 0) to the target's straight sweep is |x - x_cross| sin(a).
    half = p.eps / math.sin(a)
    assert p.gamma_i == pytest.approx(x_cross - half + 20.0, abs=1e-6)
    assert p.gamma_f == pytest.approx(x_cross + half + 20.0, abs=1e-6)


def test_gamma_i_around_a_corner():
    """An L-shaped path with a fillet; the target crosses the second leg."""
    path = WaypointPath([[0.0, 0.0], [100.0, 0.0], [100.0, 300.0]], fillet_radius=15.0)
    plan = OwnPlan(path, gamma0=60.0, gamma_rate=V_OWN)
    # Arc length to (100, 40): 100 - 15 + quarter circle + (40 - 15).
    s_cross = 85.0 + 15.0 * math.pi / 2 + 25.0
    t_cross = (s_cross - 60.0) / V_OWN  # when the own craft is at (100, 40)
    tr = track([100.0 + 1.5 * t_cross, 40.0], [-1.5, 0.0])  # westward through (100, 40) then
    p = predict_conflict(tr, plan, 0.0, V_OWN, R_VH, A_MAX)
    assert p.collision
    assert p.gamma_i == pytest.approx(s_cross - p.eps, abs=0.02)
    assert p.gamma_f == pytest.approx(s_cross + p.eps, abs=0.02)


def test_sampled_path_plan_and_end_of_path_clamp():
    """Plans on SampledPath (e.g. a re-planned local path) and a plan that reaches its end."""
    pts = np.array([[0.0, 0.0], [20.0, 0.0], [40.0, 10.0], [60.0, 10.0]])
    path = SampledPath(pts)
    plan = OwnPlan(path, gamma0=0.0, gamma_rate=2.0)
    p = predict_conflict(track([0, 200], [0, 1.0]), plan, 0.0, 2.0, R_VH, A_MAX)
    np.testing.assert_allclose(p.own_positions, path.point(np.clip(2.0 * (p.times), 0, path.length)))
    np.testing.assert_allclose(p.own_positions[-1], [60.0, 10.0])
    # A target waiting at the path's end is a conflict.
    q = predict_conflict(track([62.0, 10.0], [0.0, 0.0]), plan, 0.0, 2.0, R_VH, A_MAX)
    assert q.collision and q.nearly_static
    assert plan.gamma_at(1000.0) == pytest.approx(path.length)


def test_batched_prediction_equals_single(east_plan):
    tracks = [
        track([50.0, -40.0], [0.0, 1.5], tid=1),
        track([-20.0, -5.0], [-1.5, -0.2], tid=2),
        track([90.0, 30.0], [-0.5, -1.0], omega=-0.02, tid=3, time=-1.0),
        track([60.0, 1.0], [0.0, 0.0], tid=4),
    ]
    batch = predict_conflicts(tracks, east_plan, 0.0, V_OWN, R_VH, A_MAX)
    assert [b.track_id for b in batch] == [1, 2, 3, 4]
    for tr, b in zip(tracks, batch, strict=True):
        s = predict_conflict(tr, east_plan, 0.0, V_OWN, R_VH, A_MAX)
        assert b.collision == s.collision
        np.testing.assert_allclose(b.distances, s.distances)
        assert b.t_i == s.t_i and b.t_f == s.t_f and b.gamma_i == s.gamma_i
    assert predict_conflicts([], east_plan, 0.0, V_OWN, R_VH, A_MAX) == []


def test_parameter_validation():
    with pytest.raises(ValueError):
        PredictionParams(time_step=0.0)
    with pytest.raises(ValueError):
        PredictionParams(zeta=-1.0)
    with pytest.raises(ValueError):
        PredictionParams(k_sigma=float("nan"))
    with pytest.raises(ValueError):
        OwnPlan(WaypointPath([[0, 0], [1, 0]]), gamma0=0.0, gamma_rate=-1.0)
