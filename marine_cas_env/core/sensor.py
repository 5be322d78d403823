"""The radar of each craft (docs/design.md §2, "Sensor").

Every ``period`` seconds a craft's radar reports a position fix of each dynamic obstacle within
``max_range`` of it: ``z = p_true + n``, ``n ~ N(0, sigma^2 I_2)``, kept with probability
``detection_probability``. Contact ids are persistent (perfect association). Static polygons
in range are reported by id; their shape is known once seen. Noise draws come from the
generator the world passes in, in a fixed order, so runs are reproducible from a seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.geometry import polygon_distance
from marine_cas_env.core.obstacles import StaticObstacle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RadarParams:
    """Radar settings, shared by all craft of a scenario.

    Attributes:
        max_range: detection range R_s (m).
        period: scan period (s); a scan happens when the clock reaches the next multiple.
        noise_sigma: position noise standard deviation per axis (m).
        detection_probability: probability that an obstacle in range gives a fix in a scan.
    """

    max_range: float = 300.0
    period: float = 1.0
    noise_sigma: float = 2.0
    detection_probability: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_range) and self.max_range > 0.0):
            raise ValueError(f"RadarParams.max_range must be > 0 m, got {self.max_range!r}")
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ValueError(f"RadarParams.period must be > 0 s, got {self.period!r}")
        if not (math.isfinite(self.noise_sigma) and self.noise_sigma >= 0.0):
            raise ValueError(f"RadarParams.noise_sigma must be >= 0 m, got {self.noise_sigma!r}")
        if not (0.0 < self.detection_probability <= 1.0):
            raise ValueError(
                f"RadarParams.detection_probability must be in (0, 1], got {self.detection_probability!r}"
            )


class Radar:
    """Radar model for all craft of a world at once.

    :meth:`scan` returns, per craft, the list of :class:`RadarContact` of this scan (empty
    when the scan period has not elapsed) and the ids of static obstacles in range.
    """

    def __init__(self, params: RadarParams) -> None:
        self.params = params
        self._next_scan = 0.0

    def reset(self) -> None:
        """Schedule the first scan at t = 0."""
        self._next_scan = 0.0

    def due(self, time: float) -> bool:
        """Whether a scan happens at ``time`` (s)."""
        return time >= self._next_scan - 1e-9

    def scan(
        self,
        time: float,
        vessel_xy: FloatArray,
        obstacle_xy: FloatArray,
        obstacle_radius: FloatArray,
        rng: np.random.Generator,
    ) -> list[list[RadarContact]]:
        """Position fixes of dynamic obstacles for every craft.

        Args:
            time: scan time (s).
            vessel_xy: (N, 2) craft positions (m).
            obstacle_xy: (D, 2) true obstacle positions (m).
            obstacle_radius: (D,) obstacle radii (m).
            rng: the world's sensor generator. Exactly ``N * D * 3`` numbers are drawn per
                scan (2 noise, 1 detection), whether or not obstacles are in range, so the
                random stream does not depend on geometry.

        Returns:
            One list of contacts per craft (empty when no scan is due).
        """
        n = vessel_xy.shape[0]
        d = obstacle_xy.shape[0]
        if not self.due(time):
            return [[] for _ in range(n)]
        while self._next_scan <= time + 1e-9:
            self._next_scan += self.params.period
        if d == 0:
            return [[] for _ in range(n)]
        noise = rng.standard_normal((n, d, 2)) * self.params.noise_sigma
        detect_draw = rng.random((n, d))
        rel = obstacle_xy[None, :, :] - vessel_xy[:, None, :]
        in_range = np.einsum("ndi,ndi->nd", rel, rel) <= self.params.max_range**2
        detected = in_range & (detect_draw < self.params.detection_probability)
        fixes = obstacle_xy[None, :, :] + noise
        out: list[list[RadarContact]] = []
        for i in range(n):
            contacts = [
                RadarContact(
                    contact_id=int(j),
                    time=float(time),
                    position=fixes[i, j].copy(),
                    sigma=self.params.noise_sigma,
                    radius=float(obstacle_radius[j]),
                )
                for j in detected[i].nonzero()[0]  # = np.flatnonzero (1-D), cheaper
            ]
            out.append(contacts)
        return out


def static_in_range(
    vessel_xy: FloatArray,
    obstacles: Sequence[StaticObstacle],
    max_range: float,
    known: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """(N, S) mask: is static obstacle s within ``max_range`` of craft n (exact polygon distance)?

    A bounding-circle test rules out far obstacles before the exact distance is computed.
    ``known`` (N, S), optional: pairs already known to be seen; they are not tested again and
    come back False (the caller ORs the result into ``known``, so the union is unchanged).
    """
    mask = np.zeros((vessel_xy.shape[0], len(obstacles)), dtype=bool)
    for s, obstacle in enumerate(obstacles):
        if known is not None and known[:, s].all():
            continue
        near = np.linalg.norm(vessel_xy - obstacle.centroid, axis=1) - obstacle.bounding_radius <= max_range
        if known is not None:
            near &= ~known[:, s]
        if np.any(near):
            idx = np.flatnonzero(near)
            mask[idx, s] = polygon_distance(vessel_xy[idx], obstacle.vertices) <= max_range
    return mask
