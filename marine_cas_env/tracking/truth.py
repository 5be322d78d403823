"""The ``"truth"`` tracker: perfect estimates of the obstacles the radar sees (an ablation).

It is the upper bound for tracking quality: it reads the simulator's true obstacle states for
every contact id in this step's radar contacts (so detection probability and range still apply)
and keeps a track alive between scans, predicted by model (1), until it has been unseen for
``max_unseen`` seconds. Policies that must not use ground truth should not select it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import TrackEstimate

TruthSource = Callable[[float], NDArray[np.float64]]
"""Callable returning the true obstacle states (D, 5) [x, y, theta, v, omega] at a time (s)."""


class TruthTracker:
    """Tracks with the true state of each detected obstacle."""

    def __init__(self, truth: TruthSource, sensor_range: float, max_unseen: float = 5.0) -> None:
        self._truth = truth
        self.sensor_range = sensor_range
        self.max_unseen = max_unseen
        self._last_seen: dict[int, float] = {}
        self._radius: dict[int, float] = {}
        self._time = 0.0

    def reset(self, rng: np.random.Generator) -> None:
        """Forget all tracks (no randomness is used)."""
        self._last_seen.clear()
        self._radius.clear()
        self._time = 0.0

    def update(
        self, time: float, contacts: Sequence[RadarContact], own_position: NDArray[np.float64]
    ) -> None:
        """Mark the contacts of this step as seen and drop stale tracks."""
        self._time = time
        for c in contacts:
            self._last_seen[c.contact_id] = time
            self._radius[c.contact_id] = c.radius
        truth = self._truth(time)
        for tid in list(self._last_seen):
            far = math.dist(truth[tid, :2], own_position) > self.sensor_range
            if time - self._last_seen[tid] > self.max_unseen or far:
                del self._last_seen[tid]
                del self._radius[tid]

    def tracks(self) -> list[TrackEstimate]:
        """Exact estimates at the last update time, zero covariance."""
        if not self._last_seen:
            return []
        truth = self._truth(self._time)
        out = []
        for tid in sorted(self._last_seen):
            x, y, th, v, w = truth[tid]
            out.append(
                TrackEstimate(
                    track_id=tid,
                    time=self._time,
                    position=np.array([x, y]),
                    velocity=np.array([v * math.cos(th), v * math.sin(th)]),
                    position_cov=np.zeros((2, 2)),
                    radius=self._radius[tid],
                    turn_rate=float(w),
                    last_seen=self._last_seen[tid],
                )
            )
        return out
