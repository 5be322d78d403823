"""Scenario sources of the vector env: fixed scenarios, lists, and samplers (docs/vector_env.md §1).

A *sampler* draws the scenario of each new episode from a :class:`numpy.random.Generator` that
the vector env owns per env (seeded as docs/vector_env.md §3 says), so a batch is reproducible.
Anything with a ``sample(rng)`` method, or a plain callable ``f(rng)``, is a sampler; it returns
a :class:`~marine_cas_env.scenarios.spec.Scenario` (or a name or file path), or ``(scenario, seed)`` to also fix the
episode's env seed. A sampler tells the largest team it can draw through ``max_team_size``
(otherwise ``max_agents`` of :func:`marine_cas_env.vector_env`, default 6).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from marine_cas_env.scenarios.registry import get_scenario
from marine_cas_env.scenarios.spec import Scenario

SampleResult = Scenario | tuple[Scenario, int]


def resolve_scenario(item: Any, where: str = "scenario") -> Scenario:
    """A :class:`Scenario` from a registered name, a scenario file path, or a Scenario."""
    if isinstance(item, Scenario):
        return item
    if isinstance(item, os.PathLike):
        item = os.fspath(item)
    if isinstance(item, str):
        return get_scenario(item)
    raise TypeError(
        f"{where} must be a registered name, a scenario file path, a Scenario, a list of those, "
        f"or a sampler (an object with sample(rng) or a callable rng -> Scenario); got {type(item).__name__}"
    )


@dataclass(frozen=True)
class RandomScenarioSampler:
    """Random scenarios over the generator's parameter ranges (:class:`RandomScenarioParams`).

    Each episode draws a generator seed uniformly in ``range(*seed_range)`` with the env's
    sampler generator and returns ``random_scenario(seed, params)``; the env's own seed scheme
    (docs/vector_env.md §3) seeds the episode itself.

    Attributes:
        params: the generator's ranges (team size, path, traffic density, ...).
        seed_range: ``(start, stop)`` of the generator seeds, ``0 <= start < stop``.
    """

    params: RandomScenarioParams = field(default_factory=RandomScenarioParams)
    seed_range: tuple[int, int] = (0, 2**31 - 1)

    def __post_init__(self) -> None:
        start, stop = self.seed_range
        if not (isinstance(start, int) and isinstance(stop, int) and 0 <= start < stop):
            raise ValueError(
                f"seed_range must be (start, stop) integers with 0 <= start < stop, got {self.seed_range!r}"
            )
        if not isinstance(self.params, RandomScenarioParams):
            raise TypeError(f"params must be a RandomScenarioParams, got {type(self.params).__name__}")

    @property
    def max_team_size(self) -> int:
        """The largest team the generator draws."""
        return int(self.params.team_size[1])

    def sample(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario."""
        seed = int(rng.integers(self.seed_range[0], self.seed_range[1]))
        return random_scenario(seed, self.params)


@dataclass(frozen=True)
class ScenarioListSampler:
    """A scenario drawn uniformly from a list (names, scenario files or Scenarios) each episode.

    The items are resolved once, at construction, so a bad name or file fails early.
    """

    items: Sequence[Any]
    scenarios: tuple[Scenario, ...] = field(init=False)

    def __post_init__(self) -> None:
        if isinstance(self.items, (str, bytes)) or not len(self.items):
            raise ValueError("ScenarioListSampler needs a non-empty list of names, files or Scenarios")
        scenarios = tuple(resolve_scenario(x, f"items[{i}]") for i, x in enumerate(self.items))
        object.__setattr__(self, "scenarios", scenarios)

    @property
    def max_team_size(self) -> int:
        """The largest team among the listed scenarios."""
        return max(s.n_vessels for s in self.scenarios)

    def sample(self, rng: np.random.Generator) -> Scenario:
        """The next episode's scenario."""
        return self.scenarios[int(rng.integers(0, len(self.scenarios)))]


def as_sampler(source: Any) -> Callable[[np.random.Generator], SampleResult] | None:
    """The draw function of ``source`` when it is a sampler, else None (a fixed scenario or list)."""
    if isinstance(source, (str, os.PathLike, Scenario, list, tuple)):
        return None
    sample = getattr(source, "sample", None)
    if callable(sample):
        return sample
    if callable(source):
        return source
    return None
