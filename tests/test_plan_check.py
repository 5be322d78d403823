"""Analytical checks of the plan-validation pieces (docs/cas_additions.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.plan_check import densify, rejoin_heading_error, static_clearance
from marine_cas_env.cas.prediction import OwnPlan, PredictionParams, predict_conflicts
from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.tracking.base import TrackEstimate

SQUARE = np.array([[10.0, 2.0], [14.0, 2.0], [14.0, 6.0], [10.0, 6.0]])


def test_static_clearance_is_the_distance_of_the_closest_sample() -> None:
    line = np.array([[0.0, 0.0], [30.0, 0.0]])
    assert static_clearance(line, [SQUARE], spacing=0.25) == pytest.approx(2.0)
    through = np.array([[0.0, 4.0], [30.0, 4.0]])
    assert static_clearance(through, [SQUARE], spacing=0.25) == pytest.approx(-2.0)  # inside: negative
    assert static_clearance(line, []) == math.inf
    dense = densify(line, 0.5)
    assert len(dense) == 61 and np.allclose(np.diff(dense[:, 0]), 0.5)


def test_rejoin_heading_error_against_the_tangent() -> None:
    path = SampledPath(np.array([[0.0, 0.0], [100.0, 0.0]]))
    pts = np.array([[40.0, 10.0], [50.0, 0.0]])
    assert math.degrees(rejoin_heading_error(pts, path, 50.0)) == pytest.approx(45.0)
    assert math.degrees(rejoin_heading_error(pts[::-1], path, 50.0)) == pytest.approx(135.0)


def test_own_plan_offset_decays_exponentially() -> None:
    path = SampledPath(np.array([[0.0, 0.0], [100.0, 0.0]]))
    plan = OwnPlan(path, 10.0, 1.0, offset=(0.0, 8.0), offset_decay=4.0)
    pos = plan.positions(np.array([0.0, 4.0, 40.0]))
    assert np.allclose(pos[0], [10.0, 8.0])
    assert np.allclose(pos[1], [14.0, 8.0 * math.exp(-1.0)])
    assert abs(pos[2, 1]) < 1e-3
    with pytest.raises(ValueError, match="offset_decay"):
        OwnPlan(path, 0.0, 1.0, offset=(1.0, 0.0), offset_decay=0.0)
    with pytest.raises(ValueError, match="offset"):
        OwnPlan(path, 0.0, 1.0, offset=(math.nan, 0.0))


def test_a_stopped_craft_off_its_path_is_predicted_where_it_is() -> None:
    """A craft 30 m off its path, stopped: a vessel passing over the craft's real position is a
    conflict only when the prediction starts there (the offset), not from the path point."""
    path = SampledPath(np.array([[0.0, 0.0], [200.0, 0.0]]))
    vessel = TrackEstimate(
        track_id=7,
        time=0.0,
        position=np.array([50.0, -10.0]),
        velocity=np.array([0.0, 1.5]),
        position_cov=np.zeros((2, 2)),
        radius=3.0,
    )
    on_path = OwnPlan(path, 50.0, 0.0)
    off_path = OwnPlan(path, 50.0, 0.0, offset=(0.0, 30.0), offset_decay=math.inf)
    params = PredictionParams()
    [p0] = predict_conflicts([vessel], on_path, 0.0, 0.0, 1.2, 0.5, params)
    [p1] = predict_conflicts([vessel], off_path, 0.0, 0.0, 1.2, 0.5, params)
    # Both predictions see the vessel cross x = 50; only the one from the real position has the
    # right time: at y = 30 it arrives after ~26.7 s, at the path point after ~6.7 s.
    assert p0.collision and p1.collision
    assert p0.t_collision < 10.0 < p1.t_collision
    assert p1.own_positions[0] == pytest.approx([50.0, 30.0])
