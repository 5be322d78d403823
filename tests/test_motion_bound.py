"""``may_conflict_within`` never drops a track that the prediction would find in conflict within
the horizon, so the actual-motion check that filters its tracks with it gives the same result."""

from __future__ import annotations

import math

import numpy as np

from marine_cas_env.cas.prediction import OwnPlan, PredictionParams, may_conflict_within, predict_conflicts
from marine_cas_env.guidance.path import SampledPath
from marine_cas_env.tracking.base import TrackEstimate


def _track(rng: np.random.Generator, k: int, t0: float) -> TrackEstimate:
    a = rng.normal(size=(2, 2)) * rng.uniform(0.0, 3.0)
    return TrackEstimate(
        track_id=k,
        time=t0 - float(rng.choice([0.0, rng.uniform(0.0, 4.0)])),
        position=rng.uniform(-80.0, 80.0, 2),
        velocity=rng.normal(size=2) * rng.uniform(0.0, 3.0),
        position_cov=a @ a.T,
        radius=float(rng.uniform(0.5, 3.0)),
        turn_rate=float(rng.choice([0.0, 1e-9, rng.normal() * 0.1])),
    )


def test_dropped_tracks_have_no_conflict_within_the_horizon() -> None:
    rng = np.random.default_rng(4)
    params = PredictionParams()
    t0, horizon, radius = 10.0, 10.0, 1.0
    dropped = kept_with_conflict = 0
    for _ in range(300):
        speed = float(rng.uniform(0.0, 2.0))
        reach = speed * horizon + 1.0
        theta = float(rng.uniform(-math.pi, math.pi))
        line = SampledPath(np.array([[0.0, 0.0], [reach * math.cos(theta), reach * math.sin(theta)]]))
        tracks = [_track(rng, k, t0) for k in range(6)]
        preds = predict_conflicts(tracks, OwnPlan(line, 0.0, speed), t0, speed, radius, 0.2, params)
        for tr, p in zip(tracks, preds, strict=True):
            soon = p.collision and p.t_collision is not None and p.t_collision - t0 <= horizon
            if not may_conflict_within(tr, np.zeros(2), reach, t0, horizon, radius, params):
                dropped += 1
                assert not soon
            elif soon:
                kept_with_conflict += 1
        # Each track's prediction is its own: the filtered batch gives the same numbers.
        keep = [
            tr for tr in tracks if may_conflict_within(tr, np.zeros(2), reach, t0, horizon, radius, params)
        ]
        sub = predict_conflicts(keep, OwnPlan(line, 0.0, speed), t0, speed, radius, 0.2, params)
        by_id = {p.track_id: p for p in preds}
        for p in sub:
            q = by_id[p.track_id]
            assert np.array_equal(p.distances, q.distances) and p.t_collision == q.t_collision
    assert dropped > 300 and kept_with_conflict > 20  # both cases occur
