"""Bad input gets a clear error that says what was wrong and what was expected."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env import parallel_env
from marine_cas_env.core.obstacles import ObstacleLeg, StaticObstacle
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.scenarios.spec import PathSpec, Scenario, VesselSpec


def zeros(env) -> dict:
    return {a: np.zeros(2, dtype=np.float32) for a in env.agents}


@pytest.fixture
def env():
    e = parallel_env("paper_fig1")
    e.reset(seed=0)
    return e


def test_step_before_reset() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        parallel_env("paper_fig1").step({})


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 2)), np.zeros(1), 0.5, "go"])
def test_wrong_action_shape(env, bad) -> None:
    with pytest.raises(ValueError, match=r"expected shape \(2,\)"):
        env.step({**zeros(env), "asc_0": bad})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_or_inf_action(env, value) -> None:
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step({**zeros(env), "asc_1": np.array([0.0, value])})


def test_out_of_bounds_action_raises_by_default_and_clips_on_request(env) -> None:
    with pytest.raises(ValueError, match=r"outside the action space \[-1, 1\]"):
        env.step({**zeros(env), "asc_0": np.array([1.5, 0.0])})
    clipping = parallel_env("paper_fig1", out_of_bounds="clip")
    clipping.reset(seed=0)
    clipping.step({**zeros(clipping), "asc_0": np.array([1.5, 0.0])})
    assert clipping.world.nu[0, 0] > 1.5  # full surge reference applied


def test_unknown_agent(env) -> None:
    with pytest.raises(ValueError, match="unknown agent 'asc_9'"):
        env.step({**zeros(env), "asc_9": np.zeros(2)})


def test_action_for_dead_agent() -> None:
    env = parallel_env("paper_fig1", collision_ends="agent")
    env.reset(seed=0)
    env.agents.remove("asc_2")  # as if it had been terminated
    with pytest.raises(ValueError, match="no longer live"):
        env.step({a: np.zeros(2) for a in env.possible_agents})


def test_missing_action_holds_previous_reference(env) -> None:
    env.step({"asc_0": np.array([1.0, 0.0]), "asc_1": np.array([1.0, 0.0]), "asc_2": np.array([1.0, 0.0])})
    for _ in range(10):
        env.step({"asc_0": np.array([1.0, 0.0]), "asc_1": np.array([1.0, 0.0])})  # asc_2 missing
    assert env.world.nu[2, 0] == pytest.approx(env.world.nu[0, 0], rel=1e-6)  # still at full surge


def test_missing_action_raises_when_asked() -> None:
    env = parallel_env("paper_fig1", missing_action="raise")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['asc_2'\]"):
        env.step({"asc_0": np.zeros(2), "asc_1": np.zeros(2)})


def test_actions_not_a_dict(env) -> None:
    with pytest.raises(TypeError, match="actions must be a dict"):
        env.step([np.zeros(2)] * 3)


def test_step_after_episode_end() -> None:
    env = parallel_env("paper_fig1", max_steps=2)
    env.reset(seed=0)
    env.step(zeros(env))
    env.step(zeros(env))
    assert env.agents == []
    with pytest.raises(RuntimeError, match="call reset"):
        env.step({})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tracker": "magic"}, "invalid config tracker='magic'"),
        ({"n_obstacle_slots": -1}, "n_obstacle_slots"),
        ({"collision_ends": "sometimes"}, "collision_ends"),
        ({"near_miss_distance": 0.0}, "near_miss_distance"),
        ({"max_steps": 0}, "max_steps"),
        ({"dynamics": "hovercraft"}, "dynamics"),
        ({"detection_probability": 1.5}, "detection_probability"),
        ({"render_size": (10, 10)}, "render_size"),
        ({"reward_weights": {"progress": -1.0}}, "reward weight 'progress'"),
    ],
)
def test_invalid_config_value(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        parallel_env("paper_fig1", **kwargs)


def test_unknown_config_key_and_scenario() -> None:
    with pytest.raises(TypeError, match="unknown env config option"):
        parallel_env("paper_fig1", trackr="kf")
    with pytest.raises(TypeError, match="unknown reward weight"):
        parallel_env("paper_fig1", reward_weights={"speed": 1.0})
    with pytest.raises(ValueError, match="unknown scenario 'nowhere'; expected one of"):
        parallel_env("nowhere")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("paper_fig1", render_mode="ascii-art")
    with pytest.raises(ValueError, match="unknown agent"):
        parallel_env("paper_fig1").observation_space("boat")


def test_impossible_parameters() -> None:
    with pytest.raises(ValueError, match="max_speed"):
        VesselParams(max_speed=-1.0)
    with pytest.raises(ValueError, match="cruise_speed"):
        VesselParams(cruise_speed=5.0, max_speed=3.0)
    with pytest.raises(ValueError, match="not simple"):
        StaticObstacle(0, [(0, 0), (10, 10), (10, 0), (0, 10)])
    with pytest.raises(ValueError, match="speed"):
        ObstacleLeg(duration=10.0, speed=-1.0)
    with pytest.raises(ValueError, match="mission_speed"):
        Scenario(
            name="fast",
            description="",
            path=PathSpec(((0.0, 0.0), (100.0, 0.0))),
            vessels=(VesselSpec(),),
            mission_speed=4.0,
        )
    with pytest.raises(ValueError, match="start in contact"):
        parallel_env(
            Scenario(
                name="crowded",
                description="",
                path=PathSpec(((0.0, 0.0), (100.0, 0.0))),
                vessels=(VesselSpec(), VesselSpec(lateral_offset=1.0)),
            )
        ).reset(seed=0)
