"""Training with stable-baselines3: the agent-flattening VecEnv, PPO runs, checkpoints, views."""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from stable_baselines3.common.vec_env import VecEnvWrapper  # noqa: E402

from training.train import TrainConfig, checkpoint_dirs, latest_checkpoint, train  # noqa: E402
from training.vec_env import (  # noqa: E402
    AgentVecMonitor,
    CurriculumStage,
    MaskedVecNormalize,
    MultiAgentVecEnv,
    ScenarioSampler,
)

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "training" / "configs" / "smoke.yaml"
SHIPPED = REPO / "training" / "checkpoints" / "ppo_small"

SMALL = {"team_size": [1, 2], "path_length": [200, 300], "static_count": [0, 1]}


def _sampler(max_steps: int | None = 4, **generator: object) -> ScenarioSampler:
    env_config: dict[str, object] = {"tracker": "kf"}
    if max_steps is not None:
        env_config["max_steps"] = max_steps
    return ScenarioSampler(
        seed_range=(3_000_000, 3_100_000),
        generator={**SMALL, **generator},
        curriculum=(CurriculumStage(1.0, (0.0, 1.0)),),
        env_config=env_config,
    )


# --------------------------------------------------------------------------- VecEnv semantics


def test_truncation_sets_timelimit_and_terminal_observation() -> None:
    venv = MultiAgentVecEnv(_sampler(max_steps=4), n_envs=2, max_agents=2, seed=5)
    try:
        obs = venv.reset()
        assert obs.shape == (4, venv.observation_space.shape[0])
        live = [bool(i["active"]) for i in venv.reset_infos]
        actions = np.tile(np.array([0.0, 0.0], dtype=np.float32), (4, 1))
        for _ in range(3):
            _, _, dones, infos = venv.step(actions)
            assert not dones.any()
        assert any(live)
        new_obs, rewards, dones, infos = venv.step(actions)
        for slot in range(4):
            info = infos[slot]
            if live[slot]:
                assert dones[slot]
                assert info["TimeLimit.truncated"] is True
                term = info["terminal_observation"]
                assert term.shape == new_obs[slot].shape
                assert venv.observation_space.contains(term)
                assert not np.array_equal(term, new_obs[slot]), (
                    "returned obs must be the next episode's first"
                )
                assert "agent_steps" in info and "is_success" in info
            else:
                assert not info.get("acted")
                if dones[slot]:  # a padded slot taken by the next episode's craft
                    assert info["padding_end"] and info["TimeLimit.truncated"] is False
    finally:
        venv.close()


def test_true_termination_is_not_truncation() -> None:
    sampler = ScenarioSampler(
        seed_range=(3_000_000, 3_100_000),
        generator={
            "team_size": [1, 1],
            "path_shapes": ["straight"],
            "path_length": [60, 60],
            "static_count": [0, 0],
        },
        curriculum=(CurriculumStage(1.0, (0.0, 0.0)),),
        env_config={"tracker": "kf"},
    )
    venv = MultiAgentVecEnv(sampler, n_envs=1, max_agents=2, seed=1)
    try:
        venv.reset()
        full_ahead = np.tile(np.array([1.0, 0.0], dtype=np.float32), (2, 1))
        for _ in range(200):
            _, _, dones, infos = venv.step(full_ahead)
            if dones[0]:
                break
        assert dones[0]
        assert infos[0]["TimeLimit.truncated"] is False
        assert infos[0]["is_success"] is True
        assert infos[1].get("padding") and not dones[1]
    finally:
        venv.close()


class _Spy(VecEnvWrapper):
    """Records what the wrapped VecEnv hands to SB3."""

    def __init__(self, venv: object) -> None:
        super().__init__(venv)
        self.steps: list[tuple[np.ndarray, np.ndarray, list[dict]]] = []

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> tuple:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.steps.append((rewards.copy(), dones.copy(), [dict(i) for i in infos]))
        return obs, rewards, dones, infos


def test_ppo_bootstraps_truncated_episodes() -> None:
    """SB3 sees TimeLimit.truncated and adds gamma * V(terminal_observation) to the reward."""
    import torch
    from stable_baselines3 import PPO

    base = MultiAgentVecEnv(_sampler(max_steps=3), n_envs=1, max_agents=2, seed=2)
    spy = _Spy(MaskedVecNormalize(AgentVecMonitor(base), norm_reward=False))
    model = PPO(
        "MlpPolicy", spy, n_steps=4, batch_size=8, seed=0, device="cpu", policy_kwargs={"net_arch": [8]}
    )
    _, callback = model._setup_learn(total_timesteps=16, callback=None)
    try:
        assert model.collect_rollouts(spy, callback, model.rollout_buffer, n_rollout_steps=4)
        truncated = 0
        for t, (rewards, dones, infos) in enumerate(spy.steps):
            for slot in range(spy.num_envs):
                expected = float(rewards[slot])
                if dones[slot] and infos[slot].get("TimeLimit.truncated"):
                    truncated += 1
                    term = torch.as_tensor(infos[slot]["terminal_observation"][None])
                    with torch.no_grad():
                        value = model.policy.predict_values(term)[0, 0].item()
                    expected += model.gamma * value
                assert math.isclose(
                    float(model.rollout_buffer.rewards[t, slot]), expected, rel_tol=1e-5, abs_tol=1e-6
                )
        assert truncated >= 1
    finally:
        spy.close()


def test_monitor_and_normalize_skip_padded_slots() -> None:
    base = MultiAgentVecEnv(_sampler(max_steps=3, team_size=[1, 1]), n_envs=1, max_agents=3, seed=4)
    venv = MaskedVecNormalize(AgentVecMonitor(base))
    try:
        venv.reset()
        episodes = []
        for _ in range(7):
            _, _, _, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
            episodes += [i["episode"] for i in infos if "episode" in i]
        assert len(episodes) == 2  # one craft, two truncated episodes of 3 steps
        assert all(e["l"] == 3 for e in episodes)
        assert venv.obs_rms.count == pytest.approx(1e-4 + 8)  # 1 reset + 7 steps of one live craft
        assert base.agent_steps == 7
    finally:
        venv.close()


def test_two_processes_match_one_process() -> None:
    actions = np.zeros((4, 2), dtype=np.float32)
    outputs = []
    for n_processes in (1, 2):
        venv = MultiAgentVecEnv(
            _sampler(max_steps=5), n_envs=2, max_agents=2, seed=9, n_processes=n_processes
        )
        try:
            run = [venv.reset()]
            for _ in range(6):
                obs, rewards, dones, _ = venv.step(actions)
                run += [obs, rewards, dones.astype(np.float32)]
            outputs.append(run)
            assert venv.agent_steps > 0
        finally:
            venv.close()
    for a, b in zip(*outputs, strict=True):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------- seeds


def test_training_seeds_must_avoid_evaluation_block() -> None:
    with pytest.raises(ValueError, match="evaluation block"):
        ScenarioSampler(seed_range=(9_000, 10_001))
    with pytest.raises(ValueError, match="evaluation block"):
        ScenarioSampler(seed_range=(29_999, 40_000))
    ScenarioSampler(seed_range=(30_000, 40_000))
    raw = yaml.safe_load(SMOKE.read_text())
    bad = json.loads(json.dumps(raw))
    bad["scenarios"]["seed_range"] = [0, 1_000_000]
    with pytest.raises(ValueError, match="evaluation block"):
        TrainConfig.from_dict(bad)
    bad = json.loads(json.dumps(raw))
    bad["evaluation"]["seeds"] = [10_005]
    with pytest.raises(ValueError, match="evaluation block"):
        TrainConfig.from_dict(bad)
    bad = json.loads(json.dumps(raw))
    bad["evaluation"]["seeds"] = [raw["scenarios"]["seed_range"][0]]
    with pytest.raises(ValueError, match="training seed range"):
        TrainConfig.from_dict(bad)
    for path in (REPO / "training" / "configs").glob("*.yaml"):
        TrainConfig.from_yaml(path)  # the shipped configs pass


def test_sampler_curriculum_and_scenarios() -> None:
    sampler = ScenarioSampler(
        seed_range=(1_000_000, 2_000_000),
        curriculum=(CurriculumStage(0.5, (0.0, 1.0)), CurriculumStage(1.0, (5.0, 8.0))),
    )
    assert sampler.params_at(0.1).traffic_density == (0.0, 1.0)
    assert sampler.params_at(0.7).traffic_density == (5.0, 8.0)
    assert sampler.params_at(1.5).traffic_density == (5.0, 8.0)
    rng = np.random.default_rng(0)
    seeds = [sampler.sample(rng, 0.0)[1] for _ in range(5)]
    assert len(set(seeds)) == 5 and all(1_000_000 <= s < 2_000_000 for s in seeds)
    with pytest.raises(ValueError, match="unknown generator"):
        ScenarioSampler(seed_range=(1_000_000, 2_000_000), generator={"no_such_field": 1})


# --------------------------------------------------------------------------- training run


def test_short_ppo_run_checkpoints_resumes_and_evaluates(tmp_path: Path) -> None:
    from training.ppo_policy import load_ppo_policy
    from training.train_cli import add_train_arguments, cmd_train

    out = tmp_path / "run"
    parser = argparse.ArgumentParser()
    add_train_arguments(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["train", "--config", str(SMOKE), "--out", str(out)])
    assert cmd_train(args) == 0
    summary = json.loads((out / "train_summary.json").read_text())
    budget = yaml.safe_load(SMOKE.read_text())["budget_agent_steps"]
    assert budget <= summary["agent_steps"] < budget + 200
    assert (out / "final" / "model.zip").is_file() and (out / "final" / "normalizer.json").is_file()
    assert (out / "final" / "policy.json").is_file() and (out / "final" / "policy_weights.pt").is_file()
    assert 1 <= len(checkpoint_dirs(out)) <= 2
    assert (out / "training_curve.png").is_file()
    assert list((out / "tb").iterdir())
    rows = (out / "monitor" / "part_000.monitor.csv").read_text().splitlines()
    assert rows[1].split(",") == ["r", "l", "t", "is_success", "collision", "agent_steps"] and len(rows) > 2
    assert (out / "eval.jsonl").read_text().strip()

    with pytest.raises(ValueError, match="already holds checkpoints"):
        train(SMOKE, out)

    raw = yaml.safe_load(SMOKE.read_text())
    raw["budget_agent_steps"] = budget + 1000
    longer = tmp_path / "longer.yaml"
    longer.write_text(yaml.safe_dump(raw))
    first = latest_checkpoint(out)
    resumed = train(longer, out, resume=True)
    assert resumed["segment"] == 1 and resumed["resumed_from"] == str(first)
    assert resumed["agent_steps"] >= budget + 1000 > summary["agent_steps"]
    assert (out / "monitor" / "part_001.monitor.csv").is_file()
    state = json.loads((out / "final" / "state.json").read_text())
    assert state["agent_steps"] == resumed["agent_steps"] and state["segment"] == 1

    import marine_cas_env
    from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario

    env = marine_cas_env.parallel_env(
        random_scenario(3_950_000, RandomScenarioParams(team_size=(2, 2))), max_steps=40
    )
    policy = load_ppo_policy(str(out / "final"), env)
    assert policy.name == f"ppo:{out / 'final'}"
    from stable_baselines3 import PPO

    from training.policy_format import MlpActor
    from training.ppo_policy import ObservationNormalizer, PPOController

    sb3 = PPOController(
        PPO.load(str(out / "final" / "model.zip"), device="cpu"),
        ObservationNormalizer.from_json(out / "final" / "normalizer.json"),
    )
    observations, infos = env.reset(seed=3_950_000)
    policy.reset(3_950_000)
    steps = 0
    while env.agents:
        actions = policy.act(observations, infos)
        assert set(actions) == set(env.agents)
        assert all(env.action_space(a).contains(v) for a, v in actions.items())
        ctrl = policy.controller(env.agents[0])
        assert isinstance(ctrl.model, MlpActor)  # the safe format training wrote, not the zip
        assert np.array_equal(actions[env.agents[0]], sb3.act(observations[env.agents[0]], {}))
        observations, _, _, _, infos = env.step(actions)
        steps += 1
    assert 1 <= steps <= 40 and env.metrics.summary()["steps"] == steps


def test_ppo_policy_rejects_mismatched_observations(tmp_path: Path) -> None:
    import marine_cas_env
    from training.ppo_policy import load_ppo_policy

    if not (SHIPPED / "model.zip").is_file():
        pytest.skip("no shipped checkpoint")
    env = marine_cas_env.parallel_env("paper_fig1", n_obstacle_slots=2)
    with pytest.raises(ValueError, match="expects observations of shape"):
        load_ppo_policy(str(SHIPPED), env)
    with pytest.raises(FileNotFoundError):
        load_ppo_policy(str(tmp_path / "missing.zip"), env)


# --------------------------------------------------------------------------- shipped policy


@pytest.mark.parametrize("name", ["ppo_small", "ppo_risk", "ppo_risk_pace"])
def test_shipped_checkpoint_reproduces_recorded_metrics(name: str) -> None:
    from training.ppo_policy import METRICS_FILE, run_checkpoint_episode, shipped_checkpoints

    shipped = REPO / "training" / "checkpoints" / name
    assert shipped_checkpoints()[name] == shipped  # registered: ppo:NAME works from a wheel too
    recorded = json.loads((shipped / METRICS_FILE).read_text())
    assert len(recorded["episodes"]) == 2
    assert (shipped / "training_curve.png").is_file() and (shipped / "normalizer.json").is_file()
    assert not (shipped / "vecnormalize.pkl").exists()  # nothing shipped is a pickle
    shipped_config = yaml.safe_load((shipped / "config.yaml").read_text())
    # The run's config is the repository config of the run's name (ppo_risk ships a run of ppo_risk_lr.yaml).
    source = REPO / "training" / "configs" / f"{shipped_config['name']}.yaml"
    assert shipped_config == yaml.safe_load(source.read_text())
    for episode in recorded["episodes"]:
        replay = run_checkpoint_episode(shipped, episode["suite"], episode["episode_id"])  # the safe format
        assert replay["env_seed"] == episode["env_seed"]
        got, want = replay["metrics"], episode["metrics"]
        for key in ("collisions", "collided_agents", "mission_completed", "steps"):
            assert got[key] == want[key], key
        for key in (
            "mean_cross_track_m",
            "mean_formation_error_m",
            "extra_path_length_ratio",
            "min_separation_m",
        ):
            if want[key] is None:
                assert got[key] is None
            else:
                assert got[key] == pytest.approx(want[key], rel=1e-4, abs=1e-6), key


# --------------------------------------------------------------------------- single-agent view


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"others": "absent"},
        {
            "scenario": "random",
            "generator": {"team_size": [2, 3], "path_length": [200, 300]},
            "tracker": "kf",
        },
    ],
)
def test_gym_view_passes_gymnasium_and_sb3_checkers(kwargs: dict) -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from training.gym_view import GYM_ID, MarineCASGymEnv

    env = gymnasium.make(GYM_ID, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(MarineCASGymEnv(**kwargs), warn=True)
    env.close()


def test_gym_view_episode_and_registries() -> None:
    import pettingzoo

    from training.gym_view import PETTINGZOO_ID, MarineCASGymEnv, register_envs

    register_envs()  # idempotent
    env = MarineCASGymEnv(scenario="paper_fig1", max_steps=15)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and "gamma" in info
    n_team = len(env.parallel_env.possible_agents)
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
        steps += 1
        done = terminated or truncated
        assert math.isfinite(reward)
    assert steps <= 15 and (truncated or terminated)
    assert len(env.parallel_infos) == n_team or terminated
    par = pettingzoo.make("parallel", PETTINGZOO_ID, scenario="paper_fig1")
    assert par.metadata["name"] == "marine_cas_v0"
    assert par.possible_agents[0] == "asc_0"


# --------------------------------------------------------------------------- RLlib example


def test_rllib_env_follows_the_parallel_api() -> None:
    from pettingzoo.test import parallel_api_test

    from training.rllib_example import RandomScenarioParallelEnv

    env = RandomScenarioParallelEnv(_sampler(max_steps=20, team_size=[1, 3]), max_agents=3, seed=1)
    parallel_api_test(env, num_cycles=30)
    obs, infos = env.reset(seed=2)
    assert set(obs) <= set(env.possible_agents) and all(isinstance(i, dict) for i in infos.values())


def test_rllib_example_smoke_or_clear_import_error(tmp_path: Path) -> None:
    """With RLlib installed (CI's second environment, ``.ci/rllib``, sets
    MARINE_CAS_REQUIRE_RLLIB=1 so that a missing RLlib fails there): one PPO iteration through
    the PettingZoo wrapper, one shared module, a saved checkpoint. Without it: a clear error."""
    from training import rllib_example

    try:
        import ray.rllib  # noqa: F401
    except ImportError:
        if os.environ.get("MARINE_CAS_REQUIRE_RLLIB") == "1":
            pytest.fail("MARINE_CAS_REQUIRE_RLLIB=1 but ray.rllib does not import")
        with pytest.raises(ImportError, match="ray\\[rllib\\]"):
            rllib_example.require_rllib()
        return
    history = rllib_example.smoke(out=tmp_path / "rllib")
    assert len(history) == 1
    assert history[0]["num_env_steps_sampled_lifetime"] >= 200
    assert history[0]["modules"] == ["shared"]  # parameter sharing: every craft trains one module
    assert any((tmp_path / "rllib").iterdir())


def test_seed_override_is_recorded_and_kept_on_resume(tmp_path: Path) -> None:
    """``train(..., seed=N)`` (``--seed N``) replaces the config's seed; a resume must use the same."""
    raw = yaml.safe_load(SMOKE.read_text())
    raw["budget_agent_steps"] = 600
    raw["evaluation"] = {}
    config = tmp_path / "short.yaml"
    config.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    train(config, out, progress=False, seed=41)
    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == 41
    raw["budget_agent_steps"] = 1200
    config.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match=r"started with seed 41, not 3; resume with --seed 41"):
        train(config, out, resume=True, progress=False)
    resumed = train(config, out, resume=True, progress=False, seed=41)
    assert resumed["segment"] == 1 and resumed["agent_steps"] >= 1200
    with pytest.raises(ValueError, match="evaluation block"):
        train(config, tmp_path / "other", progress=False, seed=15000)
