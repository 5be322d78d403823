"""Collision diagnostics: every contact names the craft, what it hit, when, and what the policy knew."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import make_policy
from marine_cas_env import parallel_env
from marine_cas_env.encounters import GIVE_WAY_CLASSES
from marine_cas_env.metrics import CONTACT_KINDS, EpisodeMetrics
from training.aggregate import VESSEL_CONTACT_ROLES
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
    # The contact is matched to the craft's encounter record with the same vessel.
    (enc,) = [e for e in rec["encounters"] if e["agent"] == rec["contacts"][0]["agent"] and e["obstacle"] == 0]
    role = "give_way" if enc["class"] in GIVE_WAY_CLASSES else "stand_on"
    assert agg[f"collisions_vessel_{role}"] == 1
    assert sum(agg[f"collisions_vessel_{r}"] for r in VESSEL_CONTACT_ROLES) == 1


def test_vessel_contacts_are_split_by_the_craft_colreg_role() -> None:
    def contact(agent: str, ident: object, kind: str = "vessel") -> dict[str, object]:
        return {"agent": agent, "kind": kind, "id": ident, "time_s": 5.0, "clearance_m": -0.1}

    def encounter(agent: str, obstacle: int, cls: str) -> dict[str, object]:
        return {"agent": agent, "obstacle": obstacle, "class": cls, "risk": True}

    record = {
        "collisions": 5,
        "contacts": [
            contact("a_0", 0),  # head-on: give way
            contact("a_1", 0),  # overtaken by vessel 0: the vessel's duty
            contact("a_0", 1),  # crossing stand-on
            contact("a_1", 2),  # no record of (a_1, 2): unclassified
            contact("a_0", 3, kind="static"),  # not a vessel: not counted by role
        ],
        "encounters": [
            encounter("a_0", 0, "head_on"),
            encounter("a_1", 0, "overtaken"),
            encounter("a_0", 1, "crossing_stand_on"),
            encounter("a_0", 2, "crossing_give_way"),  # another craft's pair: must not match a_1
        ],
    }
    agg = aggregate([record])
    assert agg["collisions_vessel"] == 4 and agg["collisions_static"] == 1
    assert (agg["collisions_vessel_give_way"], agg["collisions_vessel_stand_on"]) == (1, 2)
    assert agg["collisions_vessel_unclassified"] == 1
    assert aggregate([])["collisions_vessel_give_way"] == 0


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
