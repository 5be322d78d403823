"""marine_cas_env: teams of autonomous surface craft following paths in formation among obstacles.

Create the PettingZoo parallel env with :func:`parallel_env`::

    import marine_cas_env
    env = marine_cas_env.parallel_env(scenario="paper_fig1", tracker="kf")
    observations, infos = env.reset(seed=0)
"""

from marine_cas_env.env.parallel_env import MarineCASParallelEnv, parallel_env
from marine_cas_env.scenarios.registry import get_scenario, list_scenarios

__version__ = "0.1.0"

__all__ = ["MarineCASParallelEnv", "__version__", "get_scenario", "list_scenarios", "parallel_env"]
