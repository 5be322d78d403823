"""Small fast paths of the env step and the CAS give exactly the results of the general code."""

from __future__ import annotations

import math

import numpy as np

import marine_cas_env
from marine_cas_env.cas.static_conflict import bounding_circle
from marine_cas_env.core.geometry import TWO_PI, next_vertices, wrap_angle
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.env.actions import encode_action


def test_scalar_wrap_angle_is_bitwise_the_array_formula() -> None:
    rng = np.random.default_rng(0)
    xs = np.concatenate(
        [
            rng.normal(size=20000) * 20.0,
            [math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, -1e-300, 1e10, 2 * math.pi],
        ]
    )
    ref = xs - TWO_PI * np.ceil((xs - math.pi) / TWO_PI)
    fast = np.array([wrap_angle(float(x)) for x in xs])
    assert np.array_equal(fast.view(np.int64), ref.view(np.int64))  # signs of zero included
    assert isinstance(wrap_angle(np.float64(4.0)), float)
    assert math.isnan(wrap_angle(float("nan")))


def test_encode_action_saturates_like_clipping_the_float32_array() -> None:
    params = VesselParams()
    rng = np.random.default_rng(1)
    for u, r in zip(rng.uniform(-3, 3 * params.max_speed, 500), rng.uniform(-3, 3, 500), strict=True):
        a_u = 2.0 * float(u) / params.max_speed - 1.0
        a_r = float(r) / params.max_yaw_rate
        ref = np.clip(np.array([a_u, a_r], dtype=np.float32), -1.0, 1.0)
        out = encode_action(params, u, r)
        assert out.dtype == np.float32 and np.array_equal(out, ref)


def test_next_vertices_is_roll() -> None:
    v = np.arange(10.0).reshape(5, 2)
    assert np.array_equal(next_vertices(v), np.roll(v, -1, axis=0))


def testbounding_circle_cached_only_for_read_only_polygons() -> None:
    v = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0]])
    c1, r1 = bounding_circle(v)
    v[2, 1] = 10.0  # writeable arrays are never cached
    c2, r2 = bounding_circle(v)
    assert r2 > r1 and not np.array_equal(c1, c2)
    v.setflags(write=False)
    assert bounding_circle(v)[1] == bounding_circle(v)[1] == r2


def test_obstacle_states_memo_returns_fresh_copies() -> None:
    env = marine_cas_env.parallel_env("paper_fig1")
    env.reset(seed=0)
    world = env.world
    a = world.obstacle_states()
    a[:] = 0.0  # the caller may modify its copy
    b = world.obstacle_states()
    assert np.array_equal(b, world.fleet.states_at([world.time])[0])
    t1 = world.time + 7.0
    assert np.array_equal(world.obstacle_states(t1), world.fleet.states_at([t1])[0])


def test_cpa_and_segment_distance_equal_their_vector_forms() -> None:
    """The per-coordinate forms give the numbers of the einsum / norm formulas, bit for bit."""
    from marine_cas_env.core.geometry import cpa, point_segment_distance

    rng = np.random.default_rng(2)
    p = rng.normal(size=(4, 5, 2)) * 80.0
    v = rng.normal(size=(4, 5, 2)) * rng.choice([0.0, 1e-7, 2.0], size=(4, 5, 1))
    vv = np.einsum("...i,...i->...", v, v)
    tcpa = np.where(vv > 1e-12, -np.einsum("...i,...i->...", p, v) / np.where(vv > 1e-12, vv, 1.0), 0.0)
    dcpa = np.linalg.norm(p + v * tcpa[..., None], axis=-1)
    t_fast, d_fast = cpa(p, v)
    assert t_fast.tobytes() == tcpa.tobytes() and d_fast.tobytes() == dcpa.tobytes()

    pts = rng.normal(size=(60, 1, 2)) * 30.0
    a = rng.normal(size=(1, 7, 2)) * 30.0
    b = a + rng.normal(size=(1, 7, 2)) * rng.choice([0.0, 1.0, 20.0], size=(1, 7, 1))
    ab, ap = b - a, pts - a
    den = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", ap, ab) / np.where(den > 0.0, den, 1.0), 0.0, 1.0)
    ref = np.linalg.norm(pts - (a + t[..., None] * ab), axis=-1)
    assert point_segment_distance(pts, a, b).tobytes() == ref.tobytes()
