"""The batched (vector) env and its scenario sources (docs/vector_env.md)."""

from marine_cas_env.vector.samplers import RandomScenarioSampler, ScenarioListSampler
from marine_cas_env.vector.vector_env import MarineCASVectorEnv, vector_env

__all__ = ["MarineCASVectorEnv", "RandomScenarioSampler", "ScenarioListSampler", "vector_env"]
