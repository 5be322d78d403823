"""Seeded fuzz: 10^4 env steps over random scenarios, every tracker and dynamics model, random
configs and random (also extreme, missing and clipped) actions. Nothing may raise, every
observation must be finite and inside its space, every reward finite (docs/reliability.md)."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

from marine_cas_env import parallel_env
from marine_cas_env.core.vessel import DYNAMICS_MODELS
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from marine_cas_env.tracking.registry import TRACKERS

TOTAL_STEPS = int(os.environ.get("FUZZ_STEPS", "10000"))
"""Env steps in all (``FUZZ_STEPS`` overrides it, e.g. for a longer local run)."""
EPISODE_STEPS = 120


def _random_config(rng: np.random.Generator) -> dict:
    return {
        "tracker": str(rng.choice(sorted(TRACKERS))),
        "dynamics": str(rng.choice(DYNAMICS_MODELS, p=[0.85, 0.15])),
        "collision_ends": str(rng.choice(["all", "agent", "none"])),
        "out_of_bounds": "clip",
        "radar_noise_sigma": float(rng.choice([0.0, 0.5, 3.0])),
        "detection_probability": float(rng.choice([0.3, 0.9, 1.0])),
        "n_obstacle_slots": int(rng.integers(0, 6)),
        "n_sectors": int(rng.integers(0, 17)),
    }


def _random_action(rng: np.random.Generator) -> np.ndarray:
    kind = rng.integers(0, 4)
    if kind == 0:
        return rng.choice([-1.0, 1.0], size=2)  # the corners of the action box
    if kind == 1:
        return rng.uniform(-3.0, 3.0, size=2)  # out of bounds: clipped
    return rng.uniform(-1.0, 1.0, size=2).astype(np.float32)


def test_fuzz_ten_thousand_steps() -> None:
    rng = np.random.default_rng(14)
    params = RandomScenarioParams(team_size=(1, 3), path_length=(300.0, 600.0))
    steps = 0
    seen: set[tuple[str, str]] = set()
    while steps < TOTAL_STEPS:
        seed = int(rng.integers(0, 2**31 - 1))
        config = _random_config(rng)
        # Few integration sub-steps keep 10^4 steps cheap; robustness, not accuracy, is tested.
        substeps = 1 if config["dynamics"] == "otter" else int(rng.integers(1, 4))
        scenario = dataclasses.replace(random_scenario(seed, params), substeps=substeps)
        env = parallel_env(scenario, **config)
        space = env.observation_space(env.possible_agents[0])
        observations, infos = env.reset(seed=seed)
        seen.add((config["tracker"], config["dynamics"]))
        for _ in range(EPISODE_STEPS):
            if not env.agents:
                break
            actions = {a: _random_action(rng) for a in env.agents if rng.random() > 0.05}  # some missing
            observations, rewards, terminations, truncations, infos = env.step(actions)
            steps += 1
            for agent, obs in observations.items():
                assert obs.dtype == np.float32 and np.all(np.isfinite(obs)), (seed, config, agent)
                assert space.contains(obs), (seed, config, agent, obs[~((obs >= space.low) & (obs <= space.high))])
                assert math.isfinite(rewards[agent]), (seed, config, agent)
            assert set(terminations) == set(truncations) == set(rewards) == set(observations)
        env.close()
    assert {t for t, _ in seen} == set(TRACKERS) and {d for _, d in seen} == set(DYNAMICS_MODELS)
