"""End-to-end scenario outcomes with the path_following baseline."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import list_policies, make_policy
from marine_cas_env import get_scenario, list_scenarios, parallel_env
from marine_cas_env.env.info import COLLISION_KINDS


def run(scenario: str, seed: int = 0, **config):
    env = parallel_env(scenario, **config)
    policy = make_policy("path_following", env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    spreads = []
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        if infos:
            gammas = [i["gamma"] for i in infos.values()]
            spreads.append(max(gammas) - min(gammas))
    return env, env.metrics.summary(), np.array(spreads)


def test_scenarios_listed() -> None:
    assert {"paper_fig1", "paper_fig1_no_obstacles", "paper_fig6", "paper_fig7"} <= set(list_scenarios())
    assert "path_following" in list_policies()
    with pytest.raises(ValueError, match="unknown policy 'nope'; expected one of"):
        make_policy("nope", None)


def test_path_following_completes_obstacle_free_fig1_in_formation() -> None:
    env, m, spreads = run("paper_fig1_no_obstacles")
    assert m["mission_completed"] and m["collisions"] == 0
    # Formation: the along-path spread of the gammas stays below 1 m through the L corner
    # (measured: max ~0.96 m in the fillet, ~0 on the legs) and the craft stay on their paths.
    assert m["max_formation_error_m"] < 1.5
    assert m["final_formation_error_m"] < 0.05
    assert m["max_cross_track_m"] < 1.0
    assert m["mean_cross_track_m"] < 0.1
    assert m["min_separation_teammate_m"] > 15.0
    # The mission takes about L / v_L.
    assert m["steps"] == pytest.approx(env.nominal_path.length / 1.5, rel=0.05)


def test_formation_is_restored_after_a_perturbed_start() -> None:
    # Jitter the start: the coordination law must pull the gammas together again.
    import dataclasses

    scenario = dataclasses.replace(get_scenario("paper_fig1_no_obstacles"), start_position_jitter=4.0)
    env, m, spreads = run(scenario, seed=3)
    assert m["mission_completed"]
    assert spreads[:5].max() > 1.0
    assert spreads[-50:].max() < 0.2


@pytest.mark.parametrize(
    ("scenario", "what"), [("paper_fig1", "static"), ("paper_fig6", "vessel"), ("paper_fig7", "static")]
)
def test_path_following_collides_in_the_paper_scenarios(scenario: str, what: str) -> None:
    env = parallel_env(scenario)
    policy = make_policy("path_following", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    hits = []
    while env.agents:
        obs, _, term, _, infos = env.step(policy.act(obs, infos))
        hits += [COLLISION_KINDS[i["collision_kind"]] for i in infos.values() if i["collision"]]
    assert what in hits
    assert env.metrics.summary()["collisions"] >= 1
    assert not env.metrics.summary()["mission_completed"]


def test_fig1_traffic_meets_the_team_when_collisions_do_not_end_the_episode() -> None:
    env, m, _ = run("paper_fig1", collision_ends="none")
    assert m["min_separation_obstacle_m"] < 5.0  # the moving obstacles are on a collision course
    assert m["mission_completed"]


def test_collision_ends_agent_mode_removes_only_the_colliding_craft() -> None:
    env = parallel_env("paper_fig7", collision_ends="agent")
    policy = make_policy("path_following", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    removed = set()
    while env.agents:
        obs, _, term, _, infos = env.step(policy.act(obs, infos))
        removed |= {a for a, t in term.items() if t and infos[a]["collision"]}
        assert not removed & set(env.agents)
    assert removed and removed != set(env.possible_agents)
