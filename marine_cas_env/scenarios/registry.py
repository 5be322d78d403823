"""Named scenarios: ``list_scenarios()`` and ``get_scenario(name)``."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path

from marine_cas_env.scenarios.imazu import imazu_cases, imazu_scenario
from marine_cas_env.scenarios.paper import paper_fig1, paper_fig1_no_obstacles, paper_fig6, paper_fig7
from marine_cas_env.scenarios.spec import Scenario

SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "paper_fig1": paper_fig1,
    "paper_fig1_no_obstacles": paper_fig1_no_obstacles,
    "paper_fig6": paper_fig6,
    "paper_fig7": paper_fig7,
    **{f"imazu_{c:02d}": functools.partial(imazu_scenario, c) for c in imazu_cases()},
}
SCENARIO_FILE_SUFFIXES = (".yaml", ".yml", ".json")


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios, sorted."""
    return sorted(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """The built-in scenario ``name``, or the scenario file at path ``name`` (.yaml/.yml/.json).

    Raises:
        ValueError: unknown name (the message lists the valid ones), or an invalid file
            (:class:`~marine_cas_env.scenarios.io.ScenarioFileError` names the file and field).
    """
    if name.endswith(SCENARIO_FILE_SUFFIXES) and name not in SCENARIOS:
        from marine_cas_env.scenarios.io import load_scenario

        if not Path(name).is_file():
            raise ValueError(f"scenario file {name!r} does not exist")
        return load_scenario(name)
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; expected one of {list_scenarios()}") from None
