"""Turn a :class:`~marine_cas_env.scenarios.spec.Scenario` into simulation objects.

The builder draws the scenario's optional randomisation (start jitter, obstacle jitter) from
the generator it is given, so a seeded reset gives the same world every time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.comms import CommGraph
from marine_cas_env.core.obstacles import DynamicObstacleFleet, StaticObstacle
from marine_cas_env.core.sensor import Radar
from marine_cas_env.core.world import World
from marine_cas_env.guidance.path import Path, WaypointPath, formation_path
from marine_cas_env.scenarios.spec import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BuiltScenario:
    """Simulation objects of one scenario.

    Attributes:
        world: the world (not yet reset).
        nominal_path: p0(gamma).
        vessel_paths: p_i(gamma), one per craft, parameterised by the shared gamma.
        initial_eta: (N, 3) start poses.
        initial_nu: (N, 3) start body velocities.
    """

    world: World
    nominal_path: Path
    vessel_paths: tuple[Path, ...]
    initial_eta: FloatArray
    initial_nu: FloatArray


def build_paths(scenario: Scenario) -> tuple[Path, tuple[Path, ...]]:
    """The nominal path and each craft's formation path."""
    nominal = WaypointPath(np.array(scenario.path.waypoints, dtype=float), scenario.path.fillet_radius)
    paths = tuple(
        formation_path(nominal, v.along_offset, v.lateral_offset)
        if (v.along_offset or v.lateral_offset)
        else nominal
        for v in scenario.vessels
    )
    return nominal, paths


def build(
    scenario: Scenario, rng: np.random.Generator, paths: tuple[Path, tuple[Path, ...]] | None = None
) -> BuiltScenario:
    """Build the world and initial state of ``scenario``, drawing its jitter from ``rng``.

    Args:
        scenario: the mission.
        rng: generator for the scenario's randomisation (used only if a jitter is non-zero,
            but always advanced by the same amount so streams stay aligned).
        paths: pre-built paths (they do not depend on the seed) to save rebuilding.
    """
    nominal, vessel_paths = paths if paths is not None else build_paths(scenario)
    n = scenario.n_vessels
    start_noise = rng.standard_normal((n, 3))
    obstacle_noise = rng.standard_normal((len(scenario.dynamic_obstacles), 2))
    eta = np.zeros((n, 3))
    nu = np.zeros((n, 3))
    for i, (spec, path) in enumerate(zip(scenario.vessels, vessel_paths, strict=True)):
        s0 = spec.start_gamma
        eta[i, :2] = path.point(s0) + scenario.start_position_jitter * start_noise[i, :2]
        eta[i, 2] = float(path.heading(s0)) + scenario.start_heading_jitter * start_noise[i, 2]
        speed = scenario.mission_speed if spec.start_speed is None else spec.start_speed
        nu[i, 0] = speed * float(path.speed_factor(s0))
    eta[:, 2] = np.arctan2(np.sin(eta[:, 2]), np.cos(eta[:, 2]))
    statics = [
        StaticObstacle(k, np.array(o.vertices, dtype=float)) for k, o in enumerate(scenario.static_obstacles)
    ]
    poses = np.array(
        [
            [
                o.position[0] + scenario.obstacle_position_jitter * obstacle_noise[k, 0],
                o.position[1] + scenario.obstacle_position_jitter * obstacle_noise[k, 1],
                o.heading,
            ]
            for k, o in enumerate(scenario.dynamic_obstacles)
        ]
    ).reshape(-1, 3)
    fleet = DynamicObstacleFleet(
        poses, [o.radius for o in scenario.dynamic_obstacles], [o.legs for o in scenario.dynamic_obstacles]
    )
    world = World(
        vessel_params=[v.params for v in scenario.vessels],
        static_obstacles=statics,
        dynamic_obstacles=fleet,
        radar=Radar(scenario.radar),
        comms=CommGraph(scenario.comms, n),
        dt=scenario.decision_period,
        substeps=scenario.substeps,
    )
    if any(not math.isfinite(v) for v in eta.ravel()):
        raise ValueError(f"scenario {scenario.name!r}: start poses are not finite")
    return BuiltScenario(world, nominal, vessel_paths, eta, nu)
