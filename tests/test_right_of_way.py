"""Right of way (docs/design.md §4.6): COLREG encounter classes, frames, and the team rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.right_of_way import (
    Encounter,
    RightOfWayParams,
    classify_encounter,
    encounter_bearings,
    gives_way_to_obstacle,
    nautical_to_project,
    preferred_pass_side,
    project_to_nautical,
    team_priority,
)

NORTH = math.pi / 2  # project-frame heading of a ship steering north
EAST, SOUTH, WEST = 0.0, -math.pi / 2, math.pi

# Canonical encounters in the project frame: own ship at the origin steering north.
# (target position, target course, expected class).
PROJECT_CASES = [
    ((0.0, 100.0), SOUTH, Encounter.HEAD_ON),
    ((3.0, 100.0), SOUTH + math.radians(2.0), Encounter.HEAD_ON),
    ((100.0, 100.0), WEST, Encounter.CROSSING_GIVE_WAY),  # from starboard
    ((-100.0, 100.0), EAST, Encounter.CROSSING_STAND_ON),  # from port
    ((100.0, -20.0), math.radians(150.0), Encounter.CROSSING_GIVE_WAY),  # starboard, just abaft beam
    ((0.0, 60.0), NORTH, Encounter.OVERTAKING),  # slower ship ahead, same course
    ((10.0, 60.0), NORTH + 0.2, Encounter.OVERTAKING),
    ((0.0, -60.0), NORTH, Encounter.OVERTAKEN),  # faster ship astern
    ((-15.0, -60.0), NORTH - 0.1, Encounter.OVERTAKEN),
    ((0.0, -60.0), SOUTH, Encounter.NONE),  # astern, steering away: each abaft the other's beam
]

# The same encounters in nautical coordinates (X north, Y east, psi clockwise from north, deg):
# own ship at (0, 0) steering 000.
NAUTICAL_CASES = [
    ((100.0, 0.0), 180.0, Encounter.HEAD_ON),
    ((100.0, 3.0), 178.0, Encounter.HEAD_ON),
    ((100.0, 100.0), 270.0, Encounter.CROSSING_GIVE_WAY),
    ((100.0, -100.0), 90.0, Encounter.CROSSING_STAND_ON),
    ((-20.0, 100.0), 300.0, Encounter.CROSSING_GIVE_WAY),
    ((60.0, 0.0), 0.0, Encounter.OVERTAKING),
    ((60.0, 10.0), 360.0 - math.degrees(0.2), Encounter.OVERTAKING),
    ((-60.0, 0.0), 0.0, Encounter.OVERTAKEN),
    ((-60.0, -15.0), math.degrees(0.1), Encounter.OVERTAKEN),
    ((-60.0, 0.0), 180.0, Encounter.NONE),
]


@pytest.mark.parametrize("target, course, expected", PROJECT_CASES)
def test_canonical_encounters_project_frame(target, course, expected):
    assert classify_encounter([0.0, 0.0], NORTH, target, course) is expected


@pytest.mark.parametrize(
    "case, other",
    list(zip(NAUTICAL_CASES, PROJECT_CASES, strict=True)),
    ids=[c[2].value for c in NAUTICAL_CASES],
)
def test_same_encounters_from_nautical_coordinates(case, other):
    (X, Y), psi, expected = case
    x, y, theta = nautical_to_project(X, Y, psi)
    ox, oy, otheta = nautical_to_project(0.0, 0.0, 0.0)
    assert (ox, oy) == (0.0, 0.0) and otheta == pytest.approx(NORTH)
    assert classify_encounter([ox, oy], otheta, [x, y], theta) is expected
    # And the nautical case is the project-frame case, point for point.
    np.testing.assert_allclose([x, y], other[0], atol=1e-12)
    assert math.cos(theta - other[1]) == pytest.approx(1.0)


def test_imazu_style_crossing_give_way_side():
    """Own ship at (X, Y) = (-6, 0) NM steering 000; a target from starboard steering 270 must be
    given way to, one from port steering 090 stood on (a mirrored frame swaps these)."""
    nm = 1852.0
    own = nautical_to_project(-6 * nm, 0.0, 0.0)
    stbd = nautical_to_project(0.0, 6 * nm, 270.0)
    port = nautical_to_project(0.0, -6 * nm, 90.0)
    assert classify_encounter(own[:2], own[2], stbd[:2], stbd[2]) is Encounter.CROSSING_GIVE_WAY
    assert classify_encounter(own[:2], own[2], port[:2], port[2]) is Encounter.CROSSING_STAND_ON
    # The mistake docs/design.md §1 warns about (x = X, y = Y, theta = psi) mirrors the answer.
    wrong_own = (-6 * nm, 0.0, 0.0)
    wrong_stbd = (0.0, 6 * nm, math.radians(270.0))
    assert classify_encounter(wrong_own[:2], wrong_own[2], wrong_stbd[:2], wrong_stbd[2]) is not (
        Encounter.CROSSING_GIVE_WAY
    )


def test_frame_conversion_values_and_round_trip():
    x, y, theta = nautical_to_project(10.0, 20.0, 90.0)
    assert (x, y) == (20.0, 10.0) and theta == pytest.approx(0.0)
    assert nautical_to_project(0.0, 0.0, 0.0)[2] == pytest.approx(math.pi / 2)
    assert nautical_to_project(0.0, 0.0, 180.0)[2] == pytest.approx(-math.pi / 2)
    assert nautical_to_project(0.0, 0.0, 270.0)[2] == pytest.approx(math.pi)
    rng = np.random.default_rng(3)
    X, Y, psi = rng.uniform(-1e3, 1e3, 50), rng.uniform(-1e3, 1e3, 50), rng.uniform(0.0, 360.0, 50)
    x, y, theta = nautical_to_project(X, Y, psi)
    assert np.all((theta > -math.pi) & (theta <= math.pi))
    X2, Y2, psi2 = project_to_nautical(x, y, theta)
    np.testing.assert_allclose(X2, X)
    np.testing.assert_allclose(Y2, Y)
    np.testing.assert_allclose(psi2, psi, atol=1e-9)
    assert project_to_nautical(1.0, 2.0, math.pi / 2) == (2.0, 1.0, 0.0)


def test_bearings_are_clockwise_from_the_bow():
    beta_t, beta_o, dc = encounter_bearings([0, 0], NORTH, [100, 100], WEST)
    assert beta_t == pytest.approx(math.radians(45.0))  # starboard bow
    assert beta_o == pytest.approx(math.radians(-45.0))  # own ship on the target's port bow
    assert dc == pytest.approx(math.pi / 2)


def test_head_on_sector_parameter():
    target = (100.0 * math.sin(math.radians(8.0)), 100.0 * math.cos(math.radians(8.0)))
    course = SOUTH  # reciprocal courses, each sees the other 8 deg on the starboard bow
    assert classify_encounter([0, 0], NORTH, target, course) is Encounter.CROSSING_GIVE_WAY
    wide = RightOfWayParams(head_on_sector=math.radians(10.0), head_on_course_tolerance=math.radians(20.0))
    assert classify_encounter([0, 0], NORTH, target, course, wide) is Encounter.HEAD_ON
    # Both bearings must be in the sector: target 3 deg on the bow but own ship 8 deg on the
    # target's port bow (course difference 191 deg, within the course tolerance) is a crossing.
    ahead = (100.0 * math.sin(math.radians(3.0)), 100.0 * math.cos(math.radians(3.0)))
    skew = math.radians(90.0 - 191.0)
    _, beta_o, _ = encounter_bearings([0, 0], NORTH, ahead, skew)
    assert beta_o == pytest.approx(math.radians(-8.0))
    assert classify_encounter([0, 0], NORTH, ahead, skew) is Encounter.CROSSING_GIVE_WAY
    with pytest.raises(ValueError):
        RightOfWayParams(head_on_sector=0.0)
    with pytest.raises(ValueError):
        RightOfWayParams(head_on_sector=2.0, abaft_beam=1.9)


def test_nearly_ahead_crossing_is_decided_from_the_target_side():
    # Target dead ahead crossing from starboard to port (own ship on its port side): give way.
    assert classify_encounter([0, 0], NORTH, [0, 100], WEST) is Encounter.CROSSING_GIVE_WAY
    # Crossing from port to starboard (own ship on its starboard side): stand on.
    assert classify_encounter([0, 0], NORTH, [0, 100], EAST) is Encounter.CROSSING_STAND_ON


def test_speeds_enable_the_closing_test():
    # Same-course ship ahead: overtaking only if own ship is faster.
    assert classify_encounter([0, 0], NORTH, [0, 60], NORTH, own_speed=2.0, target_speed=1.0) is (
        Encounter.OVERTAKING
    )
    assert (
        classify_encounter([0, 0], NORTH, [0, 60], NORTH, own_speed=1.0, target_speed=2.0) is Encounter.NONE
    )
    # A crossing target that has already crossed ahead and opens the range.
    assert (
        classify_encounter([0, 0], NORTH, [100, 100], EAST, own_speed=1.0, target_speed=2.0) is Encounter.NONE
    )


def test_team_gives_way_to_non_team_vessels():
    for enc in Encounter:
        assert gives_way_to_obstacle(enc) is True


def test_preferred_pass_side():
    assert preferred_pass_side(Encounter.HEAD_ON) == "starboard"
    assert preferred_pass_side(Encounter.CROSSING_GIVE_WAY) == "starboard"
    for enc in (Encounter.CROSSING_STAND_ON, Encounter.OVERTAKING, Encounter.OVERTAKEN, Encounter.NONE):
        assert preferred_pass_side(enc) is None


def test_team_priority_crossing_starboard_track_has_priority():
    a_pos, a_head = (0.0, 0.0), NORTH
    b_pos, b_head = (100.0, 100.0), WEST  # on A's starboard bow; A on B's port bow
    assert team_priority(a_pos, a_head, b_pos, b_head) is True  # A gives way
    assert team_priority(b_pos, b_head, a_pos, a_head) is False  # B (starboard track) stands on
    # The same built from nautical coordinates.
    a = nautical_to_project(0.0, 0.0, 0.0)
    b = nautical_to_project(100.0, 100.0, 270.0)
    assert team_priority(a[:2], a[2], b[:2], b[2]) is True
    assert team_priority(b[:2], b[2], a[:2], a[2]) is False


def test_team_priority_head_on_and_overtaking():
    assert team_priority((0, 0), NORTH, (0, 100), SOUTH) is True
    assert team_priority((0, 100), SOUTH, (0, 0), NORTH) is True  # both turn to starboard
    assert team_priority((0, 0), NORTH, (0, 50), NORTH) is True  # own ship overtakes
    assert team_priority((0, 50), NORTH, (0, 0), NORTH) is False  # the one overtaken stands on


def test_team_priority_never_leaves_a_pair_without_a_burdened_craft():
    rng = np.random.default_rng(11)
    for _ in range(2000):
        a, b = rng.uniform(-200, 200, 2), rng.uniform(-200, 200, 2)
        ha, hb = rng.uniform(-math.pi, math.pi, 2)
        ab = classify_encounter(a, ha, b, hb)
        ba = classify_encounter(b, hb, a, ha)
        if ab is Encounter.NONE:  # each abaft the other's beam: moving apart
            assert ba is Encounter.NONE
            continue
        assert team_priority(a, ha, b, hb) or team_priority(b, hb, a, ha)
        if ab is Encounter.CROSSING_GIVE_WAY:
            assert ba in (Encounter.CROSSING_STAND_ON, Encounter.CROSSING_GIVE_WAY)
        if ab is Encounter.OVERTAKING:
            assert ba is Encounter.OVERTAKEN
