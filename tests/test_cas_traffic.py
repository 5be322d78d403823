"""End to end, seeded: the ``cas`` additions beyond the paper (docs/cas_additions.md) in traffic.

Each scenario is built here, outside every suite, so it is not a tuning target.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines import make_policy
from baselines.cas import PAPER_SWITCHES_OFF, CASParams, CASPolicy
from marine_cas_env import parallel_env
from marine_cas_env.cas.plan_check import rejoin_heading_error, tangential_rejoin
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.scenarios.spec import DynamicObstacleSpec, PathSpec, Scenario, VesselSpec


def _vessel(x: float, y: float, heading: float, speed: float, radius: float = 4.0) -> DynamicObstacleSpec:
    return DynamicObstacleSpec(
        position=(x, y), heading=heading, radius=radius, legs=(ObstacleLeg(math.inf, speed),)
    )


def _scenario(name: str, length: float, vessels: tuple[VesselSpec, ...], traffic, max_steps: int) -> Scenario:
    return Scenario(
        name=name,
        description=name,
        path=PathSpec(waypoints=((0.0, 0.0), (length, 0.0))),
        vessels=vessels,
        dynamic_obstacles=tuple(traffic),
        max_steps=max_steps,
    )


def _run(scenario: Scenario, policy_name: str = "cas", seed: int = 3):
    env = parallel_env(scenario)
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    handled: dict[str, set[int]] = {}
    while env.agents:
        actions = policy.act(obs, infos)
        for a in env.agents:
            ctrl = policy.controller(a)
            if ctrl is not None and hasattr(ctrl, "supervisor"):
                # Tracks a maneuver avoids: the supervisor's, and those a re-plan covered with a
                # virtual obstacle after checking the new path against every track.
                handled.setdefault(a, set()).update(ctrl.supervisor.handled_tracks)
                if ctrl.maneuver is not None:
                    handled[a].update(ctrl.maneuver.covered)
        obs, _, _, _, infos = env.step(actions)
    return env, policy, env.metrics.summary(), handled


def test_team_of_two_overtakes_a_slower_vessel_on_its_course() -> None:
    """A 0.75 m/s vessel ahead on the team's course: the team passes it (COLREG 13) and finishes,
    instead of waiting behind it."""
    team = (VesselSpec(lateral_offset=6.0), VesselSpec(lateral_offset=-6.0))
    sc = _scenario("overtake", 500.0, team, [_vessel(60.0, 0.0, 0.0, 0.75)], max_steps=700)
    env, policy, m, _ = _run(sc)
    assert m["collisions"] == 0, m["contacts"]
    assert m["mission_completed"]
    # The team really passed the vessel (it is behind both craft at the end) and did not dawdle:
    # the nominal time is 333 s, the slow vessel would need 587 s for the same stretch.
    vessel_x = env.world.obstacle_states()[0, 0]
    assert vessel_x < 500.0 - 20.0
    assert m["completion_time_s"] < 500.0
    assert sum(s["n_replans"] for s in policy.summary().values()) >= 1


def test_crossing_vessel_arriving_during_a_replan_is_avoided() -> None:
    """A head-on vessel makes the craft re-plan; while it follows the local path a vessel
    crossing from starboard arrives. Both are handled, no contact."""
    traffic = [
        _vessel(330.0, 0.0, math.pi, 1.5),  # head-on: the craft re-plans to starboard from t ~ 45 s
        # From the south, through the point (150, -35) of that local path at t ~ 105 s.
        _vessel(150.0, -192.5, 0.5 * math.pi, 1.5),
    ]
    sc = _scenario("crossing_during_replan", 450.0, (VesselSpec(),), traffic, max_steps=600)
    _, _, m, handled = _run(sc)
    assert m["collisions"] == 0, m["contacts"]
    assert m["mission_completed"]
    assert {0, 1} <= handled["asc_0"]  # both vessels were the subject of a maneuver
    assert m["min_separation_obstacle_m"] > 0.0


def test_three_vessels_converging_at_once() -> None:
    """Head-on, crossing from starboard and crossing from port, all at the same point and time."""
    traffic = [
        _vessel(600.0, 0.0, math.pi, 1.5),
        _vessel(300.0, -300.0, 0.5 * math.pi, 1.5),
        _vessel(300.0, 300.0, -0.5 * math.pi, 1.5),
    ]
    sc = _scenario("three_converging", 600.0, (VesselSpec(),), traffic, max_steps=800)
    _, _, m, handled = _run(sc)
    assert m["collisions"] == 0, m["contacts"]
    assert m["mission_completed"]
    assert len(handled["asc_0"]) >= 2


def _join_angles(
    scenario: str | Scenario, params: CASParams, seed: int = 0
) -> tuple[list[float], dict, list[float]]:
    """Lead-in angles of every re-planned path (deg) and the craft's heading error to the mission
    path while back on it (deg, within 5 m of the path in MISSION)."""
    env = parallel_env(scenario)
    policy = CASPolicy(params, env=env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    seen: dict[int, float] = {}
    errors: list[float] = []
    while env.agents:
        actions = policy.act(obs, infos)
        for a in env.agents:
            c = policy.controller(a)
            m = c.maneuver
            if m is not None and m.kind == "replan" and id(m) not in seen:
                seen[id(m)] = math.degrees(
                    rejoin_heading_error(m.local_path.points[:-1], c.mission.path, m.rejoin_gamma)
                )
            own = np.asarray(infos[a]["own_state"], dtype=float)
            pr = c.mission.path.project(own[:2])
            if c.supervisor.state.value == "mission" and pr.distance < 5.0:
                tx, ty = np.asarray(c.mission.path.tangent(pr.s), dtype=float).reshape(2)
                d = own[2] - math.atan2(ty, tx)
                errors.append(abs(math.degrees(math.atan2(math.sin(d), math.cos(d)))))
        obs, _, _, _, infos = env.step(actions)
    return list(seen.values()), env.metrics.summary(), errors


@pytest.mark.parametrize("scenario", ["paper_fig6", "paper_fig7"])
def test_rejoin_is_tangential_without_turn_back(scenario: str) -> None:
    angles, m, errors = _join_angles(scenario, CASParams())
    assert m["collisions"] == 0 and m["mission_completed"]
    assert angles and max(angles) <= 30.0 + 1e-6, angles  # the lead-in joins at <= 30 deg
    assert max(errors) < 60.0  # no turn-back once on the path again
    # The paper's streamline enters the goal sink from the side: the craft swings further off.
    _, _, paper_errors = _join_angles(scenario, CASParams(**PAPER_SWITCHES_OFF))
    assert max(paper_errors) > max(errors) + 20.0


def test_tangential_rejoin_geometry() -> None:
    """Analytical: a streamline that comes back to a straight path from the side at 90 deg is cut
    where it is within the join distance and joined at atan(d / L) <= 30 deg."""
    path = SampledPath(np.array([[0.0, 0.0], [200.0, 0.0]]))
    # Out to y = 20, along, then straight down onto the path at x = 100 (a 90 deg arrival).
    stream = np.array([[0.0, 0.0], [20.0, 20.0], [90.0, 20.0], [100.0, 10.0], [100.0, 3.0], [100.0, 0.0]])
    pts, g = tangential_rejoin(stream, path, 50.0, 100.0, 4.0, math.radians(30.0), 8.0)
    # Cut at (100, 3) (3 m off the path), lead-in to x = 100 + 3 / tan 30 deg = 105.2 ... but at
    # least 8 m: to (108, 0), then 8 m along the path.
    assert np.allclose(pts[-3], [100.0, 3.0])
    assert np.allclose(pts[-2], [108.0, 0.0]) and np.allclose(pts[-1], [116.0, 0.0])
    assert g == pytest.approx(116.0)
    lead = pts[-2] - pts[-3]
    assert math.degrees(math.atan2(-lead[1], lead[0])) <= 30.0
    assert rejoin_heading_error(pts, path, g) == pytest.approx(0.0, abs=1e-9)
    # An obstacle over the lead-in: that cut is refused, the whole streamline is kept.
    block = np.array([[101.0, -2.0], [107.0, -2.0], [107.0, 2.0], [101.0, 2.0]])
    pts2, g2 = tangential_rejoin(stream, path, 50.0, 100.0, 4.0, math.radians(30.0), 8.0, obstacles=[block])
    assert np.allclose(pts2[: len(stream)], stream) and g2 == pytest.approx(108.0)


def test_bad_cas_params_are_rejected() -> None:
    with pytest.raises(ValueError, match="rejoin_max_angle"):
        CASParams(rejoin_max_angle=math.radians(95.0))
    with pytest.raises(ValueError, match="emergency_horizon"):
        CASParams(emergency_horizon=0.0)
    with pytest.raises(ValueError, match="replan_iterations"):
        CASParams(replan_iterations=-1)


def test_cas_without_switches_resolves_and_rejects_unknown_names() -> None:
    from baselines.cas import cas_without
    from training.evaluate import check_policy_spec, resolve_policy

    check_policy_spec("cas_without:emergency")
    env = parallel_env("paper_fig6")
    policy = resolve_policy("cas_without:emergency,overtake", env)
    assert policy.params.emergency is False and policy.params.overtake is False
    assert policy.params.plan_validation is True
    with pytest.raises(ValueError, match="plan_validation"):
        cas_without("warp_drive", env)
    with pytest.raises(ValueError, match="switches"):
        cas_without("", env)
    # cas_paper has every addition off.
    paper = make_policy("cas_paper", env)
    paper_params = paper.params
    assert all(getattr(paper_params, k) == v for k, v in PAPER_SWITCHES_OFF.items())


def test_single_craft_passes_a_slower_vessel_in_one_lane() -> None:
    """A 1.0 m/s vessel 150 m ahead on the course of a 1.5 m/s craft: the craft passes it in an
    overtaking lane (COLREG 13), without weaving from side to side, and finishes in time."""
    sc = _scenario("overtake_one", 900.0, (VesselSpec(),), [_vessel(150.0, 0.0, 0.0, 1.0, radius=3.0)], max_steps=900)
    env = parallel_env(sc)
    policy = make_policy("cas", env)
    obs, infos = env.reset(seed=5)
    policy.reset(5)
    lanes, sides = 0, set()
    while env.agents:
        actions = policy.act(obs, infos)
        ctrl = policy.controller("asc_0")
        if ctrl.maneuver is not None and ctrl.maneuver.lane_track is not None:
            lanes += 1
        y = float(infos["asc_0"]["own_state"][1])
        if abs(y) > 8.0:
            sides.add(math.copysign(1.0, y))
        obs, _, _, _, infos = env.step(actions)
    m = env.metrics.summary()
    assert m["collisions"] == 0, m["contacts"]
    assert m["mission_completed"]
    assert lanes > 0
    assert len(sides) == 1  # one side only
    assert m["completion_time_s"] < 1.2 * 900.0 / 1.5
    assert env.world.obstacle_states()[0, 0] < 900.0 - 20.0  # really passed


def test_replan_keeps_clear_of_a_teammate_it_does_not_yield_to() -> None:
    """``team_replan``: a new local path is checked against every teammate, not only those the
    craft yields to (none here). A head-on vessel on the craft's path and a teammate crossing
    where the re-plan passes it: the re-plan gives the teammate a virtual obstacle and the path
    keeps clear of its predicted track; without the switch the teammate is not looked at."""
    import numpy as np

    from baselines.cas import cas_without
    from marine_cas_env.cas.prediction import OwnPlan
    from marine_cas_env.tracking.base import TrackEstimate

    def build(policy):
        env = parallel_env(_scenario("unit", 400.0, (VesselSpec(),), [], max_steps=10))
        obs, infos = env.reset(seed=1)
        policy = policy(env)
        policy.reset(1)
        policy.act(obs, infos)
        ctrl = policy.controller("asc_0")
        own = np.asarray(infos["asc_0"]["own_state"], dtype=float)
        vessel = TrackEstimate(7, 0.0, own[:2] + np.array([150.0, 0.0]), np.array([-1.5, 0.0]), np.eye(2), 3.0)
        # A teammate 90 m to starboard, heading north: it crosses the starboard side of the vessel
        # (where the re-plan passes it) about 60 s from now.
        mate = TrackEstimate(
            1_000_001, 0.0, own[:2] + np.array([66.0, -90.0]), np.array([0.0, 1.0]), np.zeros((2, 2)), 1.0
        )
        ctrl._tracks_now = [vessel]
        ctrl._all_mates_now = [mate]
        ctrl._mates_now = []
        ctrl._rate_now = 1.5
        plan = OwnPlan(ctrl.mission.path, 0.0, 1.5)
        preds, _ = ctrl._predict(plan, 0.0, 1.5, [vessel], [])
        ctrl.last_predictions = preds
        pred = next(p for p in preds if p.collision)
        ctrl._build(ctrl.supervisor.switch(0.0, "replan", "test", pred), 0.0, 0.0, own)
        m = ctrl.maneuver
        check = OwnPlan(m.local_path, 0.0, 1.5)
        _, team = ctrl._predict(check, 0.0, 1.5, [], [mate], statics=False)
        return m, team[0]

    m, team = build(lambda env: make_policy("cas", env))
    assert 1_000_001 in m.covered
    assert not team.collision
    m_off, _ = build(lambda env: cas_without("team_replan", env))
    assert 1_000_001 not in m_off.covered
