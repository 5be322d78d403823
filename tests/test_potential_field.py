"""Harmonic potential field by the panel method (docs/design.md §4.4): equations, boundary conditions, paths."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from marine_cas_env.cas.potential_field import (
    FieldParams,
    HarmonicField,
    build_panels,
    fig5_scene,
    inflate_polygon,
    panel_potential,
    panel_velocity,
    plan_local_path,
    plot_field,
    streamline,
    streamlines,
    swept_disk_polygon,
)
from marine_cas_env.core.geometry import (
    point_segment_distance,
    points_in_polygon,
    polygon_area,
    polygon_distance,
    segments_self_intersect,
)

SQUARE = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
# U open to the west (away from the goal at +x): cavity x in (0, 5), y in (-5, 5).
U_SHAPE = np.array(
    [[0.0, -8.0], [8.0, -8.0], [8.0, 8.0], [0.0, 8.0], [0.0, 5.0], [5.0, 5.0], [5.0, -5.0], [0.0, -5.0]]
)
# A thin plate: 20 m long, 0.2 m thick, across the way to the goal.
PLATE = np.array([[-0.1, -10.0], [0.1, -10.0], [0.1, 10.0], [-0.1, 10.0]])


def _hexagon(cx: float, cy: float, r: float) -> np.ndarray:
    ang = np.linspace(0.0, 2.0 * math.pi, 6, endpoint=False)
    return np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])


THREE = [
    inflate_polygon(np.array([[-16.0, -4.0], [-10.0, -4.0], [-10.0, 2.0], [-16.0, 2.0]]), 1.5),
    inflate_polygon(np.array([[0.0, 6.0], [8.0, 8.0], [3.0, 14.0]]), 1.5),
    inflate_polygon(_hexagon(4.0, -9.0, 4.0), 1.5),
]

CASES = {
    "square": ([SQUARE], np.array([25.0, 0.0])),
    "three": (THREE, np.array([26.0, 1.0])),
    "u_shape": ([U_SHAPE], np.array([25.0, 0.0])),
    "thin_plate": ([PLATE], np.array([15.0, 0.0])),
}


def _outside_starts(
    field: HarmonicField, rng: np.random.Generator, n: int, lo: tuple[float, float], hi: tuple[float, float]
) -> np.ndarray:
    """``n`` uniform starts in the box, outside the obstacles and at least 2 m from the goal."""
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < n:
        cand = rng.uniform(lo, hi, (4 * n, 2))
        ok = ~field.inside_obstacle(cand) & (np.hypot(*(cand - field.goal).T) > 2.0)
        out.append(cand[ok])
    return np.vstack(out)[:n]


def _assert_clear(points: np.ndarray, obstacles: list[np.ndarray]) -> None:
    """Points and the chords between them (densified) stay strictly outside every obstacle."""
    frac = np.linspace(0.0, 1.0, 5)[:-1]
    dense = (points[:-1, None, :] + frac[None, :, None] * (points[1:] - points[:-1])[:, None, :]).reshape(
        -1, 2
    )
    dense = np.vstack([dense, points[-1:]])
    for poly in obstacles:
        d = polygon_distance(dense, poly)
        assert d.min() > 0.0, f"path enters an obstacle (signed distance {d.min():.3g} m)"


def _scale(field: HarmonicField) -> float:
    """Scale of the boundary-condition system: the largest right-hand side term."""
    pan = field.panels
    d = pan.control - field.goal
    vg = field.sink_strength / (2.0 * math.pi) * d / np.einsum("ij,ij->i", d, d)[:, None]
    return max(field.normal_speed, float(np.abs(np.einsum("ij,ij->i", vg, pan.normal)).max()))


# ---- the panel kernel -----------------------------------------------------------------------


def _point_source(s: float, p: np.ndarray, a: np.ndarray, t: np.ndarray, axis: int) -> float:
    """Velocity component of a unit point source at a + s t, seen at p."""
    r = p - (a + s * t)
    return float(r[axis] / (r @ r)) / (2.0 * math.pi)


def _log_source(s: float, p: np.ndarray, a: np.ndarray, t: np.ndarray) -> float:
    """Potential ln|p - s| / (2 pi) of a unit point source at a + s t."""
    r = p - (a + s * t)
    return math.log(math.hypot(r[0], r[1])) / (2.0 * math.pi)


def test_panel_velocity_matches_quadrature_of_point_sources() -> None:
    rng = np.random.default_rng(3)
    for _ in range(4):
        a, b = rng.uniform(-3.0, 3.0, (2, 2))
        pts = rng.uniform(-6.0, 6.0, (5, 2))
        got = panel_velocity(pts, a[None], b[None])[:, 0, :]
        phi = panel_potential(pts, a[None], b[None])[:, 0]
        length = float(np.hypot(*(b - a)))
        t = (b - a) / length
        for k, p in enumerate(pts):
            ref = [
                quad(_point_source, 0.0, length, args=(p, a, t, axis), epsabs=1e-13, epsrel=1e-12, limit=200)[
                    0
                ]
                for axis in (0, 1)
            ]
            assert got[k] == pytest.approx(ref, rel=1e-8, abs=1e-11)
            ref_phi = quad(_log_source, 0.0, length, args=(p, a, t), epsabs=1e-13, limit=200)[0]
            assert phi[k] == pytest.approx(ref_phi, rel=1e-8, abs=1e-11)


def test_panel_velocity_normal_jump_on_the_panel() -> None:
    a, b = np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]])
    left = panel_velocity([[1.0, 1e-9]], a, b)[0, 0]
    right = panel_velocity([[1.0, -1e-9]], a, b)[0, 0]
    assert left[1] == pytest.approx(0.5, abs=1e-8) and right[1] == pytest.approx(-0.5, abs=1e-8)


# ---- the solved field -----------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_boundary_condition_and_condition_8(name: str) -> None:
    obstacles, goal = CASES[name]
    field = HarmonicField(obstacles, goal)
    res = field.boundary_residual()
    assert np.abs(res).max() <= 1e-9 * _scale(field)
    # The same from the public velocity, just outside each control point: v . n = V_i.
    pan = field.panels
    probe = pan.control + 1e-7 * pan.length[:, None] * pan.normal
    vn = np.einsum("ij,ij->i", field.velocity(probe), pan.normal)
    assert vn == pytest.approx(field.normal_speeds, rel=1e-4, abs=1e-5 * _scale(field))
    # Condition (8) and the automatic V_i.
    lam_g = field.sink_strength
    assert field.normal_speed > 0.0
    assert 0.0 < field.source_flux < -lam_g
    assert field.source_flux == pytest.approx(field.params.kappa * -lam_g, rel=1e-9)
    # Panel sizes: no longer than the max, nor than the plate's thickness.
    assert pan.length.max() <= field.params.max_panel_length * (1 + 1e-9)
    if name == "thin_plate":
        assert pan.length.max() <= 0.2 * (1 + 1e-9)
    # Between control points the walls still repel almost everywhere (inflow only in short
    # stretches next to panel joints): with 2 m panels on the thin plate 13 to 20 % would leak.
    assert _leaking_fraction(field) < 0.03


def _leaking_fraction(field: HarmonicField) -> float:
    """Share of the boundary length where the flow just outside goes into the obstacle."""
    pan = field.panels
    frac = (np.arange(50) + 0.5) / 50
    pts = pan.start[:, None, :] + frac[None, :, None] * (pan.end - pan.start)[:, None, :]
    pts = pts + 1e-7 * pan.length[:, None, None] * pan.normal[:, None, :]
    vn = np.einsum("ijk,ik->ij", field.velocity(pts.reshape(-1, 2)).reshape(pts.shape), pan.normal)
    return float(((vn <= 0.0) * pan.length[:, None]).sum() / (len(frac) * pan.length.sum()))


def test_orientation_does_not_matter() -> None:
    goal = np.array([20.0, 3.0])
    ccw = HarmonicField([U_SHAPE], goal)
    cw = HarmonicField([U_SHAPE[::-1]], goal)
    assert polygon_area(U_SHAPE) > 0.0 > polygon_area(U_SHAPE[::-1])
    pts = np.array([[-10.0, 2.0], [12.0, -9.0], [2.5, 0.3]])
    assert ccw.velocity(pts) == pytest.approx(cw.velocity(pts), rel=1e-9, abs=1e-14)
    # Outward normals point away from the body.
    pan = cw.panels
    assert not points_in_polygon(pan.control + 1e-3 * pan.normal, U_SHAPE).any()
    assert points_in_polygon(pan.control - 1e-3 * pan.normal, U_SHAPE).all()


def test_sink_is_strengthened_when_the_stream_would_make_v_negative() -> None:
    tri = np.array([[0.0, 0.0], [9.0, 1.0], [2.0, 6.0]])
    base = FieldParams()
    strengthened = 0
    for alpha in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False):
        params = FieldParams(stream_speed=100.0, stream_angle=float(alpha))
        field = HarmonicField([tri], [30.0, 3.0], params)
        assert field.normal_speed > 0.0
        assert 0.0 < field.source_flux < -field.sink_strength
        assert np.abs(field.boundary_residual()).max() <= 1e-9 * max(_scale(field), 100.0)
        strengthened += field.sink_strength < base.sink_strength
    assert strengthened > 0


def test_goal_inside_or_enclosed_is_refused() -> None:
    with pytest.raises(ValueError, match="inside obstacle"):
        HarmonicField([SQUARE], [1.0, 1.0])
    ring = [
        np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, -8.0], [-10.0, -8.0]]),
        np.array([[8.0, -10.0], [10.0, -10.0], [10.0, 10.0], [8.0, 10.0]]),
        np.array([[-10.0, 8.0], [10.0, 8.0], [10.0, 10.0], [-10.0, 10.0]]),
        np.array([[-10.0, -10.0], [-8.0, -10.0], [-8.0, 10.0], [-10.0, 10.0]]),
    ]
    with pytest.raises(ValueError, match="enclosed"):
        HarmonicField(ring, [0.0, 0.0])


def test_divergence_and_curl_free_and_potential_gradient() -> None:
    obstacles, goal = CASES["three"]
    field = HarmonicField(obstacles + [U_SHAPE + [-5.0, 20.0]], goal)
    rng = np.random.default_rng(11)
    pts = rng.uniform([-30.0, -25.0], [35.0, 35.0], (400, 2))
    clear = np.full(len(pts), np.inf)
    for poly in field.obstacles:
        clear = np.minimum(clear, polygon_distance(pts, poly))
    clear = np.minimum(clear, np.hypot(*(pts - goal).T))
    pts, clear = pts[clear > 1.0][:200], clear[clear > 1.0][:200]
    h = 1e-4
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    vxp, vxm = field.velocity(pts + ex), field.velocity(pts - ex)
    vyp, vym = field.velocity(pts + ey), field.velocity(pts - ey)
    div = (vxp[:, 0] - vxm[:, 0] + vyp[:, 1] - vym[:, 1]) / (2 * h)
    curl = (vxp[:, 1] - vxm[:, 1] - vyp[:, 0] + vym[:, 0]) / (2 * h)
    speed = np.hypot(*field.velocity(pts).T)
    # Relative to |v| / distance-to-the-nearest-singularity, the scale of the derivatives.
    assert np.max(np.abs(div) * clear / speed) < 1e-5
    assert np.max(np.abs(curl) * clear / speed) < 1e-5
    # Sanity: the derivative scale is not zero (the test can see a wrong field).
    dvx = (vxp - vxm) / (2 * h)
    assert np.median(np.hypot(*dvx.T) * clear / speed) > 1e-2
    # v = grad(phi).
    grad = np.column_stack(
        [
            (field.potential(pts + ex) - field.potential(pts - ex)) / (2 * h),
            (field.potential(pts + ey) - field.potential(pts - ey)) / (2 * h),
        ]
    )
    assert np.max(np.hypot(*(grad - field.velocity(pts)).T) / speed) < 1e-5


# ---- streamlines ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_hundred_random_streamlines_reach_the_goal(name: str) -> None:
    obstacles, goal = CASES[name]
    field = HarmonicField(obstacles, goal)
    rng = np.random.default_rng(2024)
    if name == "u_shape":
        # The hard case: 30 starts inside the cavity, which opens away from the goal.
        cavity = rng.uniform([0.5, -4.5], [4.5, 4.5], (30, 2))
        starts = np.vstack([cavity, _outside_starts(field, rng, 70, (-30.0, -30.0), (35.0, 30.0))])
    else:
        starts = _outside_starts(field, rng, 100, (-30.0, -30.0), (35.0, 30.0))
    lines = streamlines(field, starts)
    assert len(lines) == 100
    failed = [(i, ln.reason) for i, ln in enumerate(lines) if not ln.reached]
    assert not failed, failed[:5]
    budget = (
        field.params.length_budget_factor * np.hypot(*(starts - goal).T) + field.params.length_budget_margin
    )
    for i, ln in enumerate(lines):
        assert np.array_equal(ln.points[0], starts[i]) and np.array_equal(ln.points[-1], goal)
        assert ln.length <= budget[i] + field.params.goal_tolerance
        spacing = np.hypot(*np.diff(ln.points, axis=0).T)
        assert spacing.max() <= field.params.spacing * (1 + 1e-9)
        _assert_clear(ln.points, obstacles)
    if name == "u_shape":
        # Paths from the cavity leave by its mouth (west), then go round to the goal.
        for ln in lines[:30]:
            assert ln.points[:, 0].min() < 0.0


def test_integrator_never_crosses_an_obstacle_edge() -> None:
    # A deliberately coarse, leaky field (2 m panels on a 0.2 m plate, no refinement): streamlines
    # that head for a leak are stopped (blocked, or stuck), never let through the plate.
    params = FieldParams(leak_refinements=0, thickness_factor=1e6)
    field = HarmonicField([PLATE], [15.0, 0.0], params)
    ys = np.linspace(-9.5, 9.5, 40)
    starts = np.vstack([np.column_stack([np.full(40, x), ys]) for x in (-0.15, 0.15)])
    lines = streamlines(field, starts)
    assert any(not ln.reached for ln in lines)
    for ln in lines:
        assert ln.reached or ln.reason.startswith(("blocked", "stagnation"))
        _assert_clear(ln.points, [PLATE])


def test_single_streamline_equals_batch_member() -> None:
    obstacles, goal = CASES["three"]
    field = HarmonicField(obstacles, goal)
    starts = np.array([[-28.0, 3.0], [-5.0, -20.0], [10.0, 20.0]])
    batch = streamlines(field, starts)
    for s, ln in zip(starts, batch, strict=True):
        one = streamline(field, s)
        assert one.reached and one.points == pytest.approx(ln.points, abs=1e-12)


def test_stagnation_start_is_perturbed_to_starboard() -> None:
    field = HarmonicField([SQUARE], [25.0, 0.0])
    # The stagnation point in front of the square lies on the symmetry axis y = 0.
    xs = np.linspace(-40.0, -5.5, 2000)
    vx = field.velocity(np.column_stack([xs, np.zeros_like(xs)]))[:, 0]
    k = int(np.flatnonzero(np.sign(vx[:-1]) != np.sign(vx[1:]))[0])
    lo, hi = xs[k], xs[k + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.sign(field.velocity([mid, 0.0])[0]) == np.sign(field.velocity([lo, 0.0])[0]):
            lo = mid
        else:
            hi = mid
    stag = np.array([0.5 * (lo + hi), 0.0])
    assert np.hypot(*field.velocity(stag)) < 1e-6 * field.sink_speed(30.0)
    for start in (stag, np.array([-30.0, 0.0])):  # at the saddle, and upstream on its dividing line
        ln = streamline(field, start)
        assert ln.reached and ln.perturbations >= 1 and "perturbation" in ln.reason
        # Starboard of the way to the goal (+x) is south: the path passes the square to the south.
        assert ln.points[:, 1].max() < 1e-6 and ln.points[:, 1].min() < -5.0
        _assert_clear(ln.points, [SQUARE])
    # A craft heading west (away from the goal) has its starboard to the north.
    ln = streamline(field, stag, heading=math.pi)
    assert ln.reached and ln.points[:, 1].min() > -1e-6 and ln.points[:, 1].max() > 5.0


def test_unreachable_within_a_tiny_budget() -> None:
    params = FieldParams(length_budget_factor=0.3, length_budget_margin=0.0)
    field = HarmonicField([SQUARE], [25.0, 0.0], params)
    ln = streamline(field, [-20.0, 3.0])
    assert not ln.reached and "budget" in ln.reason
    assert ln.length == pytest.approx(0.3 * math.hypot(45.0, 3.0), abs=params.step)
    path = np.array([[-30.0, 0.0], [40.0, 0.0]])
    plan = plan_local_path([-20.0, 3.0], 0.0, path, np.array([0.0, 70.0]), 55.0, [SQUARE], params)
    assert plan.fallback and not plan.reached and "budget" in plan.reason


# ---- the local planner ----------------------------------------------------------------------


def test_goal_inside_obstacle_is_moved_along_the_path() -> None:
    path = np.array([[-30.0, 0.0], [0.0, 0.0], [0.0, 40.0]])
    gammas = np.array([0.0, 30.0, 70.0])
    obstacle = np.array([[-4.0, 5.0], [4.0, 5.0], [4.0, 15.0], [-4.0, 15.0]])
    params = FieldParams()
    plan = plan_local_path([-25.0, 1.0], 0.0, path, gammas, 40.0, [obstacle], params)  # (0, 10): inside
    assert plan.reached and not plan.fallback and "moved" in plan.reason
    assert plan.rejoin_gamma >= 30.0 + 15.0 + params.goal_clearance - 1e-9
    assert plan.rejoin_gamma <= 30.0 + 15.0 + params.goal_clearance + params.goal_search_step + 1e-9
    assert plan.goal == pytest.approx([0.0, plan.rejoin_gamma - 30.0])
    assert polygon_distance(plan.goal[None], obstacle)[0] >= params.goal_clearance
    assert np.array_equal(plan.points[-1], plan.goal)
    _assert_clear(plan.points, [obstacle])
    # No clear point on the rest of the path: fallback.
    wall = np.array([[-4.0, 5.0], [4.0, 5.0], [4.0, 60.0], [-4.0, 60.0]])
    plan = plan_local_path([-25.0, 1.0], 0.0, path, gammas, 40.0, [wall], params)
    assert plan.fallback and not plan.reached and plan.field is None


def test_overlapping_obstacles() -> None:
    a = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    b = np.array([[2.0, 2.0], [12.0, 2.0], [12.0, 9.0], [2.0, 9.0]])
    inner = np.array([[-2.0, -2.0], [1.0, -2.0], [1.0, 1.0], [-2.0, 1.0]])  # wholly inside a
    obstacles = [a, b, inner]
    goal = np.array([25.0, 0.0])
    field = HarmonicField(obstacles, goal)
    pan = field.panels
    # The panels lie on the boundary of the union: no control point inside another obstacle.
    for k, poly in enumerate(obstacles):
        others = pan.obstacle != k
        assert not points_in_polygon(pan.control[others] + 1e-6 * pan.normal[others], poly).any()
    assert not np.any(pan.obstacle == 2)
    assert np.abs(field.boundary_residual()).max() <= 1e-9 * _scale(field)
    assert 0.0 < field.source_flux < -field.sink_strength
    rng = np.random.default_rng(5)
    starts = _outside_starts(field, rng, 100, (-30.0, -30.0), (35.0, 30.0))
    lines = streamlines(field, starts)
    assert all(ln.reached for ln in lines), [ln.reason for ln in lines if not ln.reached][:3]
    for ln in lines:
        _assert_clear(ln.points, obstacles)
    # The planner also handles them (start in the notch where they meet).
    path = np.array([[-30.0, 0.0], [40.0, 0.0]])
    plan = plan_local_path([8.0, 0.0], 0.0, path, np.array([0.0, 70.0]), 55.0, obstacles)
    assert plan.reached
    _assert_clear(plan.points, obstacles)


def test_start_inside_inflated_obstacle_steps_out() -> None:
    path = np.array([[-30.0, 0.0], [40.0, 0.0]])
    gammas = np.array([0.0, 70.0])
    inflated = inflate_polygon(SQUARE, 2.0)
    start = np.array([-6.0, 1.0])  # 1 m from the real square: inside the inflated one
    plan = plan_local_path(start, 0.0, path, gammas, 55.0, [inflated])
    assert plan.reached and "stepped out" in plan.reason
    assert np.array_equal(plan.points[0], start)
    assert not points_in_polygon(plan.points[1:], inflated).any()
    assert polygon_distance(plan.points[1:2], inflated)[0] == pytest.approx(0.5, abs=0.05)


# ---- obstacle preparation -------------------------------------------------------------------


def _coverage(poly: np.ndarray, dist: np.ndarray, inside: np.ndarray, margin: float, arc_step: float) -> None:
    assert not segments_self_intersect(poly) and polygon_area(poly) > 0.0
    assert inside[dist <= margin * (1 - 1e-9)].all()  # contains everything within the margin
    assert not inside[dist > margin / math.cos(0.5 * arc_step) + 1e-9].any()  # and not much more


@pytest.mark.parametrize("margin", [0.8, 2.0])
def test_inflate_polygon_non_convex(margin: float) -> None:
    rng = np.random.default_rng(7)
    for shape in (U_SHAPE, U_SHAPE[::-1], SQUARE):
        out = inflate_polygon(shape, margin)
        pts = rng.uniform(shape.min(axis=0) - margin - 1.0, shape.max(axis=0) + margin + 1.0, (20000, 2))
        dist = np.maximum(polygon_distance(pts, shape), 0.0)
        _coverage(out, dist, points_in_polygon(pts, out), margin, math.pi / 8)
    assert inflate_polygon(SQUARE[::-1], 0.0) == pytest.approx(SQUARE)


def test_inflate_polygon_fills_a_cavity_whose_mouth_closes() -> None:
    # A C with a 2 m mouth and a wide cavity: margin 1.5 closes the mouth; the hole is filled.
    c_shape = np.array(
        [[0, 0], [10, 0], [10, 10], [0, 10], [0, 6], [1, 6], [1, 8], [8, 8], [8, 2], [1, 2], [1, 4], [0, 4]],
        dtype=float,
    )
    out = inflate_polygon(c_shape, 1.5)
    assert not segments_self_intersect(out)
    assert points_in_polygon(np.array([[4.5, 5.0], [-1.0, 5.0]]), out).all()
    assert not points_in_polygon(np.array([[-1.6, 5.0]]), out).any()


@pytest.mark.parametrize(
    "track",
    [
        np.array([[0.0, 0.0], [20.0, 5.0]]),  # straight: a stadium
        np.column_stack(
            [10.0 * np.sin(np.linspace(0, 2.5, 30)), 10.0 - 10.0 * np.cos(np.linspace(0, 2.5, 30))]
        ),
        np.column_stack([3.0 * np.sin(np.linspace(0, 3.0, 25)), 3.0 - 3.0 * np.cos(np.linspace(0, 3.0, 25))]),
    ],
)
@pytest.mark.parametrize("radius", [2.0, 6.0])
def test_swept_disk_polygon(track: np.ndarray, radius: float) -> None:
    out = swept_disk_polygon(track, radius)
    rng = np.random.default_rng(9)
    pts = rng.uniform(track.min(axis=0) - radius - 1.0, track.max(axis=0) + radius + 1.0, (20000, 2))
    dist = point_segment_distance(pts[:, None, :], track[:-1][None], track[1:][None]).min(axis=1)
    _coverage(out, dist, points_in_polygon(pts, out), radius, math.pi / 8)


def test_swept_disk_of_random_tracks_contains_the_swept_region() -> None:
    """Random walks that bend hard and cross themselves: the (GEOS) union is one simple
    polygon that holds every point within the radius of the track."""
    rng = np.random.default_rng(11)
    for _ in range(12):
        heading = np.cumsum(rng.normal(0.0, 0.6, int(rng.integers(3, 40))))
        track = np.cumsum(np.column_stack([np.cos(heading), np.sin(heading)]) * rng.uniform(0.5, 3.0), axis=0)
        radius = float(rng.uniform(0.5, 6.0))
        out = swept_disk_polygon(track, radius)
        assert not segments_self_intersect(out) and polygon_area(out) > 0.0
        pts = rng.uniform(track.min(axis=0) - radius - 1.0, track.max(axis=0) + radius + 1.0, (5000, 2))
        dist = point_segment_distance(pts[:, None, :], track[:-1][None], track[1:][None]).min(axis=1)
        assert points_in_polygon(pts, out)[dist <= radius * (1 - 1e-9)].all()


def test_swept_disk_of_one_point_is_a_circle() -> None:
    out = swept_disk_polygon(np.array([[3.0, 4.0]]), 5.0)
    r = np.hypot(*(out - [3.0, 4.0]).T)
    assert r.min() >= 5.0 and r.max() <= 5.0 / math.cos(math.pi / 16) + 1e-9


# ---- parameters and plotting ----------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        {"sink_strength": 1.0},
        {"kappa": 1.0},
        {"kappa": 0.0},
        {"stream_speed": -1.0},
        {"step": 0.0},
        {"max_panel_length": float("nan")},
        {"min_panel_length": 5.0},
        {"min_step_fraction": 0.0},
        {"max_turn_per_step": 4.0},
        {"goal_clearance": -1.0},
    ],
)
def test_field_params_validation(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        FieldParams(**bad)


def test_build_panels_respects_max_panels() -> None:
    with pytest.raises(ValueError, match="max_panels"):
        build_panels([PLATE], FieldParams(max_panels=50))


def test_fig5_scene_paths_reach_the_goal() -> None:
    real, inflated, goal, starts = fig5_scene()
    field = HarmonicField(inflated, goal)
    lines = streamlines(field, starts)
    assert all(ln.reached for ln in lines), [ln.reason for ln in lines]
    for ln in lines:
        _assert_clear(ln.points, inflated)
    for poly, big in zip(real, inflated, strict=True):
        assert points_in_polygon(poly, big).all()


def test_plot_field_writes_png(tmp_path: Path) -> None:
    obstacles, goal = CASES["three"]
    field = HarmonicField(obstacles, goal)
    target = tmp_path / "fig5.png"
    plot_field(field, target, obstacles, starts=np.array([[-28.0, 3.0], [-20.0, -15.0]]), resolution=50)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["fig5.png"]
