"""Fast paths of the harmonic-field planner are bit-identical to the general code."""

from __future__ import annotations

import numpy as np
import pytest

from marine_cas_env.cas import harmonic_field
from marine_cas_env.cas import potential_field as pf
from marine_cas_env.cas import streamlines as streamlines_module
from marine_cas_env.cas.panel_kernels import (
    panel_terms,
    panel_terms_reusing,
    panel_terms_rows,
    refined_sources,
)
from marine_cas_env.cas.panels import subdivide_panels
from marine_cas_env.cas.streamline_one import field_velocity_one, streamline_one


def _same(a: pf.Streamline, b: pf.Streamline) -> bool:
    return (
        np.array_equal(a.points, b.points)
        and a.reached == b.reached
        and a.reason == b.reason
        and a.length == b.length
        and a.perturbations == b.perturbations
    )


@pytest.fixture(scope="module")
def fig5_field() -> pf.HarmonicField:
    _, inflated, goal, _ = pf.fig5_scene()
    return pf.HarmonicField(inflated, goal, pf.FieldParams())


def test_single_start_matches_the_batch_integrator(fig5_field: pf.HarmonicField) -> None:
    _, _, _, starts = pf.fig5_scene()
    rng = np.random.default_rng(0)
    cases = [(s, None) for s in starts] + [
        (s, float(h)) for s, h in zip(rng.uniform(-50.0, 40.0, (25, 2)), rng.uniform(-3, 3, 25), strict=True)
    ]
    reasons = set()
    for start, heading in cases:
        heads = None if heading is None else np.array([heading])
        batch = streamlines_module._streamlines_batch(fig5_field, np.array([start], dtype=float), fig5_field.params, heads)[0]
        one = streamline_one(fig5_field, np.asarray(start, dtype=float), fig5_field.params, heading)
        assert _same(batch, one), (start, heading, batch.reason, one.reason)
        assert _same(pf.streamline(fig5_field, start, heading=heading), one)
        reasons.add(batch.reason.split(" ")[0])
    assert {"reached", "start"} <= reasons  # reached, and starts inside obstacles


@pytest.mark.parametrize("heading", [None, 0.0, 0.7, -0.7])
def test_single_start_matches_through_stagnation_pushes(heading: float | None) -> None:
    square = np.array([[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]])
    field = pf.HarmonicField([square], np.array([30.0, 0.0]), pf.FieldParams())
    for start in ((-30.0, 0.0), (-12.0, 0.0), (-8.0, 0.0)):
        heads = None if heading is None else np.array([heading])
        batch = streamlines_module._streamlines_batch(field, np.array([start]), field.params, heads)[0]
        one = streamline_one(field, np.array(start), field.params, heading)
        assert _same(batch, one)
        assert batch.perturbations >= 1  # the dividing streamline stagnates in front of the square


def test_one_point_velocity_matches(fig5_field: pf.HarmonicField) -> None:
    rng = np.random.default_rng(1)
    for p in rng.uniform(-60.0, 40.0, (50, 2)):
        vx, vy = field_velocity_one(fig5_field, float(p[0]), float(p[1]))
        ref = fig5_field._velocity(p[None].copy())[0]
        assert vx == ref[0] and vy == ref[1]


def test_panel_terms_reuse_after_refinement_is_exact() -> None:
    rng = np.random.default_rng(2)
    a = rng.uniform(-10, 10, (40, 2))
    b = a + rng.uniform(-2, 2, (40, 2))
    pts = rng.uniform(-12, 12, (40, 2))
    old = panel_terms_reusing(pts, a, b)
    counts = np.where(rng.uniform(size=40) < 0.2, 2, 1).astype(np.int64)
    a2, b2, _, _ = subdivide_panels(a, b, np.zeros((40, 2)), np.zeros(40, dtype=np.int64), counts)
    source = refined_sources(counts)
    # One point per panel: its midpoint (unchanged exactly for unsplit panels).
    pts2 = 0.5 * (a2 + b2)
    new = panel_terms_reusing(pts2, a2, b2, panel_terms_reusing(0.5 * (a + b), a, b), source, source)
    ref_lr, ref_beta = panel_terms(pts2, a2, b2)
    assert np.array_equal(new.log_ratio, ref_lr) and np.array_equal(new.beta, ref_beta)
    assert old.log_ratio.shape == (40, 40)
    lr1, beta1 = panel_terms_rows(
        1.5, -2.0, a2[:, 0][None].copy(), a2[:, 1][None].copy(), b2[:, 0][None].copy(), b2[:, 1][None].copy()
    )
    lr, beta = panel_terms(np.array([[1.5, -2.0]]), a2, b2)
    assert np.array_equal(lr1, lr) and np.array_equal(beta1, beta)


def test_field_with_term_reuse_equals_full_recomputation(monkeypatch: pytest.MonkeyPatch) -> None:
    _, inflated, goal, _ = pf.fig5_scene()
    fast = pf.HarmonicField(inflated, goal, pf.FieldParams())
    original = harmonic_field.panel_terms_reusing
    monkeypatch.setattr(harmonic_field, "panel_terms_reusing", lambda p, a, b, *rest: original(p, a, b))
    full = pf.HarmonicField(inflated, goal, pf.FieldParams())
    assert fast.panels.count == full.panels.count > 0
    assert np.array_equal(fast.panels.start, full.panels.start)
    assert np.array_equal(fast.strengths, full.strengths)
    assert fast.sink_strength == full.sink_strength and fast.normal_speed == full.normal_speed
