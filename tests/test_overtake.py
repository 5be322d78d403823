"""Analytical checks of the overtaking lane (docs/cas_additions.md, "Overtaking a slower vessel")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.overtake import overtaking_lane
from marine_cas_env.guidance.path import SampledPath

PATH = SampledPath(np.array([[0.0, 0.0], [1000.0, 0.0]]))
ANGLE = math.radians(30.0)


def _lane(own=(100.0, 0.0), vessel=(160.0, 1.0), velocity=(1.0, 0.0), speed=1.5):
    return overtaking_lane(
        PATH, own[0], own, vessel, velocity, speed, eps=10.0, clearance=5.0, lead=25.0, max_angle=ANGLE, tail=8.0
    )


def test_lane_geometry_and_timing() -> None:
    out = _lane()
    assert out is not None
    points, g_j = out
    # The vessel is at y = +1 (port of the path), the craft on the path: it passes to starboard,
    # eps + clearance = 15 m off the vessel's line.
    lane_y = points[1:-2, 1]
    assert np.allclose(lane_y, 1.0 - 15.0)
    # Both leads at 30 deg to the path, the local path ends along it.
    lead_out = points[1] - points[0]
    lead_in = points[-2] - points[-3]
    assert math.atan2(abs(lead_out[1]), lead_out[0]) == pytest.approx(ANGLE, abs=1e-9)
    assert math.atan2(abs(lead_in[1]), lead_in[0]) == pytest.approx(ANGLE, abs=1e-9)
    assert points[-1, 1] == pytest.approx(0.0) and points[-1, 0] == pytest.approx(g_j + 8.0)
    # At 1.5 m/s the craft reaches P(g_j) when the vessel (1 m/s) is exactly `lead` = 25 m behind.
    length = float(np.sum(np.linalg.norm(np.diff(points[:-1], axis=0), axis=1)))
    vessel_x = 160.0 + 1.0 * length / 1.5
    assert g_j - vessel_x == pytest.approx(25.0, abs=1e-6)


def test_lane_keeps_the_side_the_craft_is_on() -> None:
    points, _ = _lane(own=(100.0, 6.0), vessel=(160.0, 0.0))
    assert np.all(points[1:-2, 1] == pytest.approx(15.0))  # already to port of it: passes to port


def test_no_lane_where_it_does_not_apply() -> None:
    assert _lane(vessel=(60.0, 0.0)) is None  # astern
    assert _lane(velocity=(-1.0, 0.0)) is None  # head-on
    assert _lane(velocity=(1.45, 0.0)) is None  # about as fast as the craft
    assert _lane(vessel=(900.0, 0.0)) is None  # the pass would end beyond the path
    with pytest.raises(ValueError, match="speed > 0"):
        _lane(speed=0.0)
