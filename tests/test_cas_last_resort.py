"""The last resort of ``cas`` (docs/cas_additions.md, "Last resort"): the escape never steers into
a known polygon, and imminent contact with a teammate is acted on by the craft that gives way.

Scenes are built here, outside every suite.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.cas_emergency import EmergencyEscape
from baselines.cas_team_guard import teammate_contacts
from baselines.velocity_obstacle import VOParams, arc_polygon_time, polygon_time_to_collision
from marine_cas_env import parallel_env
from marine_cas_env.core.comms import Broadcast
from marine_cas_env.scenarios.spec import PathSpec, Scenario, VesselSpec
from marine_cas_env.tracking.base import TrackEstimate
from tests.helpers import unit_mission

WALL = {0: np.array([[6.0, -60.0], [60.0, -60.0], [60.0, 60.0], [6.0, 60.0]])}
"""A coast 6 m ahead of a craft at the origin heading east (+x), along the whole path."""




def _boxed_in_tracks() -> list[TrackEstimate]:
    """Five vessels closing on the craft from astern and both beams: no velocity is free."""

    def track(i: int, x: float, y: float, vx: float, vy: float) -> TrackEstimate:
        return TrackEstimate(i, 0.0, np.array([x, y]), np.array([vx, vy]), np.eye(2) * 0.01, 2.0)

    return [
        track(0, -25, 0, 2.5, 0),
        track(1, 0, 25, 0, -1.5),
        track(2, 0, -25, 0, 1.5),
        track(3, -20, 20, 1.5, -1.5),
        track(4, -20, -20, 1.5, 1.5),
    ]


def test_escape_never_steers_into_a_known_polygon() -> None:
    """Boxed in by vessels with a coast ahead, no velocity is free: the least-bad choice of the
    plain fallback heads into the coast; with the hard constraint the escape stops instead."""
    mission = unit_mission()
    own = np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])
    vessel = mission.vessel

    soft = EmergencyEscape(mission, horizon=24.0)
    soft.command(own, 0.0, _boxed_in_tracks(), {}, WALL)
    v_soft = soft._vo.last_decision.chosen_velocity
    hard = EmergencyEscape(mission, horizon=24.0, static_hard_horizon=12.0)
    u, _ = hard.command(own, 0.0, _boxed_in_tracks(), {}, WALL)
    v_hard = hard._vo.last_decision.chosen_velocity

    verts = WALL[0] - own[:2]
    edges = (verts, np.roll(verts, -1, axis=0))
    tau_soft = polygon_time_to_collision(v_soft[None], verts, *edges, vessel.radius)[0]
    assert tau_soft < 15.0  # the fallback without the constraint heads into the coast (R_vh)
    assert u == 0.0 and np.allclose(v_hard, 0.0)  # stops rather than enter


def test_hard_constraint_keeps_free_velocities_that_stay_clear() -> None:
    """With room to turn (the coast 20 m ahead, a turn radius of 8.6 m) and no vessels, the
    escape still moves, turned away from the coast (6 m ahead it could only stop)."""
    mission = unit_mission()
    own = np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])
    esc = EmergencyEscape(mission, horizon=24.0, static_hard_horizon=12.0)
    u, _ = esc.command(own, 0.0, [], {}, {0: WALL[0] + [14.0, 0.0]})
    assert u > 0.0
    v = esc._vo.last_decision.chosen_velocity
    assert v[0] < 0.5 * math.hypot(*v)  # turned away from the coast


def test_arc_time_sees_what_the_chord_misses() -> None:
    """A 90 deg port turn at 1.8 m/s and 10 deg/s bulges about 3 m to starboard of its chord: a
    polygon just to starboard of the chord is entered on the arc."""
    r_max = math.radians(10.0)
    rho = 1.8 / r_max
    # Chord of the turn from heading 0 to pi/2: from (0, 0) to (rho, rho); the arc passes
    # through (rho sin 45, rho (1 - cos 45)) ~ (7.3, 3.0). A small box 1.5 m to starboard of the
    # chord's midpoint, on the arc side.
    mid = np.array([0.5 * rho, 0.5 * rho])
    normal = np.array([math.sqrt(0.5), -math.sqrt(0.5)])
    c = mid + 2.7 * normal
    box = np.array([c + [-0.3, -0.3], c + [0.3, -0.3], c + [0.3, 0.3], c + [-0.3, 0.3]])
    edges = (box, np.roll(box, -1, axis=0))
    offsets = np.array([0.5 * math.pi])
    v_after = np.array([[0.0, 1.8]])
    on_arc = arc_polygon_time(0.0, 1.8, r_max, offsets, v_after, box, *edges, 0.5)[0]
    chord_velocity = np.array([[rho, rho]]) / (0.5 * math.pi / r_max)
    on_chord = polygon_time_to_collision(chord_velocity, box, *edges, 0.5)[0]
    assert on_arc < 0.5 * math.pi / r_max
    assert on_chord > 0.5 * math.pi / r_max


def test_bad_hard_horizon_is_rejected() -> None:
    with pytest.raises(ValueError, match="static_hard_horizon"):
        VOParams(static_hard_horizon=30.0)
    with pytest.raises(ValueError, match="static_hard_horizon"):
        VOParams(static_hard_horizon=-1.0)


def _msg(sender: int, x: float, y: float, heading: float, speed: float) -> Broadcast:
    return Broadcast(sender, 0.0, 0.0, speed, (x, y), heading, speed)


def test_teammate_guard_acts_for_the_craft_that_gives_way() -> None:
    """A teammate crossing from starboard 12 m ahead: the own craft (it sees the mate to
    starboard) gives way and stops; the mate (stand-on) holds its course until contact is
    within half the horizon. A stopped teammate ahead of a stand-on craft is gone round."""
    own = np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])
    mate = _msg(1, 9.0, -9.0, 0.5 * math.pi, 1.5)  # to starboard, heading north: meets in ~4 s
    contacts = teammate_contacts(own, 0, 1.5, 0.0, {"asc_1": mate}, 1.2, 6.0, 3.0)
    assert [c.agent for c in contacts] == ["asc_1"]
    assert not contacts[0].go_round  # it stops
    # The same geometry seen from the mate: the own craft is on its port side, it stands on.
    mate_state = np.array([9.0, -9.0, 0.5 * math.pi, 1.5, 0.0, 0.0])
    back = _msg(0, 0.0, 0.0, 0.0, 1.5)
    assert teammate_contacts(mate_state, 1, 1.5, 0.0, {"asc_0": back}, 1.2, 6.0, 3.0) == []
    # Far apart, or opening: nothing.
    far = _msg(1, 90.0, -90.0, 0.5 * math.pi, 1.5)
    assert teammate_contacts(own, 0, 1.5, 0.0, {"asc_1": far}, 1.2, 6.0, 3.0) == []
    behind = _msg(1, -8.0, 0.0, math.pi, 1.5)
    assert teammate_contacts(own, 0, 1.5, 0.0, {"asc_1": behind}, 1.2, 6.0, 3.0) == []
    # A stopped craft about to start towards a teammate that is stopped 7 m ahead: the surge
    # about to be commanded counts. Head-on, both give way: the higher index goes round.
    still = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    ahead = _msg(1, 7.0, 0.0, math.pi, 0.0)
    assert teammate_contacts(still, 0, 0.0, 0.0, {"asc_1": ahead}, 1.2, 6.0, 3.0) == []
    (low,) = teammate_contacts(still, 0, 1.8, 0.0, {"asc_1": ahead}, 1.2, 6.0, 3.0)
    (high,) = teammate_contacts(still, 2, 1.8, 0.0, {"asc_1": ahead}, 1.2, 6.0, 3.0)
    assert not low.go_round and high.go_round
    assert abs(high.bearing) < 1e-9  # dead ahead: the higher index turns away to starboard


def test_two_teammates_head_on_both_under_cas_do_not_touch() -> None:
    """Two craft of one team on lanes 4 m apart, one turned round 30 m ahead of the other:
    head-on, both under ``cas``. The guard stops them before contact (it is engaged), they do
    not touch and keep more than ``2 R_vh + 3 m`` apart."""
    from baselines import make_policy

    team = (VesselSpec(lateral_offset=2.0), VesselSpec(lateral_offset=-2.0))
    sc = Scenario(
        name="teammates_head_on",
        description="teammates head-on",
        path=PathSpec(waypoints=((0.0, 0.0), (300.0, 0.0))),
        vessels=team,
        max_steps=120,
    )
    env = parallel_env(sc)
    policy = make_policy("cas", env)
    obs, infos = env.reset(seed=3)
    policy.reset(3)
    world = env.world
    world.eta[0, :3] = (20.0, 0.0, 0.0)
    world.eta[1, :3] = (50.0, 2.0, math.pi)
    min_sep, engaged = math.inf, False
    while env.agents:
        actions = policy.act(obs, infos)
        engaged |= any(policy.controller(a)._team_stop for a in env.agents)
        obs, _, _, _, infos = env.step(actions)
        if len(env.agents) == 2:
            min_sep = min(min_sep, float(np.hypot(*(world.eta[0, :2] - world.eta[1, :2]))))
    m = env.metrics.summary()
    assert m["collisions"] == 0, m["contacts"]
    assert engaged
    assert min_sep > 2 * 1.2 + 3.0


def test_degenerate_field_is_a_failed_plan_not_a_crash(monkeypatch: pytest.MonkeyPatch) -> None:
    """A degenerate panel system (``RuntimeError`` of the harmonic field, met once in a
    development run) gives a failed local plan, so the CAS falls back instead of ending the
    episode with an exception."""
    from marine_cas_env.cas import local_planner

    def degenerate(*args: object, **kwargs: object) -> None:
        raise RuntimeError("panel system is degenerate (sum L_j x_1j <= 0)")

    monkeypatch.setattr(local_planner, "HarmonicField", degenerate)
    path = np.array([[0.0, 0.0], [200.0, 0.0]])
    box = np.array([[40.0, -10.0], [60.0, -10.0], [60.0, 10.0], [40.0, 10.0]])
    plan = local_planner.plan_local_path((0.0, 0.0), 0.0, path, np.array([0.0, 200.0]), 100.0, [box])
    assert plan.fallback and not plan.reached
    assert "degenerate" in plan.reason
