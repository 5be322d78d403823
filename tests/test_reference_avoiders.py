"""The reference avoiders of the benchmark: the velocity-obstacle avoider and the naive APF.

What is asserted is what holds and matters: valid actions on the paper scenarios, one
decentralised controller per craft, the VO avoider clearing a head-on vessel (to starboard)
that path following hits and rejoining its path, the naive APF skirting a square whose corner
faces it and getting trapped in front of one whose face is square to the path (the local
minimum the harmonic field of the paper avoids). ``paper_fig6`` is run for both and its metrics
printed (``pytest -s``); only the VO avoider's success there is asserted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import marine_cas_env
from baselines.base import Policy
from baselines.path_following import make_path_following
from baselines.potential_field_naive import APFParams, NaiveAPFController, make_naive_apf
from baselines.velocity_obstacle import (
    VelocityObstacleController,
    VOParams,
    capsule_time_to_collision,
    disc_time_to_collision,
    make_velocity_obstacle,
    polygon_time_to_collision,
)
from marine_cas_env.core.geometry import point_segment_distance
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.env.info import info_view
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

FACTORIES: dict[str, Callable[..., Policy]] = {
    "velocity_obstacle": make_velocity_obstacle,
    "naive_apf": make_naive_apf,
}
CONTROLLERS = {"velocity_obstacle": VelocityObstacleController, "naive_apf": NaiveAPFController}


def head_on_scenario() -> Scenario:
    """One craft east along y = 0 from the origin; a vessel at (300, 0) heading west at 1.5 m/s."""
    return Scenario(
        name="test_head_on",
        description="A single head-on vessel on a straight path.",
        path=PathSpec(waypoints=((0.0, 0.0), (400.0, 0.0))),
        vessels=(VesselSpec(),),
        dynamic_obstacles=(
            DynamicObstacleSpec(
                position=(300.0, 0.0),
                heading=math.pi,
                radius=5.0,
                legs=(ObstacleLeg(duration=math.inf, speed=1.5),),
            ),
        ),
        max_steps=500,
    )


def square_scenario(rotated: bool) -> Scenario:
    """One craft east along y = 0; a 20 m square on the path near x = 200.

    ``rotated``: the square turned 45 deg (a corner towards the craft), centred 3 m to port of
    the path; otherwise axis-aligned, its west face square to the path across y in [-10, 10].
    """
    if rotated:
        cx, cy, h = 200.0, 3.0, 10.0 * math.sqrt(2.0)
        vertices = ((cx - h, cy), (cx, cy - h), (cx + h, cy), (cx, cy + h))
    else:
        vertices = ((190.0, -10.0), (210.0, -10.0), (210.0, 10.0), (190.0, 10.0))
    return Scenario(
        name="test_square",
        description="A single square obstacle on a straight path.",
        path=PathSpec(waypoints=((0.0, 0.0), (400.0, 0.0))),
        vessels=(VesselSpec(),),
        static_obstacles=(StaticObstacleSpec(vertices=vertices, name="square"),),
        max_steps=500,
    )


def run_episode(
    scenario: str | Scenario,
    factory: Callable[..., Policy],
    seed: int = 0,
    max_steps: int | None = None,
    **config: Any,
) -> tuple[dict[str, Any], dict[str, list[dict[str, Any]]]]:
    """Run one episode; return the metrics summary and each agent's infos, step by step."""
    env = marine_cas_env.parallel_env(scenario, **config)
    obs, infos = env.reset(seed=seed)
    policy = factory(env)
    policy.reset(seed)
    history: dict[str, list[dict[str, Any]]] = {a: [infos[a]] for a in env.agents}
    steps = 0
    while env.agents and (max_steps is None or steps < max_steps):
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        for a, info in infos.items():
            history[a].append(info)
        steps += 1
    return env.metrics.summary(), history


# ---------------------------------------------------------------------- the geometry kernels
def test_disc_time_to_collision_matches_the_closed_form() -> None:
    # A point at the origin moving +x at 2 m/s towards a disk of radius 1 at (10, 0): 4.5 s.
    p = np.array([[10.0, 0.0], [10.0, 5.0], [0.5, 0.0]])
    w = np.array([[2.0, 0.0]])[:, None, :]
    tau = disc_time_to_collision(p[None], w, np.array([1.0, 1.0, 1.0]))
    assert tau[0, 0] == pytest.approx(4.5)
    assert math.isinf(tau[0, 1])  # misses
    assert tau[0, 2] == 0.0  # inside and closing
    opening = disc_time_to_collision(p[None], -w, np.array([1.0, 1.0, 1.0]))
    assert math.isinf(opening[0, 2])  # inside but opening: free to back out


def test_capsule_and_polygon_times_to_collision_agree() -> None:
    # A wall x = 10, y in [-5, 5], inflated by 1 m: entered at x = 9.
    v = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.5], [1.0, 1.0], [1.0, 0.6]])
    tau = capsule_time_to_collision(v, np.array([[10.0, -5.0]]), np.array([[10.0, 5.0]]), 1.0)
    # side strip; parallel; strip at y = 4.5; passes beyond the end disk; the end disk (10, 5)
    t_disk = (10.0 + 0.6 * 5.0 - math.sqrt((10.0 + 3.0) ** 2 - 1.36 * (125.0 - 1.0))) / 1.36
    np.testing.assert_allclose(tau[:, 0], [9.0, np.inf, 9.0, np.inf, t_disk])
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        verts = rng.uniform(-20.0, 20.0, size=(5, 2))
        a, b = verts, np.roll(verts, -1, axis=0)
        radius = float(rng.uniform(0.5, 5.0))
        if point_segment_distance(np.zeros(2), a, b).min() <= radius:
            continue
        vel = rng.normal(scale=2.0, size=(40, 2))
        np.testing.assert_allclose(
            polygon_time_to_collision(vel, verts, a, b, radius),
            capsule_time_to_collision(vel, a, b, radius).min(axis=1),
        )
        checked += 1
    assert checked > 100


def test_params_are_validated() -> None:
    with pytest.raises(ValueError):
        VOParams(dynamic_horizon=0.0)
    with pytest.raises(ValueError):
        VOParams(n_courses=2)
    with pytest.raises(ValueError):
        APFParams(static_influence=-1.0)
    with pytest.raises(ValueError):
        APFParams(repulsive_gain=math.nan)


# ---------------------------------------------------------------------- interface
@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize("scenario", ["paper_fig1", "paper_fig6", "paper_fig7"])
def test_valid_actions_for_every_agent(name: str, scenario: str) -> None:
    env = marine_cas_env.parallel_env(scenario)
    obs, infos = env.reset(seed=0)
    policy = FACTORIES[name](env)
    assert policy.name == name
    policy.reset(0)
    for _ in range(50):
        if not env.agents:
            break
        actions = policy.act(obs, infos)
        assert set(actions) == set(env.agents)
        for a in actions.values():
            assert a.shape == (2,) and a.dtype == np.float32
            assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
            assert env.action_space("asc_0").contains(a)
        obs, _, _, _, infos = env.step(actions)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_controllers_are_decentralised(name: str) -> None:
    """A controller fed only its own craft's observation and info acts exactly as in the team policy."""
    env = marine_cas_env.parallel_env("paper_fig1")
    obs, infos = env.reset(seed=0)
    policy = FACTORIES[name](env)
    policy.reset(0)
    loner = CONTROLLERS[name](info_view(infos["asc_1"])["mission"])
    loner.reset(None)
    # One agent's obs and info only: the policy answers for that agent alone.
    only = policy.act({"asc_1": obs["asc_1"]}, {"asc_1": infos["asc_1"]})
    assert set(only) == {"asc_1"}
    policy.reset(0)
    for _ in range(150):  # through the island, with teammates and a tracked vessel in view
        if not env.agents:
            break
        actions = policy.act(obs, infos)
        mine = loner.act(obs["asc_1"], dict(infos["asc_1"]))
        np.testing.assert_array_equal(actions["asc_1"], mine)
        obs, _, _, _, infos = env.step(actions)


# ---------------------------------------------------------------------- velocity obstacles
@pytest.mark.parametrize("tracker", ["truth", "kf"])
def test_path_following_hits_the_head_on_vessel(tracker: str) -> None:
    summary, _ = run_episode(head_on_scenario(), make_path_following, tracker=tracker)
    assert summary["collisions"] == 1 and not summary["mission_completed"]


@pytest.mark.parametrize(("tracker", "seed"), [("truth", 0), ("kf", 0), ("kf", 1), ("kf", 2)])
def test_velocity_obstacle_clears_a_head_on_vessel_to_starboard_and_rejoins(tracker: str, seed: int) -> None:
    summary, history = run_episode(head_on_scenario(), make_velocity_obstacle, seed=seed, tracker=tracker)
    assert summary["collisions"] == 0
    assert summary["mission_completed"]
    assert summary["min_separation_obstacle_m"] > 1.0
    cross = np.array([info["cross_track"] for info in history["asc_0"]])
    assert cross.min() < -5.0  # it turned to starboard (cross-track < 0: right of the path) ...
    assert cross.max() < 3.0  # ... and not to port (COLREG rule 14)
    assert abs(cross[-1]) < 0.5  # back on its path at the end
    assert np.all(np.abs(cross[-40:]) < 1.0)


def test_velocity_obstacle_on_paper_fig6() -> None:
    summary, _ = run_episode("paper_fig6", make_velocity_obstacle)
    print("velocity_obstacle on paper_fig6 (seed 0):", summary)
    assert summary["collisions"] == 0
    assert summary["mission_completed"]


# ---------------------------------------------------------------------- naive potential field
def test_naive_apf_skirts_a_square_whose_corner_faces_it() -> None:
    scenario = square_scenario(rotated=True)
    assert run_episode(scenario, make_path_following)[0]["collisions"] == 1
    summary, history = run_episode(scenario, make_naive_apf)
    assert summary["collisions"] == 0
    assert summary["mission_completed"]
    assert summary["min_separation_static_m"] > 2.0
    assert abs(history["asc_0"][-1]["cross_track"]) < 0.5


def test_naive_apf_is_trapped_by_a_face_on_square() -> None:
    """The local minimum of the naive field: attraction and repulsion cancel in front of the face."""
    summary, history = run_episode(square_scenario(rotated=False), make_naive_apf)
    assert summary["collisions"] == 0
    assert not summary["mission_completed"]
    last = history["asc_0"][-100:]
    xs = np.array([info["own_state"][0] for info in last])
    assert np.all(xs < 190.0) and np.ptp(xs) < 5.0  # held in front of the west face
    assert abs(last[-1]["cross_track"]) < 2.0  # with nothing pushing it sideways


def test_naive_apf_on_paper_fig6() -> None:
    summary, _ = run_episode("paper_fig6", make_naive_apf)
    print("naive_apf on paper_fig6 (seed 0):", summary)
    assert summary["steps"] > 0 and summary["collisions"] in (0, 1)
