"""The fixed-size observation vector of one agent, and its documented layout.

The layout (blocks in order; K obstacle slots, M teammate slots, S sectors from the config):

======  ===========================  =====================================================  =====
block   fields (per slot)             meaning, unit                                           range
======  ===========================  =====================================================  =====
own     u, v, r                       surge (m/s), sway (m/s), yaw rate (rad/s)               +-10, +-10, +-2
own     a_u_prev, a_r_prev            previous action (normalised)                            [-1, 1]
own     u_max, r_max, R_vh            own limits: m/s, rad/s, collision radius m              [0, 20], [0, 5], [0, 50]
path    e                             cross-track error to own path, + = port of path (m)     +-200
path    sin(dpsi), cos(dpsi)          heading minus path tangent heading                      [-1, 1]
path    kappa, kappa_ahead            path curvature at gamma and 20 m ahead (1/m)            +-1
path    L - gamma                     remaining path length (m)                               [0, 5000]
path    gamma / L                     mission progress                                        [-0.5, 1.5]
coord   sum_j (gamma_i - gamma_j)     coordination error over received broadcasts (m)        +-1000
coord   v_L, h_i                      mission speed (m/s), path speed factor |dp_i/dgamma|    [0, 20], [0, 5]
obst    x_b, y_b                      tracked obstacle position, body frame (m)               +-1000
(xK)    vx_b, vy_b                    its velocity relative to own, body frame (m/s)          +-20
        R_ob                          its radius (m)                                          [0, 100]
        DCPA, TCPA                    closest approach (m) and time to it (s, < 0 = past)     [0, 2000], +-600
        present                       1 if the slot holds a track, else 0 (all zeros)         {0, 1}
mate    x_b, y_b                      teammate position from its broadcast, body frame (m)    +-1000
(xM)    vx_b, vy_b                    its velocity relative to own, body frame (m/s)          +-20
        gamma_j - gamma_i             its path-parameter lead (m)                             +-1000
        present                       1 if the slot holds a teammate, else 0                  {0, 1}
static  range_k, k = 0..S-1           free range along bearing 2 pi k / S counter-clockwise   [0, sector_range]
                                      from the bow to the nearest static polygon (m)
======  ===========================  =====================================================  =====

Obstacles and teammates are sorted nearest first; empty slots are zeros with ``present = 0``.
Every value is clipped to its range so the observation always lies in the Box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from marine_cas_env.core.geometry import cpa, ray_segment_ranges

FloatArray = NDArray[np.float64]

OWN_FIELDS = (
    ("u", "surge speed", "m/s", -10.0, 10.0),
    ("v", "sway speed (+ port)", "m/s", -10.0, 10.0),
    ("r", "yaw rate (+ counter-clockwise)", "rad/s", -2.0, 2.0),
    ("a_u_prev", "previous surge action", "1", -1.0, 1.0),
    ("a_r_prev", "previous yaw-rate action", "1", -1.0, 1.0),
    ("u_max", "own surge-speed limit", "m/s", 0.0, 20.0),
    ("r_max", "own yaw-rate limit", "rad/s", 0.0, 5.0),
    ("radius", "own collision radius", "m", 0.0, 50.0),
    ("cross_track", "cross-track error to own path (+ port)", "m", -200.0, 200.0),
    ("sin_heading_error", "sin(heading - path heading)", "1", -1.0, 1.0),
    ("cos_heading_error", "cos(heading - path heading)", "1", -1.0, 1.0),
    ("curvature", "path curvature at gamma (+ left)", "1/m", -1.0, 1.0),
    ("curvature_ahead", "path curvature 20 m ahead", "1/m", -1.0, 1.0),
    ("remaining", "remaining path length L - gamma", "m", 0.0, 5000.0),
    ("progress", "gamma / L", "1", -0.5, 1.5),
    ("coordination_error", "sum over received broadcasts of (gamma_i - gamma_j)", "m", -1000.0, 1000.0),
    ("mission_speed", "team speed along the path v_L", "m/s", 0.0, 20.0),
    ("speed_factor", "h_i = |dp_i/dgamma| at gamma", "1", 0.0, 5.0),
)
OBSTACLE_FIELDS = (
    ("x_b", "tracked obstacle position, body x (bow)", "m", -1000.0, 1000.0),
    ("y_b", "tracked obstacle position, body y (port)", "m", -1000.0, 1000.0),
    ("vx_b", "obstacle velocity relative to own, body x", "m/s", -20.0, 20.0),
    ("vy_b", "obstacle velocity relative to own, body y", "m/s", -20.0, 20.0),
    ("radius", "obstacle radius", "m", 0.0, 100.0),
    ("dcpa", "distance at closest point of approach", "m", 0.0, 2000.0),
    ("tcpa", "time to closest point of approach (< 0: passed)", "s", -600.0, 600.0),
    ("present", "1 if the slot holds a track", "1", 0.0, 1.0),
)
TEAMMATE_FIELDS = (
    ("x_b", "teammate position from its broadcast, body x", "m", -1000.0, 1000.0),
    ("y_b", "teammate position from its broadcast, body y", "m", -1000.0, 1000.0),
    ("vx_b", "teammate velocity relative to own, body x", "m/s", -20.0, 20.0),
    ("vy_b", "teammate velocity relative to own, body y", "m/s", -20.0, 20.0),
    ("gamma_lead", "gamma_j - gamma_i", "m", -1000.0, 1000.0),
    ("present", "1 if the slot holds a teammate", "1", 0.0, 1.0),
)
CURVATURE_LOOKAHEAD = 20.0


@dataclass(frozen=True)
class ObservationRow:
    """One documented entry of the observation vector."""

    index: int
    name: str
    meaning: str
    unit: str
    low: float
    high: float


class ObservationLayout:
    """Index layout, bounds and documentation of the observation vector for a config."""

    def __init__(
        self, n_obstacle_slots: int, n_teammate_slots: int, n_sectors: int, sector_range: float
    ) -> None:
        self.k = n_obstacle_slots
        self.m = n_teammate_slots
        self.s = n_sectors
        rows: list[ObservationRow] = []

        def add(prefix: str, table: tuple[tuple[str, str, str, float, float], ...]) -> None:
            for name, meaning, unit, lo, hi in table:
                rows.append(ObservationRow(len(rows), prefix + name, meaning, unit, lo, hi))

        add("own.", OWN_FIELDS)
        self.own = slice(0, len(rows))
        start = len(rows)
        for k in range(self.k):
            add(f"obstacle[{k}].", OBSTACLE_FIELDS)
        self.obstacles = slice(start, len(rows))
        start = len(rows)
        for k in range(self.m):
            add(f"teammate[{k}].", TEAMMATE_FIELDS)
        self.teammates = slice(start, len(rows))
        start = len(rows)
        for k in range(self.s):
            bearing = 360.0 * k / max(self.s, 1)
            rows.append(
                ObservationRow(
                    len(rows),
                    f"sector[{k}]",
                    f"free range at {bearing:.1f} deg CCW from the bow",
                    "m",
                    0.0,
                    sector_range,
                )
            )
        self.sectors = slice(start, len(rows))
        self.rows = tuple(rows)
        self.size = len(rows)
        self.low = np.array([r.low for r in rows], dtype=np.float32)
        self.high = np.array([r.high for r in rows], dtype=np.float32)
        angles = 2.0 * math.pi * np.arange(self.s) / max(self.s, 1)
        self.sector_angles = angles
        self.sector_range = sector_range

    def space(self) -> spaces.Box:
        """The observation Box (float32)."""
        return spaces.Box(low=self.low, high=self.high, dtype=np.float32)

    def index(self, name: str) -> int:
        """Index of a named entry, e.g. ``"own.cross_track"`` or ``"obstacle[0].dcpa"``."""
        for row in self.rows:
            if row.name == name:
                return row.index
        raise KeyError(f"no observation entry named {name!r}")

    def table(self) -> str:
        """The layout as a Markdown table (index, name, meaning, unit, low, high)."""
        lines = ["| index | name | meaning | unit | low | high |", "|---|---|---|---|---|---|"]
        lines += [
            f"| {r.index} | `{r.name}` | {r.meaning} | {r.unit} | {r.low:g} | {r.high:g} |" for r in self.rows
        ]
        return "\n".join(lines)


def _nearest_block(
    own_xy: FloatArray,
    own_heading: FloatArray,
    own_velocity: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    present: NDArray[np.bool_],
    k: int,
) -> tuple[NDArray[np.intp], FloatArray, FloatArray, NDArray[np.bool_]]:
    """Nearest ``k`` padded entries per craft, in body-frame relative coordinates.

    ``own_*`` (N, 2) / (N,); ``positions``/``velocities`` (N, T, 2) world frame; ``present`` (N, T).
    Returns the chosen indices (N, k'), relative positions and velocities (N, k', 2) in the body
    frame, and their presence (N, k'), with k' = min(k, T).
    """
    rel_p = positions - own_xy[:, None, :]
    rel_v = velocities - own_velocity[:, None, :]
    d2 = np.where(present, rel_p[..., 0] ** 2 + rel_p[..., 1] ** 2, np.inf)
    order = np.argsort(d2, axis=1, kind="stable")[:, :k]
    rows = np.arange(own_xy.shape[0])[:, None]
    rel_p = rel_p[rows, order]
    rel_v = rel_v[rows, order]
    mask = present[rows, order]
    c = np.cos(own_heading)[:, None, None]
    s = np.sin(own_heading)[:, None, None]
    rot = np.concatenate([rel_p, rel_v], axis=-1)  # (N, k, 4): px, py, vx, vy
    body = np.empty_like(rot)
    body[..., 0::2] = c * rot[..., 0::2] + s * rot[..., 1::2]
    body[..., 1::2] = -s * rot[..., 0::2] + c * rot[..., 1::2]
    body_p = body[..., 0:2]
    body_v = body[..., 2:4]
    return order, body_p, body_v, mask


def obstacle_block(
    own_xy: FloatArray,
    own_heading: FloatArray,
    own_velocity: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    radii: FloatArray,
    present: NDArray[np.bool_],
    k: int,
) -> FloatArray:
    """(N, k, 8) obstacle slots for all craft: nearest ``k`` tracked obstacles of each.

    ``positions``/``velocities`` (N, T, 2) world frame, ``radii`` (N, T), ``present`` (N, T)
    mark the padded entries that hold a track. DCPA/TCPA by :func:`~marine_cas_env.core.geometry.cpa`
    (frame-invariant, computed in the body frame).
    """
    n = own_xy.shape[0]
    out = np.zeros((n, k, len(OBSTACLE_FIELDS)))
    if k == 0 or positions.shape[1] == 0:
        return out
    order, body_p, body_v, mask = _nearest_block(
        own_xy, own_heading, own_velocity, positions, velocities, present, k
    )
    tcpa, dcpa = cpa(body_p, body_v)
    kk = order.shape[1]
    m = mask.astype(float)
    out[:, :kk, 0:2] = body_p * m[..., None]
    out[:, :kk, 2:4] = body_v * m[..., None]
    out[:, :kk, 4] = radii[np.arange(n)[:, None], order] * m
    out[:, :kk, 5] = dcpa * m
    out[:, :kk, 6] = tcpa * m
    out[:, :kk, 7] = m
    return out


def teammate_block(
    own_xy: FloatArray,
    own_heading: FloatArray,
    own_velocity: FloatArray,
    own_gamma: FloatArray,
    positions: FloatArray,
    velocities: FloatArray,
    gammas: FloatArray,
    present: NDArray[np.bool_],
    m: int,
) -> FloatArray:
    """(N, m, 6) teammate slots for all craft from their received broadcasts (nearest first).

    ``positions``/``velocities`` (N, T, 2), ``gammas`` (N, T), ``present`` (N, T).
    """
    n = own_xy.shape[0]
    out = np.zeros((n, m, len(TEAMMATE_FIELDS)))
    if m == 0 or positions.shape[1] == 0:
        return out
    order, body_p, body_v, mask = _nearest_block(
        own_xy, own_heading, own_velocity, positions, velocities, present, m
    )
    kk = order.shape[1]
    w = mask.astype(float)
    out[:, :kk, 0:2] = body_p * w[..., None]
    out[:, :kk, 2:4] = body_v * w[..., None]
    out[:, :kk, 4] = (gammas[np.arange(n)[:, None], order] - own_gamma[:, None]) * w
    out[:, :kk, 5] = w
    return out


def sector_ranges(
    xy: FloatArray,
    headings: FloatArray,
    angles: FloatArray,
    seg_a: FloatArray,
    seg_b: FloatArray,
    max_range: float,
) -> FloatArray:
    """(N, S) free range along each sector ray, for all craft at once (m)."""
    if angles.shape[0] == 0:
        return np.zeros((xy.shape[0], 0))
    bearings = headings[:, None] + angles[None, :]
    directions = np.stack([np.cos(bearings), np.sin(bearings)], axis=-1)
    return ray_segment_ranges(xy, directions, seg_a, seg_b, max_range)


def default_layout() -> ObservationLayout:
    """The layout of an env built with the default config."""
    from marine_cas_env.env.config import EnvConfig

    c = EnvConfig()
    return ObservationLayout(c.n_obstacle_slots, c.n_teammate_slots, c.n_sectors, c.sector_range)


if __name__ == "__main__":  # README's observation table: python -m marine_cas_env.env.observation
    print(default_layout().table())
