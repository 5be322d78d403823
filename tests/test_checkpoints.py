"""The safe checkpoint format (docs/checkpoints.md): round trip, refusal of pickles, no SB3 at inference."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")

from training.policy_format import (  # noqa: E402
    POLICY_JSON,
    WEIGHTS_FILE,
    CheckpointFormatError,
    load_safe_actor,
)
from training.ppo_policy import (  # noqa: E402
    NORMALIZER_JSON,
    SHIPPED_CHECKPOINT,
    ObservationNormalizer,
    PPOController,
    UntrustedCheckpointError,
    load_model,
    load_ppo_policy,
    resolve_checkpoint,
)
from training.trust import TRUST_ENV_VAR, trust_from_env, trust_requested, trusting  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
OBS_DIM = 92


class _WritesFile:
    """Pickles to ``exec(code)``: unpickling it writes ``marker`` (the attack of a crafted checkpoint)."""

    def __init__(self, marker: Path) -> None:
        self.code = f"open({str(marker)!r}, 'w').write('pwned')"

    def __reduce__(self) -> tuple:
        return (exec, (self.code,))


def _malicious_zip(folder: Path, marker: Path) -> Path:
    """A ``model.zip`` whose ``data`` entry holds a serialized object that runs code when SB3 loads it."""
    folder.mkdir(parents=True, exist_ok=True)
    payload = base64.b64encode(pickle.dumps(_WritesFile(marker))).decode()
    data = {"policy_class": {":type:": "<class 'type'>", ":serialized:": payload}}
    path = folder / "model.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", json.dumps(data))
        zf.writestr("_stable_baselines3_version", "2.9.2")
    return path


def _observations(n: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return list((40.0 * rng.standard_normal((n, OBS_DIM))).astype(np.float32))


def _tiny_sb3_checkpoint(folder: Path, seed: int = 3) -> tuple[object, ObservationNormalizer]:
    """A small SB3 PPO (ReLU 32x16, weights scaled so clipping bites) saved as ``model.zip`` + normaliser."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    class Dummy(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(OBS_DIM, np.float32), {}

        def step(self, action):
            return np.zeros(OBS_DIM, np.float32), 0.0, True, False, {}

    model = PPO(
        "MlpPolicy",
        Dummy(),
        n_steps=16,
        batch_size=16,
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": {"pi": [32, 16], "vf": [8]}, "activation_fn": torch.nn.ReLU},
    )
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in [*model.policy.mlp_extractor.policy_net.parameters(), *model.policy.action_net.parameters()]:
            p.copy_(torch.randn(p.shape, generator=gen) * 0.12)
    folder.mkdir(parents=True, exist_ok=True)
    model.save(str(folder / "model.zip"))
    rng = np.random.default_rng(seed)
    normalizer = ObservationNormalizer(
        mean=rng.normal(size=OBS_DIM), var=rng.uniform(0.5, 30.0, OBS_DIM), clip=10.0, epsilon=1e-8
    )
    normalizer.to_json(folder / NORMALIZER_JSON)
    return model, normalizer


# --------------------------------------------------------------------------- round trip


def test_export_round_trip_gives_the_same_actions_as_sb3(tmp_path: Path) -> None:
    from training.policy_format import MlpActor
    from training.ppo_policy import main

    model, normalizer = _tiny_sb3_checkpoint(tmp_path / "ck")
    with pytest.raises(UntrustedCheckpointError, match="--trust-checkpoint"):
        load_model(tmp_path / "ck", trust_checkpoint=False)
    assert main(["export-safe", str(tmp_path / "nowhere")]) == 2
    assert main(["export-safe", str(tmp_path / "ck")]) == 0
    meta = json.loads((tmp_path / "ck" / POLICY_JSON).read_text())
    assert meta["architecture"]["hidden_sizes"] == [32, 16] and meta["architecture"]["activation"] == "relu"
    actor, loaded_norm = load_model(tmp_path / "ck", trust_checkpoint=False)
    assert isinstance(actor, MlpActor)
    assert np.array_equal(loaded_norm.mean, normalizer.mean) and np.array_equal(loaded_norm.var, normalizer.var)
    safe, sb3 = PPOController(actor, loaded_norm), PPOController(model, normalizer)
    actions = []
    for x in _observations(1500, seed=11):
        a, b = safe.act(x, {}), sb3.act(x, {})
        assert a.dtype == b.dtype == np.float32
        assert np.array_equal(a, b), (a, b)
        actions.append(a)
    actions = np.array(actions)
    # The check means something: actions vary, and many sit on the clipping bounds.
    assert actions.std(axis=0).min() > 0.1 and 0.05 < np.mean(np.abs(actions) == 1.0) < 0.95


def test_exporter_refuses_what_the_safe_actor_cannot_reproduce(tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    from training.policy_format import write_safe_checkpoint

    env = gym.make("Pendulum-v1")
    sde = PPO("MlpPolicy", env, use_sde=True, n_steps=16, batch_size=16, device="cpu", seed=0)
    with pytest.raises(CheckpointFormatError, match="only an unsquashed diagonal Gaussian actor"):
        write_safe_checkpoint(sde.policy, tmp_path, None)
    discrete = gym.make("CartPole-v1")
    with pytest.raises(CheckpointFormatError, match="only flat Box actions"):
        write_safe_checkpoint(PPO("MlpPolicy", discrete, n_steps=16, batch_size=16, device="cpu").policy, tmp_path, None)
    assert not any(tmp_path.iterdir())


def test_shipped_weight_average_matches_its_sb3_export() -> None:
    """``ppo_risk_pace`` ships a weight average: its ``model.zip`` (the run's model carrying the
    averaged actor) acts as the safe format on the same (normalised, feature-extended) inputs."""
    from stable_baselines3 import PPO

    from training.policy_format import load_safe_actor, max_action_difference
    from training.ppo_policy import shipped_checkpoints

    folder = shipped_checkpoints()["ppo_risk_pace"]
    state = json.loads((folder / "state.json").read_text())
    assert state["weight_average"]["half_life_agent_steps"] == 250_000
    actor, spec, normalizer = load_safe_actor(folder)
    assert normalizer == "normalizer.json"
    sb3 = PPO.load(str(folder / "model.zip"), device="cpu")  # the repository's own file
    probes = [row.astype(np.float32) for row in np.random.default_rng(11).normal(size=(300, spec.obs_dim))]
    assert max_action_difference(actor, sb3, probes) < 1e-6


def test_shipped_policy_is_safe_and_matches_its_sb3_export() -> None:
    from stable_baselines3 import PPO

    import marine_cas_env
    from training.policy_format import MlpActor

    assert (SHIPPED_CHECKPOINT / POLICY_JSON).is_file() and (SHIPPED_CHECKPOINT / "model.zip").is_file()
    actor, normalizer = load_model("ppo_small", trust_checkpoint=False)
    assert isinstance(actor, MlpActor)
    sb3 = PPO.load(str(SHIPPED_CHECKPOINT / "model.zip"), device="cpu")
    safe_ctrl, sb3_ctrl = PPOController(actor, normalizer), PPOController(sb3, normalizer)
    worst, n = 0.0, 0
    for x in _observations(1000, seed=5):
        a, b = safe_ctrl.act(x, {}), sb3_ctrl.act(x, {})
        worst = max(worst, float(np.abs(a - b).max()))
        n += 1
    env = marine_cas_env.parallel_env("paper_fig7", max_steps=150)
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {}
        for agent in env.agents:
            a, b = safe_ctrl.act(observations[agent], infos[agent]), sb3_ctrl.act(observations[agent], infos[agent])
            worst = max(worst, float(np.abs(a - b).max()))
            n += 1
            actions[agent] = b
        observations, _, _, _, infos = env.step(actions)
    assert n > 1150 and worst < 1e-6, (n, worst)


def test_shipped_policy_loads_and_acts_without_stable_baselines3() -> None:
    script = """
import sys
import marine_cas_env
from training.ppo_policy import load_ppo_policy
env = marine_cas_env.parallel_env("paper_fig1", max_steps=30)
observations, infos = env.reset(seed=0)
policy = load_ppo_policy("ppo_small", env, trust_checkpoint=False)
policy.reset(0)
while env.agents:
    observations, _, _, _, infos = env.step(policy.act(observations, infos))
print(type(policy.controller(env.possible_agents[0]).model).__name__)
print(sorted(m for m in sys.modules if m.split(".")[0] in ("stable_baselines3", "cloudpickle")))
"""
    env = {k: v for k, v in os.environ.items() if k != TRUST_ENV_VAR}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["MlpActor", "[]"]


CANDIDATES = sorted((REPO / "training" / "candidates").glob("*/seed_*"))


@pytest.mark.parametrize("folder", CANDIDATES, ids=[f"{c.parent.name}/{c.name}" for c in CANDIDATES])
def test_candidate_policies_load_and_act_in_range(folder: Path) -> None:
    """The kept candidates (training/candidates/README.md) are complete safe checkpoints with features."""
    import marine_cas_env

    env = marine_cas_env.parallel_env("paper_fig1", max_steps=5)
    observations, infos = env.reset(seed=0)
    policy = load_ppo_policy(str(folder), env, trust_checkpoint=False)
    policy.reset(0)
    actions = policy.act(observations, infos)
    assert set(actions) == set(env.agents)
    for action in actions.values():
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    assert json.loads((folder / "weight_average.json").read_text())["half_life_agent_steps"] == 250_000


def test_training_writes_the_safe_format(tmp_path: Path) -> None:
    """save_checkpoint writes policy.json + weights beside model.zip, and they act like the model."""
    import torch
    from stable_baselines3 import PPO

    from training.train import save_checkpoint

    model, _ = _tiny_sb3_checkpoint(tmp_path / "src")
    target = save_checkpoint(tmp_path / "ck", model, None, {"agent_steps": 1})
    assert {p.name for p in target.iterdir()} >= {"model.zip", POLICY_JSON, WEIGHTS_FILE, "state.json"}
    actor, norm = load_model(target, trust_checkpoint=False)
    assert norm is None and json.loads((target / POLICY_JSON).read_text())["normalizer"] is None
    reloaded = PPO.load(str(target / "model.zip"), device="cpu")
    for x in _observations(300, seed=2):
        assert np.array_equal(actor.predict(x)[0], reloaded.predict(x, deterministic=True)[0])
    assert torch.equal(actor.log_std, model.policy.log_std.detach())


# --------------------------------------------------------------------------- refusing pickles


def test_crafted_model_zip_is_refused_without_the_flag_and_never_executed(tmp_path: Path, monkeypatch, capsys) -> None:
    import marine_cas_env
    from marine_cas_env.cli import main
    from training.evaluate import EvaluationError, evaluate, resolve_policy

    monkeypatch.delenv(TRUST_ENV_VAR, raising=False)
    marker = tmp_path / "pwned.txt"
    _malicious_zip(tmp_path / "evil", marker)
    env = marine_cas_env.parallel_env("paper_fig1")
    env.reset(seed=0)
    with pytest.raises(UntrustedCheckpointError, match="unpickling.*--trust-checkpoint.*export-safe"):
        load_ppo_policy(str(tmp_path / "evil"), env)
    with pytest.raises(UntrustedCheckpointError):
        resolve_policy(f"ppo:{tmp_path / 'evil' / 'model.zip'}", env)
    assert main(["run", "--scenario", "paper_fig1", "--policy", f"ppo:{tmp_path / 'evil'}", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "--trust-checkpoint" in capsys.readouterr().err
    with pytest.raises((UntrustedCheckpointError, EvaluationError)):
        evaluate("paper", f"ppo:{tmp_path / 'evil'}", tmp_path / "ev", workers=2, progress=False)
    assert not marker.exists()

    # The control: the file really is an attack, which the opt-in lets run (SB3 unpickles it).
    with pytest.raises(Exception):  # noqa: B017 - SB3 fails after the payload ran
        load_ppo_policy(str(tmp_path / "evil"), env, trust_checkpoint=True)
    assert marker.read_text() == "pwned"
    env.close()


def test_crafted_weights_file_is_refused(tmp_path: Path) -> None:
    import hashlib
    import shutil

    import torch

    marker = tmp_path / "pwned.txt"
    folder = tmp_path / "ck"
    shutil.copytree(SHIPPED_CHECKPOINT, folder, ignore=shutil.ignore_patterns("model.zip", "monitor.csv", "*.png"))
    torch.save({"action_net.weight": _WritesFile(marker)}, str(folder / WEIGHTS_FILE))
    meta = json.loads((folder / POLICY_JSON).read_text())
    meta["weights_sha256"] = hashlib.sha256((folder / WEIGHTS_FILE).read_bytes()).hexdigest()
    (folder / POLICY_JSON).write_text(json.dumps(meta))
    with pytest.raises(CheckpointFormatError, match="weights_only"):
        load_model(folder, trust_checkpoint=True)  # trust does not matter: the safe format never unpickles code
    assert not marker.exists()


def _edit_policy_json(folder: Path, edit) -> None:
    meta = json.loads((folder / POLICY_JSON).read_text())
    edit(meta)
    (folder / POLICY_JSON).write_text(json.dumps(meta))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.update(version=2), "version 2 is not supported"),
        (lambda m: m.update(format="other"), "format must be"),
        (lambda m: m.update(weights_sha256="0" * 64), "does not match"),
        (lambda m: m.update(weights="../model.zip"), "plain file name"),
        (lambda m: m["architecture"].update(activation="swish"), "activation 'swish' is not supported"),
        (lambda m: m["architecture"].update(hidden_sizes=[64, 32]), "do not match|shape"),
        (lambda m: m["architecture"].update(obs_dim=0), "obs_dim must be an integer >= 1"),
        (lambda m: m["architecture"].update(squash_output=True), "squash_output must be false"),
        (lambda m: m["architecture"].pop("action_low"), "missing fields \\['action_low'\\]"),
        (lambda m: m["architecture"].update(action_low=[2.0, -1.0]), "exceeds action_high"),
    ],
)
def test_malformed_safe_checkpoints_give_clear_errors(tmp_path: Path, edit, message: str) -> None:
    import shutil

    folder = tmp_path / "ck"
    shutil.copytree(SHIPPED_CHECKPOINT, folder, ignore=shutil.ignore_patterns("model.zip", "monitor.csv", "*.png"))
    _edit_policy_json(folder, edit)
    with pytest.raises(CheckpointFormatError, match=message):
        load_safe_actor(folder)


def test_safe_checkpoint_with_missing_files(tmp_path: Path) -> None:
    import shutil

    folder = tmp_path / "ck"
    shutil.copytree(SHIPPED_CHECKPOINT, folder, ignore=shutil.ignore_patterns("model.zip", "monitor.csv", "*.png"))
    (folder / NORMALIZER_JSON).unlink()
    with pytest.raises(FileNotFoundError, match="normalizer 'normalizer.json'"):
        load_model(folder)
    (folder / WEIGHTS_FILE).unlink()
    with pytest.raises(FileNotFoundError, match="weights 'policy_weights.pt'"):
        load_model(folder)


def test_trust_environment_variable(monkeypatch) -> None:
    monkeypatch.setenv(TRUST_ENV_VAR, "maybe")
    with pytest.raises(ValueError, match=f"{TRUST_ENV_VAR}='maybe' is not understood"):
        trust_from_env()
    monkeypatch.setenv(TRUST_ENV_VAR, "0")
    assert trust_from_env() is False
    with trusting(True):
        assert os.environ[TRUST_ENV_VAR] == "1" and trust_from_env()
    assert os.environ[TRUST_ENV_VAR] == "0"
    monkeypatch.delenv(TRUST_ENV_VAR)
    with trusting(False):
        assert not trust_from_env()
    assert TRUST_ENV_VAR not in os.environ
    with pytest.raises(TypeError, match="trust_checkpoint must be True, False or None"):
        trust_requested(1)  # type: ignore[arg-type]


def test_evaluate_workers_honour_the_trust_flag(tmp_path: Path, monkeypatch) -> None:
    """A trusted SB3-only checkpoint runs in spawned workers; the flag reaches them."""
    from training.evaluate import evaluate

    monkeypatch.delenv(TRUST_ENV_VAR, raising=False)
    _tiny_sb3_checkpoint(tmp_path / "zip_only")
    spec = f"ppo:{tmp_path / 'zip_only'}"
    suite = tmp_path / "short"
    suite.mkdir()
    for k in range(2):  # two short one-craft scenarios (a few dozen steps each)
        (suite / f"s{k}.yaml").write_text(
            f"schema_version: 1\nname: short_{k}\npath:\n  waypoints: [[0.0, 0.0], [{30 + 10 * k}.0, 0.0]]\n"
            "vessels:\n- along_offset: 0.0\nmission_speed: 1.5\n"
        )
    with pytest.raises(UntrustedCheckpointError):
        evaluate(str(suite), spec, tmp_path / "refused", workers=2, progress=False)
    result = evaluate(str(suite), spec, tmp_path / "ok", workers=2, progress=False, trust_checkpoint=True)
    assert result.ran == 2 and all(r["steps"] > 0 for r in result.records)


def test_docs_snippets_give_the_shipped_policy_actions(monkeypatch, tmp_path: Path) -> None:
    """The Python blocks of docs/checkpoints.md work: plain SB3 + JSON normaliser and torch alone
    give ``ppo_small``'s actions, the features block gives ``ppo_risk``'s, and the action-prior
    block after it gives those of ``ppo_risk`` with an ``action_prior.json`` added."""
    import re

    import marine_cas_env
    from training.action_prior import ActionPrior

    text = (REPO / "docs" / "checkpoints.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 4
    monkeypatch.chdir(REPO)
    env = marine_cas_env.parallel_env("paper_fig1")
    observations, infos = env.reset(seed=0)
    policy = load_ppo_policy("ppo_small", env)
    policy.reset(0)
    for _ in range(60):
        observations, _, _, _, infos = env.step(policy.act(observations, infos))
    agent = env.agents[0]
    want = policy.controller(agent).act(observations[agent], infos[agent])
    risk = load_ppo_policy("ppo_risk", env)
    risk.reset(0)
    want_risk = risk.act(observations, infos)[agent]
    residual = tmp_path / "ppo_risk_residual"
    shutil.copytree(resolve_checkpoint("ppo_risk").parent, residual)
    ActionPrior(residual_scale=0.5).write(residual)
    want_residual = load_ppo_policy(str(residual), env).act(observations, infos)[agent]
    assert np.max(np.abs(want_residual - want_risk)) > 1e-3
    for k, expected in enumerate((want, want, want_risk)):
        namespace = {"obs": observations[agent], "env": env}
        exec(compile(blocks[k], "docs/checkpoints.md", "exec"), namespace)  # noqa: S102 - our own doc
        got = np.clip(np.asarray(namespace["action"], dtype=np.float64), -1.0, 1.0)
        assert np.max(np.abs(got - expected)) < 1e-6
    # The action-prior block continues the features block's namespace.
    namespace["folder"] = str(residual)
    exec(compile(blocks[3], "docs/checkpoints.md", "exec"), namespace)  # noqa: S102 - our own doc
    assert np.max(np.abs(np.asarray(namespace["action"], dtype=np.float64) - want_residual)) < 1e-6
    env.close()
