"""Stalls of ``cas`` teams (docs/cas_additions.md, "Stalls: waiting for teammates"), seeded.

Scenes are built here, outside every suite.
"""

from __future__ import annotations

import math

import numpy as np

from baselines import make_policy
from baselines.cas import CASParams, CASPolicy
from marine_cas_env import parallel_env
from marine_cas_env.cas.speed_correction import SpeedCorrection
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.scenarios.spec import DynamicObstacleSpec, PathSpec, Scenario, VesselSpec
from marine_cas_env.tracking.base import TrackEstimate


def _column(traffic: tuple[DynamicObstacleSpec, ...], max_steps: int) -> Scenario:
    """Three craft in a column (20 m apart along one path), 600 m east."""
    team = (VesselSpec(along_offset=20.0), VesselSpec(), VesselSpec(along_offset=-20.0))
    return Scenario(
        name="column",
        description="column",
        path=PathSpec(waypoints=((0.0, 0.0), (600.0, 0.0))),
        vessels=team,
        dynamic_obstacles=traffic,
        max_steps=max_steps,
    )


def _run(scenario: Scenario, policy, seed: int = 2):
    env = parallel_env(scenario)
    policy = policy(env) if callable(policy) else make_policy(policy, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    return env.metrics.summary()


def test_column_of_craft_does_not_crawl_behind_its_leader() -> None:
    """A column of three craft crossed by a vessel: the craft re-plan, then follow each other
    again. Each one predicts the craft ahead at its broadcast speed; with ``team_follow`` the
    craft behind does not yield to the one ahead (the coordination keeps their spacing) and the
    column finishes near its nominal time (600 m / 1.5 m/s = 400 s; 478 s here, 589 s without
    the switch)."""
    crossing = DynamicObstacleSpec(
        position=(160.0, -150.0), heading=0.5 * math.pi, radius=4.0, legs=(ObstacleLeg(math.inf, 1.4),)
    )
    m = _run(_column((crossing,), 900), "cas")
    assert m["collisions"] == 0, m["contacts"]
    assert m["mission_completed"]
    assert m["completion_time_s"] < 1.35 * 400.0


def test_teammate_yield_is_a_bounded_wait() -> None:
    """A teammate yield that holds the craft stopped is dropped after ``yield_max_wait`` seconds,
    and no yield to the same teammate starts again for ``yield_skip_time``; without the switch
    the craft keeps waiting."""

    def controller(params: CASParams):
        env = parallel_env(_column((), 10))
        obs, infos = env.reset(seed=1)
        policy = CASPolicy(params, env=env)
        policy.reset(1)
        policy.act(obs, infos)
        return policy.controller("asc_1")

    for limit in (True, False):
        ctrl = controller(CASParams(yield_wait_limit=limit))
        own = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        # A teammate 15 m to starboard, crossing ahead and still: the yield's rate is 0.
        mate = TrackEstimate(1_000_002, 0.0, np.array([12.0, -9.0]), np.array([0.0, 0.3]), np.zeros((2, 2)), 1.2)
        ctrl.team_yield = SpeedCorrection.stop(0.0, 0.0, 1e9, ctrl.mission.vessel.max_speed)
        ctrl._yield_to = mate.track_id
        waited = 0
        for k in range(40):
            ctrl._update_team_yield(float(k), 0.0, [], [mate], own[:2], own)
            if ctrl.team_yield is None:
                break
            waited += 1
        if limit:
            assert 19 <= waited <= 22, waited
            assert ctrl._yield_skip[mate.track_id] > waited + 25.0
        else:
            assert ctrl.team_yield is not None and waited == 40
