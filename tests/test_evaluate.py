"""The evaluation harness: outputs, determinism, resume after SIGKILL, workers, Ray, compare, RESULTS.md."""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import assert_same
from training.compare import compare
from training.evaluate import (
    TIMING_FIELDS,
    EvaluationError,
    check_policy_spec,
    deterministic_part,
    evaluate,
    read_episodes,
    register_policy_prefix,
    resolve_policy,
)

REPO = Path(__file__).resolve().parents[1]
SLICE = 4
"""Episodes of ``imazu`` used by the resume / workers tests (about 1 s each with path_following)."""


def _by_id(records: list[dict]) -> dict[str, dict]:
    return {r["episode_id"]: deterministic_part(r) for r in records}


@pytest.fixture(scope="module")
def imazu_reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """An uninterrupted in-process run of the first SLICE imazu episodes."""
    out = tmp_path_factory.mktemp("imazu_ref")
    result = evaluate("imazu", "path_following", out, episodes=SLICE, progress=False)
    assert result.ran == SLICE and result.resumed == 0
    return _by_id(read_episodes(out / "episodes.jsonl"))


def test_small_evaluation_writes_expected_files(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    result = evaluate("paper", "path_following", out, episodes=2, progress=False, worst_plots=1)
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2
    records = [json.loads(line) for line in lines]
    assert [r["episode_id"] for r in records] == ["paper/paper_fig1", "paper/paper_fig6"]
    expected = {
        "suite",
        "policy",
        "episode_id",
        "scenario",
        "env_seed",
        "version",
        "n_agents",
        "collisions",
        "collided_agents",
        "mission_completed",
        "min_separation_m",
        "steps",
        "time_s",
        "completion_time_s",
        "mean_cross_track_m",
        "mean_formation_error_m",
        "extra_path_length_ratio",
        "path_length_m",
        *TIMING_FIELDS,
    }
    for r in records:
        assert expected <= set(r), expected - set(r)
        assert r["suite"] == "paper" and r["policy"] == "path_following"
    assert records[0]["scenario"] == "paper_fig1" and records[0]["env_seed"] == 29000
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "episodes",
        "collision_rate",
        "collision_rate_ci95",
        "completion_rate",
        "mean_completion_time_s",
        "median_completion_time_s",
        "mean_min_separation_m",
        "mean_extra_path_length_ratio",
        "mean_formation_error_m",
        "mean_cross_track_m",
        "groups",
    ):
        assert key in summary, key
    assert summary["episodes"] == 2 and summary["collision_rate"] == 1.0  # path following hits both
    assert summary == result.summary
    assert set(summary["groups"]) == {
        "n_agents=1",
        "n_agents=3",
    }
    run = json.loads((out / "run.json").read_text())
    assert run["suite"] == "paper" and run["policy"] == "path_following" and run["episodes"] == 2
    assert (out / "summary.csv").read_text().startswith("suite,policy,group,episodes,")
    assert "collision rate" in (out / "summary.md").read_text()
    assert len(list((out / "worst").glob("*.png"))) == 1
    # Rerunning a finished evaluation runs nothing and gives the same summary.
    again = evaluate("paper", "path_following", out, episodes=2, progress=False)
    assert again.ran == 0 and again.resumed == 2
    assert_same(deterministic_part(again.summary), deterministic_part(summary))


def test_two_runs_give_identical_episode_metrics(tmp_path: Path) -> None:
    a = evaluate("paper", "path_following", tmp_path / "a", progress=False)
    b = evaluate("paper", "path_following", tmp_path / "b", progress=False)
    assert len(a.records) == 3
    assert_same(_by_id(a.records), _by_id(b.records))


def test_resume_after_sigkill_gives_the_uninterrupted_set(tmp_path: Path, imazu_reference: dict) -> None:
    out = tmp_path / "killed"
    episodes = out / "episodes.jsonl"
    cmd = [sys.executable, "-m", "training.evaluate", "--suite", "imazu", "--policy", "path_following"]
    cmd += ["--out", str(out), "--episodes", str(SLICE), "--quiet", "--worst-plots", "0"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90.0
        while time.monotonic() < deadline and proc.poll() is None:
            if episodes.exists() and episodes.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.02)
        assert proc.poll() is None, f"evaluation ended before it could be killed: {proc.stderr.read()!r}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    done = episodes.read_bytes().count(b"\n")
    assert 1 <= done < SLICE
    with open(episodes, "ab") as fh:  # a torn last write, as a kill inside write() would leave
        fh.write(b'{"episode_id": "imazu/0')
    with pytest.warns(RuntimeWarning, match="dropped 1"):
        result = evaluate("imazu", "path_following", out, episodes=SLICE, progress=False)
    assert result.resumed == done and result.ran == SLICE - done
    text = episodes.read_text()
    assert text.endswith("\n") and len(text.splitlines()) == SLICE
    assert_same(_by_id(read_episodes(episodes)), imazu_reference)


def test_refuses_to_resume_into_another_evaluation(tmp_path: Path) -> None:
    evaluate("paper", "path_following", tmp_path, episodes=1, progress=False)
    with pytest.raises(EvaluationError, match=r"another evaluation: suite 'paper' \(asked 'imazu'\)"):
        evaluate("imazu", "path_following", tmp_path, episodes=1, progress=False)
    (tmp_path / "run.json").unlink()  # episodes alone also identify the run
    with pytest.raises(EvaluationError, match="holds episodes of suite 'paper'"):
        evaluate("imazu", "path_following", tmp_path, episodes=1, progress=False)


def test_workers_2_equals_workers_1(tmp_path: Path, imazu_reference: dict) -> None:
    result = evaluate("imazu", "path_following", tmp_path, episodes=SLICE, workers=2, progress=False)
    assert [r["episode_id"] for r in result.records] == sorted(imazu_reference)
    assert_same(_by_id(read_episodes(tmp_path / "episodes.jsonl")), imazu_reference)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
def test_ray_backend_equals_local(tmp_path: Path, imazu_reference: dict) -> None:
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        result = evaluate(
            "imazu", "path_following", tmp_path, episodes=2, backend="ray", workers=2, progress=False
        )
    finally:
        ray.shutdown()
    assert result.ran == 2
    expected = {k: v for k, v in imazu_reference.items() if k in ("imazu/01", "imazu/02")}
    assert_same(_by_id(read_episodes(tmp_path / "episodes.jsonl")), expected)


def test_unknown_names_give_one_line_errors(tmp_path: Path) -> None:
    from training.cli_commands import add_evaluate_arguments, cmd_evaluate

    with pytest.raises(ValueError, match=r"unknown suite 'atlantis'; expected one of \['paper'"):
        evaluate("atlantis", "path_following", tmp_path)
    with pytest.raises(ValueError, match="unknown policy 'yolo'; valid: .*path_following") as info:
        evaluate("paper", "yolo", tmp_path)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="unknown policy prefix 'zzz' in 'zzz:model.zip'; valid prefixes"):
        check_policy_spec("zzz:model.zip")
    with pytest.raises(EvaluationError, match="policy 'ppo:nowhere.zip' cannot be built: ") as info:
        evaluate("paper", "ppo:nowhere.zip", tmp_path / "ppo")
    assert "\n" not in str(info.value) and not (tmp_path / "ppo").exists()
    with pytest.raises(ValueError, match="episodes must be an integer in 1..3"):
        evaluate("paper", "path_following", tmp_path, episodes=4)
    parser = argparse.ArgumentParser()
    add_evaluate_arguments(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["evaluate", "--suite", "atlantis", "--policy", "path_following", "--out", str(tmp_path)]
    )
    with pytest.raises(ValueError, match="unknown suite 'atlantis'; valid: paper, imazu") as info:
        cmd_evaluate(args)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "run.json").exists()


def make_labelled_path_following(argument: str, env: object) -> object:
    """Resolver of the test prefix ``labelled:NAME``: path following, named NAME."""
    from baselines import make_policy

    policy = make_policy("path_following", env)
    policy.name = argument
    return policy


def test_policy_prefix_resolution_reaches_worker_processes(tmp_path: Path) -> None:
    import marine_cas_env
    from training.evaluate import POLICY_PREFIXES

    with pytest.raises(ValueError, match="package.module:function"):
        register_policy_prefix("bad", "no_colon")
    register_policy_prefix("labelled", "tests.test_evaluate:make_labelled_path_following")
    try:
        assert resolve_policy("labelled:pf", marine_cas_env.parallel_env("paper_fig6")).name == "pf"
        # workers=2: a spawned process resolves the prefix registered here.
        result = evaluate("paper", "labelled:pf", tmp_path / "w", episodes=1, workers=2, progress=False)
        plain = evaluate("paper", "path_following", tmp_path / "p", episodes=1, progress=False)
    finally:
        POLICY_PREFIXES.pop("labelled")
    assert result.records[0]["policy"] == "labelled:pf"
    ignore = {"policy", *TIMING_FIELDS}
    assert_same(
        {k: v for k, v in result.records[0].items() if k not in ignore},
        {k: v for k, v in plain.records[0].items() if k not in ignore},
    )


def test_suite_subgroups(imazu_reference: dict) -> None:
    from marine_cas_env.scenarios.suites import get_suite
    from training.evaluate import suite_subgroup

    assert imazu_reference["imazu/01"]["subgroup"] == "1 target ship"
    suite = get_suite("random-200")
    assert suite_subgroup("random-200", 0, suite.episode(0)[0]) == "traffic 0.5-1.5 vessels/km"
    assert suite_subgroup("random-200", 6, suite.episode(6)[0]) == "traffic 1.5-3 vessels/km"
    assert suite_subgroup("paper", 0, get_suite("paper").episode(0)[0]) is None


def test_partial_trailing_line_is_repaired(tmp_path: Path) -> None:
    path = tmp_path / "episodes.jsonl"
    path.write_text('{"episode_id": "a", "x": 1}\n{"episode_id": "b", "x": 2}\n{"episode_id": "c", "x"')
    with pytest.warns(RuntimeWarning, match="dropped 1"):
        records = read_episodes(path, repair=True)
    assert [r["episode_id"] for r in records] == ["a", "b"]
    assert path.read_text() == '{"episode_id": "a", "x": 1}\n{"episode_id": "b", "x": 2}\n'


def test_compare_names_both_dirs_and_plots(tmp_path: Path) -> None:
    from training.cli_commands import add_evaluate_arguments

    a, b = tmp_path / "run_a", tmp_path / "run_b"
    evaluate("paper", "path_following", a, episodes=1, progress=False)
    evaluate("paper", "path_following", b, episodes=2, progress=False)
    png = tmp_path / "cmp.png"
    table = compare([a, b], out_png=png)
    assert str(a) in table and str(b) in table
    assert "path_following (run_a)" in table and "path_following (run_b)" in table
    assert "| collision rate (95 % CI) |" in table and "differ in suite or number of episodes" in table
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    parser = argparse.ArgumentParser()
    add_evaluate_arguments(parser.add_subparsers(dest="command"))
    md = tmp_path / "cmp.md"
    args = parser.parse_args(["compare", str(a), str(b), "--out", str(md)])
    assert args.func(args) == 0
    assert md.read_text().strip() == compare([a, b])
    with pytest.raises(ValueError, match="not an evaluation directory"):
        compare([tmp_path / "nowhere"])


def test_results_md_quick(tmp_path: Path) -> None:
    from training.results import main

    out = tmp_path / "RESULTS.md"
    runs = tmp_path / "runs"
    argv = ["--suites", "paper", "--policies", "path_following", "--episodes", "2", "--workers", "1"]
    argv += ["--runs-dir", str(runs), "--out", str(out), "--quiet", "--ablation-dir", str(tmp_path / "no-ablation")]
    assert main(argv) == 0
    text = out.read_text()
    assert (
        "python -m training.results --suites paper --policies path_following --workers 1 --episodes 2" in text
    )
    assert "## `paper` (2 episodes)" in text and "| collision rate (95 % CI) | 100.0 %" in text
    assert "team size 1 (1)" in text
    assert (runs / "paper" / "path_following" / "episodes.jsonl").exists()
    assert (runs / "paper" / "compare.png").exists()


def _encounter(
    dcpa: float, cls: str, compliant: bool | None, risk: bool = True, passed: bool = True, clearance: float = 5.0
) -> dict:
    return {
        "dcpa_m": dcpa,
        "class": cls,
        "colreg_compliant": compliant,
        "risk": risk,
        "cpa_passed": passed,
        "clearance_m": clearance,
    }


def test_aggregate_pools_encounters_and_maneuvers() -> None:
    from training.evaluate import aggregate

    records = [
        {
            "collisions": 0,
            "encounters": [
                _encounter(10.0, "head_on", True),
                _encounter(20.0, "crossing_give_way", False),
                _encounter(80.0, "crossing_stand_on", None, risk=False),
            ],
            "time_in_state_s": {"mission": 90.0, "avoid_speed": 10.0, "avoid_replan": 0.0},
            "n_replans": 1,
            "n_speed_corrections": 2,
        },
        {
            "collisions": 1,
            "encounters": [
                _encounter(2.0, "overtaking", False, passed=False, clearance=-0.5),  # ended in contact
                _encounter(30.0, "crossing_stand_on", None),
                _encounter(150.0, "head_on", None, passed=False),  # cut short: no achieved DCPA yet
            ],
            "time_in_state_s": {"mission": 50.0, "avoid_speed": 0.0, "avoid_replan": 50.0},
            "n_replans": 3,
            "n_speed_corrections": 0,
        },
        {"collisions": 0, "encounters": [], **dict.fromkeys(("time_in_state_s", "n_replans", "n_speed_corrections"))},
    ]
    agg = aggregate(records)
    assert agg["n_encounters"] == 6 and agg["n_risk_encounters"] == 5
    risk_dcpa = [10.0, 20.0, 2.0, 30.0]
    assert agg["worst_dcpa_m"] == 2.0
    assert agg["dcpa_median_m"] == pytest.approx(15.0)
    assert agg["dcpa_p5_m"] == pytest.approx(float(__import__("numpy").percentile(risk_dcpa, 5)))
    assert agg["colreg_give_way_encounters"] == 3
    assert agg["colreg_compliance_rate"] == pytest.approx(1 / 3)
    lo, hi = agg["colreg_compliance_rate_ci95"]
    assert 0.0 < lo < 1 / 3 < hi < 1.0
    assert agg["colreg_compliance_head_on"] == 1.0
    assert agg["colreg_compliance_crossing_give_way"] == 0.0
    assert agg["colreg_compliance_overtaking"] == 0.0
    # Maneuvers: only the two records with a supervisor count.
    assert agg["mean_replans"] == 2.0 and agg["mean_speed_corrections"] == 1.0
    assert agg["time_fraction_mission"] == pytest.approx(140.0 / 200.0)
    assert agg["time_fraction_avoid_replan"] == pytest.approx(50.0 / 200.0)
    assert agg["time_fraction_avoiding"] == pytest.approx(60.0 / 200.0)


def test_aggregate_without_encounters_or_supervisor_gives_none() -> None:
    from training.evaluate import aggregate

    agg = aggregate([{"collisions": 0, "encounters": []}])
    assert agg["n_encounters"] == 0 and agg["dcpa_median_m"] is None
    assert agg["colreg_compliance_rate"] is None and agg["colreg_compliance_rate_ci95"] is None
    assert agg["mean_replans"] is None and agg["time_fraction_avoiding"] is None


def test_cas_episode_records_encounters_and_supervisor_time() -> None:
    from training.evaluate import run_suite_episode

    record = run_suite_episode("paper", "cas", "paper/paper_fig6")
    assert record["mission_completed"] and record["collisions"] == 0
    assert record["n_encounters"] == len(record["encounters"]) >= 1
    assert record["min_dcpa_m"] == pytest.approx(min(e["dcpa_m"] for e in record["encounters"]))
    times = record["time_in_state_s"]
    assert set(times) == {"mission", "avoid_speed", "avoid_replan"}
    assert sum(times.values()) == pytest.approx(record["time_s"], abs=1.0 + 1e-9)
    assert record["n_replans"] >= 1  # Fig. 6: the long conflict makes a virtual obstacle and a re-plan
    baseline = run_suite_episode("paper", "path_following", "paper/paper_fig6")
    assert baseline["time_in_state_s"] is None and baseline["n_replans"] is None
    [enc] = baseline["encounters"]
    assert enc["clearance_m"] <= 0.0 and enc["colreg_compliant"] is False  # it collides
