"""Guidance: gamma coordination, desired surge, LOS law, closed-loop kinematic simulations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.guidance.coordination import (
    CoordinationParams,
    coordination_correction,
    desired_surge,
)
from marine_cas_env.guidance.los import LOSParams, los_course, los_yaw_rate
from marine_cas_env.guidance.path import Path, PathProjection, SampledPath, WaypointPath, formation_path

R_FILLET = 20.0
MAX_YAW_RATE = math.radians(10.0)


def l_path() -> WaypointPath:
    return WaypointPath([[0.0, 0.0], [150.0, 0.0], [150.0, 150.0]], fillet_radius=R_FILLET)


def projection(heading: float = 0.0, cross_track: float = 0.0, curvature: float = 0.0) -> PathProjection:
    return PathProjection(
        s=0.0,
        point=np.zeros(2),
        heading=heading,
        cross_track=cross_track,
        curvature=curvature,
        speed_factor=1.0,
        distance=abs(cross_track),
    )


# ------------------------------------------------------------------------------------------
# Coordination
# ------------------------------------------------------------------------------------------


def test_coordination_correction_is_odd_and_bounded() -> None:
    params = CoordinationParams(gain=0.7)
    rng = np.random.default_rng(0)
    for _ in range(50):
        gi = rng.normal(0.0, 3.0)
        gj = rng.normal(0.0, 3.0, size=3)
        v = coordination_correction(gi, gj.tolist(), params)
        assert v == pytest.approx(-coordination_correction(-gi, (-gj).tolist(), params), abs=1e-15)
        assert abs(v) <= params.gain
        # Ahead of the neighbours on aggregate -> slow down.
        assert math.copysign(1.0, v) == -math.copysign(1.0, np.sum(gi - gj))


def test_coordination_correction_values_and_saturation() -> None:
    params = CoordinationParams(gain=0.5, error_scale=1.0)
    assert coordination_correction(3.0, [], params) == 0.0
    assert coordination_correction(2.0, [2.0, 2.0], params) == 0.0
    assert coordination_correction(1.0, [0.0, 0.5], params) == pytest.approx(-0.5 * math.tanh(1.5))
    assert coordination_correction(1e3, [0.0], params) == pytest.approx(-0.5)
    assert coordination_correction(-1e3, [0.0], params) == pytest.approx(0.5)
    # The error scale stretches the law: error 2 at scale 2 == error 1 at scale 1.
    wide = CoordinationParams(gain=0.5, error_scale=2.0)
    assert coordination_correction(2.0, [0.0], wide) == pytest.approx(
        coordination_correction(1.0, [0.0], params)
    )
    # Small errors: linear with slope k_c / gamma_s.
    assert coordination_correction(1e-4, [0.0], wide) == pytest.approx(-0.25e-4, rel=1e-6)
    assert coordination_correction(0.5, np.array([0.0]), params) == pytest.approx(-0.5 * math.tanh(0.5))


def test_two_virtual_craft_gammas_converge() -> None:
    params = CoordinationParams(gain=0.5)
    v_l, dt = 1.5, 0.05
    gammas = [0.0, 10.0]
    errors = [abs(gammas[0] - gammas[1])]
    for step in range(1, 801):  # 40 s
        vc = [coordination_correction(gammas[i], [gammas[1 - i]], params) for i in range(2)]
        gammas = [g + dt * (v_l + c) for g, c in zip(gammas, vc, strict=True)]
        errors.append(abs(gammas[0] - gammas[1]))
        # The corrections are antisymmetric: the mean moves at exactly v_L.
        assert 0.5 * (gammas[0] + gammas[1]) == pytest.approx(5.0 + v_l * step * dt, rel=1e-12)
    errors_arr = np.array(errors)
    assert np.all(np.diff(errors_arr) <= 1e-12)  # monotone decay
    assert errors_arr[200] < 6.0  # saturated phase: closes at about 2 k_c = 1 m/s
    assert errors_arr[-1] < 1e-6  # exponential phase: rate 2 k_c / gamma_s = 1/s


def test_desired_surge() -> None:
    assert desired_surge(1.0, 1.5, 0.0, 3.0) == pytest.approx(1.5)
    assert desired_surge(0.7, 1.5, 0.3, 3.0) == pytest.approx(0.7 * 1.8)
    assert desired_surge(1.3, 1.5, -0.5, 3.0) == pytest.approx(1.3)
    assert desired_surge(2.5, 1.5, 0.5, 3.0) == 3.0  # saturated at u_max
    assert desired_surge(1.0, 0.2, -0.5, 3.0) == 0.0  # never backwards
    with pytest.raises(ValueError):
        desired_surge(-1.0, 1.5, 0.0, 3.0)
    with pytest.raises(ValueError):
        desired_surge(1.0, 1.5, 0.0, -3.0)
    with pytest.raises(ValueError):
        desired_surge(1.0, math.nan, 0.0, 3.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gain": -0.1}, "gain"),
        ({"gain": math.inf}, "gain"),
        ({"error_scale": 0.0}, "error_scale"),
        ({"error_scale": math.nan}, "error_scale"),
    ],
)
def test_coordination_params_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CoordinationParams(**kwargs)


def test_coordination_rejects_non_finite_gammas() -> None:
    with pytest.raises(ValueError, match="finite"):
        coordination_correction(0.0, [math.nan], CoordinationParams())


# ------------------------------------------------------------------------------------------
# LOS law
# ------------------------------------------------------------------------------------------


def test_los_course() -> None:
    assert los_course(projection(0.3, 0.0), 8.0) == pytest.approx(0.3)
    # Left of the path (e > 0): steer right, by 45 deg at e = Delta.
    assert los_course(projection(0.3, 8.0), 8.0) == pytest.approx(0.3 - math.pi / 4)
    assert los_course(projection(0.3, -8.0), 8.0) == pytest.approx(0.3 + math.pi / 4)
    # Far away: almost straight at the path.
    assert los_course(projection(0.0, -1e6), 8.0) == pytest.approx(math.pi / 2, abs=1e-5)
    # Wrapped to (-pi, pi].
    chi = los_course(projection(math.pi, -8.0), 8.0)
    assert chi == pytest.approx(-3 * math.pi / 4)
    with pytest.raises(ValueError, match="lookahead"):
        los_course(projection(), 0.0)


def test_los_yaw_rate_gain_feedforward_and_saturation() -> None:
    params = LOSParams(lookahead=8.0, heading_gain=0.8)
    # On the path, on course, on a straight leg: no yaw rate.
    assert los_yaw_rate(projection(1.0), 1.0, 1.5, params, MAX_YAW_RATE) == 0.0
    # Heading error only.
    r = los_yaw_rate(projection(0.0), 0.1, 1.5, params, 10.0)
    assert r == pytest.approx(-0.08)
    # Curvature feed-forward u kappa, and without it.
    r = los_yaw_rate(projection(0.0, curvature=0.05), 0.0, 1.5, params, 10.0)
    assert r == pytest.approx(0.075)
    no_ff = LOSParams(curvature_feedforward=False)
    assert los_yaw_rate(projection(0.0, curvature=0.05), 0.0, 1.5, no_ff, 10.0) == 0.0
    # The course error is wrapped: heading just across +-pi from the course.
    r = los_yaw_rate(projection(math.pi - 0.05), -math.pi + 0.05, 1.5, params, 10.0)
    assert r == pytest.approx(-0.08)
    # Saturation.
    assert los_yaw_rate(projection(0.0, 100.0), 0.0, 1.5, params, MAX_YAW_RATE) == -MAX_YAW_RATE
    assert los_yaw_rate(projection(0.0, -100.0), 0.0, 1.5, params, MAX_YAW_RATE) == MAX_YAW_RATE
    with pytest.raises(ValueError, match="max_yaw_rate"):
        los_yaw_rate(projection(), 0.0, 1.5, params, 0.0)
    with pytest.raises(ValueError, match="finite"):
        los_yaw_rate(projection(), math.nan, 1.5, params, 1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lookahead": 0.0}, "lookahead"),
        ({"lookahead": -2.0}, "lookahead"),
        ({"heading_gain": 0.0}, "heading_gain"),
        ({"heading_gain": math.inf}, "heading_gain"),
        ({"curvature_feedforward": 1}, "curvature_feedforward"),
    ],
)
def test_los_params_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        LOSParams(**kwargs)


# ------------------------------------------------------------------------------------------
# Closed loop: a pure-kinematic unicycle (direct yaw rate, no lag) under LOS
# ------------------------------------------------------------------------------------------


def simulate(
    path: Path,
    start: tuple[float, float, float],
    speed: float,
    params: LOSParams,
    dt: float = 0.05,
    window: float = 10.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Euler-integrate x' = u cos(theta), y' = u sin(theta), theta' = r_d until the path end.

    Returns the (s, cross_track) history.
    """
    x, y, theta = start
    s_hint = path.project([x, y]).s
    history = []
    for _ in range(int(2 * path.arc_length / (speed * dt))):
        proj = path.project([x, y], s_hint=s_hint, window=window)
        s_hint = proj.s
        history.append((proj.s, proj.cross_track))
        if proj.s >= path.length - 1e-6:
            break
        u = speed * proj.speed_factor
        r = los_yaw_rate(proj, theta, u, params, MAX_YAW_RATE)
        x += dt * u * math.cos(theta)
        y += dt * u * math.sin(theta)
        theta += dt * r
    return np.array(history)[:, 0], np.array(history)[:, 1]


@pytest.mark.parametrize("feedforward", [True, False])
def test_los_converges_on_l_path_with_fillet(feedforward: bool) -> None:
    path = l_path()
    arc_start, arc_end = 150.0 - R_FILLET, 150.0 - R_FILLET + R_FILLET * math.pi / 2
    s, e = simulate(path, (0.0, -6.0, 0.4), 1.5, LOSParams(curvature_feedforward=feedforward))
    assert s[-1] >= path.length - 1e-6  # reached the end
    assert np.all(np.diff(s) >= -1e-9)  # never jumps back
    leg1 = (s > 80.0) & (s < arc_start)
    turn = (s >= arc_start) & (s <= arc_end)
    leg2 = s > arc_end + 60.0
    assert np.max(np.abs(e[leg1])) < 0.1
    assert np.max(np.abs(e[leg2])) < 0.1
    assert np.max(np.abs(e[turn])) < 3.0
    if feedforward:
        assert np.max(np.abs(e[turn])) < 0.5
    else:  # without feed-forward the craft drifts to the outside (right, e < 0) of the left turn
        assert np.min(e[turn]) < -0.1


def test_los_follows_a_formation_path_and_a_replanned_sampled_path() -> None:
    base = l_path()
    inner = formation_path(base, 0.0, 6.0)  # inside the turn: radius 14 m, h = 0.7 there
    s, e = simulate(inner, (0.0, 0.0, 0.0), 1.5, LOSParams())
    assert s[-1] >= inner.length - 1e-6
    assert np.max(np.abs(e[(s > 60.0) & (s < 125.0)])) < 0.1
    assert np.max(np.abs(e)) < 6.5
    assert np.max(np.abs(e[s > 220.0])) < 0.1
    # A wiggly re-planned path (arc-length parameter) sampled every 0.5 m.
    t = np.linspace(0.0, 200.0, 401)
    wiggle = SampledPath(np.stack([t, 10.0 * np.sin(t / 25.0)], axis=-1))
    s, e = simulate(wiggle, (0.0, 3.0, 0.0), 1.5, LOSParams())
    assert s[-1] >= wiggle.length - 1e-6
    assert np.max(np.abs(e[s > 60.0])) < 0.3


def test_three_craft_hold_a_triangle_formation() -> None:
    base = l_path()
    offsets = [(0.0, 0.0), (-8.0, 8.0), (-8.0, -8.0)]  # leader, port and starboard wingmen
    paths = [formation_path(base, m, d) for m, d in offsets]
    coord = CoordinationParams(gain=0.5)
    los = LOSParams()
    v_l, u_max, dt = 1.5, 3.0, 0.05
    # Start with a lag on one wingman and a lead on the other, and lateral errors.
    # Initial gammas 20, 10 and 24 (the wingmen's paths are 8 m behind the leader's).
    starts = [(20.0, 2.0, 0.0), (-8.0 + 10.0, 8.0 - 3.0, 0.2), (-8.0 + 24.0, -8.0 + 2.0, -0.1)]
    state = [list(st) for st in starts]
    hints = [p.project(st[:2]).s for p, st in zip(paths, state, strict=True)]
    window = 10.0
    spread = []
    for _ in range(int(220.0 / dt)):
        projs = [
            p.project(st[:2], s_hint=h, window=window) for p, st, h in zip(paths, state, hints, strict=True)
        ]
        gammas = [pr.s for pr in projs]
        hints = gammas
        spread.append(max(gammas) - min(gammas))
        if max(gammas) > base.length - 20.0:
            break
        for i, (pr, st) in enumerate(zip(projs, state, strict=True)):
            vc = coordination_correction(gammas[i], gammas[:i] + gammas[i + 1 :], coord)
            u = desired_surge(pr.speed_factor, v_l, vc, u_max)
            r = los_yaw_rate(pr, st[2], u, los, MAX_YAW_RATE)
            st[0] += dt * u * math.cos(st[2])
            st[1] += dt * u * math.sin(st[2])
            st[2] += dt * r
    spread_arr = np.array(spread)
    assert spread_arr[0] > 10.0
    assert spread_arr[-1] < 0.3  # gammas agree: the formation holds ...
    # ... also through the turn, where the inner craft slows (h < 1) and the outer one speeds up.
    assert np.max(spread_arr[len(spread_arr) // 2 :]) < 0.25
    # Positions match the formation geometry at the common gamma.
    g = float(np.mean(hints))
    for p, st in zip(paths, state, strict=True):
        assert np.linalg.norm(p.point(g) - np.array(st[:2])) < 0.5
