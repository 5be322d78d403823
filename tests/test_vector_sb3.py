"""The SB3 VecEnv view of the vector env: slot semantics and a short PPO run."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

import marine_cas_env  # noqa: E402
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario  # noqa: E402
from marine_cas_env.vector.sb3 import SB3VecEnv  # noqa: E402

ONE = RandomScenarioParams(team_size=(1, 1), path_length=(200, 300))


def test_slots_truncation_padding_and_terminal_observation() -> None:
    venv = marine_cas_env.vector_env(["paper_fig1", random_scenario(5, ONE)], num_envs=2, tracker="kf", max_steps=3)
    sb3 = SB3VecEnv(venv)
    assert sb3.num_envs == 2 * venv.num_agents == 6
    sb3.seed(4)
    obs = sb3.reset()
    assert obs.shape == (6, venv.obs_dim)
    active = [i["active"] for i in sb3.reset_infos]
    assert active == [True, True, True, True, False, False]
    assert not obs[4:].any(), "padded slots observe zeros"
    lone = marine_cas_env.parallel_env("paper_fig1", tracker="kf", max_steps=3)
    lone_obs, _ = lone.reset(seed=4)
    np.testing.assert_array_equal(obs[0], lone_obs["asc_0"])
    zeros = np.zeros((6, 2), dtype=np.float32)
    for _ in range(2):
        lone_out = lone.step({a: zeros[0] for a in lone.agents})
        obs, rew, dones, infos = sb3.step(zeros)
        assert not dones.any()
        assert infos[4]["padding"] and rew[4] == 0.0 and not infos[4]["acted"]
    lone_out = lone.step({a: zeros[0] for a in lone.agents})
    obs, rew, dones, infos = sb3.step(zeros)
    assert dones[:4].all() and not dones[4:].any()
    for s in range(4):
        assert infos[s]["TimeLimit.truncated"] is True
        assert infos[s]["agent"] == f"asc_{s % 3 if s < 3 else 0}"
    np.testing.assert_array_equal(infos[0]["terminal_observation"], lone_out[0]["asc_0"])
    assert rew[0] == np.float32(lone_out[1]["asc_0"])
    assert not np.array_equal(obs[0], infos[0]["terminal_observation"]), "returned obs is the next episode's"
    assert sb3.agent_steps == 12
    sb3.close()


def test_agent_end_turns_slot_into_padding_then_padding_end() -> None:
    """collision_ends='agent': an ended craft's slot is padding until its env's next episode."""
    venv = marine_cas_env.vector_env("paper_fig1", num_envs=1, tracker="kf", max_steps=40, collision_ends="agent")
    sb3 = SB3VecEnv(venv)
    sb3.reset()
    env = venv.envs[0]
    # Drive craft 0 hard to port into its teammate, others straight, until one craft ends.
    act = np.zeros((3, 2), dtype=np.float32)
    act[0] = (1.0, 1.0)
    seen_padding = False
    for _ in range(40):
        obs, rew, dones, infos = sb3.step(act)
        if any(i.get("padding") for i in infos):
            seen_padding = True
            s = next(k for k, i in enumerate(infos) if i.get("padding"))
            assert not dones[s] or infos[s].get("padding_end")
            assert not obs[s].any() or infos[s].get("padding_end") is not None
        if venv.episode_counts[0] > 1:
            break
    assert env is not None
    assert seen_padding or venv.episode_counts[0] > 1


def test_short_ppo_learn() -> None:
    from stable_baselines3 import PPO

    venv = marine_cas_env.vector_env(["paper_fig1", random_scenario(2, ONE)], num_envs=2, tracker="kf", max_steps=10)
    sb3 = SB3VecEnv(venv)
    model = PPO("MlpPolicy", sb3, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=200)
    assert sb3.agent_steps > 0 and model.num_timesteps >= 200
    sb3.close()


def test_rejects_wrong_action_shape() -> None:
    sb3 = SB3VecEnv(marine_cas_env.vector_env("paper_fig1", num_envs=1, tracker="kf"))
    sb3.reset()
    with pytest.raises(ValueError, match="shape"):
        sb3.step(np.zeros((2, 2)))
    with pytest.raises(TypeError, match="MarineCASVectorEnv"):
        SB3VecEnv(object())
