"""Scenarios: dataclass descriptions, the paper's missions, and the registry."""

from marine_cas_env.scenarios.registry import get_scenario, list_scenarios
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

__all__ = [
    "DynamicObstacleSpec",
    "PathSpec",
    "Scenario",
    "StaticObstacleSpec",
    "VesselSpec",
    "get_scenario",
    "list_scenarios",
]
