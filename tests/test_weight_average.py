"""The exponential moving average of the actor's weights (``training/weight_average.py``)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from training.train_config import TrainConfig  # noqa: E402
from training.weight_average import EMA_DIR, EMA_JSON, ActorWeightAverage, WeightAverageConfig  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "training" / "configs" / "smoke.yaml"


def _fake_policy() -> SimpleNamespace:
    """The three parts of an SB3 actor that the average reads."""
    nn = torch.nn
    return SimpleNamespace(
        mlp_extractor=SimpleNamespace(policy_net=nn.Sequential(nn.Linear(3, 4), nn.Tanh())),
        action_net=nn.Linear(4, 2),
        log_std=nn.Parameter(torch.zeros(2)),
    )


def _fill(policy: SimpleNamespace, value: float) -> None:
    with torch.no_grad():
        for p in [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]:
            p.fill_(value)


def test_update_is_the_half_life_average() -> None:
    """w_bar <- d w_bar + (1 - d) w with d = 0.5 ** (gap / h), on every actor tensor."""
    policy = _fake_policy()
    _fill(policy, 0.0)
    average = ActorWeightAverage(WeightAverageConfig(half_life_agent_steps=1000), policy, agent_steps=0)
    assert set(average.tensors) == {
        "policy_net.0.weight", "policy_net.0.bias", "action_net.weight", "action_net.bias", "log_std"
    }
    _fill(policy, 1.0)
    assert average.update(policy, 1000) == 0.5
    assert all(bool((t == 0.5).all()) for t in average.tensors.values())
    _fill(policy, 3.0)
    assert average.update(policy, 3000) == 0.25  # two half-lives: 0.5 * 0.25 + 3 * 0.75
    assert all(bool((t == 2.375).all()) for t in average.tensors.values())
    assert average.update(policy, 3000) == 1.0  # no agent-step since: nothing changes
    assert average.updates == 2 and average.last_agent_steps == 3000
    assert all(bool((t == 2.375).all()) for t in average.tensors.values())
    # the average holds copies: the live weights are untouched, and moving them leaves it alone
    assert bool((policy.action_net.weight == 3.0).all())
    _fill(policy, -7.0)
    assert bool((average.tensors["log_std"] == 2.375).all())


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (250000, "must be a mapping"),
        ({}, "needs exactly 'half_life_agent_steps'"),
        ({"half_life_agent_steps": 100, "decay": 0.9}, r"unknown key\(s\) \['decay'\]"),
        ({"half_life_agent_steps": 0}, "integer >= 1, got 0"),
        ({"half_life_agent_steps": -5}, "integer >= 1"),
        ({"half_life_agent_steps": 2.5e5}, "integer >= 1, got 250000.0"),
        ({"half_life_agent_steps": True}, "integer >= 1, got True"),
        ({"half_life_agent_steps": "250000"}, "integer >= 1"),
    ],
)
def test_bad_weight_average_sections_are_refused(raw: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        WeightAverageConfig.from_raw(raw)
    config = yaml.safe_load(SMOKE.read_text())
    config["weight_average"] = raw
    with pytest.raises(ValueError, match=message):
        TrainConfig.from_dict(config)


def test_training_writes_a_loadable_average_and_resumes_it(tmp_path: Path) -> None:
    """A short run writes ema/ in every checkpoint; a resumed run continues the saved average."""
    import marine_cas_env
    from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
    from training.policy_format import load_safe_actor
    from training.ppo_policy import load_ppo_policy
    from training.train import checkpoint_dirs, train

    raw = yaml.safe_load(SMOKE.read_text())
    raw["weight_average"] = {"half_life_agent_steps": 400}
    raw["evaluation"] = {}
    config = tmp_path / "ema.yaml"
    config.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    summary = train(config, out, progress=False)
    folders = [*checkpoint_dirs(out), out / "final"]
    for folder in folders:
        ema = folder / EMA_DIR
        assert {p.name for p in ema.iterdir()} >= {"policy.json", "policy_weights.pt", "normalizer.json", EMA_JSON}
        assert (ema / "normalizer.json").read_bytes() == (folder / "normalizer.json").read_bytes()
        record = json.loads((ema / EMA_JSON).read_text())
        state = json.loads((folder / "state.json").read_text())
        assert record["half_life_agent_steps"] == 400 and 1 <= record["updates"]
        assert 0 < record["last_update_agent_steps"] <= state["agent_steps"]
        meta = json.loads((ema / "policy.json").read_text())
        assert meta["provenance"]["source"] == "exponential moving average of the actor's weights"
    averaged, _, _ = load_safe_actor(out / "final" / EMA_DIR)
    live, _, _ = load_safe_actor(out / "final")
    pairs = zip(averaged.state_dict().values(), live.state_dict().values(), strict=True)
    gaps = [float((a - b).abs().max()) for a, b in pairs]
    assert max(gaps) > 0  # the average is not the last weights

    env = marine_cas_env.parallel_env(random_scenario(3_950_000, RandomScenarioParams(team_size=(2, 2))), max_steps=20)
    policy = load_ppo_policy(str(out / "final" / EMA_DIR), env)
    observations, infos = env.reset(seed=3_950_000)
    actions = policy.act(observations, infos)
    assert all(env.action_space(a).contains(v) for a, v in actions.items())

    # export_run ships the average: its safe files as written, a model.zip that acts as it does
    from stable_baselines3 import PPO

    from training.policy_format import max_action_difference
    from training.train import export_run
    from training.weight_average import write_averaged_sb3_model

    shipped = export_run(out, tmp_path / "shipped", episodes=[], source="final/ema")
    for name in ("policy.json", "policy_weights.pt", "normalizer.json"):
        assert (shipped / name).read_bytes() == (out / "final" / EMA_DIR / name).read_bytes(), name
    state = json.loads((shipped / "state.json").read_text())
    assert state["weight_average"] == json.loads((out / "final" / EMA_DIR / EMA_JSON).read_text())
    assert state["agent_steps"] == json.loads((out / "final" / "state.json").read_text())["agent_steps"]
    exported = PPO.load(str(shipped / "model.zip"), device="cpu")  # our own file: trusted
    probes = [
        np.asarray(o, dtype=np.float32)
        for o in np.random.default_rng(5).normal(size=(8, averaged.spec.obs_dim))
    ]
    assert max_action_difference(averaged, exported, probes) < 1e-6
    raw_model = PPO.load(str(out / "final" / "model.zip"), device="cpu")
    assert max_action_difference(averaged, raw_model, probes) > 1e-4  # the zip is not the run's raw actor
    with pytest.raises(FileNotFoundError, match="ema/weight_average.json"):
        write_averaged_sb3_model(out / "checkpoints", tmp_path / "nothing.zip")

    # resuming loads the saved average (not a fresh one from the live weights) ...
    newest = checkpoint_dirs(out)[-1]
    saved = json.loads((newest / EMA_DIR / EMA_JSON).read_text())
    raw["budget_agent_steps"] = summary["agent_steps"] + 600
    config.write_text(yaml.safe_dump(raw))
    resumed = train(config, out, resume=True, progress=False)
    record = json.loads((out / "final" / EMA_DIR / EMA_JSON).read_text())
    assert record["updates"] > saved["updates"] and resumed["segment"] == 1
    # ... and refuses a different half-life
    raw["weight_average"] = {"half_life_agent_steps": 800}
    raw["budget_agent_steps"] += 600
    config.write_text(yaml.safe_dump(raw))
    with pytest.raises(ValueError, match="half-life 400 agent-steps, but the config says 800"):
        train(config, out, resume=True, progress=False)


def test_resume_reads_the_saved_tensors(tmp_path: Path) -> None:
    """``resume`` returns exactly the written average, and a checkpoint without one starts afresh."""
    import gymnasium
    from stable_baselines3 import PPO

    env = gymnasium.make("Pendulum-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    config = WeightAverageConfig(half_life_agent_steps=100)
    average = ActorWeightAverage(config, model.policy, 0)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(0.125)
    average.update(model.policy, 37)
    average.write(model.policy, tmp_path, None)
    back = ActorWeightAverage.resume(config, model.policy, tmp_path, 50)
    assert back.last_agent_steps == 37 and back.updates == 1
    assert all(torch.equal(back.tensors[k], average.tensors[k]) for k in average.tensors)
    fresh = ActorWeightAverage.resume(config, model.policy, tmp_path / "elsewhere", 50)
    assert fresh.updates == 0 and fresh.last_agent_steps == 50
    live = dict(model.policy.action_net.state_dict())
    assert torch.equal(fresh.tensors["action_net.weight"], live["weight"])


def test_the_average_does_not_change_training(tmp_path: Path) -> None:
    """The same config with and without weight_average: the run's own weights are the same bits."""
    from training.train import train

    raw = yaml.safe_load(SMOKE.read_text())
    raw["evaluation"] = {}
    finals = []
    for name, average in (("plain", None), ("averaged", {"half_life_agent_steps": 300})):
        if average is not None:
            raw["weight_average"] = average
        config = tmp_path / f"{name}.yaml"
        config.write_text(yaml.safe_dump(raw))
        train(config, tmp_path / name, progress=False)
        finals.append(torch.load(tmp_path / name / "final" / "policy_weights.pt", weights_only=True))
    assert (tmp_path / "averaged" / "final" / EMA_DIR).is_dir() and not (tmp_path / "plain" / "final" / EMA_DIR).exists()
    plain, averaged = finals
    assert set(plain) == set(averaged) and all(torch.equal(plain[k], averaged[k]) for k in plain)
