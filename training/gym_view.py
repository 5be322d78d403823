"""A single-agent Gymnasium view of the env, and the registry entries of both APIs.

:class:`MarineCASGymEnv` gives one craft (``agent``) to the learner; its teammates are driven
by the scripted ``path_following`` baseline (``others="path_following"``, default) or removed
from the scenario (``others="absent"``). Spaces are the parallel env's per-craft ones:
observation ``Box(float32, (obs_size,))``, action ``Box(-1, 1, (2,), float32)``. The episode
ends when the learner's craft terminates (collision, mission complete) or is truncated (step
limit); ``info`` is that craft's parallel-env info (plain values, ``docs/infos.md``); the
infos of every craft are in :attr:`MarineCASGymEnv.parallel_infos`.

``scenario`` is a registered name, a :class:`~marine_cas_env.scenarios.spec.Scenario`, or
``"random"``: a new :func:`~marine_cas_env.scenarios.random_gen.random_scenario` at every
reset, its seed drawn with the env's ``np_random`` in ``seed_range`` (which must avoid the
evaluation block). ``reset(seed=s)`` seeds ``np_random`` (Gymnasium's convention) and the
parallel env's reset seed is drawn from it, so an episode is a pure function of the seed.

Registration (done on import, idempotent): ``gymnasium.make("MarineCAS-v0", ...)`` builds
this view; ``pettingzoo.make("parallel", "marine_cas_v0", ...)`` builds the parallel env
(PettingZoo 1.27's registry).
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from marine_cas_env.env.parallel_env import MarineCASParallelEnv
from marine_cas_env.scenarios.registry import get_scenario
from marine_cas_env.scenarios.spec import Scenario

GYM_ID = "MarineCAS-v0"
PETTINGZOO_ID = "marine_cas_v0"
OTHERS_MODES = ("path_following", "absent")
def _plain_info(info: dict[str, Any]) -> dict[str, Any]:
    """The parallel env's info of the learner's craft (already plain values: docs/infos.md)."""
    return dict(info)


class MarineCASGymEnv(gymnasium.Env):
    """One craft of the team as a Gymnasium env (see the module docstring).

    Args:
        scenario: registered name, a :class:`Scenario`, or ``"random"``.
        agent_index: which craft the learner drives (``asc_{agent_index}``).
        others: ``"path_following"`` (scripted teammates) or ``"absent"`` (only this craft).
        seed_range: ``(start, stop)`` of generator seeds for ``scenario="random"``.
        generator: :class:`~marine_cas_env.scenarios.random_gen.RandomScenarioParams` overrides
            for ``scenario="random"``.
        render_mode: ``None`` or ``"rgb_array"``.
        **config: :class:`~marine_cas_env.env.config.EnvConfig` options of the parallel env.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario = "paper_fig1",
        agent_index: int = 0,
        others: str = "path_following",
        seed_range: tuple[int, int] = (1_000_000, 2_000_000),
        generator: dict[str, Any] | None = None,
        render_mode: str | None = None,
        **config: Any,
    ) -> None:
        if others not in OTHERS_MODES:
            raise ValueError(f"others must be one of {OTHERS_MODES}, got {others!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.others = others
        self.agent_index = int(agent_index)
        self.render_mode = render_mode
        self.config = dict(config)
        self._random = isinstance(scenario, str) and scenario == "random"
        self._sampler = None
        if self._random:
            from training.vec_env import ScenarioSampler

            self._sampler = ScenarioSampler(seed_range=tuple(seed_range), generator=dict(generator or {}))
            base = self._sampler.sample(np.random.default_rng(0), 1.0)[0]
        else:
            base = get_scenario(scenario) if isinstance(scenario, str) else scenario
        self._fixed = None if self._random else self._prepare(base)
        probe = MarineCASParallelEnv(self._prepare(base), **self.config)
        self.observation_space = probe.observation_space(probe.possible_agents[0])
        self.action_space = probe.action_space(probe.possible_agents[0])
        self._env: MarineCASParallelEnv | None = None
        self._team: Any = None
        self._obs: dict[str, NDArray[np.float32]] = {}
        self._infos: dict[str, dict[str, Any]] = {}
        self.agent = "asc_0"

    def _prepare(self, scenario: Scenario) -> Scenario:
        """The scenario with the learner's craft chosen (and its teammates removed if absent)."""
        n = len(scenario.vessels)
        index = min(self.agent_index, n - 1)
        if self.others == "absent":
            return replace(scenario, vessels=(scenario.vessels[index],))
        return scenario

    def _learner(self, scenario: Scenario) -> str:
        if self.others == "absent":
            return "asc_0"
        return f"asc_{min(self.agent_index, len(scenario.vessels) - 1)}"

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode; returns the learner's observation and info."""
        super().reset(seed=seed)
        if self._random:
            assert self._sampler is not None
            scenario = self._prepare(self._sampler.sample(self.np_random, 1.0)[0])
        else:
            assert self._fixed is not None
            scenario = self._fixed
        if self._env is not None:
            self._env.close()
        self._env = MarineCASParallelEnv(
            scenario, render_mode="rgb_array" if self.render_mode else None, **self.config
        )
        self.agent = self._learner(scenario)
        env_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._obs, self._infos = self._env.reset(seed=env_seed)
        self._team = None
        if self.others == "path_following" and len(self._env.possible_agents) > 1:
            from baselines.path_following import make_path_following

            self._team = make_path_following(self._env)
            self._team.reset(env_seed)
        return self._obs[self.agent], _plain_info(self._infos[self.agent])

    @property
    def parallel_env(self) -> MarineCASParallelEnv | None:
        """The underlying parallel env of the current episode."""
        return self._env

    @property
    def parallel_infos(self) -> dict[str, dict[str, Any]]:
        """The full infos of every craft from the last reset or step."""
        return self._infos

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Act for the learner's craft (teammates act by themselves); Gymnasium step tuple."""
        if self._env is None:
            raise RuntimeError("step() called before reset()")
        if self.agent not in self._env.agents:
            raise RuntimeError("step() called after the episode ended; call reset()")
        actions: dict[str, Any] = {}
        if self._team is not None:
            others = {a: o for a, o in self._obs.items() if a != self.agent and a in self._env.agents}
            actions.update(self._team.act(others, self._infos))
        actions[self.agent] = np.asarray(action, dtype=np.float32).reshape(2)
        obs, rewards, terms, truncs, infos = self._env.step(actions)
        self._obs, self._infos = obs, infos
        return (
            obs[self.agent],
            float(rewards[self.agent]),
            bool(terms[self.agent]),
            bool(truncs[self.agent]),
            _plain_info(infos[self.agent]),
        )

    def render(self) -> NDArray[np.uint8] | None:
        """The parallel env's frame (``rgb_array``), or None without a render mode."""
        if self.render_mode is None or self._env is None:
            return None
        return self._env.render()

    def close(self) -> None:
        """Close the parallel env."""
        if self._env is not None:
            self._env.close()
            self._env = None


def register_envs() -> None:
    """Register ``MarineCAS-v0`` (Gymnasium) and ``marine_cas_v0`` (PettingZoo parallel); idempotent."""
    if GYM_ID not in gymnasium.registry:
        gymnasium.register(id=GYM_ID, entry_point="training.gym_view:MarineCASGymEnv")
    import pettingzoo

    if PETTINGZOO_ID not in pettingzoo.parallel_registry:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pettingzoo.register(
                "parallel", PETTINGZOO_ID, entry_point="marine_cas_env.env.parallel_env:parallel_env"
            )


register_envs()
