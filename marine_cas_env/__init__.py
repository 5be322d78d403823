"""marine_cas_env: teams of autonomous surface craft following paths in formation among obstacles.

Create the PettingZoo parallel env with :func:`parallel_env`::

    import marine_cas_env
    env = marine_cas_env.parallel_env(scenario="paper_fig1", tracker="imm")
    observations, infos = env.reset(seed=0)

and the batched env (B envs, padded to N craft) with :func:`vector_env`::

    venv = marine_cas_env.vector_env("paper_fig1", num_envs=64)
    obs, infos = venv.reset(seed=0)        # obs: float32 (B, N, obs_dim)

The versioned module :mod:`marine_cas_env.marine_cas_v0` has PettingZoo's conventional
``env()`` (AEC), ``raw_env()`` and ``parallel_env()``; ``pettingzoo.make("aec", "marine_cas_v0")``
and ``pettingzoo.make("parallel", "marine_cas_v0", max_cycles=600)`` give the same envs.
"""

import os

# Every matrix in the env and the CAS is small (4x4 filters, a few hundred panels): OpenBLAS
# threads only add overhead and oversubscribe the cores under multi-process evaluation (a
# 300-panel solve measured 176 ms threaded against 0.8 ms single-threaded on a busy 2-core
# machine). Takes effect only if numpy is not imported yet; a user's setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from marine_cas_env.env.parallel_env import MarineCASParallelEnv, parallel_env
from marine_cas_env.scenarios.registry import get_scenario, list_scenarios
from marine_cas_env.vector import MarineCASVectorEnv, vector_env

__version__ = "0.1.0"

__all__ = [
    "MarineCASParallelEnv",
    "MarineCASVectorEnv",
    "__version__",
    "get_scenario",
    "list_scenarios",
    "parallel_env",
    "vector_env",
]


def _register() -> None:
    """Register ``MarineCAS-v0`` (Gymnasium single-agent view) and ``marine_cas_v0`` (PettingZoo)."""
    import gymnasium
    import pettingzoo

    if "MarineCAS-v0" not in gymnasium.registry:
        gymnasium.register(id="MarineCAS-v0", entry_point="training.gym_view:MarineCASGymEnv")
    if not hasattr(pettingzoo, "register"):  # PettingZoo < 1.28 has no registry
        return
    for env_type, registry_name, entry in (
        ("parallel", "parallel_registry", "marine_cas_env.marine_cas_v0:parallel_env"),
        ("aec", "aec_registry", "marine_cas_env.marine_cas_v0:env"),
    ):
        registry = getattr(pettingzoo, registry_name, None)
        if registry is None or "marine_cas_v0" not in registry:
            pettingzoo.register(env_type, "marine_cas_v0", entry_point=entry)


_register()
