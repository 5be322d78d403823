"""Scale training out with Ray RLlib: PPO with one policy shared by every craft.

RLlib talks to the env through its PettingZoo wrapper,
``ray.rllib.env.wrappers.pettingzoo_env.ParallelPettingZooEnv``. The wrapped env is a
:class:`RandomScenarioParallelEnv`: a PettingZoo parallel env that draws a new training
scenario from a :class:`~training.vec_env.ScenarioSampler` at every reset (seeds outside the
evaluation block) and declares ``max_agents`` possible agents, so RLlib's spaces stay fixed
while team sizes vary. Every agent id maps to the single module ``"shared"``
(parameter sharing), the same setup as :mod:`training.train`'s SB3 PPO.

On a laptop ``ray.init()`` starts a local cluster; on a real cluster pass its address
(``train_rllib(..., ray_address="auto")``) and raise ``num_env_runners``: each env runner
is a Ray actor stepping its own envs, exactly as the evaluation harness spreads episodes
over Ray tasks. Workers need this package installed.

Requires ``pip install -e ".[rllib]"`` (``ray[rllib]``). RLlib 2.61 pins ``gymnasium==1.2.2``
(this project is developed with gymnasium 1.4), so install it in its own virtual environment
(CI does, in ``.ci/rllib``, and runs the smoke test there);
:func:`require_rllib` raises an ``ImportError`` naming the missing piece otherwise. Checked
with ray[rllib] 2.61.0, gymnasium 1.2.2, torch 2.13 (CPU), pettingzoo 1.27: :func:`smoke`
(one iteration in the driver) and two iterations with one env-runner actor plus a saved
checkpoint both run.

RLlib's own wrapper sets ``agents`` once, from the first episode; the env built here keeps it
in step with the live craft (RLlib's pre-check requires it) and declares the spaces of all
``max_agents`` possible craft.

Command line::

    python -m training.rllib_example --iterations 20 --env-runners 2 --out runs/rllib
    python -m training.rllib_example --smoke
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from marine_cas_env.env.parallel_env import MarineCASParallelEnv, parallel_env
from training.vec_env import CurriculumStage, ScenarioSampler

RLLIB_INSTALL_HINT = (
    "the RLlib example needs Ray RLlib: pip install 'ray[rllib]' (RLlib 2.61 pins gymnasium==1.2.2, "
    "which conflicts with this project's gymnasium 1.4: use a separate virtual environment)"
)

PLAIN_INFO_KEYS = ("time", "gamma", "cross_track", "collision", "clearance", "finished", "mission_completed")
"""Info entries passed on to RLlib (plain values only; tracks and mission objects are dropped)."""

ENV_NAME = "marine_cas_rllib"


class RandomScenarioParallelEnv(ParallelEnv):
    """A PettingZoo parallel env with a new random training scenario at every reset.

    Args:
        sampler: the training scenario source (its seeds avoid the evaluation block).
        max_agents: ``possible_agents`` are ``asc_0 .. asc_{max_agents-1}``; each episode's
            team uses the first ones.
        seed: seeds the scenario stream (``reset(seed=...)`` re-seeds it).
    """

    metadata = {"name": "marine_cas_random_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, sampler: ScenarioSampler, max_agents: int = 6, seed: int = 0) -> None:
        if sampler.max_team_size > max_agents:
            raise ValueError(
                f"the generator draws teams of up to {sampler.max_team_size} craft, max_agents={max_agents}"
            )
        self.sampler = sampler
        self.possible_agents = [f"asc_{i}" for i in range(max_agents)]
        self.agents: list[str] = []
        space = sampler.observation_space()
        self.observation_spaces = {a: space for a in self.possible_agents}
        act = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.action_spaces = {a: act for a in self.possible_agents}
        self._rng = np.random.default_rng(seed)
        self._env: MarineCASParallelEnv | None = None
        self.progress = 1.0
        self.render_mode = None

    def observation_space(self, agent: str) -> spaces.Box:
        """The (shared) observation Box."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The (shared) action Box."""
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        """Draw a new scenario and start it."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        scenario, env_seed = self.sampler.sample(self._rng, self.progress)
        if self._env is not None:
            self._env.close()
        self._env = parallel_env(scenario, **self.sampler.env_config)
        obs, infos = self._env.reset(seed=env_seed)
        self.agents = list(self._env.agents)
        return obs, {a: _plain(i) for a, i in infos.items()}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the current scenario (PettingZoo parallel API)."""
        if self._env is None:
            raise RuntimeError("step() called before reset()")
        obs, rew, term, trunc, infos = self._env.step(actions)
        self.agents = list(self._env.agents)
        return obs, rew, term, trunc, {a: _plain(i) for a, i in infos.items()}

    def close(self) -> None:
        """Close the current scenario's env."""
        if self._env is not None:
            self._env.close()
            self._env = None


def _plain(info: dict[str, Any]) -> dict[str, Any]:
    return {k: info[k] for k in PLAIN_INFO_KEYS if k in info}


def default_sampler(max_steps: int | None = None) -> ScenarioSampler:
    """The example's training scenarios: the ppo_small generator ranges at full density."""
    env_config: dict[str, Any] = {"collision_ends": "agent", "near_miss_distance": 20.0}
    if max_steps is not None:
        env_config["max_steps"] = max_steps
    return ScenarioSampler(
        seed_range=(1_000_000, 2_000_000),
        generator={"team_size": (1, 6), "path_length": (400, 1000)},
        curriculum=(CurriculumStage(until=1.0, traffic_density=(0.5, 8.0)),),
        env_config=env_config,
    )


def require_rllib() -> Any:
    """Import RLlib's PettingZoo wrapper, or raise an ImportError with the install hint."""
    try:
        from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv
    except ImportError as exc:
        raise ImportError(f"{RLLIB_INSTALL_HINT} (import failed: {exc})") from exc
    return ParallelPettingZooEnv


def make_rllib_env(env_config: dict[str, Any]) -> Any:
    """RLlib env creator: ``ParallelPettingZooEnv`` around a :class:`RandomScenarioParallelEnv`.

    ``env_config`` keys: ``max_agents`` (6), ``seed`` (0; RLlib's ``worker_index`` and
    ``vector_index`` are added when present), ``max_steps`` (None = the scenario's).
    """
    ParallelPettingZooEnv = require_rllib()

    class _LiveAgentsPettingZooEnv(ParallelPettingZooEnv):  # type: ignore[misc, valid-type]
        """RLlib's wrapper, keeping ``agents`` in step with the episode's live craft."""

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
            out = super().reset(seed=seed, options=options)
            self.agents = list(self.par_env.agents)
            return out

        def step(self, action_dict: dict) -> tuple[dict, dict, dict, dict, dict]:
            out = super().step(action_dict)
            self.agents = list(self.par_env.agents)
            return out

    seed = int(env_config.get("seed", 0))
    seed = (
        seed * 10_007
        + 101 * int(getattr(env_config, "worker_index", 0))
        + int(getattr(env_config, "vector_index", 0))
    )
    inner = RandomScenarioParallelEnv(
        default_sampler(env_config.get("max_steps")),
        max_agents=int(env_config.get("max_agents", 6)),
        seed=seed,
    )
    env = _LiveAgentsPettingZooEnv(inner)
    # The wrapper takes its spaces from the first episode's team; declare every possible craft.
    env.observation_space = spaces.Dict({a: inner.observation_space(a) for a in inner.possible_agents})
    env.action_space = spaces.Dict({a: inner.action_space(a) for a in inner.possible_agents})
    env.possible_agents = list(inner.possible_agents)
    env.agents = list(inner.agents)
    return env


def build_config(
    env_runners: int = 1,
    max_steps: int | None = None,
    seed: int = 0,
    train_batch: int = 4000,
    minibatch: int = 500,
) -> Any:
    """The RLlib ``PPOConfig``: one ``"shared"`` module for every craft."""
    require_rllib()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_rllib_env)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"max_agents": 6, "seed": seed, "max_steps": max_steps})
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, *args, **kwargs: "shared")
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={
                    "shared": RLModuleSpec(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
                }
            )
        )
        .training(
            lr=3e-4,
            gamma=0.99,
            train_batch_size_per_learner=train_batch,
            minibatch_size=minibatch,
            num_epochs=5,
        )
        .debugging(seed=seed)
    )


def train_rllib(
    iterations: int = 20,
    env_runners: int = 1,
    out: str | Path | None = None,
    ray_address: str | None = None,
    max_steps: int | None = None,
    train_batch: int = 4000,
    minibatch: int = 500,
) -> list[dict[str, Any]]:
    """Train for ``iterations`` RLlib iterations; returns one summary per iteration.

    Args:
        iterations: ``algo.train()`` calls.
        env_runners: Ray actors collecting experience (0 = in the driver).
        out: where to save the final checkpoint (None: not saved).
        ray_address: a cluster address (None: a local Ray instance).
        max_steps: env step limit (None: the scenario's).
        train_batch, minibatch: PPO batch sizes (env steps of all agents).
    """
    require_rllib()
    import ray

    ray.init(address=ray_address, ignore_reinit_error=True, include_dashboard=False)
    try:
        algo = build_config(env_runners, max_steps, train_batch=train_batch, minibatch=minibatch).build_algo()
        history: list[dict[str, Any]] = []
        for i in range(iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            history.append(
                {
                    "iteration": i + 1,
                    "episode_return_mean": runners.get("episode_return_mean"),
                    "num_env_steps_sampled_lifetime": runners.get("num_env_steps_sampled_lifetime"),
                    # Modules that learned this iteration: ["shared"] under parameter sharing.
                    "modules": sorted(k for k in result.get("learners", {}) if not k.startswith("__")),
                }
            )
            print(json.dumps(history[-1]), flush=True)
        if out is not None:
            Path(out).mkdir(parents=True, exist_ok=True)
            algo.save_to_path(str(Path(out).resolve()))
        algo.stop()
        return history
    finally:
        ray.shutdown()


def smoke(out: str | Path | None = None) -> list[dict[str, Any]]:
    """A seconds-long check: one tiny PPO iteration in the driver (no env-runner actors),
    saving the checkpoint to ``out`` when given."""
    return train_rllib(iterations=1, env_runners=0, out=out, max_steps=40, train_batch=200, minibatch=100)


def main(argv: list[str] | None = None) -> int:
    """Command line of the example (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m training.rllib_example", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--iterations", type=int, default=20)
    parser.add_argument("--env-runners", type=int, default=1)
    parser.add_argument("--out", default=None, help="directory of the final RLlib checkpoint")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    parser.add_argument("--smoke", action="store_true", help="one tiny iteration, then exit")
    args = parser.parse_args(argv)
    if args.smoke:
        smoke()
    else:
        train_rllib(args.iterations, args.env_runners, args.out, args.address)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
