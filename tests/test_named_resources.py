"""Shipped checkpoints and configs by name (package data, any working directory), and file suites."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from marine_cas_env.cli import main as cli_main
from marine_cas_env.scenarios.suites import file_suite, get_suite
from training.evaluate import evaluate
from training.ppo_policy import resolve_checkpoint, shipped_checkpoints
from training.train_cli import resolve_config, shipped_configs


def test_shipped_checkpoint_and_configs_resolve_from_any_directory(tmp_path: Path) -> None:
    assert "ppo_small" in shipped_checkpoints()
    assert {"smoke", "ppo_small"} <= set(shipped_configs())
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert resolve_checkpoint("ppo_small").name == "policy.json"  # the safe format
        assert resolve_checkpoint("training/checkpoints/ppo_small") == resolve_checkpoint("ppo_small")
        assert resolve_config("smoke").name == "smoke.yaml"
        assert resolve_config("training/configs/smoke.yaml") == resolve_config("smoke")
        with pytest.raises(FileNotFoundError, match="shipped policy name: .*ppo_small"):
            resolve_checkpoint("no_such_policy")
        with pytest.raises(ValueError, match="shipped configs: .*smoke"):
            resolve_config("nothing.yaml")
    finally:
        os.chdir(here)


def test_list_shows_the_learned_policies(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["list"]) == 0
    assert "ppo:ppo_small" in capsys.readouterr().out


def test_file_suites_from_a_folder_and_a_file(tmp_path: Path) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for name in ("imazu_01", "imazu_02"):
        assert cli_main(["export", name, str(folder / f"{name}.yaml")]) == 0
    (folder / "notes.txt").write_text("not a scenario")
    suite = get_suite(str(folder))
    assert suite.episode_ids == ("files/imazu_01.yaml", "files/imazu_02.yaml")
    assert len(file_suite(folder / "imazu_02.yaml")) == 1
    result = evaluate(str(folder), "path_following", tmp_path / "run", workers=1, progress=False)
    assert result.summary["episodes"] == 2
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no scenario file"):
        file_suite(tmp_path / "empty")
    with pytest.raises(ValueError, match="unknown suite"):
        get_suite(str(tmp_path / "missing"))
