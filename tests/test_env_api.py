"""The official PettingZoo checkers and the basic contract of the parallel env."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, render_test
from pettingzoo.utils import parallel_to_aec

import marine_cas_env
from marine_cas_env import list_scenarios, parallel_env
from marine_cas_env.env.info import CONTACT_COLUMNS, info_view


@pytest.mark.parametrize("scenario", ["paper_fig1", "paper_fig6", "paper_fig7"])
def test_parallel_api(scenario: str) -> None:
    parallel_api_test(parallel_env(scenario), num_cycles=200)


def test_aec_api() -> None:
    api_test(parallel_to_aec(parallel_env("paper_fig1")), num_cycles=100)


def test_render_test() -> None:
    render_test(lambda render_mode=None: parallel_to_aec(parallel_env("paper_fig1", render_mode=render_mode)))


def test_agents_and_spaces() -> None:
    env = parallel_env("paper_fig1")
    assert env.possible_agents == ["asc_0", "asc_1", "asc_2"]
    assert env.observation_space("asc_0") is env.observation_space("asc_0")
    assert env.action_space("asc_1").shape == (2,)
    obs, infos = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents) == set(infos)
    for o in obs.values():
        assert env.observation_space("asc_0").contains(o)
    assert env.observation_layout.size == 18 + 8 * 5 + 6 * 3 + 16
    state = env.state()
    assert env.state_space.shape == state.shape


def test_observations_stay_in_space_under_random_actions() -> None:
    env = parallel_env("paper_fig1", collision_ends="none", tracker="kf")
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    space = env.observation_space("asc_0")
    for _ in range(200):
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents})
        for o in obs.values():
            assert space.contains(o), o[~((o >= space.low) & (o <= space.high))]


def test_every_scenario_resets() -> None:
    for name in list_scenarios():
        env = parallel_env(name)
        obs, infos = env.reset(seed=0)
        assert len(obs) == env.scenario.n_vessels


def test_infos_expose_what_a_policy_needs() -> None:
    env = parallel_env("paper_fig1")
    _, infos = env.reset(seed=0)
    raw = infos["asc_0"]
    for key in ("mission_waypoints", "own_state", "radar_contacts", "static_vertices", "broadcasts", "tracks", "gamma"):
        assert key in raw
    info = info_view(raw)
    assert set(info["broadcasts"]) == {"asc_1", "asc_2"}
    assert info["mission"].vessel.radius == 1.2
    assert info["radar_contacts"] == []  # fig1's traffic starts beyond the 300 m radar range
    assert raw["radar_contacts"].shape == (2, len(CONTACT_COLUMNS)) and not raw["radar_contacts"][:, 0].any()
    _, infos6 = parallel_env("paper_fig6").reset(seed=0)
    (contact,) = info_view(infos6["asc_0"])["radar_contacts"]  # fig6's target starts 180 m away
    assert contact.contact_id == 0 and contact.sigma == 2.0
    _, _, _, _, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert {k for k in infos["asc_0"] if k.startswith("reward_")} == {
        "reward_progress",
        "reward_cross_track",
        "reward_formation",
        "reward_schedule",
        "reward_collision",
        "reward_near_miss",
        "reward_control_effort",
        "reward_clearance_polygon",
        "reward_clearance_vessel",
        "reward_clearance_teammate",
        "reward_speed",
    }


def test_rewards_are_the_sum_of_the_reported_terms() -> None:
    env = parallel_env("paper_fig1", reward_weights={"progress": 2.0})
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({a: np.array([0.0, 0.1], np.float32) for a in env.agents})
    for a, r in rewards.items():
        assert r == pytest.approx(sum(v for k, v in infos[a].items() if k.startswith("reward_")))
    assert infos["asc_0"]["reward_progress"] > 1.0  # weight 2 at about mission speed


def test_registry_and_module_level_constructor() -> None:
    assert "paper_fig1_no_obstacles" in marine_cas_env.list_scenarios()
    env = marine_cas_env.parallel_env(scenario="paper_fig6", tracker="truth")
    assert env.possible_agents == ["asc_0"]
