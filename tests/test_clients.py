"""The RL clients we claim, each through its own official tools.

* PettingZoo's whole test set (AEC and parallel API, seeds, max_cycles, render) plus a
  multi-step determinism check of our own (PettingZoo's seed tests compare step by step but
  stop at the first divergence they can see; ours compares every array of 300 steps).
* SuperSuit -> stable-baselines3 PPO, the PettingZoo docs recipe, with the default episode end
  and with ``collision_ends="agent"`` through ``black_death_v3``.
* TorchRL's ``PettingZooWrapper`` with ``check_env_specs`` and a rollout.
* Tianshou's ``PettingZooEnv`` wrapping the AEC env for a few steps.

The clients live in the ``clients`` extra. Without them the client tests skip, unless
``MARINE_CAS_REQUIRE_CLIENTS=1`` (set by CI), which turns a missing client into a failure.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import replace

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    performance_benchmark,
    render_test,
    seed_test,
)

from marine_cas_env import get_scenario, marine_cas_v0
from marine_cas_env.env.info import check_plain
from marine_cas_env.scenarios.spec import StaticObstacleSpec


def _client(name: str):  # type: ignore[no-untyped-def]
    if os.environ.get("MARINE_CAS_REQUIRE_CLIENTS") == "1":
        return importlib.import_module(name)
    return pytest.importorskip(name)


def _rammed_scenario():  # type: ignore[no-untyped-def]
    """paper_fig1 with a wall 3 m ahead of asc_0's start: asc_0 hits it within a few steps."""
    base = get_scenario("paper_fig1")
    wall = StaticObstacleSpec(vertices=((11.0, -10.0), (40.0, -10.0), (40.0, 10.0), (11.0, 10.0)), name="wall")
    return replace(base, name="rammed", static_obstacles=(*base.static_obstacles, wall))


# ---------------------------------------------------------------------- PettingZoo
def test_pettingzoo_api_tests() -> None:
    api_test(marine_cas_v0.env(), num_cycles=60)
    parallel_api_test(marine_cas_v0.parallel_env(), num_cycles=60)


def test_pettingzoo_seed_tests() -> None:
    parallel_seed_test(lambda: marine_cas_v0.parallel_env(scenario="paper_fig6"), num_cycles=60)
    seed_test(lambda: marine_cas_v0.env(scenario="paper_fig6"), num_cycles=60)


def test_pettingzoo_max_cycles_test() -> None:
    max_cycles_test(marine_cas_v0)


def test_pettingzoo_render_test() -> None:
    render_test(lambda render_mode=None: marine_cas_v0.env(render_mode=render_mode, render_size=(96, 96)))


def test_pettingzoo_performance_benchmark(capsys: pytest.CaptureFixture[str]) -> None:
    """PettingZoo's own benchmark (it runs for 5 s and prints turns per second)."""
    performance_benchmark(marine_cas_v0.env(collision_ends="none"))
    assert "turns per second" in capsys.readouterr().out


def test_pettingzoo_registries() -> None:
    import pettingzoo

    aec = pettingzoo.make("aec", "marine_cas_v0", max_cycles=5)
    par = pettingzoo.make("parallel", "marine_cas_v0", max_cycles=5)
    assert par.max_steps == 5
    aec.reset(seed=0)
    assert aec.agent_selection == "asc_0"


def test_step_after_the_episode_ended_is_a_no_op() -> None:
    env = marine_cas_v0.parallel_env(max_cycles=2)
    env.reset(seed=0)
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env.step({}) == ({}, {}, {}, {}, {})
    with pytest.raises(ValueError, match="after the episode ended"):
        env.step({"asc_0": np.zeros(2, np.float32)})


def test_infos_are_plain_with_fixed_shapes_and_the_same_keys_at_reset() -> None:
    env = marine_cas_v0.parallel_env(scenario="paper_fig1", collision_ends="agent")
    _, infos = env.reset(seed=3)
    reference = {k: np.shape(v) for k, v in infos["asc_0"].items()}
    for _ in range(120):
        for info in infos.values():
            check_plain(info)
            assert {k: np.shape(v) for k, v in info.items()} == reference
        if not env.agents:
            break
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})


def test_multi_step_determinism_every_array() -> None:
    """Two envs, the same seed and actions: every observation, reward and info equal for 300 steps."""
    envs = [marine_cas_v0.parallel_env(scenario="paper_fig1", collision_ends="none") for _ in range(2)]
    outs = [e.reset(seed=11) for e in envs]
    assert data_equivalence(outs[0], outs[1])
    rng = np.random.default_rng(0)
    for _ in range(300):
        if not envs[0].agents:
            break
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in envs[0].agents}
        outs = [e.step(actions) for e in envs]
        assert data_equivalence(outs[0], outs[1])
    assert envs[0].world.time == envs[1].world.time > 100.0


# ---------------------------------------------------------------------- SuperSuit -> SB3
def _supersuit_ppo(penv, steps: int) -> None:  # type: ignore[no-untyped-def]
    ss = _client("supersuit")
    sb3 = _client("stable_baselines3")
    venv = ss.pettingzoo_env_to_vec_env_v1(penv)
    venv = ss.concat_vec_envs_v1(venv, 2, num_cpus=0, base_class="stable_baselines3")
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, verbose=0)
    model.learn(steps)
    assert model.num_timesteps >= steps


def test_supersuit_to_sb3_default() -> None:
    _supersuit_ppo(marine_cas_v0.parallel_env(max_cycles=50), 400)


def test_supersuit_black_death_to_sb3_with_agents_that_die() -> None:
    ss = _client("supersuit")
    scenario = _rammed_scenario()
    # The scenario really removes one craft mid-episode while the others sail on.
    env = marine_cas_v0.parallel_env(scenario=scenario, collision_ends="agent", max_cycles=40)
    env.reset(seed=0)
    while env.agents and "asc_0" in env.agents:
        env.step({a: np.array([0.0, 0.0], np.float32) for a in env.agents})
    assert "asc_0" not in env.agents and env.agents
    penv = ss.black_death_v3(
        marine_cas_v0.parallel_env(scenario=scenario, collision_ends="agent", max_cycles=40)
    )
    _supersuit_ppo(penv, 600)


# ---------------------------------------------------------------------- TorchRL
def test_torchrl_pettingzoo_wrapper() -> None:
    _client("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(env=marine_cas_v0.parallel_env(scenario="paper_fig1"), use_mask=True, seed=0)
    check_env_specs(env)
    rollout = env.rollout(30)
    assert rollout["asc", "observation"].shape[-1] == 92
    assert rollout.batch_size[0] == 30


# ---------------------------------------------------------------------- Tianshou
def test_tianshou_pettingzoo_env() -> None:
    _client("tianshou")
    from tianshou.env import PettingZooEnv

    env = PettingZooEnv(marine_cas_v0.env(scenario="paper_fig1"))
    obs, _ = env.reset(seed=0)
    assert obs["agent_id"] == "asc_0" and obs["obs"].shape == (92,)
    rewards = []
    for _ in range(12):
        obs, rew, term, trunc, _ = env.step(env.action_space.sample())
        rewards.append(rew)
    assert np.all(np.isfinite(rewards)) and len(rewards[-1]) == 3
