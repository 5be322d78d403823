"""Batched path projection: project_many gives each craft's Path.project values bit for bit."""

from __future__ import annotations

import numpy as np

from marine_cas_env.guidance.path import SampledPath, WaypointPath, formation_path
from marine_cas_env.guidance.projection import project_many


def paths() -> list:
    base = WaypointPath(np.array([[0.0, 0.0], [200.0, 0.0], [260.0, 120.0], [100.0, 300.0]]), 30.0)
    wiggle = np.linspace(0.0, 400.0, 161)
    polyline = SampledPath(np.stack([wiggle, 20.0 * np.sin(wiggle / 25.0)], axis=1), wiggle)
    return [base, formation_path(base, -10.0, 12.0), formation_path(base, 5.0, -8.0), polyline]


def test_project_many_equals_each_path_projected_alone() -> None:
    rng = np.random.default_rng(4)
    pool = paths()
    chosen = [pool[k] for k in rng.integers(0, len(pool), 300)]
    hints = np.array([rng.uniform(-20.0, p.length + 20.0) for p in chosen])
    points = np.array([p.point(min(max(h, 0.0), p.length)) for p, h in zip(chosen, hints, strict=True)])
    points += rng.normal(0.0, 15.0, points.shape)
    hints += rng.normal(0.0, 30.0, hints.shape)  # hints off the foot, windows clipped at both ends
    for window in (60.0, 5.0, 0.0):
        got = project_many(chosen, points, hints, window)
        for i, p in enumerate(chosen):
            ref = p.project(points[i], s_hint=float(hints[i]), window=window)
            assert got.s[i] == ref.s, (i, window)
            assert got.heading[i] == ref.heading
            assert got.cross_track[i] == ref.cross_track
            assert got.curvature[i] == ref.curvature
            assert got.speed_factor[i] == ref.speed_factor
    alone = project_many(chosen[:1], points[:1], hints[:1], 60.0)
    together = project_many(chosen, points, hints, 60.0)
    assert alone.s[0] == together.s[0] and alone.cross_track[0] == together.cross_track[0]
