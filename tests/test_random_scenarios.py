"""The random scenario generator and the named suites: determinism, coverage, valid and real encounters."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

import marine_cas_env
from marine_cas_env.core.geometry import relative_bearing
from marine_cas_env.scenarios.builder import build_paths
from marine_cas_env.scenarios.io import geometry_problems
from marine_cas_env.scenarios.random_gen import (
    ENCOUNTER_TYPES,
    FORMATIONS,
    PATH_SHAPES,
    RandomScenarioParams,
    encounter_types,
    formation_offsets,
    random_scenario,
)
from marine_cas_env.scenarios.suites import (
    EVALUATION_SEED_BLOCK,
    EVALUATION_SEED_RANGES,
    Suite,
    check_training_seeds,
    get_suite,
    list_suites,
)


@pytest.fixture(scope="module")
def random_200() -> list[tuple]:
    suite = get_suite("random-200")
    return [suite.episode(k) for k in range(len(suite))]


@pytest.fixture(scope="module")
def dense() -> list[tuple]:
    suite = get_suite("dense-traffic")
    return [suite.episode(k) for k in range(len(suite))]


def classify(own_xy, own_heading: float, target_xy, target_heading: float) -> str:
    """COLREG class from the two relative bearings (deg, clockwise from the bow, starboard +)."""
    b_own = math.degrees(float(relative_bearing(own_xy, own_heading, target_xy)))
    b_tgt = math.degrees(float(relative_bearing(target_xy, target_heading, own_xy)))
    if abs(b_own) <= 10.0 and abs(b_tgt) <= 10.0:
        return "head-on"
    if abs(b_tgt) > 112.5 and abs(b_own) < 67.5:
        return "overtaking"
    if abs(b_own) > 112.5 and abs(b_tgt) < 67.5:
        return "overtaken"
    return "crossing-starboard" if b_own > 0 else "crossing-port"


# ------------------------------------------------------------------------------ determinism


def test_same_seed_gives_the_same_scenario() -> None:
    params = RandomScenarioParams(team_size=(3, 5), traffic_density=(4.0, 6.0))
    for seed in (0, 1, 17, 12345, 2**40):
        assert random_scenario(seed) == random_scenario(seed)
        assert random_scenario(seed, params) == random_scenario(seed, params)


def test_different_seeds_give_different_scenarios() -> None:
    scenarios = [random_scenario(seed) for seed in range(30)]
    for i in range(len(scenarios)):
        for j in range(i + 1, len(scenarios)):
            a, b = scenarios[i], scenarios[j]
            assert (a.path, a.vessels, a.dynamic_obstacles, a.radar) != (
                b.path,
                b.vessels,
                b.dynamic_obstacles,
                b.radar,
            )


def test_the_global_numpy_generator_is_neither_used_nor_touched() -> None:
    # The legacy global generator is used here on purpose, to show the generator ignores it.
    np.random.seed(1)  # noqa: NPY002
    first = random_scenario(42)
    np.random.seed(999)  # noqa: NPY002
    before = np.random.get_state()[1].tolist()  # noqa: NPY002
    assert random_scenario(42) == first
    assert np.random.get_state()[1].tolist() == before  # noqa: NPY002


def test_bad_seeds_and_params_are_refused() -> None:
    with pytest.raises(ValueError, match="non-negative integer"):
        random_scenario(-1)
    with pytest.raises(ValueError, match="non-negative integer"):
        random_scenario(1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"team_size: expected \(min, max\) integers"):
        RandomScenarioParams(team_size=(0, 3))
    with pytest.raises(ValueError, match="encounter_types"):
        RandomScenarioParams(encounter_types=("sideways",))
    with pytest.raises(ValueError, match="overtaken_speed_ratio"):
        RandomScenarioParams(overtaken_speed_ratio=(0.8, 1.2))


def test_formation_offsets() -> None:
    assert formation_offsets("line-abreast", 3, 10.0) == [(0.0, -10.0), (0.0, 0.0), (0.0, 10.0)]
    assert formation_offsets("column", 3, 10.0) == [(10.0, 0.0), (0.0, 0.0), (-10.0, 0.0)]
    wedge = formation_offsets("wedge", 3, 10.0)
    assert [d for _, d in wedge] == [0.0, 10.0, -10.0]
    assert wedge[0][0] > wedge[1][0] == wedge[2][0] and sum(m for m, _ in wedge) == pytest.approx(0.0)
    assert formation_offsets("wedge", 1, 10.0) == [(0.0, 0.0)]


def test_restricted_params_are_obeyed() -> None:
    params = RandomScenarioParams(
        team_size=(2, 2),
        formations=("column",),
        path_shapes=("L",),
        encounter_types=("head-on",),
        static_count=(0, 0),
    )
    for seed in range(10):
        s = random_scenario(seed, params)
        assert s.n_vessels == 2 and all(v.lateral_offset == 0.0 for v in s.vessels)
        assert len(s.path.waypoints) == 3 and not s.static_obstacles
        assert set(encounter_types(s)) <= {"head-on"}


# -------------------------------------------------------------------------------- coverage


def test_random_200_covers_every_encounter_type_team_size_formation_and_shape(random_200) -> None:
    suite = get_suite("random-200")
    assert len(suite) == 200 and len(set(suite.episode_ids)) == 200
    kinds = Counter(k for s, _ in random_200 for k in encounter_types(s))
    assert set(kinds) == set(ENCOUNTER_TYPES)
    assert min(kinds.values()) >= 30
    sizes = Counter(s.n_vessels for s, _ in random_200)
    assert sorted(sizes) == [1, 2, 3, 4, 5, 6] and min(sizes.values()) >= 30
    formations = {f for s, _ in random_200 for f in FORMATIONS if f"in {f} formation" in s.description}
    shapes = {p for s, _ in random_200 for p in PATH_SHAPES if f"on a {p} path" in s.description}
    assert formations == set(FORMATIONS) and shapes == set(PATH_SHAPES)
    names = {o.name.split(" island")[0] for s, _ in random_200 for o in s.static_obstacles}
    assert names == {"convex", "non-convex"}
    # Traffic densities: vessels per km of path spread from sparse to busy.
    per_km = [1000.0 * len(s.dynamic_obstacles) / build_paths(s)[0].length for s, _ in random_200]
    assert min(per_km) < 1.0 and max(per_km) > 6.0


def test_dense_traffic_is_dense(dense, random_200) -> None:
    assert len(dense) == 50
    mean_dense = np.mean([len(s.dynamic_obstacles) for s, _ in dense])
    mean_random = np.mean([len(s.dynamic_obstacles) for s, _ in random_200])
    assert mean_dense > 2.5 * mean_random
    assert min(len(s.dynamic_obstacles) for s, _ in dense) >= 4


def test_every_suite_scenario_is_valid(random_200, dense) -> None:
    # Paths and offset paths build, polygons are simple, no craft starts in contact with anything.
    for scenario, _ in random_200 + dense:
        assert geometry_problems(scenario, scenario.name) == []


def test_a_sample_constructs_the_env_and_resets(random_200, dense) -> None:
    sample = random_200[::12] + dense[::10]
    assert len(sample) >= 20
    for scenario, seed in sample:
        env = marine_cas_env.parallel_env(scenario)
        observations, infos = env.reset(seed=seed)
        assert len(observations) == scenario.n_vessels
        xy = np.array([infos[a]["own_state"][:2] for a in env.agents])
        obstacles = env.world.obstacle_states()
        for o, state in zip(scenario.dynamic_obstacles, obstacles, strict=True):
            assert np.linalg.norm(xy - state[:2], axis=1).min() > o.radius + 1.2 + 20.0
        env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})


def test_traffic_really_meets_the_team_with_the_named_encounter(random_200) -> None:
    """Each vessel's track comes within the miss distance of a craft's formation point at the same time."""
    miss = RandomScenarioParams().miss_distance
    checked = Counter()
    for scenario, _ in random_200[:80]:
        nominal, paths = build_paths(scenario)
        v = scenario.mission_speed
        t = np.arange(0.0, nominal.length / v, 0.25)
        gamma = v * t
        craft_xy = np.stack([p.point(gamma) for p in paths])  # (N, T, 2)
        for o in scenario.dynamic_obstacles:
            u = np.array([math.cos(o.heading), math.sin(o.heading)])
            track = np.asarray(o.position) + np.outer(t * o.legs[0].speed, u)
            dist = np.linalg.norm(craft_xy - track[None], axis=2)
            i, k = np.unravel_index(np.argmin(dist), dist.shape)
            assert dist[i, k] <= miss + 0.5, (scenario.name, o.name, dist[i, k])
            # 60 m of team travel before the meeting the path is straight: classify there.
            k0 = max(0, k - int(60.0 / v / 0.25))
            heading = float(nominal.heading(gamma[k0]))
            assert classify(craft_xy[i, k0], heading, track[k0], o.heading) == o.name, (scenario.name, o.name)
            checked[o.name] += 1
    assert set(checked) == set(ENCOUNTER_TYPES)


# ---------------------------------------------------------------------------------- suites


def test_suites_are_listed_and_sized() -> None:
    assert list_suites() == ["paper", "imazu", "random-200", "dense-traffic", "imazu-5seeds"]
    sizes = {name: len(get_suite(name)) for name in list_suites()}
    assert sizes == {"paper": 3, "imazu": 22, "random-200": 200, "dense-traffic": 50, "imazu-5seeds": 110}
    five = get_suite("imazu-5seeds")
    # Case c of repeat j is the imazu suite's case c with another radar-noise seed.
    assert five.episode_by_id("imazu-5seeds/02/3")[0] == get_suite("imazu").episode_by_id("imazu/02")[0]
    assert len({five.episode(k)[1] for k in range(len(five))}) == 110
    with pytest.raises(ValueError, match=r"unknown suite 'nope'; expected one of \['paper'"):
        get_suite("nope")
    paper = get_suite("paper")
    assert isinstance(paper, Suite)
    assert [paper.episode(k)[0].name for k in range(3)] == ["paper_fig1", "paper_fig6", "paper_fig7"]
    assert get_suite("imazu").episode_by_id("imazu/02")[0].name == "imazu_02"
    with pytest.raises(IndexError):
        paper.episode(3)
    with pytest.raises(KeyError):
        paper.episode_by_id("paper/fig9")


def test_suites_are_deterministic() -> None:
    for name in list_suites():
        suite = get_suite(name)
        for k in (0, len(suite) - 1):
            assert suite.episode(k) == suite.episode(k)


def test_evaluation_seeds_are_reserved_and_disjoint() -> None:
    ranges = list(EVALUATION_SEED_RANGES.values())
    for r in ranges:
        assert r.start >= EVALUATION_SEED_BLOCK.start and r.stop <= EVALUATION_SEED_BLOCK.stop
    for i in range(len(ranges)):
        for j in range(i + 1, len(ranges)):
            assert not set(ranges[i]) & set(ranges[j])
    for name in list_suites():
        suite = get_suite(name)
        seeds = [suite.episode(k)[1] for k in range(len(suite))]
        assert sorted(seeds) == list(EVALUATION_SEED_RANGES[name])
    check_training_seeds(range(0, 10_000))
    check_training_seeds(range(30_000, 31_000))
    with pytest.raises(
        ValueError, match=r"training seeds 10005 lie in the evaluation block range\(10000, 30000\)"
    ):
        check_training_seeds([3, 10_005])
