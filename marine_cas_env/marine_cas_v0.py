"""The PettingZoo entry points of the env, version 0, by the Farama conventions.

::

    from marine_cas_env import marine_cas_v0

    env = marine_cas_v0.env(scenario="paper_fig1", max_cycles=600)            # AEC (agent by agent)
    penv = marine_cas_v0.parallel_env(scenario="paper_fig1", render_mode=None)  # parallel (native)

* :func:`parallel_env`: the native :class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv`.
* :func:`raw_env`: the AEC view of it (``pettingzoo.utils.conversions.parallel_to_aec``) without
  wrappers.
* :func:`env`: the AEC view with PettingZoo's order-enforcing wrapper, what
  ``pettingzoo.make("marine_cas_v0")`` gives in the AEC registry.

Every keyword is an :class:`~marine_cas_env.env.config.EnvConfig` field, plus ``scenario``,
``render_mode`` and ``max_cycles`` (PettingZoo's name for the step limit ``max_steps``). The
version suffix changes whenever a change to the env alters the outcome of a seeded episode
through its observations, rewards, dynamics or ends.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper
from pettingzoo.utils.env import AECEnv

from marine_cas_env.env.parallel_env import MarineCASParallelEnv
from marine_cas_env.env.parallel_env import parallel_env as _parallel_env

__all__ = ["env", "parallel_env", "raw_env"]


def parallel_env(render_mode: str | None = None, **kwargs: Any) -> MarineCASParallelEnv:
    """The parallel env (PettingZoo parallel API)."""
    return _parallel_env(render_mode=render_mode, **kwargs)


def raw_env(render_mode: str | None = None, **kwargs: Any) -> AECEnv:
    """The AEC env with no wrappers (agents act one after another, the world steps once per cycle)."""
    return parallel_to_aec_wrapper(parallel_env(render_mode=render_mode, **kwargs))


def env(render_mode: str | None = None, **kwargs: Any) -> AECEnv:
    """The AEC env with PettingZoo's order-enforcing wrapper (the ``pettingzoo.make`` AEC entry)."""
    return parallel_to_aec(parallel_env(render_mode=render_mode, **kwargs))
