"""The batched radar (core/radar_batch.py) against each world's lone scan, bit for bit."""

from __future__ import annotations

import copy

import numpy as np

import marine_cas_env
from marine_cas_env.core.radar_batch import scan_worlds
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario

SCENARIOS = ["paper_fig1", "imazu_07"] + [
    random_scenario(40 + k, RandomScenarioParams(team_size=(1, 4))) for k in range(8)
]


def _contact_rows(lists):
    return [
        [(c.contact_id, c.time, c.position.tobytes(), c.sigma, c.radius, type(c.position)) for c in craft]
        for craft in lists
    ]


def _check_same(worlds, rngs):
    """scan_worlds of copies of all worlds == each copy's own World.scan_radar, state included
    (the copies' scans are made due: the envs have already scanned at this time)."""
    worlds = copy.deepcopy(worlds)
    for w in worlds:
        w.radar._next_scan = w.time
    batch_worlds, batch_rngs = copy.deepcopy(worlds), copy.deepcopy(rngs)
    lone_worlds, lone_rngs = copy.deepcopy(worlds), copy.deepcopy(rngs)
    batched = scan_worlds(batch_worlds, batch_rngs)
    alone = [w.scan_radar(r) for w, r in zip(lone_worlds, lone_rngs, strict=True)]
    seen = 0
    for b in range(len(worlds)):
        assert _contact_rows(batched[b]) == _contact_rows(alone[b]), f"world {b}: contacts differ"
        assert np.array_equal(batch_worlds[b].static_seen, lone_worlds[b].static_seen), f"world {b}: static_seen"
        assert batch_worlds[b].radar._next_scan == lone_worlds[b].radar._next_scan
        assert batch_rngs[b].bit_generator.state == lone_rngs[b].bit_generator.state, f"world {b}: rng"
        seen += sum(len(c) for c in alone[b])
    return seen


def test_scan_worlds_matches_lone_scans() -> None:
    envs = [
        marine_cas_env.parallel_env(s, tracker="truth", detection_probability=0.8, collision_ends="agent")
        for s in SCENARIOS
    ]
    for k, env in enumerate(envs):
        env.reset(seed=k)
    rng = np.random.default_rng(3)
    fixes = 0
    newly_seen = 0
    for step in range(40):
        if step == 5:  # a craft that is gone gets no contacts (its draws are still made)
            envs[0].world.deactivate(np.array([True] + [False] * (envs[0].world.n - 1)))
        worlds = [e.world for e in envs if e.agents]
        before = sum(int(w.static_seen.sum()) for w in worlds)
        fixes += _check_same(worlds, [e._radar_rng for e in envs if e.agents])
        for env in envs:
            if env.agents:
                env.step({a: rng.uniform(-0.2, 1.0, 2) for a in env.agents})
        newly_seen += sum(int(w.static_seen.sum()) for w in worlds) - before
    assert fixes > 100  # the comparison covered real fixes
    assert newly_seen > 0  # and polygons coming into range


def test_scan_worlds_between_scans_and_without_obstacles() -> None:
    env = marine_cas_env.parallel_env("paper_fig1", tracker="truth")
    env.reset(seed=0)
    world = copy.deepcopy(env.world)
    world.radar._next_scan = world.time + 0.5  # no scan due: nothing drawn, empty lists
    rng = np.random.default_rng(1)
    state = copy.deepcopy(rng.bit_generator.state)
    assert scan_worlds([world], [rng]) == [[[] for _ in range(world.n)]]
    assert rng.bit_generator.state == state
