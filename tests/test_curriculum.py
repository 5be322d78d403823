"""Curriculum stages that change generator ranges (clutter, team size) beside traffic density."""

from __future__ import annotations

import numpy as np
import pytest

from training.train import TrainConfig
from training.vec_env import CurriculumStage, ScenarioSampler


def _sampler() -> ScenarioSampler:
    return ScenarioSampler(
        seed_range=(1_000_000, 2_000_000),
        generator={"static_count": [1, 4], "team_size": [1, 6]},
        curriculum=(
            CurriculumStage(0.2, (0.0, 1.0), {"team_size": [1, 2], "static_count": [0, 1]}),
            CurriculumStage(1.0, (0.5, 8.0)),
        ),
    )


def test_stage_overrides_apply_only_in_their_stage() -> None:
    s = _sampler()
    early, late = s.params_at(0.1), s.params_at(0.5)
    assert early.team_size == (1, 2) and early.static_count == (0, 1) and early.traffic_density == (0.0, 1.0)
    assert late.team_size == (1, 6) and late.static_count == (1, 4) and late.traffic_density == (0.5, 8.0)
    assert s.max_team_size == 6
    rng = np.random.default_rng(0)
    for _ in range(10):
        scenario, _ = s.sample(rng, 0.1)
        assert 1 <= len(scenario.vessels) <= 2


def test_max_team_size_covers_every_stage() -> None:
    s = ScenarioSampler(
        seed_range=(1_000_000, 2_000_000),
        generator={"team_size": [1, 3]},
        curriculum=(CurriculumStage(0.5, (0.0, 1.0)), CurriculumStage(1.0, (0.5, 2.0), {"team_size": [1, 5]})),
    )
    assert s.max_team_size == 5


def test_bad_stage_generator_option_is_named() -> None:
    with pytest.raises(ValueError, match="unknown curriculum generator option.*team_sizes"):
        ScenarioSampler(
            seed_range=(1_000_000, 2_000_000),
            curriculum=(CurriculumStage(1.0, (0.0, 1.0), {"team_sizes": [1, 2]}),),
        )


def test_config_parses_stage_generator_and_rejects_unknown_keys() -> None:
    raw = {
        "budget_agent_steps": 1000,
        "scenarios": {
            "curriculum": [
                {"until": 0.5, "traffic_density": [0, 1], "generator": {"static_count": [0, 1]}},
                {"until": 1.0, "traffic_density": [0.5, 4]},
            ]
        },
    }
    cfg = TrainConfig.from_dict(raw)
    assert cfg.sampler.params_at(0.1).static_count == (0, 1)
    raw["scenarios"]["curriculum"][1]["density"] = 3  # type: ignore[index]
    with pytest.raises(ValueError, match="unknown key.*density"):
        TrainConfig.from_dict(raw)
