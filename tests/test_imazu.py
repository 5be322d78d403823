"""Imazu problems: geometry (every target at the CPA point at the TCPA), frames and encounter classes."""

from __future__ import annotations

import math

import numpy as np
import pytest

import marine_cas_env
from marine_cas_env.core.geometry import relative_bearing
from marine_cas_env.core.obstacles import DynamicObstacleFleet
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.guidance.path import WaypointPath
from marine_cas_env.scenarios import imazu
from marine_cas_env.scenarios.imazu import (
    IMAZU_TABLE,
    SOURCE_DIFFERENCES,
    imazu_cases,
    imazu_scenario,
    nautical_to_project,
    table_start_project,
)

SETTINGS = [(1.5, 300.0), (2.0, 120.0), (1.0, 600.0)]


def fleet_of(scenario):
    obstacles = scenario.dynamic_obstacles
    return DynamicObstacleFleet(
        [(o.position[0], o.position[1], o.heading) for o in obstacles],
        [o.radius for o in obstacles],
        [o.legs for o in obstacles],
    )


def classify(own_xy, own_heading: float, target_xy, target_heading: float) -> str:
    """Independent COLREG classification from the two relative bearings (deg, starboard +)."""
    b_own = math.degrees(float(relative_bearing(own_xy, own_heading, target_xy)))
    b_tgt = math.degrees(float(relative_bearing(target_xy, target_heading, own_xy)))
    if abs(b_own) <= 10.0 and abs(b_tgt) <= 10.0:
        return "head-on"
    if abs(b_tgt) > 112.5 and abs(b_own) < 67.5:
        return "overtaking"
    if abs(b_own) > 112.5 and abs(b_tgt) < 67.5:
        return "overtaken"
    return "crossing-starboard" if b_own > 0 else "crossing-port"


def test_cases_are_1_to_22() -> None:
    assert imazu_cases() == list(range(1, 23))
    assert [len(IMAZU_TABLE[c]) for c in (1, 4, 5, 12, 13, 22)] == [1, 1, 2, 2, 3, 3]
    with pytest.raises(ValueError, match="unknown Imazu case 23"):
        imazu_scenario(23)
    with pytest.raises(ValueError, match="tcpa must be a finite number > 0"):
        imazu_scenario(1, tcpa=-1.0)
    with pytest.raises(ValueError, match="exceeds the craft's max_speed"):
        imazu_scenario(1, own_speed=4.0)


def test_frame_conversion() -> None:
    # North of the origin is +y, east is +x; a course of 0 (north) is theta = pi/2, 90 (east) is 0.
    assert nautical_to_project(1.0, 0.0, 0.0) == (0.0, 1.0, math.pi / 2)
    assert nautical_to_project(0.0, 1.0, math.pi / 2) == (1.0, 0.0, 0.0)
    x, y, theta = nautical_to_project(0.0, 0.0, math.radians(270.0))
    assert theta == pytest.approx(math.pi)  # heading west
    x, y, theta = nautical_to_project(0.0, 0.0, math.radians(-135.0))
    assert theta == pytest.approx(-3 * math.pi / 4)  # course 225 (south-west) is theta = -135 deg


@pytest.mark.parametrize(("own_speed", "tcpa"), SETTINGS)
@pytest.mark.parametrize("case", list(range(1, 23)))
def test_every_target_reaches_the_cpa_point_at_the_tcpa(case: int, own_speed: float, tcpa: float) -> None:
    s = imazu_scenario(case, own_speed=own_speed, tcpa=tcpa)
    run = own_speed * tcpa
    # The own ship: a straight path north, at the origin after tcpa.
    assert s.path.waypoints == ((0.0, -run), (0.0, run))
    path = WaypointPath(np.array(s.path.waypoints), s.path.fillet_radius)
    assert np.allclose(path.point(own_speed * tcpa), [0.0, 0.0], atol=1e-9)
    assert s.mission_speed == own_speed and s.vessels[0].params.cruise_speed == own_speed
    states = fleet_of(s).states_at([0.0, tcpa])
    assert np.allclose(states[1, :, :2], 0.0, atol=1e-9 * run)
    # Before and after the TCPA the targets are elsewhere (they move).
    assert np.all(np.linalg.norm(states[0, :, :2], axis=1) > 0.5 * run)
    # Speeds: equal to the own ship's, 0.7 x for the slow (*) targets.
    for obstacle, (_, _, _, slow) in zip(s.dynamic_obstacles, IMAZU_TABLE[case], strict=True):
        assert obstacle.legs[0].speed == pytest.approx(own_speed * (0.7 if slow else 1.0))
        assert math.isinf(obstacle.legs[0].duration) and obstacle.legs[0].turn_rate == 0.0


@pytest.mark.parametrize("case", list(range(1, 23)))
def test_computed_starts_match_the_scaled_table(case: int) -> None:
    s = imazu_scenario(case)
    run = 1.5 * 300.0
    for obstacle, table_xy in zip(s.dynamic_obstacles, table_start_project(case), strict=True):
        # The table is rounded to 3-4 digits: agreement to 1e-4 of the run (0.045 m here).
        assert math.dist(obstacle.position, table_xy) < 1e-4 * run


def test_encounter_classes_of_cases_1_to_4() -> None:
    expected = {1: "head-on", 2: "crossing-starboard", 3: "overtaking", 4: "crossing-port"}
    for case, kind in expected.items():
        s = imazu_scenario(case)
        own_xy = s.path.waypoints[0]
        target = s.dynamic_obstacles[0]
        assert classify(own_xy, math.pi / 2, target.position, target.heading) == kind, case
        assert target.name == f"TS1 {kind}"


def test_give_way_side_of_the_crossings() -> None:
    own_heading = math.pi / 2  # north
    # Case 2: the target comes from the east (own starboard) heading west. Own ship gives way
    # (COLREG 15): the target's relative bearing is positive (starboard) and it sees us to port.
    s2 = imazu_scenario(2)
    own_xy = s2.path.waypoints[0]
    t2 = s2.dynamic_obstacles[0]
    assert t2.position[0] > 0.0  # east of the own track
    assert t2.heading == pytest.approx(math.pi)  # heading west
    assert math.degrees(relative_bearing(own_xy, own_heading, t2.position)) == pytest.approx(45.0)
    assert math.degrees(relative_bearing(t2.position, t2.heading, own_xy)) == pytest.approx(-45.0)
    # Case 4: the target comes from the south-west (own port side): the target gives way.
    s4 = imazu_scenario(4)
    t4 = s4.dynamic_obstacles[0]
    assert t4.position[0] < 0.0
    assert relative_bearing(own_xy, own_heading, t4.position) < 0.0
    assert relative_bearing(t4.position, t4.heading, own_xy) > 0.0  # we are on its starboard side
    # The naive mapping (x = X, y = Y) would mirror the crossing: the test above would fail with it.
    naive_xy = (0.0, 6.0)  # case 2's target at (X, Y) = (0, 6) NM read as (x, y)
    assert relative_bearing((-6.0, 0.0), 0.0, naive_xy) < 0.0


@pytest.mark.parametrize("case", list(range(1, 23)))
def test_target_names_carry_their_encounter_class(case: int) -> None:
    s = imazu_scenario(case)
    own_xy = s.path.waypoints[0]
    for k, target in enumerate(s.dynamic_obstacles, start=1):
        assert target.name == f"TS{k} {classify(own_xy, math.pi / 2, target.position, target.heading)}"


def test_parameters_reach_the_scenario() -> None:
    radar = RadarParams(max_range=500.0, noise_sigma=0.5)
    s = imazu_scenario(13, own_speed=2.0, tcpa=200.0, target_radius=8.0, radar=radar)
    assert s.radar == radar
    assert all(o.radius == 8.0 for o in s.dynamic_obstacles)
    assert s.max_steps == math.ceil(1.25 * 2 * 200.0)
    assert s.name == "imazu_13" and s.n_vessels == 1


def test_source_differences_are_noted() -> None:
    assert set(SOURCE_DIFFERENCES) == {2, 8, 12, 22}
    doc = imazu.__doc__
    assert "8, 12 and 22" in doc and "270" in doc
    for case in SOURCE_DIFFERENCES:
        assert "Note:" in imazu_scenario(case).description
    # The transcription's repeats: 8 = 5, 22 = 15, 12 = 6 with the targets swapped.
    assert IMAZU_TABLE[8] == IMAZU_TABLE[5] and IMAZU_TABLE[22] == IMAZU_TABLE[15]
    assert IMAZU_TABLE[12] == IMAZU_TABLE[6][::-1]


def test_every_case_runs_in_the_env() -> None:
    for case in imazu_cases():
        env = marine_cas_env.parallel_env(imazu_scenario(case))
        observations, _ = env.reset(seed=case)
        assert list(observations) == ["asc_0"]
