"""End to end, seeded: the paper's CAS avoids what plain path following hits, and restores formation."""

from __future__ import annotations

import pytest

from baselines import make_policy
from marine_cas_env import parallel_env


def run(scenario: str, policy_name: str, seed: int = 0):
    env = parallel_env(scenario)
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    states: set[str] = set()
    while env.agents:
        actions = policy.act(obs, infos)
        states |= {i["cas"]["state"] for i in infos.values() if "cas" in i}
        obs, _, _, _, infos = env.step(actions)
    return env, policy, env.metrics.summary(), states


@pytest.mark.parametrize("policy_name", ["cas", "cas_paper"])
@pytest.mark.parametrize(
    ("scenario", "maneuvers"),
    [("paper_fig1", {"avoid_replan"}), ("paper_fig6", {"avoid_replan"}), ("paper_fig7", {"avoid_replan"})],
)
def test_cas_avoids_completes_and_restores_formation(
    scenario: str, maneuvers: set[str], policy_name: str
) -> None:
    env, policy, m, states = run(scenario, policy_name)
    assert m["collisions"] == 0, m
    assert m["mission_completed"], m
    assert m["min_separation_m"] > 0.0
    assert maneuvers <= states  # the avoidance really happened (not a lucky miss)
    assert "mission" in states
    # Formation restored: the gamma spread at the end is back to (almost) zero.
    assert m["final_formation_error_m"] < 1.0
    summary = policy.summary()
    assert all(s["state"] == "mission" for s in summary.values())  # every craft resumed its mission


@pytest.mark.parametrize("scenario", ["paper_fig1", "paper_fig6"])
def test_path_following_collides_where_cas_does_not(scenario: str) -> None:
    _, _, m, _ = run(scenario, "path_following")
    assert m["collisions"] >= 1 and not m["mission_completed"]


def test_fig6_conflict_is_long_and_triggers_a_static_virtual_obstacle() -> None:
    env = parallel_env("paper_fig6")
    policy = make_policy("cas", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    first = None
    while env.agents:
        actions = policy.act(obs, infos)
        ctrl = policy.controller("asc_0")
        if ctrl.maneuver is not None and ctrl.maneuver.kind == "replan":
            first = ctrl
            break
        obs, _, _, _, infos = env.step(actions)
    assert first is not None
    conflict = [p for p in first.last_predictions if p.collision and p.track_id == 0][0]
    assert conflict.delta_t_ob >= 15.0  # long conflict (the paper: > Delta_t_thr = 15 s)
    assert first.maneuver.virtual_obstacles  # the static virtual obstacle was built


def test_colreg_bias_gives_way_to_starboard() -> None:
    """Imazu 1 (head-on) and 2 (crossing from starboard): with the COLREG side bias the re-plan
    passes port to port / astern of the target, COLREG-compliant, in both; the paper's field
    alone takes the port side in at least one of them (so the bias, not luck, makes the
    difference). Which one depends on the radar noise through the track estimates (with the
    honest track initiation of docs/tracking.md it is Imazu 2)."""
    paper_verdicts = []
    for scenario, encounter in (("imazu_01", "head_on"), ("imazu_02", "crossing_give_way")):
        for name in ("cas", "cas_paper"):
            _, _, m, states = run(scenario, name)
            assert m["collisions"] == 0 and m["mission_completed"], (scenario, name, m)
            [enc] = [e for e in m["encounters"] if e["risk"]]
            assert enc["class"] == encounter
            if name == "cas":
                assert "avoid_replan" in states
                assert enc["colreg_compliant"] is True, scenario
                assert enc["port_offset_at_cpa_m"] < 0.0  # displaced to starboard of its path
            else:
                paper_verdicts.append(enc["colreg_compliant"])
    assert False in paper_verdicts, paper_verdicts
