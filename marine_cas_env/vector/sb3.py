"""An SB3 ``VecEnv`` view of a vector env: craft flattened to slots, one shared policy.

::

    from stable_baselines3 import PPO
    import marine_cas_env
    from marine_cas_env.vector.sb3 import SB3VecEnv

    venv = SB3VecEnv(marine_cas_env.vector_env("paper_fig1", num_envs=16))
    PPO("MlpPolicy", venv).learn(10_000)

Slot ``b * N + i`` is craft ``i`` of env ``b``; padding, ``terminal_observation`` and
``TimeLimit.truncated`` follow :mod:`marine_cas_env.vector.slots` (docs/vector_env.md §4).
Needs stable-baselines3 (the ``train`` extra).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from marine_cas_env.vector.slots import AgentSlots
from marine_cas_env.vector.vector_env import MarineCASVectorEnv


class SB3VecEnv(VecEnv):
    """``num_envs = B * N`` single-agent sub-environments over one :class:`MarineCASVectorEnv`.

    ``seed(s)`` before ``reset()`` seeds env b with ``s + b`` (the vector env's scheme); without
    it, ``reset()`` continues each env's generator. ``agent_steps`` counts craft decisions.
    """

    def __init__(self, venv: MarineCASVectorEnv) -> None:
        if not isinstance(venv, MarineCASVectorEnv):
            raise TypeError(f"SB3VecEnv wraps a MarineCASVectorEnv, got {type(venv).__name__}")
        self.vector_env = venv
        self.slots = AgentSlots(venv)
        self.agent_steps = 0
        self._actions: np.ndarray | None = None
        super().__init__(self.slots.n_slots, venv.observation_space, venv.action_space)

    def reset(self) -> VecEnvObs:
        """Reset every env (a seed from :meth:`seed` applies here, slot 0's as the base)."""
        seed = self._seeds[0] if self._seeds else None
        obs, infos = self.slots.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = infos
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (one row per slot; padded slots' rows are ignored)."""
        actions = np.asarray(actions)
        if actions.shape not in ((self.num_envs, 2), (self.num_envs * 2,)):
            raise ValueError(f"actions have shape {actions.shape}; expected ({self.num_envs}, 2), one row per slot")
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env with the stored actions."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, dones, infos, acted = self.slots.step(self._actions)
        self._actions = None
        self.agent_steps += acted
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.vector_env.close()

    def _env_of(self, indices: VecEnvIndices) -> list[Any]:
        n = self.vector_env.num_agents
        return [self.vector_env.envs[i // n] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the parallel env hosting each slot (``render_mode`` is always None)."""
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        return [getattr(e, attr_name) for e in self._env_of(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute on the parallel env hosting each slot."""
        for e in self._env_of(indices):
            setattr(e, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the parallel env hosting each slot."""
        return [getattr(e, method_name)(*method_args, **method_kwargs) for e in self._env_of(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """No slot is a Gymnasium env, so none is wrapped."""
        return [False for _ in self._get_indices(indices)]
