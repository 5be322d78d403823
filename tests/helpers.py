"""Shared test utilities."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


def assert_same(a: Any, b: Any, path: str = "") -> None:
    """Recursive bit-exact equality of nested dicts/lists/dataclasses/arrays/floats."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{path}: lengths {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), f"{path}: arrays differ"
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), f"{path}: types differ"
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, float):
        assert a == b or (np.isnan(a) and np.isnan(b)), f"{path}: {a!r} != {b!r}"
    elif hasattr(a, "__dict__") and not isinstance(a, type):
        # Objects without value semantics (paths): compare by identity of type only.
        assert type(a) is type(b), f"{path}: types differ"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def digest_rollout(scenario: Any, seed: int, steps: int, **config: Any) -> tuple[list, str]:
    """Roll out seeded random actions; return the transcript and a SHA-256 of its numbers."""
    import hashlib

    import marine_cas_env

    env = marine_cas_env.parallel_env(scenario, **config)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed + 1000)
    transcript: list = [(obs, infos)]
    h = hashlib.sha256()
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            transcript.append((obs, infos))
            continue
        actions = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        out = env.step(actions)
        transcript.append(out)
        obs, rewards = out[0], out[1]
        for a in sorted(obs):
            h.update(obs[a].tobytes())
            h.update(np.float64(rewards[a]).tobytes())
            h.update(np.asarray(out[4][a]["own_state"]).tobytes())
            h.update(np.ascontiguousarray(out[4][a]["tracks"]).tobytes())
    h.update(env.state().tobytes())
    return transcript, h.hexdigest()


def unit_mission() -> Any:
    """The MissionInfo of one default craft on a straight 400 m path along x (a unit scene)."""
    from marine_cas_env import parallel_env
    from marine_cas_env.env.info import info_view
    from marine_cas_env.scenarios.spec import PathSpec, Scenario, VesselSpec

    sc = Scenario(
        name="unit",
        description="unit",
        path=PathSpec(waypoints=((0.0, 0.0), (400.0, 0.0))),
        vessels=(VesselSpec(),),
        max_steps=5,
    )
    _, infos = parallel_env(sc).reset(seed=0)
    return info_view(infos["asc_0"])["mission"]
