"""The tracker interface: how the env (and policies) turn radar contacts into obstacle tracks.

A tracker belongs to one craft and sees only that craft's radar contacts. Each decision step
the env calls :meth:`Tracker.update` with the contacts of that step (possibly none: a
predict-only step), then reads :meth:`Tracker.tracks` for the observation features.

Implementations are registered by name in :mod:`marine_cas_env.tracking.registry` so the env
config selects them (``tracker="truth" | "kf" | ...``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact


@dataclass(frozen=True)
class TrackEstimate:
    """A tracked obstacle, as estimated at ``time``.

    Attributes:
        track_id: the contact id the track follows.
        time: time of the estimate (s).
        position: estimated position [x, y] (m, world frame).
        velocity: estimated velocity [vx, vy] (m/s, world frame).
        position_cov: 2x2 covariance of the position estimate (m^2).
        radius: obstacle radius (m).
        turn_rate: estimated turn rate omega (rad/s, counter-clockwise positive); 0 for
            trackers without a turn model.
        last_seen: time of the last fix used (s).
        extras: tracker-specific outputs (e.g. IMM mode probabilities), read-only by convention.
    """

    track_id: int
    time: float
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    position_cov: NDArray[np.float64]
    radius: float
    turn_rate: float = 0.0
    last_seen: float = 0.0
    extras: dict[str, object] = field(default_factory=dict)

    @property
    def speed(self) -> float:
        """Speed over ground (m/s)."""
        return float(np.hypot(self.velocity[0], self.velocity[1]))

    @property
    def course(self) -> float:
        """Course over ground (rad, counter-clockwise from +x)."""
        return float(np.arctan2(self.velocity[1], self.velocity[0]))

    @property
    def position_std(self) -> float:
        """Root of the largest eigenvalue of the position covariance (m)."""
        return float(np.sqrt(max(np.linalg.eigvalsh(self.position_cov)[-1], 0.0)))


@runtime_checkable
class Tracker(Protocol):
    """Multi-target tracker of one craft.

    ``reset`` clears all tracks and takes the generator used for any randomness (none of the
    shipped trackers draw random numbers, but the hook keeps determinism explicit).
    ``update(time, contacts, own_position)`` advances every track to ``time`` (predict-only
    for tracks without a fix), fuses the fixes, starts tracks for new contact ids and deletes
    stale ones (unseen for too long or out of ``sensor_range`` of ``own_position``).
    ``tracks()`` returns the current estimates, ordered by track id.
    """

    def reset(self, rng: np.random.Generator) -> None: ...

    def update(
        self, time: float, contacts: Sequence[RadarContact], own_position: NDArray[np.float64]
    ) -> None: ...

    def tracks(self) -> list[TrackEstimate]: ...
