"""Named evaluation suites: fixed lists of episodes (a scenario and an env seed each).

===================  =========  ==========================================================
suite                episodes   what
===================  =========  ==========================================================
``paper``            3          ``paper_fig1``, ``paper_fig6``, ``paper_fig7``
``imazu``            22         the Imazu problems scaled to an ASC (1.5 m/s, TCPA 300 s)
``random-200``       200        generator seeds 10000-10199, stratified: team size
                                ``1 + k % 6`` and traffic-density bin ``(k // 6) % 4``
``dense-traffic``    50         generator seeds 20000-20049, 10-15 vessels per km of path
``imazu-5seeds``     110        the 22 Imazu problems, each with 5 radar-noise seeds
===================  =========  ==========================================================

**Seeds reserved for evaluation.** Every seed these suites use (generator seeds and env reset
seeds) lies in :data:`EVALUATION_SEED_BLOCK` = ``range(10_000, 30_000)``; the exact ranges per
suite are :data:`EVALUATION_SEED_RANGES`. Training code must draw its scenario and env seeds
outside that block (check with :func:`check_training_seeds`), so a learned policy is never
evaluated on the episodes it was trained on. Future suites must take their seeds from the
unused part of the block.

Episode ``k`` of a suite is ``suite.episode(k) -> (Scenario, env_seed)``; run it as
``env = parallel_env(scenario); env.reset(seed=env_seed)``. Suites are deterministic: the same
name always lists the same episodes with the same scenarios and seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path

from marine_cas_env.scenarios.imazu import imazu_cases, imazu_scenario
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from marine_cas_env.scenarios.spec import Scenario

EVALUATION_SEED_BLOCK = range(10_000, 30_000)
"""Seeds reserved for evaluation suites: training must not use any of them."""

RANDOM_200_SEEDS = range(10_000, 10_200)
"""Generator seeds of ``random-200`` (also its env seeds)."""

DENSE_TRAFFIC_SEEDS = range(20_000, 20_050)
"""Generator seeds of ``dense-traffic`` (also its env seeds)."""

PAPER_ENV_SEEDS = range(29_000, 29_003)
"""Env seeds of the ``paper`` suite's episodes (radar noise, jitter)."""

IMAZU_ENV_SEEDS = range(29_100, 29_122)
"""Env seeds of the ``imazu`` suite's episodes (case ``c`` uses ``29_099 + c``)."""

IMAZU_REPEATS = 5
"""Radar-noise seeds per case in ``imazu-5seeds``."""

IMAZU_5SEEDS_ENV_SEEDS = range(29_200, 29_200 + 22 * IMAZU_REPEATS)
"""Env seeds of ``imazu-5seeds``: episode ``k`` (case ``k % 22 + 1``, repeat ``k // 22``) uses ``29_200 + k``."""

EVALUATION_SEED_RANGES: dict[str, range] = {
    "paper": PAPER_ENV_SEEDS,
    "imazu": IMAZU_ENV_SEEDS,
    "random-200": RANDOM_200_SEEDS,
    "dense-traffic": DENSE_TRAFFIC_SEEDS,
    "imazu-5seeds": IMAZU_5SEEDS_ENV_SEEDS,
}
"""Seeds used by each suite; all inside :data:`EVALUATION_SEED_BLOCK` and pairwise disjoint."""

PAPER_SCENARIOS: tuple[str, ...] = ("paper_fig1", "paper_fig6", "paper_fig7")
"""The registry scenarios of the ``paper`` suite."""

RANDOM_200_DENSITY_BINS: tuple[tuple[float, float], ...] = ((0.5, 1.5), (1.5, 3.0), (3.0, 5.0), (5.0, 8.0))
"""Traffic-density bins (vessels per km) cycled through by ``random-200``."""

DENSE_TRAFFIC_DENSITY: tuple[float, float] = (10.0, 15.0)
"""Traffic density (vessels per km) of ``dense-traffic``."""


@dataclass(frozen=True)
class Suite:
    """A named, fixed list of evaluation episodes.

    Attributes:
        name: suite name (``marine-cas evaluate --suite NAME``).
        description: one line for ``marine-cas list``.
        episode_ids: stable id of each episode (e.g. ``"random-200/10005"``), used to resume runs.
        make_episode: ``k -> (scenario, env_seed)`` for episode index ``k``.
    """

    name: str
    description: str
    episode_ids: tuple[str, ...]
    make_episode: Callable[[int], tuple[Scenario, int]]

    def __len__(self) -> int:
        return len(self.episode_ids)

    def episode(self, k: int) -> tuple[Scenario, int]:
        """The scenario and env seed of episode ``k`` (0-based).

        Raises:
            IndexError: ``k`` outside ``0 .. len(suite) - 1``.
        """
        if not (isinstance(k, int) and 0 <= k < len(self.episode_ids)):
            raise IndexError(f"suite {self.name!r} has episodes 0 to {len(self.episode_ids) - 1}, got {k!r}")
        return self.make_episode(k)

    def episode_by_id(self, episode_id: str) -> tuple[Scenario, int]:
        """The scenario and env seed of the episode named ``episode_id``.

        Raises:
            KeyError: unknown id.
        """
        try:
            k = self.episode_ids.index(episode_id)
        except ValueError:
            raise KeyError(f"suite {self.name!r} has no episode {episode_id!r}") from None
        return self.make_episode(k)


def random_200_params(k: int) -> RandomScenarioParams:
    """Generator ranges of ``random-200`` episode ``k``.

    Team size ``1 + k % 6`` and traffic-density bin ``(k // 6) % 4`` of :data:`RANDOM_200_DENSITY_BINS`.
    """
    size = 1 + k % 6
    density = RANDOM_200_DENSITY_BINS[(k // 6) % len(RANDOM_200_DENSITY_BINS)]
    return RandomScenarioParams(team_size=(size, size), traffic_density=density)


def dense_traffic_params() -> RandomScenarioParams:
    """Generator ranges of ``dense-traffic``: any team size, 10-15 vessels per km, at most one island."""
    return replace(RandomScenarioParams(), traffic_density=DENSE_TRAFFIC_DENSITY, static_count=(0, 1))


def _paper_episode(k: int) -> tuple[Scenario, int]:
    from marine_cas_env.scenarios.registry import get_scenario

    return get_scenario(PAPER_SCENARIOS[k]), PAPER_ENV_SEEDS[k]


def _imazu_episode(k: int) -> tuple[Scenario, int]:
    case = imazu_cases()[k]
    return imazu_scenario(case), IMAZU_ENV_SEEDS[k]


def _imazu_5seeds_episode(k: int) -> tuple[Scenario, int]:
    cases = imazu_cases()
    return imazu_scenario(cases[k % len(cases)]), IMAZU_5SEEDS_ENV_SEEDS[k]


def _random_200_episode(k: int) -> tuple[Scenario, int]:
    seed = RANDOM_200_SEEDS[k]
    return random_scenario(seed, random_200_params(k), name=f"random-200_{seed}"), seed


def _dense_episode(k: int) -> tuple[Scenario, int]:
    seed = DENSE_TRAFFIC_SEEDS[k]
    return random_scenario(seed, dense_traffic_params(), name=f"dense-traffic_{seed}"), seed


def _build_suites() -> dict[str, Suite]:
    return {
        "paper": Suite(
            name="paper",
            description="the three paper scenarios: paper_fig1, paper_fig6, paper_fig7",
            episode_ids=tuple(f"paper/{n}" for n in PAPER_SCENARIOS),
            make_episode=_paper_episode,
        ),
        "imazu": Suite(
            name="imazu",
            description="the 22 Imazu encounter problems, one ASC at 1.5 m/s, TCPA 300 s",
            episode_ids=tuple(f"imazu/{c:02d}" for c in imazu_cases()),
            make_episode=_imazu_episode,
        ),
        "random-200": Suite(
            name="random-200",
            description="200 random scenarios (seeds 10000-10199), team sizes 1-6 x 4 traffic densities",
            episode_ids=tuple(f"random-200/{s}" for s in RANDOM_200_SEEDS),
            make_episode=_random_200_episode,
        ),
        "dense-traffic": Suite(
            name="dense-traffic",
            description="50 random scenarios (seeds 20000-20049) with 10-15 vessels per km of path",
            episode_ids=tuple(f"dense-traffic/{s}" for s in DENSE_TRAFFIC_SEEDS),
            make_episode=_dense_episode,
        ),
        "imazu-5seeds": Suite(
            name="imazu-5seeds",
            description="the 22 Imazu problems, each with 5 radar-noise seeds (the outcome's spread over noise)",
            episode_ids=tuple(
                f"imazu-5seeds/{c:02d}/{j}" for j in range(IMAZU_REPEATS) for c in imazu_cases()
            ),
            make_episode=_imazu_5seeds_episode,
        ),
    }


SUITES: dict[str, Suite] = _build_suites()
"""The named suites."""


def list_suites() -> list[str]:
    """Names of the suites, in the order of the module table."""
    return list(SUITES)


FILE_SUITE_SEED = 0
"""Env seed of every episode of a suite made of scenario files."""


def file_suite(path: str | Path) -> Suite:
    """A suite of scenario files: one file, or every ``.yaml``/``.yml``/``.json`` file of a folder.

    Episode ``k`` is the ``k``-th file in sorted order with env seed :data:`FILE_SUITE_SEED`;
    its id is ``files/<file name>``. The suite's name is the path as given, so worker processes
    resolve the same suite.

    Raises:
        ValueError: no such file or folder, a file of another type, or a folder with no scenario file.
    """
    from marine_cas_env.scenarios.registry import SCENARIO_FILE_SUFFIXES, get_scenario

    root = Path(path)
    if root.is_dir():
        files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in SCENARIO_FILE_SUFFIXES)
        if not files:
            raise ValueError(f"folder {str(path)!r} holds no scenario file ({', '.join(SCENARIO_FILE_SUFFIXES)})")
    elif root.is_file():
        if root.suffix.lower() not in SCENARIO_FILE_SUFFIXES:
            raise ValueError(f"{str(path)!r} is not a scenario file: expected {', '.join(SCENARIO_FILE_SUFFIXES)}")
        files = [root]
    else:
        raise ValueError(f"no scenario file or folder at {str(path)!r}")
    names = [f.name for f in files]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario file names repeat in {str(path)!r}")

    def make(k: int) -> tuple[Scenario, int]:
        return get_scenario(str(files[k])), FILE_SUITE_SEED

    return Suite(
        name=str(path),
        description=f"{len(files)} scenario file(s) from {path}",
        episode_ids=tuple(f"files/{n}" for n in names),
        make_episode=make,
    )


def get_suite(name: str) -> Suite:
    """The suite ``name``, or the scenario file or folder of files at path ``name`` (:func:`file_suite`).

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    if name in SUITES:
        return SUITES[name]
    if Path(name).exists():
        return file_suite(name)
    raise ValueError(
        f"unknown suite {name!r}; expected one of {list_suites()}, a scenario file or a folder of them"
    )


def is_evaluation_seed(seed: int) -> bool:
    """Whether ``seed`` lies in the block reserved for evaluation."""
    return seed in EVALUATION_SEED_BLOCK


def check_training_seeds(seeds: Iterable[int]) -> None:
    """Raise if any of ``seeds`` (training scenario or env seeds) is reserved for evaluation.

    Raises:
        ValueError: naming the first few offending seeds and the reserved block.
    """
    bad = sorted({int(s) for s in seeds if is_evaluation_seed(int(s))})
    if bad:
        shown = ", ".join(str(s) for s in bad[:5]) + (", ..." if len(bad) > 5 else "")
        raise ValueError(
            f"training seeds {shown} lie in the evaluation block range({EVALUATION_SEED_BLOCK.start}, "
            f"{EVALUATION_SEED_BLOCK.stop}); use seeds outside it"
        )
