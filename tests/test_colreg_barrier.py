"""The COLREG port-side barrier makes the harmonic-field re-plan pass on the starboard side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.colreg_barrier import BarrierParams, port_barrier
from marine_cas_env.cas.potential_field import plan_local_path, swept_disk_polygon
from marine_cas_env.core.geometry import points_in_polygon

PATH_X = np.linspace(0.0, 300.0, 301)
PATH = np.column_stack([PATH_X, np.zeros_like(PATH_X)])


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_barrier_geometry() -> None:
    sweep = np.array([[100.0, -5.0], [100.0, 8.0], [120.0, 3.0]])
    poly = port_barrier(
        sweep, [100.0, 0.0], [2.0, 0.0], BarrierParams(length=50.0, half_width=1.5, overlap=2.0)
    )
    assert poly.shape == (4, 2)
    assert _signed_area(poly) == pytest.approx(3.0 * 52.0)  # counter-clockwise, 2 w x (L + overlap)
    # Anchored at the port-most sweep point (y = 8), reaching 50 m further to port.
    assert poly[:, 1].min() == pytest.approx(6.0) and poly[:, 1].max() == pytest.approx(58.0)
    assert poly[:, 0].min() == pytest.approx(98.5) and poly[:, 0].max() == pytest.approx(101.5)


def test_barrier_follows_the_path_direction() -> None:
    # Path heading north: port is west (-x).
    poly = port_barrier(np.array([[0.0, 50.0]]), [0.0, 50.0], [0.0, 1.0])
    assert poly[:, 0].min() == pytest.approx(-BarrierParams().length)
    assert poly[:, 0].max() == pytest.approx(BarrierParams().overlap)


@pytest.mark.parametrize("kwargs", [{"length": 0.0}, {"half_width": -1.0}, {"overlap": math.inf}])
def test_bad_barrier_params(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="BarrierParams"):
        BarrierParams(**kwargs)


def test_bad_barrier_input() -> None:
    with pytest.raises(ValueError, match="sweep"):
        port_barrier(np.zeros((0, 2)), [0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="path_tangent"):
        port_barrier(np.zeros((1, 2)), [0.0, 0.0], [0.0, 0.0])


def _side_at(points: np.ndarray, x: float) -> float:
    """Lateral offset of a local path where it passes ``x``."""
    k = int(np.argmin(np.abs(points[:, 0] - x)))
    return float(points[k, 1])


@pytest.mark.parametrize(
    "name, sweep",
    [
        # Head-on: the oncoming vessel's sweep lies along the path, slightly to starboard
        # (so that without the barrier the field's shorter way is to port).
        ("head_on", np.column_stack([np.linspace(130.0, 90.0, 9), np.full(9, -3.0)])),
        # Crossing from starboard: the target moves north across the path.
        ("crossing", np.column_stack([np.full(9, 110.0), np.linspace(-25.0, 15.0, 9)])),
    ],
)
def test_barrier_sends_the_replan_to_starboard(name: str, sweep: np.ndarray) -> None:
    eps = 10.0
    virtual = swept_disk_polygon(sweep, eps)
    barrier = port_barrier(sweep, [110.0, 0.0], [1.0, 0.0])
    plan = plan_local_path([0.0, 0.0], 0.0, PATH, PATH_X, 220.0, [virtual, barrier])
    assert plan.reached and not plan.fallback, plan.reason
    pts = np.asarray(plan.points)
    assert _side_at(pts, 110.0) < -eps  # passes on the starboard side (y < 0), clear of the sweep
    assert not points_in_polygon(pts, virtual).any() and not points_in_polygon(pts, barrier).any()
