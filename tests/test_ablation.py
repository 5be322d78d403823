"""The ablation runner and table (``training/ablation.py``) and its RESULTS.md section."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from training.ablation import (
    ABLATION_FILE,
    ablation_section,
    ablation_specs,
    ablation_switches,
    ablation_table,
    main,
    run_ablation,
)


def test_specs_cover_every_switch_and_reject_unknown_ones() -> None:
    from baselines.cas_params import CASParams

    switches = ablation_switches()
    assert {"escape_commit", "team_follow", "plan_validation"} <= set(switches)
    # every switch is a boolean CASParams field that cas has on
    for s in switches:
        assert getattr(CASParams(), s) is True
    specs = ablation_specs()
    assert specs[:2] == ["cas", "cas_paper"] and specs[2:] == [f"cas_without:{s}" for s in switches]
    assert ablation_specs(["team_follow"]) == ["cas", "cas_paper", "cas_without:team_follow"]
    with pytest.raises(ValueError, match="unknown switch.*expected some of"):
        ablation_specs(["warp_drive"])


def _summary(episodes: int, collisions: int, completion: float) -> dict[str, object]:
    return {
        "episodes": episodes,
        "collision_episodes": collisions,
        "collision_rate": collisions / episodes,
        "collisions_vessel": collisions,
        "collisions_static": 0,
        "collisions_teammate": 0,
        "completion_rate": completion,
        "colreg_compliance_rate": None,
        "mean_speed_ratio": 1.0,
        "mean_replans": 2.0,
        "mean_emergencies": 0.5,
    }


def test_table_shows_differences_to_cas() -> None:
    table = ablation_table(
        {
            "cas": _summary(24, 1, 0.958),
            "cas_paper": _summary(24, 5, 0.5),
            "cas_without:team_follow": _summary(24, 1, 0.875),
        }
    )
    rows = table.splitlines()
    assert len(rows) == 5
    assert rows[2].startswith("| `cas` | 24 | 1 (4.2 %) | - |")
    assert "| 5 (20.8 %) | +4 |" in rows[3] and "| 50.0 % | -45.8 pt |" in rows[3]
    assert "| 1 (4.2 %) | +0 |" in rows[4] and "-8.3 pt" in rows[4]
    assert "n/a" in rows[2]  # no give-way encounter: no COLREG figure


def test_run_resume_reference_and_section(tmp_path: Path) -> None:
    out = tmp_path / "abl"
    summaries = run_ablation("paper", 1, out, workers=1, switches=["team_follow"], progress=False)
    assert list(summaries) == ["cas", "cas_paper", "cas_without:team_follow"]
    assert all(s["episodes"] == 1 for s in summaries.values())
    manifest = json.loads((out / ABLATION_FILE).read_text())
    assert manifest["suite"] == "paper" and manifest["episodes"] == 1
    assert "--switches team_follow" in manifest["command"]
    assert not any(r["first_episodes_of_full_run"] for r in manifest["runs"].values())
    # The cas runs of the first call serve as "full runs" of a 1-episode reference.
    again = run_ablation(
        "paper", 1, tmp_path / "abl2", workers=1, switches=[], reference_runs=out, progress=False
    )
    assert again["cas"]["collision_episodes"] == summaries["cas"]["collision_episodes"]
    assert again["cas_paper"]["completion_rate"] == summaries["cas_paper"]["completion_rate"]
    runs = json.loads((tmp_path / "abl2" / ABLATION_FILE).read_text())["runs"]
    assert all(r["first_episodes_of_full_run"] for r in runs.values())
    assert not (tmp_path / "abl2" / "cas").exists()  # nothing was run again
    section = ablation_section(out)
    assert section is not None and section.startswith("## Ablation of the `cas` additions (`paper`, first 1 episodes)")
    assert "`cas_without:team_follow`" in section and manifest["command"] in section
    assert ablation_section(tmp_path / "nowhere") is None


def test_results_md_includes_the_ablation_section(tmp_path: Path) -> None:
    from training.results import main as results_main

    abl = tmp_path / "abl"
    abl.mkdir()
    manifest = {
        "suite": "random-200",
        "episodes": 24,
        "command": "python -m training.ablation --episodes 24",
        "summaries": {"cas": _summary(24, 1, 0.958), "cas_without:team_follow": _summary(24, 2, 0.9)},
    }
    (abl / ABLATION_FILE).write_text(json.dumps(manifest))
    out = tmp_path / "RESULTS.md"
    argv = ["--suites", "paper", "--policies", "path_following", "--episodes", "1", "--workers", "1"]
    argv += ["--runs-dir", str(tmp_path / "runs"), "--out", str(out), "--quiet", "--ablation-dir", str(abl)]
    assert results_main(argv) == 0
    text = out.read_text()
    assert "## Ablation of the `cas` additions (`random-200`, first 24 episodes)" in text
    assert "| `cas_without:team_follow` | 24 | 2 (8.3 %) | +1 |" in text
    assert f"--ablation-dir {abl}" in text


def test_bad_input_gets_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--suite", "paper", "--episodes", "9", "--out", "/nonexistent/x"]) == 2
    assert "episodes must be an integer in [1, 3]" in capsys.readouterr().err
    assert main(["--switches", "warp_drive"]) == 2
    assert "unknown switch" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown suite"):
        run_ablation("no-such-suite", 1, "/nonexistent/x")
