"""Named scenarios: ``list_scenarios()`` and ``get_scenario(name)``."""

from __future__ import annotations

from collections.abc import Callable

from marine_cas_env.scenarios.paper import paper_fig1, paper_fig1_no_obstacles, paper_fig6, paper_fig7
from marine_cas_env.scenarios.spec import Scenario

SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "paper_fig1": paper_fig1,
    "paper_fig1_no_obstacles": paper_fig1_no_obstacles,
    "paper_fig6": paper_fig6,
    "paper_fig7": paper_fig7,
}


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    return sorted(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name``.

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; expected one of {list_scenarios()}") from None
