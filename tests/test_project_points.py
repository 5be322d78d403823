"""``project_points`` gives, bit for bit, the ``s`` and ``distance`` of one ``project`` call per point."""

from __future__ import annotations

import numpy as np
import pytest

from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.guidance.projection import project_points


def test_project_points_equals_project_point_by_point() -> None:
    rng = np.random.default_rng(5)
    for _ in range(60):
        n = int(rng.integers(2, 300))
        steps = rng.normal(size=(n - 1, 2)) * rng.uniform(0.2, 3.0)
        steps[:, 0] += rng.uniform(0.1, 2.0)
        pts = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
        s = None if rng.uniform() < 0.5 else np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 2.0, n - 1))])
        path = SampledPath(pts, s)
        queries = pts[rng.integers(0, n, 50)] + rng.normal(size=(50, 2)) * rng.uniform(0.0, 20.0)
        hint = None if rng.uniform() < 0.2 else float(rng.uniform(-5.0, path.length + 5.0))
        window = None if hint is None else float(rng.choice([0.0, rng.uniform(0.0, 0.3 * path.length + 1.0)]))
        s_all, d_all = project_points(path, queries, hint, window)
        for q, s_k, d_k in zip(queries, s_all, d_all, strict=True):
            ref = path.project(q, s_hint=hint, window=window)
            assert s_k == ref.s and d_k == ref.distance


def test_project_points_rejects_bad_points() -> None:
    path = SampledPath(np.array([[0.0, 0.0], [10.0, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        project_points(path, np.zeros(3), None, None)
    with pytest.raises(ValueError, match="finite"):
        project_points(path, np.array([[0.0, np.nan]]), None, None)
    s, d = project_points(path, np.zeros((0, 2)), 1.0, 2.0)
    assert s.shape == d.shape == (0,)
