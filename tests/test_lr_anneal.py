"""The learning-rate annealing of ``ppo.learning_rate_final`` (training/train.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from training.train import annealed_learning_rate, train  # noqa: E402
from training.train_config import TrainConfig  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def test_linear_schedule_and_default() -> None:
    ppo = {"learning_rate": 3e-4, "learning_rate_final": 1e-5}
    assert annealed_learning_rate(ppo, 0.0) == pytest.approx(3e-4)
    assert annealed_learning_rate(ppo, 0.5) == pytest.approx(1.55e-4)
    assert annealed_learning_rate(ppo, 1.0) == pytest.approx(1e-5)
    assert annealed_learning_rate(ppo, 2.0) == pytest.approx(1e-5)
    assert annealed_learning_rate({"learning_rate": 3e-4, "learning_rate_final": None}, 0.5) is None


@pytest.mark.parametrize("bad", [0.0, -1e-4, "fast", True])
def test_bad_final_rate_is_refused(bad: object) -> None:
    raw = yaml.safe_load((REPO / "training" / "configs" / "smoke.yaml").read_text())
    raw["ppo"]["learning_rate_final"] = bad
    with pytest.raises(ValueError, match="learning_rate_final"):
        TrainConfig.from_dict(raw)


def test_optimizer_follows_the_schedule(tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    raw = yaml.safe_load((REPO / "training" / "configs" / "smoke.yaml").read_text())
    raw["ppo"]["learning_rate"] = 1e-3
    raw["ppo"]["learning_rate_final"] = 1e-4
    raw.pop("evaluation", None)
    config = tmp_path / "anneal.yaml"
    config.write_text(yaml.safe_dump(raw))
    summary = train(config, tmp_path / "run", progress=False)
    model = PPO.load(str(tmp_path / "run" / "final" / "model.zip"), device="cpu")
    # The last rollout started before the budget was reached, at progress p < 1: the rate set
    # then lies between the two ends, below the start.
    rate = model.policy.optimizer.param_groups[0]["lr"]
    assert 1e-4 <= rate < 1e-3
    steps = summary["agent_steps"]
    assert steps >= raw["budget_agent_steps"]
