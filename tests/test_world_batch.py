"""The batched world step: a world stepped inside a batch is, bit for bit, the same world stepped alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

import marine_cas_env as mce
from marine_cas_env.core.comms import CommGraph, CommsParams
from marine_cas_env.core.obstacles import DynamicObstacleFleet, ObstacleLeg, StaticObstacle
from marine_cas_env.core.sensor import Radar, RadarParams
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.core.world import World
from marine_cas_env.core.world_batch import WorldBatch, step_worlds
from marine_cas_env.scenarios.random_gen import random_scenario
from marine_cas_env.scenarios.suites import random_200_params

REPORT_FIELDS = (
    "collided_obstacle",
    "collided_static",
    "collided_vessel",
    "clearance_obstacle",
    "clearance_static",
    "clearance_vessel",
    "distance_travelled",
    "nearest_obstacle",
    "nearest_static",
    "nearest_vessel",
)


def manoeuvring_world(dynamics: str = "kinematic") -> World:
    """Two craft, a multi-leg turning obstacle, a second obstacle and two islands, close together."""
    legs = (ObstacleLeg(4.0, 1.5, 0.0), ObstacleLeg(5.0, 2.0, 0.08), ObstacleLeg(math.inf, 1.0, -0.1))
    fleet = DynamicObstacleFleet(
        [[16.0, 0.5, math.pi], [-20.0, 25.0, -1.2]], [5.0, 3.0], [legs, (ObstacleLeg(math.inf, 1.2),)]
    )
    islands = [
        StaticObstacle(0, [[10.0, 8.0], [18.0, 8.0], [18.0, 14.0], [10.0, 14.0]]),
        StaticObstacle(1, [[-5.0, -12.0], [3.0, -9.0], [0.0, -16.0]]),
    ]
    params = [VesselParams(dynamics=dynamics), VesselParams(dynamics=dynamics, radius=2.0)]
    world = World(params, islands, fleet, Radar(RadarParams()), CommGraph(CommsParams(), 2))
    world.reset(np.array([[0.0, 0.0, 0.0], [0.0, 6.0, 0.2]]), np.array([[1.0, 0.0, 0.0], [1.2, 0.0, 0.0]]))
    return world


def env_worlds(seed: int) -> list[World]:
    """Worlds of several scenarios (islands, Imazu traffic, random teams of 1-6 craft, the Otter)."""
    scenarios = [
        ("paper_fig1", {}),
        ("paper_fig7", {}),
        ("imazu_07", {}),
        ("paper_fig1", {"dynamics": "otter"}),
        *((random_scenario(41000 + k, random_200_params(k)), {}) for k in range(6)),
    ]
    worlds = []
    for k, (scenario, config) in enumerate(scenarios):
        env = mce.parallel_env(scenario, **config)
        env.reset(seed=seed + k)
        worlds.append(env.world)
    return worlds + [manoeuvring_world(), manoeuvring_world("otter")]


def references(world: World, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    u = world.max_speed * rng.uniform(0.2, 1.1, world.n)
    r = world.max_yaw_rate * rng.uniform(-1.2, 1.2, world.n)
    return u, r


def assert_same_report(a, b, where: str) -> None:
    for field in REPORT_FIELDS:
        x, y = getattr(a, field), getattr(b, field)
        assert np.array_equal(x, y), f"{where}: {field} differs: {x} vs {y}"


def assert_same_state(a: World, b: World, where: str) -> None:
    assert a.time == b.time, where
    assert np.array_equal(a.eta, b.eta), f"{where}: eta"
    assert np.array_equal(a.nu, b.nu), f"{where}: nu"
    for x, y in zip(a._internal, b._internal, strict=True):
        assert np.array_equal(x, y), f"{where}: actuator state"
    assert np.array_equal(a.obstacle_states(), b.obstacle_states()), f"{where}: obstacles"


def test_a_batch_of_mixed_worlds_steps_each_world_as_it_steps_alone() -> None:
    batched, alone = env_worlds(5), env_worlds(5)
    rng = np.random.default_rng(3)
    cache: dict = {}
    hits = {"obstacle": 0, "static": 0, "vessel": 0}
    for step in range(60):
        refs = [references(w, rng) for w in batched]
        if step == 20:  # craft that are gone stop and no longer collide
            for w in (batched[4], alone[4], batched[-1], alone[-1]):
                w.deactivate(np.arange(w.n) == 0)
        reports = step_worlds(batched, [u for u, _ in refs], [r for _, r in refs], cache)
        for b, (w, (u, r)) in enumerate(zip(alone, refs, strict=True)):
            lone = w.step(u, r)
            assert_same_report(reports[b], lone, f"world {b}, step {step}")
            assert_same_state(batched[b], w, f"world {b}, step {step}")
            hits["obstacle"] += int(lone.collided_obstacle.any())
            hits["static"] += int(lone.collided_static.any())
            hits["vessel"] += int(lone.collided_vessel.any())
    assert len(cache) == 1  # one (dt, substeps) group, laid out once
    # The manoeuvring worlds are built to make every kind of contact happen.
    assert all(v > 0 for v in hits.values()), hits


def test_the_nearest_ids_are_the_world_local_ones() -> None:
    worlds = [manoeuvring_world(), manoeuvring_world()]
    reports = WorldBatch(worlds).step([np.ones(2), np.ones(2)], [np.zeros(2), np.zeros(2)])
    for report in reports:
        assert set(report.nearest_obstacle.tolist()) <= {0, 1}
        assert set(report.nearest_vessel.tolist()) == {0, 1}
        assert set(report.nearest_static.tolist()) <= {-1, 0, 1}


def test_worlds_with_other_decision_periods_are_stepped_in_their_own_group() -> None:
    a = manoeuvring_world()
    b = World(
        [VesselParams()], [], DynamicObstacleFleet(np.zeros((0, 3)), [], []), Radar(RadarParams()),
        CommGraph(CommsParams(), 1), dt=0.5, substeps=5,
    )
    b.reset(np.zeros((1, 3)), np.zeros((1, 3)))
    reports = step_worlds([a, b], [np.ones(2), np.ones(1)], [np.zeros(2), np.zeros(1)])
    assert a.time == 1.0 and b.time == 0.5
    assert reports[1].clearance_obstacle.tolist() == [math.inf]
    with pytest.raises(ValueError, match="share dt and substeps"):
        WorldBatch([a, b])
    with pytest.raises(ValueError, match="at least one world"):
        WorldBatch([])
