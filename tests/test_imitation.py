"""The DAgger imitation stage (training/imitation.py): the learning step, rounds, resume, configs."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
torch = pytest.importorskip("torch")

from training.imitation import (  # noqa: E402
    ImitationConfig,
    actor_state,
    collect_round,
    fit_normalizer,
    fit_student,
    imitation_rounds,
    make_model,
    round_dirs,
)
from training.train import TrainConfig, train  # noqa: E402
from training.vec_env import MultiAgentVecEnv  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Training runs on one torch thread (as the configs say); on a busy machine more threads
    make small updates many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _raw(**imitation: object) -> dict:
    """A tiny config: short kf episodes of 1-2 craft, a 16x16 actor, two DAgger rounds."""
    return {
        "name": "dagger_test",
        "seed": 5,
        "budget_agent_steps": 0,
        "n_envs": 1,
        "max_agents": 2,
        "scenarios": {
            "seed_range": [3_000_000, 3_100_000],
            "generator": {"team_size": [1, 2], "path_length": [200, 300], "static_count": [0, 1]},
        },
        "env": {"tracker": "kf", "max_steps": 60},
        "ppo": {"policy_kwargs": {"net_arch": [16, 16], "activation_fn": "relu"}},
        "imitation": {
            "expert": "path_following",
            "iterations": 2,
            "agent_steps_per_iteration": 150,
            "beta": [1.0, 0.5],
            "epochs": 3,
            "batch_size": 64,
            **imitation,
        },
    }


def _write(tmp_path: Path, raw: dict) -> Path:
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_fit_normalizer_uses_unit_variance_for_constant_features() -> None:
    x = np.array([[1.0, 5.0, 0.0], [3.0, 5.0, 2.0]], dtype=np.float32)
    n = fit_normalizer(x, clip=10.0)
    assert n.mean.tolist() == [2.0, 5.0, 1.0] and n.var.tolist() == [1.0, 1.0, 1.0]
    # (o - m) / sqrt(v + eps): a constant feature that later moves by 3 reads ~3, not a clipped 10
    assert np.allclose(n(np.array([[2.0, 8.0, 1.0]], dtype=np.float32)), [[0.0, 3.0, 0.0]], atol=1e-6)


def test_fit_student_learns_a_linear_expert() -> None:
    """The squared-error fit drives a linear expert's error far below the action variance."""
    cfg = TrainConfig.from_dict(_raw())
    venv = MultiAgentVecEnv(cfg.sampler, n_envs=1, max_agents=2, seed=0)
    try:
        model = make_model(cfg, venv)
        rng = np.random.default_rng(0)
        n_obs = venv.observation_space.shape[0]
        obs = rng.normal(size=(4000, n_obs)).astype(np.float32)
        w = rng.normal(size=(n_obs, 2)) / np.sqrt(n_obs)
        actions = np.clip(obs @ w * 0.5, -1.0, 1.0).astype(np.float32)
        imitation = ImitationConfig(expert="path_following", epochs=30, batch_size=128, learning_rate=3e-3)
        normalizer = fit_normalizer(obs, clip=10.0)
        stats = fit_student(model, normalizer, obs, actions, imitation, np.random.default_rng(1))
    finally:
        venv.close()
    assert stats["loss_last_epoch"] < 0.05 * float(actions.var(axis=0).sum()) < stats["loss_first_epoch"]


def test_expert_round_labels_every_visited_state_with_the_expert_action() -> None:
    """beta = 1: the executed actions are the expert's, so the labels replay the episode."""
    cfg = TrainConfig.from_dict(_raw(agent_steps_per_iteration=40))
    obs, act, stats = collect_round(cfg, cfg.imitation, 0, None, None)
    assert obs.shape[0] == act.shape[0] == stats["samples"] >= 40
    assert obs.dtype == act.dtype == np.float32 and act.shape[1] == 2
    assert np.all(np.abs(act) <= 1.0) and stats["expert_share_executed"] == 1.0
    again = collect_round(cfg, cfg.imitation, 0, None, None)
    assert np.array_equal(obs, again[0]) and np.array_equal(act, again[1])  # seeded per round
    with pytest.raises(ValueError, match="no student"):
        collect_round(cfg, cfg.imitation, 1, None, None)  # beta 0.5 needs a student


def test_dagger_stage_writes_rounds_resumes_bit_identically_and_loads(tmp_path: Path) -> None:
    from marine_cas_env import parallel_env
    from training.ppo_policy import load_ppo_policy

    config = _write(tmp_path, _raw())
    out = tmp_path / "run"
    summary = train(config, out, progress=False)
    assert summary["agent_steps"] == 0 and "imitation" in summary["note"]
    rounds = imitation_rounds(out / "imitation")
    assert [r["round"] for r in rounds] == [0, 1] and rounds[1]["beta"] == 0.5
    assert 0.0 < rounds[1]["expert_share_executed"] < 1.0
    assert rounds[1]["dataset"] == rounds[0]["samples"] + rounds[1]["samples"]
    final = out / "final"
    assert (final / "policy.json").is_file() and (final / "normalizer.json").is_file()
    assert not (final / "vecnormalize.pkl").exists()
    weights = torch.load(str(final / "policy_weights.pt"), weights_only=True)
    assert torch.all(weights["log_std"] == -1.5)

    # Interrupted after round 0: the rerun continues and ends with the same weights, bit for bit.
    shutil.rmtree(out / "imitation" / "round_001")
    shutil.rmtree(out / "imitation" / "final")
    shutil.rmtree(final)
    (out / "train_summary.json").unlink()
    assert len(round_dirs(out / "imitation")) == 1
    train(config, out, progress=False)
    again = torch.load(str(final / "policy_weights.pt"), weights_only=True)
    assert set(again) == set(weights) and all(torch.equal(again[k], weights[k]) for k in weights)

    env = parallel_env("paper_fig1", tracker="kf", max_steps=5)
    policy = load_ppo_policy(str(final), env)
    observations, infos = env.reset(seed=0)
    actions = policy.act(observations, infos)
    assert set(actions) == set(env.agents) and all(np.all(np.abs(a) <= 1.0) for a in actions.values())


def test_dagger_then_ppo_starts_from_the_student(tmp_path: Path) -> None:
    raw = _raw(iterations=1, beta=[1.0])
    raw.update(
        budget_agent_steps=300,
        ppo={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [16, 16]}},
    )
    summary = train(_write(tmp_path, raw), tmp_path / "run", progress=False)
    assert summary["agent_steps"] >= 300
    assert summary["init_from"]["checkpoint"] == str(tmp_path / "run" / "imitation" / "final")


def test_student_state_round_trips(tmp_path: Path) -> None:
    cfg = TrainConfig.from_dict(_raw())
    venv = MultiAgentVecEnv(cfg.sampler, n_envs=1, max_agents=2, seed=0)
    try:
        model = make_model(cfg, venv)
        state = actor_state(model)
        assert sorted(state) == [
            "action_net.bias",
            "action_net.weight",
            "policy_net.0.bias",
            "policy_net.0.weight",
            "policy_net.2.bias",
            "policy_net.2.weight",
        ]
        assert isinstance(model.policy.mlp_extractor.policy_net[1], torch.nn.ReLU)  # "relu" from YAML
    finally:
        venv.close()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"expert": "ppo_small"}, "not a scripted policy"),
        ({"iterations": 0}, "iterations must be"),
        ({"beta": [1.2]}, "beta must be"),
        ({"beta": []}, "beta must be"),
        ({"learning_rate": 0}, "learning_rate must be"),
        ({"log_std": 3}, "log_std must lie"),
        ({"agent_steps_per_iteration": 10**7}, "at most"),
        ({"wobble": 1}, "unknown"),
        ({"epochs": "many"}, "imitation:"),
    ],
)
def test_bad_imitation_sections_are_refused(change: dict, message: str) -> None:
    raw = _raw()
    raw["imitation"] = {**raw["imitation"], **change}
    with pytest.raises(ValueError, match=message):
        TrainConfig.from_dict(raw)


def test_budget_zero_needs_an_imitation_stage_and_init_from_excludes_it() -> None:
    raw = _raw()
    del raw["imitation"]
    with pytest.raises(ValueError, match="budget_agent_steps must be >= 1"):
        TrainConfig.from_dict(raw)
    raw = _raw()
    raw["init_from"] = "ppo_small"
    with pytest.raises(ValueError, match="not both"):
        TrainConfig.from_dict(raw)
    raw = _raw()
    raw["ppo"]["policy_kwargs"]["activation_fn"] = "swish"
    with pytest.raises(ValueError, match="activation_fn 'swish' is unknown"):
        TrainConfig.from_dict(raw)


def test_shipped_dagger_config_parses() -> None:
    cfg = TrainConfig.from_yaml(REPO / "training" / "configs" / "ppo_dagger.yaml")
    assert cfg.imitation is not None and cfg.imitation.expert == "velocity_obstacle"
    assert json.dumps(cfg.raw)  # plain YAML values only


def test_critic_warmup_keeps_the_students_actor(tmp_path: Path) -> None:
    """During the warm-up PPO trains the critic only: the actor ends as the student left it."""
    raw = _raw(iterations=1, beta=[1.0])
    raw.update(
        budget_agent_steps=300,
        critic_warmup_agent_steps=299,
        ppo={"n_steps": 32, "batch_size": 32, "n_epochs": 2, "policy_kwargs": {"net_arch": [16, 16]}},
    )
    train(_write(tmp_path, raw), tmp_path / "run", progress=False)
    student = torch.load(str(tmp_path / "run" / "imitation" / "final" / "policy_weights.pt"), weights_only=True)
    after = torch.load(str(tmp_path / "run" / "final" / "policy_weights.pt"), weights_only=True)
    assert all(torch.equal(student[k], after[k]) for k in student)
    stats = [json.loads((tmp_path / "run" / d / "normalizer.json").read_text()) for d in ("imitation/final", "final")]
    assert stats[0]["mean"] == stats[1]["mean"] and stats[0]["var"] == stats[1]["var"]  # held too
    from training.warm_start import read_policy_tensors

    before_vf = read_policy_tensors(tmp_path / "run" / "imitation" / "final" / "model.zip")
    after_vf = read_policy_tensors(tmp_path / "run" / "final" / "model.zip")
    assert not torch.equal(before_vf["value_net.weight"], after_vf["value_net.weight"])
    with pytest.raises(ValueError, match="critic_warmup_agent_steps must lie"):
        TrainConfig.from_dict({**raw, "critic_warmup_agent_steps": 300})


def test_expert_probe_scores_held_out_episodes(tmp_path: Path) -> None:
    from training.expert_probe import probe

    result = probe(_write(tmp_path, _raw()), "path_following", pairs=200, epochs=2)
    assert result["pairs"] >= 200 and result["episodes"] >= 1
    assert len(result["held_out_mse"]) == len(result["held_out_variance"]) == 2
    assert all(x >= 0.0 for x in result["held_out_mse"] + result["held_out_variance"])
    with pytest.raises(ValueError, match="held_out must lie"):
        probe(_write(tmp_path, _raw()), "path_following", pairs=50, epochs=1, held_out=1.5)
