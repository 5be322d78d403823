"""Agent slots: the (B, N) craft rows of a vector env flattened to B * N single-agent slots.

This is the view SB3 and other single-agent learners need for parameter sharing
(docs/vector_env.md §4): craft ``i`` of env ``b`` is always slot ``b * N + i``.

* A live craft's slot carries its observation, reward and end. At its episode end: ``done``,
  ``info["terminal_observation"]`` (its last observation), ``info["TimeLimit.truncated"]`` (True
  only for the step limit), ``is_success`` (the team completed its mission), ``collision`` (the
  craft collided at some step of its episode: with ``collision_ends="none"`` a collision ends
  nothing, so the last step alone would not show it), ``agent`` and ``scenario_seed``.
* A slot with no live craft (a team smaller than N, or a craft that ended while its teammates
  go on) is *padding*: zero observation, reward 0, ``done`` False, ``info["padding"]``. When the
  next episode's craft takes the slot, that step reports ``done`` with ``info["padding_end"]``,
  a zero ``terminal_observation`` and ``TimeLimit.truncated`` False, so a padded stretch is a
  zero-reward pseudo-episode that never bootstraps into a real one.
* Every info has ``active`` (the returned observation is a live craft's) and ``acted`` (the
  slot held a live craft during the step).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.vector.vector_env import MarineCASVectorEnv


class AgentSlots:
    """Flattens a :class:`MarineCASVectorEnv` to ``B * N`` slots (see the module docstring)."""

    def __init__(self, venv: MarineCASVectorEnv) -> None:
        self.venv = venv
        self.n_slots = venv.num_envs * venv.num_agents
        self.obs_dim = venv.obs_dim
        self._collided = np.zeros(self.n_slots, dtype=bool)

    def _seed_of(self, b: int) -> int | None:
        return self.venv.scenario_seeds[b]

    def reset(self, seed: Any = None) -> tuple[NDArray[np.float32], list[dict[str, Any]]]:
        """Reset every env; returns the slot observations and reset infos."""
        obs, _ = self.venv.reset(seed=seed)
        self._collided[:] = False
        live = self.venv.agent_mask.ravel()
        infos: list[dict[str, Any]] = []
        n = self.venv.num_agents
        for s in range(self.n_slots):
            info: dict[str, Any] = {"active": bool(live[s])}
            if live[s]:
                info["scenario_seed"] = self._seed_of(s // n)
            infos.append(info)
        return obs.reshape(self.n_slots, -1), infos

    def step(
        self, actions: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_], list[dict[str, Any]], int]:
        """Step with one action row per slot (rows of padded slots are ignored; clipped to [-1, 1]).

        Returns:
            observations, rewards (float32), dones and infos per slot, and the number of craft
            that acted.
        """
        venv = self.venv
        b_count, n = venv.num_envs, venv.num_agents
        seeds_before = list(venv.scenario_seeds)
        act = np.clip(np.asarray(actions, dtype=np.float32).reshape(b_count, n, 2), -1.0, 1.0)
        obs, rew, term, trunc, infos = venv.step(act)
        step_info = infos["final_info"]
        ended_env = infos["_final_obs"]
        acted = infos["acted"].ravel()
        live = venv.agent_mask.ravel()
        ended_agent = (term | trunc).ravel()
        flat_obs = obs.reshape(self.n_slots, -1)
        terminal = np.where(ended_env[:, None, None], infos["final_obs"], obs).reshape(self.n_slots, -1)
        # A craft that ended while its env goes on keeps its last observation in the returned
        # row (the vector env's rule); the slot turns to padding from the next step.
        dones = np.zeros(self.n_slots, dtype=bool)
        out: list[dict[str, Any]] = []
        self._collided |= step_info["collision"].ravel() & acted
        completed = step_info["mission_completed"]
        for s in range(self.n_slots):
            b, i = divmod(s, n)
            info: dict[str, Any] = {"acted": bool(acted[s]), "active": bool(live[s])}
            if acted[s]:
                if ended_agent[s]:
                    dones[s] = True
                    info["terminal_observation"] = terminal[s].copy()
                    info["TimeLimit.truncated"] = bool(trunc.flat[s] and not term.flat[s])
                    info["is_success"] = bool(completed[b])
                    info["collision"] = bool(self._collided[s])
                    self._collided[s] = False
                    info["agent"] = f"asc_{i}"
                    info["scenario_seed"] = seeds_before[b]
            else:
                info["padding"] = True
                if ended_env[b] and live[s]:
                    dones[s] = True
                    info["padding_end"] = True
                    info["terminal_observation"] = np.zeros(self.obs_dim, dtype=np.float32)
                    info["TimeLimit.truncated"] = False
            out.append(info)
        return flat_obs, rew.ravel().astype(np.float32), dones, out, int(acted.sum())
