"""The marine-cas command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from marine_cas_env.cli import main


def test_run_writes_metrics_and_picture(tmp_path) -> None:
    out = tmp_path / "fig6"
    assert (
        main(["run", "--scenario", "paper_fig6", "--policy", "path_following", "--out", str(out), "--quiet"])
        == 0
    )
    metrics = json.loads((out / "metrics.json").read_text())
    assert isinstance(metrics["collisions"], int) and metrics["collisions"] == 1
    assert metrics["mission_completed"] is False
    assert isinstance(metrics["min_separation_m"], float) and metrics["min_separation_m"] <= 0.0
    assert isinstance(metrics["steps"], int) and metrics["steps"] > 10
    assert (out / "trajectory.png").stat().st_size > 10_000


def test_run_with_gif(tmp_path) -> None:
    out = tmp_path / "g"
    args = [
        "run",
        "--scenario",
        "paper_fig6",
        "--policy",
        "path_following",
        "--out",
        str(out),
        "--gif",
        "--quiet",
    ]
    assert main(args) == 0
    assert (out / "episode.gif").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("flag", "value", "expected"),
    [
        ("--scenario", "atlantis", "unknown scenario 'atlantis'; valid: imazu_01"),
        ("--policy", "yolo", "unknown policy 'yolo'; valid:"),
    ],
)
def test_unknown_names_give_one_line_error(tmp_path, capsys, flag, value, expected) -> None:
    assert main(["run", flag, value, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1


def test_list_and_console_script() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "marine_cas_env.cli", "list"], capture_output=True, text=True, check=True
    )
    assert "paper_fig1" in out.stdout and "path_following" in out.stdout


def test_export_validate_and_run_a_scenario_file(tmp_path, capsys) -> None:
    path = tmp_path / "fig6.yaml"
    assert main(["export", "paper_fig6", str(path)]) == 0
    assert main(["validate", str(path)]) == 0
    out = tmp_path / "run"
    assert (
        main(["run", "--scenario", str(path), "--policy", "path_following", "--out", str(out), "--quiet"])
        == 0
    )
    assert json.loads((out / "metrics.json").read_text())["collisions"] == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("radius: 1.2", "radius: -1.2"))
    capsys.readouterr()
    assert main(["validate", str(bad)]) == 1
    assert "vessels[0].params.radius" in capsys.readouterr().err


def test_imazu_cases_are_registered() -> None:
    from marine_cas_env import get_scenario, list_scenarios

    names = [n for n in list_scenarios() if n.startswith("imazu_")]
    assert len(names) == 22 and get_scenario("imazu_01").n_vessels == 1
