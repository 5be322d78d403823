"""Exact geometry: angles, circle-circle and circle-polygon contact on edges and corners, rays, CPA."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.geometry import (
    circle_polygon_intersect,
    circles_intersect,
    cpa,
    points_in_polygon,
    polygon_distance,
    ray_segment_ranges,
    relative_bearing,
    world_to_body,
    wrap_angle,
)

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
# A "C" shape, open to the east: non-convex.
C_SHAPE = np.array([[0, 0], [10, 0], [10, 2], [2, 2], [2, 8], [10, 8], [10, 10], [0, 10]], dtype=float)


def test_wrap_angle_range() -> None:
    a = np.linspace(-20, 20, 2001)
    w = wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    assert np.allclose(np.sin(w), np.sin(a)) and np.allclose(np.cos(w), np.cos(a))
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_circle_polygon_edge_contact() -> None:
    r = 1.2
    # Centre below the bottom edge's middle: touches at exactly r, not beyond.
    assert circle_polygon_intersect([5.0, -r + 1e-9], r, SQUARE)
    assert not circle_polygon_intersect([5.0, -r - 1e-6], r, SQUARE)


def test_circle_polygon_corner_contact() -> None:
    r = 1.2
    d = r / math.sqrt(2)
    # Diagonally off the corner (10, 10): the corner is the nearest point.
    assert circle_polygon_intersect([10 + d - 1e-9, 10 + d - 1e-9], r, SQUARE)
    assert not circle_polygon_intersect([10 + d + 1e-6, 10 + d + 1e-6], r, SQUARE)
    # Inside the edge tolerance box of both edges but farther than r from the corner: no contact.
    assert not circle_polygon_intersect([10 + 0.9 * r, 10 + 0.9 * r], r, SQUARE)


def test_circle_inside_polygon_and_non_convex_notch() -> None:
    assert circle_polygon_intersect([5.0, 5.0], 0.1, SQUARE)  # wholly inside
    # In the C's notch (free water), 3 m from the inner walls: no contact for r = 2.9, contact for 3.1.
    assert not points_in_polygon(np.array([[6.0, 5.0]]), C_SHAPE)[0]
    assert not circle_polygon_intersect([6.0, 5.0], 2.9, C_SHAPE)
    assert circle_polygon_intersect([6.0, 5.0], 3.1, C_SHAPE)


def test_polygon_distance_sign() -> None:
    d = polygon_distance(np.array([[5.0, 5.0], [5.0, -3.0], [13.0, 14.0]]), SQUARE)
    assert d == pytest.approx([-5.0, 3.0, 5.0])


def test_circles() -> None:
    assert circles_intersect([0, 0], 1.0, [2.0, 0], 1.0)
    assert not circles_intersect([0, 0], 1.0, [2.0 + 1e-9, 0], 1.0)


def test_relative_bearing_is_clockwise_from_bow() -> None:
    # Own ship at origin heading north (theta = pi/2); a target to the east is on the starboard beam.
    assert relative_bearing([0, 0], math.pi / 2, [10, 0]) == pytest.approx(math.pi / 2)
    assert relative_bearing([0, 0], math.pi / 2, [-10, 0]) == pytest.approx(-math.pi / 2)
    assert relative_bearing([0, 0], 0.0, [10, 0]) == pytest.approx(0.0)


def test_world_to_body() -> None:
    b = world_to_body(np.array([0.0, 1.0]), math.pi / 2)
    assert b == pytest.approx([1.0, 0.0])  # north is ahead when heading north
    b = world_to_body(np.array([0.0, 1.0]), 0.0)
    assert b == pytest.approx([0.0, 1.0])  # north is to port when heading east


def test_ray_ranges() -> None:
    a, b = SQUARE, np.roll(SQUARE, -1, axis=0)
    origins = np.array([[-5.0, 5.0]])
    dirs = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]])
    r = ray_segment_ranges(origins, dirs, a, b, 100.0)
    assert r[0] == pytest.approx([5.0, 100.0, 100.0])


def test_cpa() -> None:
    tcpa, dcpa = cpa(np.array([100.0, 10.0]), np.array([-2.0, 0.0]))
    assert tcpa == pytest.approx(50.0) and dcpa == pytest.approx(10.0)
    tcpa, dcpa = cpa(np.array([100.0, 10.0]), np.array([2.0, 0.0]))
    assert tcpa < 0  # diverging: CPA is in the past
