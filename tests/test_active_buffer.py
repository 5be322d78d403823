"""The rollout buffer that trains only on live craft's decisions (``training/active_buffer.py``)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.buffers import RolloutBuffer  # noqa: E402

from training.active_buffer import ActiveRolloutBuffer  # noqa: E402
from training.train_config import TrainConfig  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "training" / "configs" / "smoke.yaml"
STEPS, SLOTS = 8, 5


def _filled(cls: type, acted: np.ndarray | None = None) -> RolloutBuffer:
    """A full buffer whose observation of step t, slot k is the number 10 t + k."""
    buffer = cls(STEPS, spaces.Box(-1e6, 1e6, (1,)), spaces.Box(-1, 1, (2,)), device="cpu", n_envs=SLOTS)
    for t in range(STEPS):
        if acted is not None:
            buffer.mark([{"acted": bool(a)} for a in acted[t]])
        obs = (10 * t + np.arange(SLOTS, dtype=np.float32)).reshape(SLOTS, 1)
        buffer.add(obs, np.zeros((SLOTS, 2)), np.zeros(SLOTS), np.zeros(SLOTS), torch.zeros(SLOTS), torch.zeros(SLOTS))
    buffer.compute_returns_and_advantage(torch.zeros(SLOTS), np.zeros(SLOTS, dtype=bool))
    return buffer


def _batches(buffer: RolloutBuffer, seed: int, batch_size: int) -> list[np.ndarray]:
    np.random.seed(seed)  # noqa: NPY002  (SB3's buffers draw their minibatches from the global RNG)
    return [b.observations.numpy().reshape(-1).copy() for b in buffer.get(batch_size)]


def test_unmarked_buffer_gives_sb3_minibatches_bit_for_bit() -> None:
    ours, sb3 = _batches(_filled(ActiveRolloutBuffer), 5, 7), _batches(_filled(RolloutBuffer), 5, 7)
    assert len(ours) == len(sb3) == 6
    assert all(np.array_equal(a, b) for a, b in zip(ours, sb3, strict=True))


def test_minibatches_hold_each_active_transition_once_and_no_padding() -> None:
    rng = np.random.default_rng(0)
    acted = rng.random((STEPS, SLOTS)) < 0.6
    acted[0, 0] = True
    buffer = _filled(ActiveRolloutBuffer, acted)
    assert buffer.active_fraction == pytest.approx(acted.mean())
    for epoch in range(2):  # every epoch (a new get) draws the same set again
        batches = _batches(buffer, epoch, 4)
        seen = np.sort(np.concatenate(batches))
        expected = np.sort([10 * t + k for t in range(STEPS) for k in range(SLOTS) if acted[t, k]]).astype(np.float32)
        assert np.array_equal(seen, expected)
        assert all(len(b) == 4 for b in batches[:-1]) and 1 <= len(batches[-1]) <= 4
    buffer.reset()
    assert buffer.active.all()  # a new rollout starts unmarked


def test_mark_needs_one_info_per_slot_and_padding_in_loss_must_be_a_bool() -> None:
    buffer = _filled(ActiveRolloutBuffer)
    with pytest.raises(ValueError, match=r"one info per env slot \(5\), got 3"):
        buffer.mark([{}, {}, {}])
    raw = yaml.safe_load(SMOKE.read_text())
    raw["ppo"]["padding_in_loss"] = "no"
    with pytest.raises(ValueError, match="padding_in_loss must be true or false, got 'no'"):
        TrainConfig.from_dict(raw)


def test_training_without_padding_logs_the_share_trained_on(tmp_path: Path) -> None:
    """The smoke config (padding_in_loss false by default) trains on part of each rollout only."""
    from training.train import train

    raw = yaml.safe_load(SMOKE.read_text())
    raw["evaluation"] = {}
    raw["budget_agent_steps"] = 800
    config = tmp_path / "short.yaml"
    config.write_text(yaml.safe_dump(raw))
    train(config, tmp_path / "run", progress=False)
    (progress,) = (tmp_path / "run" / "tb").glob("smoke_0/progress.csv")
    with open(progress) as fh:
        shares = [float(row["train/active_fraction"]) for row in csv.DictReader(fh) if row.get("train/active_fraction")]
    assert shares and all(0.0 < s < 1.0 for s in shares)  # teams of 1-3 in 3 slots: some padding


def test_sb3_keywords_take_the_buffer_from_the_merged_config_only() -> None:
    """One default: ``TrainConfig.ppo`` merges ``padding_in_loss: false``; a section without the
    key is refused instead of silently taking SB3's buffer."""
    from training.policy_format import sb3_ppo_kwargs
    from training.train_config import PPO_DEFAULTS

    merged = TrainConfig.from_yaml(SMOKE).ppo
    assert merged["padding_in_loss"] is PPO_DEFAULTS["padding_in_loss"] is False
    assert sb3_ppo_kwargs(merged)["rollout_buffer_class"] is ActiveRolloutBuffer
    assert "rollout_buffer_class" not in sb3_ppo_kwargs({**merged, "padding_in_loss": True})
    bare = {k: v for k, v in merged.items() if k != "padding_in_loss"}
    with pytest.raises(KeyError, match="padding_in_loss is missing"):
        sb3_ppo_kwargs(bare)
