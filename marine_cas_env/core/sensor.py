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

from marine_cas_env.core.batch_index import expand_ranges
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.geometry import point_segment_distance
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
        drawn = self.draw(time, n, obstacle_xy.shape[0], rng)
        if drawn is None:
            return [[] for _ in range(n)]
        normals, detect_draw = drawn
        craft, obstacle = np.divmod(np.arange(normals.shape[0]), obstacle_xy.shape[0])
        found, fixes = detected_fixes(
            vessel_xy[craft], obstacle_xy[obstacle], normals, detect_draw, self.params.noise_sigma,
            self.params.max_range**2, self.params.detection_probability,
        )
        out: list[list[RadarContact]] = [[] for _ in range(n)]
        contact_lists(out, craft[found].tolist(), obstacle[found].tolist(), fixes, float(time),
                      self.params.noise_sigma, obstacle_radius.tolist())
        return out

    def draw(
        self, time: float, n: int, d: int, rng: np.random.Generator
    ) -> tuple[FloatArray, FloatArray] | None:
        """The random numbers of a scan at ``time`` of ``n`` craft and ``d`` obstacles, or None.

        None when no scan is due or there are no obstacles (nothing is drawn); otherwise the
        scan schedule advances and ``rng`` gives ``n d 2`` standard normals, then ``n d``
        uniforms, returned as (n d, 2) and (n d,) rows ordered (craft, obstacle).
        """
        if not self.due(time):
            return None
        while self._next_scan <= time + 1e-9:
            self._next_scan += self.params.period
        if d == 0:
            return None
        return rng.standard_normal((n, d, 2)).reshape(n * d, 2), rng.random((n, d)).reshape(n * d)


def detected_fixes(
    craft_xy: FloatArray,
    obstacle_xy: FloatArray,
    normals: FloatArray,
    detect_draw: FloatArray,
    sigma: float | FloatArray,
    range_squared: float | FloatArray,
    detection_probability: float | FloatArray,
) -> tuple[NDArray[np.intp], FloatArray]:
    """The fixes of (craft, obstacle) pairs: which pairs give a fix, and those fixes.

    Per pair (row): the obstacle is in range when ``|p_obs - p_craft|^2 <= R^2`` and detected
    when also ``u < detection_probability``; the fix is ``z = p_obs + sigma n`` (``n`` the pair's
    two standard normals). Element-wise per pair, so the rows of many worlds may be stacked
    (``sigma``, ``range_squared`` and ``detection_probability`` then given per pair).

    Returns the detected rows (ascending) and their fixes (K, 2).
    """
    noise = normals * sigma
    rel = obstacle_xy - craft_xy
    in_range = np.einsum("pi,pi->p", rel, rel) <= range_squared
    found = np.flatnonzero(in_range & (detect_draw < detection_probability))
    return found, obstacle_xy[found] + noise[found]


def contact_lists(
    out: list[list[RadarContact]],
    rows: list[int],
    ids: list[int],
    fixes: FloatArray,
    time: float | list[float],
    sigma: float | list[float],
    radii: list[float],
) -> None:
    """Append a :class:`RadarContact` per fix to ``out[rows[k]]`` (contact id ``ids[k]``, radius
    ``radii[ids[k]]``; ``time`` and ``sigma`` one value or one per fix)."""
    each = isinstance(time, list)
    for k, (row, cid) in enumerate(zip(rows, ids, strict=True)):
        out[row].append(
            RadarContact(
                contact_id=cid,
                time=time[k] if each else time,  # type: ignore[index]
                position=fixes[k],
                sigma=sigma[k] if each else sigma,  # type: ignore[index]
                radius=radii[k] if each else radii[cid],
            )
        )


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
    n, s = vessel_xy.shape[0], len(obstacles)
    mask = np.zeros((n, s), dtype=bool)
    if s == 0:
        return mask
    centroids = np.array([o.centroid for o in obstacles], dtype=float)
    radii = np.array([o.bounding_radius for o in obstacles], dtype=float)
    rows, polys = near_pairs(vessel_xy, centroids, radii, max_range, known)
    if rows.shape[0]:
        counts = np.array([len(o.vertices) for o in obstacles])
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        edge_a = np.concatenate([o.vertices for o in obstacles])
        edge_b = np.concatenate([np.roll(o.vertices, -1, axis=0) for o in obstacles])
        mask[rows, polys] = pairs_within(vessel_xy[rows], starts[polys], counts[polys], edge_a, edge_b, max_range)
    return mask


def near_pairs(
    xy: FloatArray, centroids: FloatArray, radii: FloatArray, max_range: float, known: NDArray[np.bool_] | None
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(craft, polygon) pairs whose bounding circle comes within ``max_range`` (m) of the craft,
    ``|p - c| - r_bound <= max_range``, leaving out the ``known`` (N, S) pairs; row-major order."""
    gap = np.linalg.norm(xy[:, None, :] - centroids[None, :, :], axis=2) - radii[None, :]
    near = gap <= max_range
    if known is not None:
        near &= ~known
    rows, polys = np.nonzero(near)
    return rows, polys


def pairs_within(
    points: FloatArray,
    edge_start: NDArray[np.intp],
    edge_count: NDArray[np.intp],
    edge_a: FloatArray,
    edge_b: FloatArray,
    max_range: float | FloatArray,
) -> NDArray[np.bool_]:
    """Per pair ``q``: is ``points[q]`` within ``max_range`` of its polygon, the closed polygon of
    edges ``edge_start[q] .. edge_start[q] + edge_count[q] - 1`` of the tables ``edge_a``/``edge_b``?

    The signed distance of :func:`~marine_cas_env.core.geometry.polygon_distance` (minimum of
    the point-segment distances, negative inside by the even-odd crossing count), computed over
    (pair, edge) rows with the same per-element operations, then ``<= max_range``.
    """
    edge, pair = expand_ranges(edge_start, edge_count)
    first = np.cumsum(edge_count) - edge_count
    p = points[pair]
    a = edge_a[edge]
    b = edge_b[edge]
    d = np.minimum.reduceat(point_segment_distance(p, a, b), first)
    py = p[:, 1]
    straddles = (a[:, 1] > py) != (b[:, 1] > py)
    dy = b[:, 1] - a[:, 1]
    safe_dy = np.where(dy == 0.0, 1.0, dy)
    x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / safe_dy
    inside = np.add.reduceat((straddles & (p[:, 0] < x_cross)).astype(np.intp), first) % 2 == 1
    return np.where(inside, -d, d) <= max_range
