"""Paths: WaypointPath geometry, SampledPath, formation offsets, projection, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.guidance.path import (
    Path,
    PathProjection,
    SampledPath,
    WaypointPath,
    formation_path,
)

# L path: east 100 m, then north 80 m, fillet R = 20 at the corner (a left turn of 90 deg).
L_WAYPOINTS = [[0.0, 0.0], [100.0, 0.0], [100.0, 80.0]]
L_RADIUS = 20.0


@pytest.fixture
def l_path() -> WaypointPath:
    return WaypointPath(L_WAYPOINTS, fillet_radius=L_RADIUS)


def brute_force(path: Path, points: np.ndarray, spacing: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Distance and parameter of the nearest of dense samples of ``path`` to each point."""
    s = np.linspace(0.0, path.length, math.ceil(path.length / spacing) + 1)
    samples = path.point(s)
    d = np.linalg.norm(points[:, None, :] - samples[None, :, :], axis=-1)
    k = d.argmin(axis=1)
    return d[np.arange(len(points)), k], s[k]


def check_against_brute_force(path: Path, pts: np.ndarray, tol: float = 0.005) -> None:
    dist, _ = brute_force(path, pts)
    for p, d_bf in zip(pts, dist, strict=True):
        proj = path.project(p)
        assert isinstance(proj, PathProjection)
        # The projection is never farther than the best sample, and samples come within tol.
        assert proj.distance <= d_bf + 1e-9
        assert proj.distance >= d_bf - tol
        # Self-consistency: the reported point is on the path at s, at the reported distance.
        np.testing.assert_allclose(path.point(proj.s), proj.point, atol=1e-9)
        assert math.isclose(np.linalg.norm(p - proj.point), proj.distance, abs_tol=1e-9)


# ------------------------------------------------------------------------------------------
# WaypointPath geometry
# ------------------------------------------------------------------------------------------


def test_l_path_length_is_analytic(l_path: WaypointPath) -> None:
    turn = math.pi / 2
    tangent = L_RADIUS * math.tan(turn / 2)
    expected = 100.0 + 80.0 - 2 * tangent + L_RADIUS * turn
    assert math.isclose(l_path.length, expected, rel_tol=1e-12)
    assert math.isclose(l_path.arc_length, expected, rel_tol=1e-12)
    # Sharp corner: the plain sum of the legs.
    assert math.isclose(WaypointPath(L_WAYPOINTS).length, 180.0, rel_tol=1e-12)


def test_multi_corner_length_and_point_spacing() -> None:
    rng = np.random.default_rng(1)
    wp = np.cumsum(rng.uniform(30.0, 60.0, size=(6, 2)) * rng.choice([-1.0, 1.0], size=(6, 2)), axis=0)
    radii = np.full(4, 3.0)
    path = WaypointPath(wp, radii)
    legs = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    turns = np.abs(path.turn_angles)
    expected = legs.sum() - 2 * np.sum(radii * np.tan(turns / 2)) + np.sum(radii * turns)
    assert math.isclose(path.length, expected, rel_tol=1e-12)
    # s is arc length: consecutive points ds apart are a chord <= ds apart, and equal on lines.
    s = np.linspace(0.0, path.length, 20001)
    chords = np.linalg.norm(np.diff(path.point(s), axis=0), axis=1)
    assert np.all(chords <= np.diff(s) + 1e-9)
    assert math.isclose(chords.sum(), path.length, rel_tol=1e-6)
    # Start and end at the first and last waypoints.
    np.testing.assert_allclose(path.point(0.0), wp[0], atol=1e-12)
    np.testing.assert_allclose(path.point(path.length), wp[-1], atol=1e-9)


def test_fillet_points_lie_on_the_circle(l_path: WaypointPath) -> None:
    centre = np.array([100.0 - L_RADIUS, L_RADIUS])
    np.testing.assert_allclose(l_path.fillet_centres, [centre], atol=1e-9)
    s_arc = np.linspace(100.0 - L_RADIUS, 100.0 - L_RADIUS + L_RADIUS * math.pi / 2, 101)
    r = np.linalg.norm(l_path.point(s_arc) - centre, axis=1)
    np.testing.assert_allclose(r, L_RADIUS, atol=1e-9)
    # Tangent points on the legs.
    np.testing.assert_allclose(l_path.point(100.0 - L_RADIUS), [100.0 - L_RADIUS, 0.0], atol=1e-9)
    np.testing.assert_allclose(l_path.point(s_arc[-1]), [100.0, L_RADIUS], atol=1e-9)


def test_right_turn_fillet_centre_and_curvature_sign() -> None:
    path = WaypointPath([[0.0, 0.0], [50.0, 0.0], [50.0, -50.0]], fillet_radius=10.0)
    np.testing.assert_allclose(path.fillet_centres, [[40.0, -10.0]], atol=1e-9)
    assert path.curvature(45.0) == pytest.approx(-0.1)
    assert path.turn_angles[0] == pytest.approx(-math.pi / 2)


def test_heading_continuous_and_matches_point_derivative() -> None:
    path = WaypointPath([[0, 0], [60, 0], [90, 40], [40, 90], [0, 60]], fillet_radius=[8.0, 12.0, 5.0])
    eps = 1e-7
    for sb in path.breakpoints()[1:-1]:
        jump = wrap_angle(path.heading(sb + eps) - path.heading(sb - eps))
        assert abs(jump) < 1e-5
    # heading = direction of dp/ds everywhere (central differences).
    s = np.linspace(1.0, path.length - 1.0, 3001)
    h = 1e-5
    d = path.point(s + h) - path.point(s - h)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1) / (2 * h), 1.0, atol=1e-5)
    direction = np.arctan2(d[:, 1], d[:, 0])
    assert np.max(np.abs(wrap_angle(direction - path.heading(s)))) < 1e-6


def test_sharp_corner_heading_jumps() -> None:
    path = WaypointPath(L_WAYPOINTS)
    assert path.heading(99.0) == pytest.approx(0.0)
    assert path.heading(100.0) == pytest.approx(math.pi / 2)  # right-continuous
    s, turn = path.heading_jumps()
    np.testing.assert_allclose(s, [100.0])
    np.testing.assert_allclose(turn, [math.pi / 2])
    assert len(WaypointPath(L_WAYPOINTS, 5.0).heading_jumps()[0]) == 0


def test_curvature_on_arc_and_legs(l_path: WaypointPath) -> None:
    s_leg1 = np.linspace(0.0, 79.9, 50)
    s_arc = np.linspace(80.01, 80.0 + L_RADIUS * math.pi / 2 - 0.01, 50)
    s_leg2 = np.linspace(80.0 + L_RADIUS * math.pi / 2 + 0.01, l_path.length, 50)
    np.testing.assert_array_equal(l_path.curvature(s_leg1), 0.0)
    np.testing.assert_allclose(l_path.curvature(s_arc), 1.0 / L_RADIUS)
    np.testing.assert_array_equal(l_path.curvature(s_leg2), 0.0)
    np.testing.assert_array_equal(l_path.speed_factor(s_arc), 1.0)


def test_vectorised_shapes_and_clamping(l_path: WaypointPath) -> None:
    s = np.linspace(-5.0, l_path.length + 5.0, 12).reshape(3, 4)
    assert l_path.point(s).shape == (3, 4, 2)
    assert l_path.heading(s).shape == (3, 4)
    assert l_path.curvature(s).shape == (3, 4)
    assert l_path.speed_factor(s).shape == (3, 4)
    assert isinstance(l_path.heading(3.0), float)
    assert l_path.point(3.0).shape == (2,)
    np.testing.assert_allclose(l_path.point(-5.0), [0.0, 0.0])
    np.testing.assert_allclose(l_path.point(l_path.length + 5.0), [100.0, 80.0])


# ------------------------------------------------------------------------------------------
# Projection
# ------------------------------------------------------------------------------------------


def test_projection_matches_brute_force_on_legs_arcs_and_corner(l_path: WaypointPath) -> None:
    rng = np.random.default_rng(7)
    legs = rng.uniform([-10.0, -30.0], [110.0, 100.0], size=(60, 2))
    corner = rng.uniform([70.0, -15.0], [115.0, 30.0], size=(60, 2))  # around the fillet
    centre = np.array([80.0, 20.0]) + rng.normal(0.0, 2.0, size=(10, 2))  # near the arc centre
    check_against_brute_force(l_path, np.concatenate([legs, corner, centre]))


def test_projection_sharp_corner_and_multi_corner_brute_force() -> None:
    rng = np.random.default_rng(11)
    sharp = WaypointPath(L_WAYPOINTS)
    check_against_brute_force(sharp, rng.uniform([60.0, -30.0], [130.0, 40.0], size=(60, 2)))
    # Many segments: the vectorised branch (global search over > 6 segments).
    zigzag = WaypointPath(
        [[0, 0], [40, 0], [60, 30], [20, 50], [50, 80], [90, 60], [100, 100]], fillet_radius=6.0
    )
    check_against_brute_force(zigzag, rng.uniform([-10.0, -10.0], [110.0, 110.0], size=(80, 2)))


def test_windowed_projection_matches_brute_force_on_the_window() -> None:
    rng = np.random.default_rng(3)
    path = WaypointPath([[0, 0], [40, 0], [60, 30], [20, 50], [50, 80], [90, 60]], fillet_radius=6.0)
    for _ in range(100):
        p = rng.uniform(-10.0, 100.0, size=2)
        hint = rng.uniform(0.0, path.length)
        window = rng.uniform(0.0, 60.0)
        proj = path.project(p, s_hint=hint, window=window)
        lo, hi = max(hint - window, 0.0), min(hint + window, path.length)
        assert lo - 1e-9 <= proj.s <= hi + 1e-9
        s = np.linspace(lo, hi, 20001)
        d_bf = np.linalg.norm(path.point(s) - p, axis=1).min()
        assert d_bf - 0.01 <= proj.distance <= d_bf + 1e-9


def test_projection_fields_on_a_leg_and_on_the_arc(l_path: WaypointPath) -> None:
    proj = l_path.project([50.0, 4.0])
    assert proj.s == pytest.approx(50.0)
    np.testing.assert_allclose(proj.point, [50.0, 0.0], atol=1e-12)
    assert proj.heading == pytest.approx(0.0)
    assert proj.curvature == 0.0
    assert proj.speed_factor == 1.0
    assert proj.distance == pytest.approx(4.0)
    # On the arc, at 45 deg: 3 m outside the fillet circle (to the right of a left turn).
    centre = np.array([80.0, 20.0])
    direction = np.array([math.cos(-math.pi / 4), math.sin(-math.pi / 4)])
    proj = l_path.project(centre + (L_RADIUS + 3.0) * direction)
    assert proj.s == pytest.approx(80.0 + L_RADIUS * math.pi / 4)
    assert proj.heading == pytest.approx(math.pi / 4)
    assert proj.curvature == pytest.approx(1.0 / L_RADIUS)
    assert proj.cross_track == pytest.approx(-3.0)
    proj = l_path.project(centre + (L_RADIUS - 2.0) * direction)
    assert proj.cross_track == pytest.approx(2.0)


def test_cross_track_sign_is_positive_to_the_left() -> None:
    east = WaypointPath([[0.0, 0.0], [100.0, 0.0]])
    assert east.project([30.0, 5.0]).cross_track == pytest.approx(5.0)
    assert east.project([30.0, -5.0]).cross_track == pytest.approx(-5.0)
    west = WaypointPath([[100.0, 0.0], [0.0, 0.0]])
    assert west.project([30.0, 5.0]).cross_track == pytest.approx(-5.0)  # north is starboard
    north = SampledPath([[0.0, 0.0], [0.0, 50.0], [0.0, 100.0]])
    assert north.project([-2.0, 40.0]).cross_track == pytest.approx(2.0)  # west is port
    assert north.project([2.0, 40.0]).cross_track == pytest.approx(-2.0)
    # Signed error = +-distance in the interior of a smooth piece.
    rng = np.random.default_rng(5)
    path = WaypointPath(L_WAYPOINTS, L_RADIUS)
    for p in rng.uniform([0.0, -20.0], [120.0, 80.0], size=(50, 2)):
        proj = path.project(p)
        if 1.0 < proj.s < path.length - 1.0:
            assert abs(proj.cross_track) == pytest.approx(proj.distance, abs=1e-9)
            n = np.array([-math.sin(proj.heading), math.cos(proj.heading)])
            assert math.copysign(1.0, proj.cross_track) == math.copysign(1.0, n @ (p - proj.point))


def hairpin() -> WaypointPath:
    """East 100 m, a tight U-turn of 12 m width, back west 100 m."""
    return WaypointPath([[0, 0], [100, 0], [100, 12], [0, 12]], fillet_radius=6.0)


def test_hint_and_window_keep_the_projection_on_the_current_leg() -> None:
    for path in (hairpin(), SampledPath(*hairpin().resampled(0.5))):
        p = np.array([50.0, 7.0])  # closer to the return leg (5 m) than to the outbound one (7 m)
        glob = path.project(p)
        assert glob.s > 150.0 and glob.distance == pytest.approx(5.0, abs=1e-6)
        # Westbound return leg: port is south, where the point is.
        assert glob.cross_track == pytest.approx(5.0, abs=1e-6)
        local = path.project(p, s_hint=48.0, window=20.0)
        assert local.s == pytest.approx(50.0, abs=1e-6)
        assert local.distance == pytest.approx(7.0, abs=1e-6)
        assert local.cross_track == pytest.approx(7.0, abs=1e-6)
        # Hints out of range are clamped; a zero window returns the hinted point itself.
        assert path.project(p, s_hint=-50.0, window=60.0).s == pytest.approx(50.0, abs=1e-6)
        zero = path.project(p, s_hint=30.0, window=0.0)
        assert zero.s == pytest.approx(30.0)
        assert zero.distance == pytest.approx(math.hypot(20.0, 7.0))


def test_zero_window_at_every_breakpoint_returns_that_point() -> None:
    path = WaypointPath([[0, 0], [40, 0], [60, 30], [20, 50], [50, 80], [90, 60]], fillet_radius=6.0)
    for path_ in (path, SampledPath(*path.resampled(0.5))):
        for sb in path_.breakpoints():
            proj = path_.project([30.0, 30.0], s_hint=float(sb), window=0.0)
            assert proj.s == pytest.approx(sb, abs=1e-9)
            np.testing.assert_allclose(proj.point, path_.point(sb), atol=1e-9)


def test_projection_beyond_the_ends() -> None:
    path = WaypointPath([[0.0, 0.0], [10.0, 0.0]])
    proj = path.project([15.0, 2.0])
    assert proj.s == 10.0
    assert proj.cross_track == pytest.approx(2.0)
    assert proj.distance == pytest.approx(math.hypot(5.0, 2.0))
    assert path.project([-3.0, -1.0]).s == 0.0


def test_projection_rejects_bad_input(l_path: WaypointPath) -> None:
    sampled = SampledPath(*l_path.resampled(1.0))
    for path in (l_path, sampled):
        with pytest.raises(ValueError, match="finite"):
            path.project([np.nan, 0.0])
        with pytest.raises(ValueError, match="shape"):
            path.project([1.0, 2.0, 3.0])
        with pytest.raises(ValueError, match="window"):
            path.project([1.0, 2.0], s_hint=3.0, window=-1.0)
        with pytest.raises(ValueError, match="s_hint"):
            path.project([1.0, 2.0], s_hint=math.inf, window=1.0)


# ------------------------------------------------------------------------------------------
# SampledPath
# ------------------------------------------------------------------------------------------


def test_sampled_path_of_resampled_waypoint_path_agrees(l_path: WaypointPath) -> None:
    spacing = 0.5
    pts, s = l_path.resampled(spacing)
    assert np.max(np.diff(s)) <= spacing + 1e-12
    assert set(l_path.breakpoints()) <= set(s.tolist())  # tangent points kept exactly
    sp = SampledPath(pts, s)
    assert sp.length == pytest.approx(l_path.length)
    # Chord sagitta on the arc: R (1 - cos(ds / 2R)) ~ ds^2 / 8R.
    sagitta = spacing**2 / (8 * L_RADIUS)
    sq = np.linspace(0.0, l_path.length, 3777)
    np.testing.assert_allclose(sp.point(sq), l_path.point(sq), atol=sagitta + 1e-9)
    # Chord direction within ds / 2R of the tangent.
    assert np.max(np.abs(wrap_angle(sp.heading(sq) - l_path.heading(sq)))) <= spacing / (2 * L_RADIUS) + 1e-9
    np.testing.assert_allclose(sp.speed_factor(sq), 1.0, atol=1e-3)
    # Curvature away from the tangent points (where the estimate blends 0 and 1/R).
    bps = l_path.breakpoints()
    away = np.min(np.abs(sq[:, None] - bps[None, :]), axis=1) > 2 * spacing
    np.testing.assert_allclose(sp.curvature(sq[away]), l_path.curvature(sq[away]), atol=1e-3)
    # Projection agrees to the sampling error.
    rng = np.random.default_rng(2)
    for p in rng.uniform([-5.0, -25.0], [125.0, 90.0], size=(100, 2)):
        a, b = l_path.project(p), sp.project(p)
        assert b.distance == pytest.approx(a.distance, abs=sagitta + 1e-9)
        # On the arc the chord foot may sit up to half a sample from the arc foot.
        assert b.s == pytest.approx(a.s, abs=spacing / 2)
        if a.distance > 0.5:  # cross-track sign is defined away from the path
            assert b.cross_track == pytest.approx(a.cross_track, abs=0.05)


def test_sampled_path_projection_matches_brute_force() -> None:
    rng = np.random.default_rng(9)
    t = np.linspace(0.0, 4 * math.pi, 300)
    path = SampledPath(np.stack([10 * t, 15 * np.sin(t)], axis=-1))
    pts = np.stack([rng.uniform(-5, 130, 100), rng.uniform(-25, 25, 100)], axis=-1)
    check_against_brute_force(path, pts)
    for p in pts[:40]:
        hint = rng.uniform(0.0, path.length)
        w = rng.uniform(0.0, 30.0)
        proj = path.project(p, s_hint=hint, window=w)
        lo, hi = max(hint - w, 0.0), min(hint + w, path.length)
        s = np.linspace(lo, hi, 40001)
        d_bf = np.linalg.norm(path.point(s) - p, axis=1).min()
        assert lo - 1e-9 <= proj.s <= hi + 1e-9
        assert d_bf - 0.01 <= proj.distance <= d_bf + 1e-9


def test_sampled_path_parameterisation() -> None:
    # s twice the arc length: h = 1/2, the point moves half as fast in s.
    path = SampledPath([[0.0, 0.0], [10.0, 0.0], [10.0, 20.0]], s=[0.0, 20.0, 60.0])
    assert path.length == 60.0 and path.arc_length == pytest.approx(30.0)
    np.testing.assert_allclose(path.point(10.0), [5.0, 0.0])
    assert path.speed_factor(10.0) == pytest.approx(0.5)
    assert path.heading(20.0) == pytest.approx(math.pi / 2)  # right-continuous at the vertex
    assert path.heading(19.999) == pytest.approx(0.0)
    # Vertex curvature: a 90 deg turn over the mean (10 + 20) / 2 m of the adjacent segments.
    assert path.curvature(20.0) == pytest.approx((math.pi / 2) / 15.0)
    proj = path.project([12.0, 5.0])
    assert proj.s == pytest.approx(30.0)
    assert proj.speed_factor == pytest.approx(0.5)
    assert proj.cross_track == pytest.approx(-2.0)
    # Default s: cumulative arc length.
    default = SampledPath([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])
    np.testing.assert_allclose(default.s_values, [0.0, 5.0, 11.0])


def test_sampled_circle_curvature_estimate() -> None:
    radius = 25.0
    th = np.linspace(0.0, math.pi, 200)
    ccw = SampledPath(np.stack([radius * np.cos(th), radius * np.sin(th)], axis=-1))
    s = np.linspace(0.0, ccw.length, 500)
    np.testing.assert_allclose(ccw.curvature(s), 1.0 / radius, rtol=1e-4)
    cw = SampledPath(np.stack([radius * np.cos(-th), radius * np.sin(-th)], axis=-1))
    np.testing.assert_allclose(cw.curvature(s), -1.0 / radius, rtol=1e-4)


# ------------------------------------------------------------------------------------------
# Formation paths
# ------------------------------------------------------------------------------------------


def test_formation_path_lateral_offsets_on_legs_and_arcs(l_path: WaypointPath) -> None:
    arc_lo, arc_hi = 80.0, 80.0 + L_RADIUS * math.pi / 2
    for d in (-6.0, 6.0):
        fp = formation_path(l_path, 0.0, d, spacing=0.5)
        assert isinstance(fp, SampledPath)
        assert fp.length == pytest.approx(l_path.length)  # s = gamma
        g_leg = np.concatenate([np.linspace(0.0, arc_lo, 40), np.linspace(arc_hi, l_path.length, 40)])
        offset = fp.point(g_leg) - l_path.point(g_leg)
        np.testing.assert_allclose(np.linalg.norm(offset, axis=1), abs(d), atol=1e-9)
        # Positive d is to port: on the first (eastbound) leg that is north.
        assert np.sign(offset[0, 1]) == np.sign(d)
        g_inner = np.concatenate(
            [np.linspace(0.0, arc_lo - 0.01, 40), np.linspace(arc_hi, l_path.length, 40)]
        )
        np.testing.assert_allclose(fp.speed_factor(g_inner), 1.0, atol=1e-9)
        # On the arc: h = 1 - d kappa (a craft inside a left turn goes slower).
        g_arc = np.linspace(arc_lo + 1.0, arc_hi - 1.0, 30)
        np.testing.assert_allclose(fp.speed_factor(g_arc), 1.0 - d / L_RADIUS, rtol=1e-3)
        # The offset path is at distance |d| from the base everywhere (parallel curve).
        for g in np.linspace(0.0, l_path.length, 50):
            q = fp.point(g)
            assert l_path.project(q).distance == pytest.approx(abs(d), abs=0.01)


def test_formation_path_along_offset_and_shared_gamma(l_path: WaypointPath) -> None:
    m, d = -5.0, 4.0
    fp = formation_path(l_path, m, d)
    # On the first leg: 5 m behind and 4 m to port of the base point at the same gamma.
    np.testing.assert_allclose(fp.point(40.0), [35.0, 4.0], atol=1e-9)
    # On the second leg (heading north): behind = south, port = west.
    np.testing.assert_allclose(fp.point(l_path.length - 10.0), [96.0, 65.0], atol=1e-9)
    # On the arc: h = sqrt((1 - d kappa)^2 + (m kappa)^2).
    kappa = 1.0 / L_RADIUS
    g_arc = np.linspace(82.0, 80.0 + L_RADIUS * math.pi / 2 - 2.0, 20)
    expected = math.hypot(1.0 - d * kappa, m * kappa)
    np.testing.assert_allclose(fp.speed_factor(g_arc), expected, rtol=1e-3)


def test_formation_path_rejects_folding_offsets(l_path: WaypointPath) -> None:
    with pytest.raises(ValueError, match="folds"):
        formation_path(l_path, 0.0, L_RADIUS + 1.0)  # inside the left turn, beyond its radius
    with pytest.raises(ValueError, match="folds"):
        formation_path(l_path, 0.0, L_RADIUS)  # exactly at the centre: a cusp
    formation_path(l_path, 0.0, -(L_RADIUS + 30.0))  # outside: fine
    with pytest.raises(ValueError, match="sharp corner"):
        formation_path(WaypointPath(L_WAYPOINTS), 0.0, 3.0)
    formation_path(WaypointPath(L_WAYPOINTS), 0.0, 0.0)  # no offset: the base itself
    with pytest.raises(ValueError, match="finite"):
        formation_path(l_path, math.nan, 0.0)
    with pytest.raises(ValueError, match="spacing"):
        formation_path(l_path, 0.0, 1.0, spacing=0.0)


# ------------------------------------------------------------------------------------------
# Invalid input
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("waypoints", "radius", "match"),
    [
        ([[0.0, 0.0]], 0.0, "at least 2"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], 0.0, "shape"),
        ([[0.0, 0.0], [5.0, 0.0], [5.0, 0.0], [5.0, 5.0]], 0.0, "coincide"),
        ([[0.0, 0.0], [np.nan, 1.0]], 0.0, "not finite"),
        ([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], -1.0, ">= 0"),
        ([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], [1.0, 2.0], "sequence of 1"),
        ([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], math.inf, "finite"),
        ([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]], 1.0, "reversal"),
        ([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], 12.0, "largest radius that fits"),
    ],
)
def test_waypoint_path_rejects_invalid_input(waypoints: list, radius: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        WaypointPath(waypoints, fillet_radius=radius)


def test_fillet_too_large_message_names_corner_and_radius() -> None:
    # Middle leg 10 m: each of its corners may use 5 m, i.e. R <= 5 for 90 deg turns.
    wp = [[0, 0], [50, 0], [50, 10], [100, 10]]
    WaypointPath(wp, fillet_radius=5.0)
    with pytest.raises(ValueError, match=r"waypoint 1 .*largest radius that fits at this corner is 5\.000 m"):
        WaypointPath(wp, fillet_radius=[6.0, 1.0])
    with pytest.raises(ValueError, match=r"waypoint 2 .*leg 1-2"):
        WaypointPath(wp, fillet_radius=[1.0, 5.5])
    # End legs have their whole length available: here the path is one quarter circle.
    arc = WaypointPath([[0, 0], [10, 0], [10, 10]], fillet_radius=10.0)
    assert arc.length == pytest.approx(5.0 * math.pi)
    proj = arc.project([3.0, 4.0])  # inside the circle of centre (0, 10)
    assert proj.distance == pytest.approx(10.0 - math.hypot(3.0, 6.0))
    assert proj.cross_track == pytest.approx(10.0 - math.hypot(3.0, 6.0))
    # A reversal without a fillet is a legal sharp U-turn.
    WaypointPath([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]])


@pytest.mark.parametrize(
    ("points", "s", "match"),
    [
        ([[0.0, 0.0]], None, "at least 2"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]], None, "coincide"),
        ([[0.0, 0.0], [np.inf, 0.0]], None, "not finite"),
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [0.0, 1.0, 1.0], "strictly increasing"),
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [0.0, 2.0, 1.0], "strictly increasing"),
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [1.0, 2.0, 3.0], "start at 0"),
        ([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [0.0, 1.0], "shape"),
        ([[0.0, 0.0], [1.0, 0.0]], [0.0, np.nan], "finite"),
        ([0.0, 1.0, 2.0], None, "shape"),
    ],
)
def test_sampled_path_rejects_invalid_input(points: list, s: list | None, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SampledPath(points, s)


def test_resampling_rejects_bad_spacing(l_path: WaypointPath) -> None:
    with pytest.raises(ValueError, match="spacing"):
        l_path.resampled(-1.0)
    with pytest.raises(ValueError, match="spacing"):
        l_path.resampled(math.nan)


@pytest.mark.parametrize(("m", "d"), [(-20.0, 0.0), (30.0, 5.0), (-10.0, -8.0), (0.0, 6.0)])
def test_formation_path_curvature_is_the_offset_curves_and_bounded(l_path: WaypointPath, m, d) -> None:
    # docs/reliability.md, "Formation-path curvature": kappa_i = kappa / h_i on the arc, 0 on
    # the legs, and |kappa_i| <= max |kappa| / (1 - d kappa) everywhere, also at the fillet's
    # tangent points where an along-track offset gives the offset curve a corner (a heading
    # step, not a curvature spike).
    fp = formation_path(l_path, m, d)
    kappa = 1.0 / L_RADIUS  # a left turn
    h = math.hypot(1.0 - d * kappa, m * kappa)
    g_arc = np.linspace(81.0, 80.0 + L_RADIUS * math.pi / 2 - 1.0, 25)
    np.testing.assert_allclose(fp.curvature(g_arc), kappa / h, rtol=1e-12)
    g_leg = np.concatenate([np.linspace(0.0, 79.0, 20), np.linspace(82.0 + L_RADIUS * math.pi / 2, fp.length, 20)])
    np.testing.assert_array_equal(fp.curvature(g_leg), 0.0)
    everywhere = np.abs(fp.curvature(np.linspace(0.0, fp.length, 20001)))
    assert everywhere.max() <= kappa / (1.0 - d * kappa) * (1 + 1e-12)
    # The heading itself is that of the offset curve: the chord directions agree with
    # psi0 + atan2(m kappa, 1 - d kappa) inside the arc.
    psi = np.asarray(fp.heading(g_arc), dtype=float)
    expected = np.asarray(l_path.heading(g_arc), dtype=float) + math.atan2(m * kappa, 1.0 - d * kappa)
    np.testing.assert_allclose(np.angle(np.exp(1j * (psi - expected))), 0.0, atol=2e-2)


def test_curvature_feature_stays_inside_the_documented_bound() -> None:
    # random_scenario(100005): a wide line-abreast team with along-track offsets of up to 45 m;
    # the feature used to reach 1.52 1/m (saturated at 1) at the fillets' tangent points.
    from baselines import make_policy
    from marine_cas_env import parallel_env
    from marine_cas_env.scenarios.random_gen import random_scenario

    env = parallel_env(random_scenario(100005), collision_ends="none", max_steps=700)
    bound = max(
        float(np.max(np.abs(k) / (1.0 - v.lateral_offset * k)))
        for v in env.scenario.vessels
        for k in [np.asarray(env.nominal_path.curvature(env.nominal_path.parameter_grid(0.5)))]
    )
    i_k, i_ahead = env.observation_layout.index("own.curvature"), env.observation_layout.index("own.curvature_ahead")
    obs, infos = env.reset(seed=0)
    policy = make_policy("path_following", env)
    policy.reset(seed=0)
    worst = 0.0
    while env.agents:
        worst = max(worst, *(max(abs(float(o[i_k])), abs(float(o[i_ahead]))) for o in obs.values()))
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    assert 0.0 < worst <= bound * (1 + 1e-6), (worst, bound)
