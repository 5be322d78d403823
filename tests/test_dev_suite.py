"""The held-out development set: files that load, match the generator, and avoid the evaluation block."""

from __future__ import annotations

from pathlib import Path

import pytest

from marine_cas_env.scenarios.io import scenario_to_dict
from marine_cas_env.scenarios.random_gen import random_scenario
from marine_cas_env.scenarios.registry import get_scenario
from marine_cas_env.scenarios.suites import get_suite, random_200_params
from training.dev_suite import write_dev_suite


def test_dev_suite_files_round_trip_the_generator(tmp_path: Path) -> None:
    paths = write_dev_suite(tmp_path, start=2_900_500, count=2)
    assert [p.name for p in paths] == ["dev_2900500.yaml", "dev_2900501.yaml"]
    for k, path in enumerate(paths):
        want = random_scenario(2_900_500 + k, random_200_params(k), name=f"dev_{2_900_500 + k}")
        got = get_scenario(str(path))
        assert len(got.vessels) == 1 + k  # team size 1 + k % 6, as in random-200
        assert scenario_to_dict(got)["vessels"] == scenario_to_dict(want)["vessels"]
    assert len(get_suite(str(tmp_path))) == 2


def test_dev_suite_refuses_the_evaluation_block_and_empty_sets(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        write_dev_suite(tmp_path, start=10_000, count=3)
    with pytest.raises(ValueError, match="count must be >= 1"):
        write_dev_suite(tmp_path, count=0)
