"""Simulation core: obstacle motion, radar, communication, the world step and its collision tests."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.comms import Broadcast, CommGraph, CommsParams
from marine_cas_env.core.obstacles import DynamicObstacleFleet, ObstacleLeg, StaticObstacle
from marine_cas_env.core.sensor import Radar, RadarParams
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.core.world import World


def integrate_unicycle(pose, legs, t_end, dt=1e-3):
    x, y, th = pose
    t = 0.0
    for leg in legs:
        tau = min(leg.duration, t_end - t)
        for _ in range(int(round(tau / dt))):
            x += leg.speed * math.cos(th + 0.5 * leg.turn_rate * dt) * dt
            y += leg.speed * math.sin(th + 0.5 * leg.turn_rate * dt) * dt
            th += leg.turn_rate * dt
        t += tau
        if t >= t_end:
            break
    return x, y


def test_obstacle_legs_are_integrated_exactly() -> None:
    legs = (ObstacleLeg(20.0, 1.5, 0.05), ObstacleLeg(10.0, 2.0, 0.0), ObstacleLeg(math.inf, 1.0, -0.1))
    fleet = DynamicObstacleFleet([[10.0, -5.0, 0.3]], [5.0], [legs])
    for t in (0.0, 7.5, 20.0, 25.0, 42.0):
        state = fleet.states_at([t])[0, 0]
        ref = integrate_unicycle((10.0, -5.0, 0.3), legs, t)
        assert state[:2] == pytest.approx(ref, abs=2e-3), t
    assert fleet.states_at([25.0])[0, 0, 3] == 2.0  # speed of the active leg


def test_constant_turn_obstacle_stays_on_its_circle() -> None:
    v, w = 1.5723, 0.0312
    fleet = DynamicObstacleFleet([[0.0, 0.0, 0.0]], [5.0], [(ObstacleLeg(math.inf, v, w),)])
    pts = fleet.states_at(np.linspace(0, 300, 61))[:, 0, :2]
    centre = np.array([0.0, v / w])
    assert np.linalg.norm(pts - centre, axis=1) == pytest.approx(np.full(61, v / w), rel=1e-9)


def test_radar_noise_statistics_range_and_period() -> None:
    radar = Radar(RadarParams(max_range=100.0, noise_sigma=2.0, period=2.0))
    rng = np.random.default_rng(0)
    obstacles = np.array([[50.0, 0.0], [150.0, 0.0]])
    errors = []
    for k in range(4000):
        t = float(k)
        contacts = radar.scan(t, np.zeros((1, 2)), obstacles, np.array([5.0, 5.0]), rng)[0]
        if k % 2:
            assert contacts == []  # period 2 s: no scan at odd seconds
            continue
        assert [c.contact_id for c in contacts] == [0]  # the second is out of range
        errors.append(contacts[0].position - obstacles[0])
    errors = np.array(errors)
    assert errors.mean(axis=0) == pytest.approx([0.0, 0.0], abs=0.15)
    assert errors.std(axis=0) == pytest.approx([2.0, 2.0], rel=0.05)


def test_radar_detection_probability() -> None:
    radar = Radar(RadarParams(detection_probability=0.6))
    rng = np.random.default_rng(1)
    hits = sum(
        len(radar.scan(float(k), np.zeros((1, 2)), np.array([[10.0, 0.0]]), np.ones(1), rng)[0])
        for k in range(3000)
    )
    assert hits / 3000 == pytest.approx(0.6, abs=0.03)


def _msg(i: int, t: float) -> Broadcast:
    return Broadcast(
        sender=i, time=t, gamma=float(i), gamma_dot=1.0, position=(0.0, 0.0), heading=0.0, speed=1.0
    )


def test_comms_delay_and_topology() -> None:
    graph = CommGraph(CommsParams(topology="line", delay_steps=2), 3)
    rng = np.random.default_rng(0)
    graph.exchange([_msg(0, 0.0), _msg(1, 0.0), _msg(2, 0.0)], rng)
    graph.exchange([_msg(0, 1.0), _msg(1, 1.0), _msg(2, 1.0)], rng)
    assert graph.inbox[1] == {}  # nothing delivered before two steps
    graph.exchange([_msg(0, 2.0), _msg(1, 2.0), _msg(2, 2.0)], rng)
    assert set(graph.inbox[1]) == {0, 2} and graph.inbox[1][0].time == 0.0
    assert set(graph.inbox[0]) == {1}  # a line: 0 hears only 1


def test_comms_loss_rate() -> None:
    graph = CommGraph(CommsParams(loss_probability=0.25), 2)
    rng = np.random.default_rng(2)
    received = 0
    for k in range(4000):
        graph.inbox = [{}, {}]
        graph.exchange([_msg(0, k), _msg(1, k)], rng)
        received += len(graph.inbox[0]) + len(graph.inbox[1])
    assert received / 8000 == pytest.approx(0.75, abs=0.02)


def make_world(static=(), obstacles=None, n=1) -> World:
    fleet = obstacles or DynamicObstacleFleet(np.zeros((0, 3)), np.zeros(0), [])
    return World(
        [VesselParams()] * n,
        [StaticObstacle(k, v) for k, v in enumerate(static)],
        fleet,
        Radar(RadarParams()),
        CommGraph(CommsParams(), n),
    )


def test_world_detects_an_edge_contact_within_a_step() -> None:
    wall = np.array([[10.0, -50.0], [12.0, -50.0], [12.0, 50.0], [10.0, 50.0]])
    world = make_world(static=[wall])
    world.reset(np.array([[0.0, 0.0, 0.0]]), np.array([[3.0, 0.0, 0.0]]))
    hits = []
    for _ in range(5):
        rep = world.step(np.array([3.0]), np.array([0.0]))
        hits.append(bool(rep.collided_static[0]))
    # The bow disk (R = 1.2) reaches x = 10 when the centre is at 8.8 m: during the third step.
    assert hits == [False, False, True, True, True]


def test_world_detects_a_corner_graze_between_samples_of_steps() -> None:
    # A craft passing a square's corner diagonally offset by slightly less / more than its radius.
    square = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])
    for offset, expected in ((1.15, True), (1.25, False)):
        world = make_world(static=[square])
        y = 4.0 + offset  # passing above the top edge, heading east
        world.reset(np.array([[-10.0, y, 0.0]]), np.array([[1.5, 0.0, 0.0]]))
        collided = any(
            bool(world.step(np.array([1.5]), np.array([0.0])).collided_static[0]) for _ in range(20)
        )
        assert collided is expected


def test_world_vessel_vessel_and_obstacle_clearance() -> None:
    fleet = DynamicObstacleFleet([[30.0, 0.0, math.pi]], [5.0], [(ObstacleLeg(math.inf, 1.5),)])
    world = make_world(obstacles=fleet, n=2)
    world.reset(np.array([[0.0, 0.0, 0.0], [0.0, 10.0, 0.0]]), np.array([[1.5, 0.0, 0.0], [1.5, 0.0, 0.0]]))
    rep = world.step(np.array([1.5, 1.5]), np.array([0.0, 0.0]))
    # Head-on closing at 3 m/s from 30 m: after 1 s the gap is 27 - 6.2 m.
    assert rep.clearance_obstacle[0] == pytest.approx(27.0 - 6.2, abs=1e-6)
    assert rep.clearance_vessel[0] == pytest.approx(10.0 - 2.4, abs=1e-6)
    steps = 0
    while not world.step(np.array([1.5, 1.5]), np.array([0.0, 0.0])).collided_obstacle[0]:
        steps += 1
    assert steps + 2 == math.ceil((30 - 6.2) / 3.0)


def test_deactivated_craft_stops_and_no_longer_collides() -> None:
    world = make_world(n=2)
    world.reset(np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]]), np.zeros((2, 3)))
    world.deactivate(np.array([False, True]))
    rep = world.step(np.array([1.0, 1.0]), np.array([0.0, 0.0]))
    assert world.eta[1, 0] == 0.0 and math.isinf(rep.clearance_vessel[0])
