"""The leak refinement computes the kernel terms of the probes that can split a panel only, and
the field it builds is bit-identical to the one with every probe computed."""

from __future__ import annotations

import numpy as np
import pytest

from marine_cas_env.cas import harmonic_field
from marine_cas_env.cas import potential_field as pf
from marine_cas_env.cas.panel_kernels import panel_terms, panel_terms_reusing, refined_sources
from marine_cas_env.cas.panels import subdivide_panels


def test_needed_rows_equal_the_full_table_and_are_flagged() -> None:
    rng = np.random.default_rng(3)
    a = rng.uniform(-10, 10, (30, 2))
    b = a + rng.uniform(-2, 2, (30, 2))
    pts = rng.uniform(-12, 12, (90, 2))
    needed = rng.uniform(size=90) < 0.5
    sub = panel_terms_reusing(pts, a, b, needed=needed)
    lr, beta = panel_terms(pts, a, b)
    assert sub.rows is not None and np.array_equal(sub.rows, needed)
    assert np.array_equal(sub.log_ratio[needed], lr[needed]) and np.array_equal(
        sub.beta[needed], beta[needed]
    )
    assert np.all(np.isfinite(sub.log_ratio)) and np.all(np.isfinite(sub.beta))
    # After a refinement: reused rows, new rows and new columns of the needed rows are exact,
    # and a row needed now whose source was a placeholder is computed anew.
    counts = np.where(rng.uniform(size=30) < 0.3, 2, 1).astype(np.int64)
    a2, b2, _, _ = subdivide_panels(a, b, np.zeros((30, 2)), np.zeros(30, dtype=np.int64), counts)
    cols = refined_sources(counts)
    rows = np.arange(90)
    rows[rng.uniform(size=90) < 0.2] = -1
    pts2 = np.where(rows[:, None] >= 0, pts, rng.uniform(-12, 12, (90, 2)))
    needed2 = np.ones(90, dtype=bool)
    needed2[::3] = False
    new = panel_terms_reusing(pts2, a2, b2, sub, rows, cols, needed2)
    lr2, beta2 = panel_terms(pts2, a2, b2)
    assert np.array_equal(new.log_ratio[needed2], lr2[needed2])
    assert np.array_equal(new.beta[needed2], beta2[needed2])


def test_field_with_needed_probes_equals_every_probe(monkeypatch: pytest.MonkeyPatch) -> None:
    _, inflated, goal, _ = pf.fig5_scene()
    fast = pf.HarmonicField(inflated, goal, pf.FieldParams())
    original = harmonic_field.panel_terms_reusing

    def every_probe(p, a, b, previous=None, rows=None, cols=None, needed=None):  # type: ignore[no-untyped-def]
        return original(p, a, b, previous, rows, cols)

    monkeypatch.setattr(harmonic_field, "panel_terms_reusing", every_probe)
    full = pf.HarmonicField(inflated, goal, pf.FieldParams())
    assert fast.panels.count == full.panels.count > 0
    assert np.array_equal(fast.panels.start, full.panels.start)
    assert np.array_equal(fast.strengths, full.strengths)
    assert fast.sink_strength == full.sink_strength and fast.normal_speed == full.normal_speed
