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


def test_padding_end_when_a_larger_team_takes_the_slots() -> None:
    """Episode 1 has one craft (slots 1, 2 padded), episode 2 three: their first step is padding_end."""
    small = random_scenario(5, ONE)

    class Alternate:
        max_team_size = 3

        def __init__(self) -> None:
            self.calls = 0

        def sample(self, rng):
            self.calls += 1
            return small if self.calls % 2 else marine_cas_env.get_scenario("paper_fig1")

    venv = marine_cas_env.vector_env(Alternate(), num_envs=1, tracker="kf", max_steps=2)
    sb3 = SB3VecEnv(venv)
    sb3.reset()
    assert [i["active"] for i in sb3.reset_infos] == [True, False, False]
    zeros = np.zeros((3, 2), dtype=np.float32)
    obs, rew, dones, infos = sb3.step(zeros)
    assert not dones.any() and infos[1]["padding"] and not obs[1:].any()
    obs, rew, dones, infos = sb3.step(zeros)
    assert dones.all()
    assert infos[0]["TimeLimit.truncated"] is True and "padding_end" not in infos[0]
    for s in (1, 2):
        assert infos[s]["padding_end"] and infos[s]["TimeLimit.truncated"] is False
        assert not infos[s]["terminal_observation"].any() and rew[s] == 0.0
        assert infos[s]["active"] and obs[s].any(), "the new craft's first observation"
    assert sb3.agent_steps == 2
    sb3.close()


def test_agent_end_while_team_goes_on() -> None:
    """collision_ends='agent': the ended craft's slot is done once, then padding."""
    import dataclasses
    import math

    from marine_cas_env.core.obstacles import ObstacleLeg
    from marine_cas_env.scenarios.spec import DynamicObstacleSpec

    base = marine_cas_env.get_scenario("paper_fig1_no_obstacles")
    probe = marine_cas_env.parallel_env(base)
    probe.reset(seed=0)
    x, y, psi = probe.world.eta[0, :3]
    # A moored obstacle 0.5 m ahead of craft 0: it collides at the first step, the others go on.
    ahead = base.vessels[0].params.radius + 2.0 + 0.5
    centre = (float(x + ahead * math.cos(psi)), float(y + ahead * math.sin(psi)))
    obstacle = DynamicObstacleSpec(centre, 0.0, 2.0, (ObstacleLeg(math.inf, 0.0),))
    scenario = dataclasses.replace(base, dynamic_obstacles=(obstacle,))
    venv = marine_cas_env.vector_env(scenario, num_envs=1, tracker="truth", collision_ends="agent")
    sb3 = SB3VecEnv(venv)
    sb3.reset()
    zeros = np.zeros((3, 2), dtype=np.float32)
    obs, rew, dones, infos = sb3.step(zeros)
    assert dones[0] and infos[0]["collision"] and infos[0]["TimeLimit.truncated"] is False
    assert not dones[1:].any() and not venv.agent_mask[0, 0] and venv.agent_mask[0, 1:].all()
    obs, rew, dones, infos = sb3.step(zeros)
    assert infos[0]["padding"] and not dones[0] and not obs[0].any() and rew[0] == 0.0
    sb3.close()


def test_short_ppo_learn() -> None:
    from stable_baselines3 import PPO

    venv = marine_cas_env.vector_env(["paper_fig1", random_scenario(2, ONE)], num_envs=2, tracker="kf", max_steps=10)
    from stable_baselines3.common.vec_env import VecCheckNan

    sb3 = SB3VecEnv(venv)
    model = PPO("MlpPolicy", VecCheckNan(sb3, raise_exception=True), n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu",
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


def test_episode_end_reports_a_collision_that_ended_nothing() -> None:
    """With ``collision_ends="none"`` the craft sails on after contact; its episode end still
    reports ``collision`` (at some step of the episode), not only a contact at the last step."""
    import marine_cas_env
    from marine_cas_env.vector.slots import AgentSlots

    venv = marine_cas_env.vector_env("imazu_01", num_envs=1, collision_ends="none", max_steps=400)
    slots = AgentSlots(venv)
    slots.reset(seed=0)
    contact_steps = []
    for t in range(400):
        _, _, dones, infos, _ = slots.step(np.zeros((slots.n_slots, 2), np.float32))
        if dones[0]:
            break
        if venv.envs[0].outcome["collision"][0]:
            contact_steps.append(t)
    assert contact_steps and contact_steps[-1] < t - 10  # contact well before the end
    assert infos[0]["TimeLimit.truncated"] is True and infos[0]["collision"] is True
    venv.close()
