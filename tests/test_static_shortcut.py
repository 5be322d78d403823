"""The plan-level bound of the static check (``_plan_clear_of``) only ever skips calls whose
result is empty: with and without it, ``predict_static_conflicts`` gives the same predictions."""

from __future__ import annotations

import numpy as np
import pytest

from marine_cas_env.cas import static_conflict
from marine_cas_env.cas.prediction import OwnPlan, PredictionParams
from marine_cas_env.cas.static_conflict import predict_static_conflicts, static_track_id
from marine_cas_env.core.geometry import polygon_distance
from marine_cas_env.guidance.path import SampledPath, WaypointPath


def _polygon(rng: np.random.Generator, centre: np.ndarray, size: float) -> np.ndarray:
    angles = np.sort(rng.uniform(0.0, 2.0 * np.pi, int(rng.integers(3, 9))))
    radii = size * rng.uniform(0.5, 1.0, len(angles))
    poly = centre + np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    poly.flags.writeable = False  # as the controller keeps them (cached bounding circles)
    return poly


def _cases(seed: int, n: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    for _ in range(n):
        n_pts = int(rng.choice([2, 5, 13, 40, 300]))
        steps = rng.normal(size=(n_pts - 1, 2)) * rng.uniform(0.3, 3.0)
        steps[:, 0] += rng.uniform(0.2, 2.0)
        pts = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
        s = (
            None
            if rng.uniform() < 0.5
            else np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 2.0, n_pts - 1))])
        )
        path = SampledPath(pts, s)
        span = np.ptp(pts, axis=0).max() + 20.0
        polys = {
            k: _polygon(
                rng,
                pts[int(rng.integers(n_pts))] + rng.normal(size=2) * rng.uniform(0, 30),
                rng.uniform(1, 15),
            )
            for k in range(int(rng.integers(1, 4)))
        }
        g0 = float(rng.uniform(-2.0, path.length + 2.0))
        rate = float(rng.uniform(0.0, 3.0))
        offset = (0.0, 0.0) if rng.uniform() < 0.3 else tuple(float(v) for v in rng.normal(size=2) * 3.0)
        decay = float("inf") if rng.uniform() < 0.3 else float(rng.uniform(1.0, 20.0))
        plan = OwnPlan(path, g0, rate, offset=offset, offset_decay=decay)  # type: ignore[arg-type]
        speed = float(rng.uniform(0.0, 2.5))
        zeta = float(rng.uniform(5.0, 60.0)) if span > 0 else 60.0
        yield polys, plan, speed, PredictionParams(zeta=zeta)


def _reference(polys, plan, v, prm):  # type: ignore[no-untyped-def]
    """The collisions of the plain algorithm: exact distances of every sample to every polygon."""
    delta = v / 0.2 + prm.zeta
    taus = np.arange(0.0, delta + 1e-9, prm.time_step)
    gammas = np.minimum(np.maximum(plan.gamma0 + plan.gamma_rate * taus, 0.0), plan.path.length)
    own = plan.path.point(gammas)
    off = plan.offset_at(taus)
    if off is not None:
        own = own + np.stack([off.real, off.imag], axis=-1)
    eps = 1.0 + prm.safety_margin
    out = []
    for oid, vertices in polys.items():
        d = polygon_distance(own, vertices)
        inside = np.flatnonzero(d < eps)
        if len(inside):
            out.append((static_track_id(oid), float(gammas[inside[0]]), float(gammas[inside[-1]]), d))
    return out


def test_shortcuts_give_the_plain_collisions(monkeypatch: pytest.MonkeyPatch) -> None:
    cases = list(_cases(0, 400))
    hits = []
    original = static_conflict._plan_clear_of

    def record(*args):  # type: ignore[no-untyped-def]
        out = original(*args)
        hits.append(out)
        return out

    monkeypatch.setattr(static_conflict, "_plan_clear_of", record)
    found = 0
    for pol, plan, v, prm in cases:
        fast = predict_static_conflicts(pol, plan, 3.0, v, 1.0, 0.2, prm, collisions_only=True)
        ref = _reference(pol, plan, v, prm)
        assert [(p.track_id, p.gamma_i, p.gamma_f) for p in fast] == [r[:3] for r in ref]
        assert all(np.array_equal(p.distances, r[3]) for p, r in zip(fast, ref, strict=True))
        found += bool(ref)
    # The test means something: both outcomes of the bound occur, and collisions are found.
    assert 50 < sum(hits) < len(hits) - 50
    assert found > 20


def test_shortcut_is_a_true_lower_bound() -> None:
    """Wherever the bound says clear, every sampled plan position keeps ``eps`` from every circle."""
    for pol, plan, v, prm in _cases(1, 300):
        delta = v / 0.2 + prm.zeta
        eps = 1.0 + prm.safety_margin
        if not static_conflict._plan_clear_of(pol, plan, delta, prm.time_step, eps):
            continue
        taus = np.arange(0.0, delta + 1e-9, prm.time_step)
        own = plan.positions(taus)
        for vertices in pol.values():
            centre, reach = static_conflict.bounding_circle(vertices)
            assert float((np.hypot(*(own - centre).T) - reach).min()) >= eps


def test_other_paths_get_no_shortcut() -> None:
    path = WaypointPath(np.array([[0.0, 0.0], [100.0, 0.0]]))
    poly = _polygon(np.random.default_rng(2), np.array([50.0, 500.0]), 5.0)
    plan = OwnPlan(path, 0.0, 1.0)
    assert not static_conflict._plan_clear_of({0: poly}, plan, 60.0, 0.5, 3.0)
    assert predict_static_conflicts({0: poly}, plan, 0.0, 1.0, 1.0, 0.2, collisions_only=True) == []
