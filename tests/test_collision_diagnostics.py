"""Collision diagnostics: every contact names the craft, what it hit, when, and what the policy knew."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import make_policy
from marine_cas_env import parallel_env
from marine_cas_env.metrics import CONTACT_KINDS, EpisodeMetrics
from training.evaluate import aggregate, policy_diagnostics, run_suite_episode


def _rollout(scenario: str, policy_name: str, seed: int = 0):
    env = parallel_env(scenario)
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    positions = {}
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        positions = {a: np.asarray(i["own_state"][:2], dtype=float) for a, i in infos.items()}
    return env, policy, env.metrics.summary(), positions


def test_vessel_contact_is_named_with_the_obstacle_id() -> None:
    env, _, m, pos = _rollout("paper_fig6", "path_following")
    assert m["collisions"] == 1 and len(m["contacts"]) == 1
    c = m["contacts"][0]
    assert c["kind"] == "vessel" and c["agent"] == "asc_0" and c["clearance_m"] <= 0.0
    assert c["time_s"] == pytest.approx(env.world.time)  # the episode ends at the contact
    # The named obstacle really is the one touching the craft.
    obs = env.world.obstacle_states()[c["id"]]
    gap = np.hypot(*(obs[:2] - pos["asc_0"])) - env.world.fleet.radii[c["id"]] - env.world.radii[0]
    assert gap <= 0.5
    assert m["collisions_by_kind"] == {"vessel": 1, "static": 0, "teammate": 0}


def test_static_contact_is_named_with_the_polygon_id() -> None:
    _, _, m, _ = _rollout("paper_fig1", "path_following")
    assert [(c["kind"], c["id"]) for c in m["contacts"]] == [("static", 0)]
    assert m["collisions_by_kind"]["static"] == 1


def test_teammate_contacts_name_each_other_once_per_event() -> None:
    m = EpisodeMetrics(agents=("a_0", "a_1", "a_2"), dt=1.0)
    m.start(np.zeros(3))
    no = np.zeros(3, dtype=bool)
    inf = np.full(3, np.inf)
    touching = np.array([True, True, False])
    ids = (np.full(3, -1), np.full(3, -1), np.array([1, 0, 0]))
    for step in range(3):  # contact starts at step 0 and persists: one event per craft
        m.record_step(
            touching,
            inf,
            inf,
            np.array([-0.1, -0.1, 3.0]),
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            np.ones(3, dtype=bool),
            kinds=(no, no, touching),
            hit_ids=ids,
            time=float(step + 1),
        )
    s = m.summary()
    assert s["collisions"] == 2
    assert [(c["agent"], c["kind"], c["id"], c["time_s"]) for c in s["contacts"]] == [
        ("a_0", "teammate", "a_1", 1.0),
        ("a_1", "teammate", "a_0", 1.0),
    ]
    assert s["collisions_by_kind"] == {"vessel": 0, "static": 0, "teammate": 2}


def test_episode_record_carries_policy_diagnostics_or_none() -> None:
    rec = run_suite_episode("paper", "path_following", "paper/paper_fig6")
    assert rec["contacts"] and rec["contacts"][0]["kind"] == "vessel"
    assert "diagnostics" in rec["contacts"][0] and rec["contacts"][0]["diagnostics"] is None
    agg = aggregate([rec, {**rec, "contacts": [], "collisions": 0}])
    assert agg["collisions_vessel"] == 1 and agg["collision_episodes_vessel"] == 1
    assert all(f"collisions_{k}" in agg for k in CONTACT_KINDS)


def test_cas_diagnostics_report_state_and_predicted_conflicts() -> None:
    env = parallel_env("paper_fig6")
    policy = make_policy("cas", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    diag = None
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
        d = policy_diagnostics(policy, "asc_0")
        if d is not None and d["state"] != "mission":
            diag = d
            break
    assert diag is not None
    assert diag["maneuver"] in ("replan", "speed", "emergency")
    assert diag["last_transition"]["to"] == diag["state"]
    assert any(
        c["kind"] == "vessel" and c["id"] == 0 and c["delta_t_ob_s"] >= 15.0 for c in diag["conflicts"]
    )
    assert policy_diagnostics(make_policy("path_following", env), "asc_0") is None
