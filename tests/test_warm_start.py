"""Warm start (``init_from``): weights read without unpickling, shape checks, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from training.policy_format import load_safe_actor  # noqa: E402
from training.ppo_policy import ObservationNormalizer, shipped_checkpoints  # noqa: E402
from training.train import TrainConfig  # noqa: E402
from training.vec_env import MaskedVecNormalize  # noqa: E402
from training.warm_start import WarmStart, apply_warm_start  # noqa: E402


class _Box(gym.Env):
    def __init__(self, n_obs: int) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.zeros(self.observation_space.shape, np.float32), 0.0, True, False, {}


def _model(net: list[int], n_obs: int = 92) -> tuple[PPO, MaskedVecNormalize]:
    venv = MaskedVecNormalize(DummyVecEnv([lambda: _Box(n_obs)]))
    return PPO("MlpPolicy", venv, device="cpu", policy_kwargs={"net_arch": net}, n_steps=8, batch_size=8), venv


def test_warm_start_reproduces_the_shipped_actor_and_normaliser() -> None:
    model, venv = _model([64, 64])
    record = apply_warm_start(WarmStart("ppo_small", log_std=-1.0, obs_count=500.0), model, venv)
    folder = shipped_checkpoints()["ppo_small"]
    actor, _, _ = load_safe_actor(folder)
    normalizer = ObservationNormalizer.from_json(folder / "normalizer.json")
    np.testing.assert_array_equal(venv.obs_rms.mean, normalizer.mean)
    assert venv.obs_rms.count == 500.0 and record["normalizer"]["obs_count"] == 500.0
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = normalizer(rng.normal(size=92).astype(np.float32) * 5)
        ours, _ = model.predict(obs, deterministic=True)
        theirs, _ = actor.predict(obs)
        np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(model.policy.log_std.detach().numpy(), [-1.0, -1.0])


def test_architecture_mismatch_is_named() -> None:
    model, venv = _model([128, 128])
    with pytest.raises(ValueError, match=r"does not fit.*policy_net.0.weight: checkpoint \(64, 92\) vs run \(128, 92\)"):
        apply_warm_start(WarmStart("ppo_small"), model, venv)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"checkpoint": "ppo_small", "lr": 1}, "unknown.*lr"),
        ({"log_std": -1.0}, "needs 'checkpoint'"),
        ({"checkpoint": "ppo_small", "log_std": "big"}, "log_std"),
        ({"checkpoint": "ppo_small", "obs_count": 0}, "obs_count"),
        (3, "checkpoint name/folder or a mapping"),
        ({"checkpoint": "ppo_small", "reset_action_rows": [-1]}, "reset_action_rows"),
        ({"checkpoint": "ppo_small", "reset_action_rows": "0"}, "reset_action_rows"),
    ],
)
def test_bad_init_from(raw: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TrainConfig.from_dict({"budget_agent_steps": 10, "init_from": raw})


def test_unknown_checkpoint_lists_the_shipped_ones(tmp_path: object) -> None:
    with pytest.raises(FileNotFoundError, match="shipped: .*ppo_small"):
        WarmStart("no_such_policy").folder()


def test_reset_action_rows_zero_that_mean_only() -> None:
    model, venv = _model([64, 64])
    apply_warm_start(WarmStart("ppo_small", reset_action_rows=(0,)), model, venv)
    reference, _ = _model([64, 64])
    apply_warm_start(WarmStart("ppo_small"), reference, venv)
    obs = np.random.default_rng(1).normal(size=(4, 92)).astype(np.float32)
    ours, _ = model.predict(obs, deterministic=True)
    theirs, _ = reference.predict(obs, deterministic=True)
    np.testing.assert_array_equal(ours[:, 0], 0.0)  # surge mean 0 everywhere: half the speed limit
    np.testing.assert_array_equal(ours[:, 1], theirs[:, 1])  # yaw unchanged
    with pytest.raises(ValueError, match="has 2 components"):
        apply_warm_start(WarmStart("ppo_small", reset_action_rows=(2,)), model, venv)
