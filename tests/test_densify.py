"""``densify`` (all segments at once) gives the points of the per-segment loop, bit for bit."""

from __future__ import annotations

import math

import numpy as np

from marine_cas_env.cas.plan_check import densify


def _loop(points: np.ndarray, spacing: float) -> np.ndarray:
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, math.ceil(math.hypot(*(b - a)) / spacing))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.vstack(out)


def test_densify_equals_the_segment_loop() -> None:
    rng = np.random.default_rng(6)
    for _ in range(500):
        pts = np.cumsum(
            rng.normal(size=(int(rng.integers(2, 120)), 2)) * rng.choice([0.01, 0.5, 3.0, 50.0]), axis=0
        )
        if len(pts) > 2 and rng.uniform() < 0.2:
            pts[1] = pts[0]  # a repeated point: one piece of length 0
        spacing = float(rng.choice([0.1, 0.5, 2.0]))
        assert np.array_equal(densify(pts, spacing), _loop(pts, spacing))
    assert densify(np.array([[1.0, 2.0]]), 0.5).shape == (1, 2)
