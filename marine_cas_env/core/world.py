"""The world: craft, obstacles, radar and communication, advanced one decision step at a time.

One :meth:`World.step` takes the surge-speed and yaw-rate references of every craft, holds them
for the decision period ``dt`` and integrates the dynamics over ``substeps`` fixed sub-steps of
``dt / substeps``. The dynamic obstacles are evaluated exactly at the same sub-step times, and
collisions are tested exactly (circle-circle, circle-polygon) at every sub-step sample.

Collision rules: craft i and obstacle k collide when their disks meet,
``|p_i - p_k| <= R_vh,i + R_ob,k``; two craft when ``|p_i - p_j| <= R_i + R_j``; a craft and a
static polygon when the disk meets the polygon (edge or corner). Clearance is the
surface-to-surface distance (m): centre distance minus the radii, or polygon distance minus
the craft radius; a clearance <= 0 is a collision.

Between samples a craft moves at most ``u_max * dt / substeps`` (0.3 m by default), less than
its radius, so it cannot cross a polygon edge undetected; the initial poses are checked with the
full containment test.

The world knows nothing of rewards, observations or policies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.comms import Broadcast, CommGraph
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.dynamics import Dynamics, make_dynamics
from marine_cas_env.core.geometry import point_segment_distance, polygon_distance
from marine_cas_env.core.obstacles import DynamicObstacleFleet, StaticObstacle
from marine_cas_env.core.sensor import Radar, static_in_range
from marine_cas_env.core.vessel import VesselParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class StepReport:
    """What happened during one decision step.

    Attributes:
        collided_obstacle: (N,) craft that touched a dynamic obstacle this step.
        collided_static: (N,) craft that touched a static polygon this step.
        collided_vessel: (N,) craft that touched another craft this step.
        clearance_obstacle: (N,) minimum clearance to any dynamic obstacle over the step (m; inf if none).
        clearance_static: (N,) minimum clearance to any static polygon over the step (m; inf if none).
        clearance_vessel: (N,) minimum clearance to any other active craft over the step (m; inf if none).
        distance_travelled: (N,) path length sailed during the step (m).
        nearest_obstacle: (N,) index of the dynamic obstacle nearest to each craft over the
            step (the one that gives ``clearance_obstacle``; -1 if none).
        nearest_static: (N,) index of the static polygon nearest to each craft over the step
            (-1 if none within reach this step).
        nearest_vessel: (N,) index of the other craft nearest to each craft over the step (-1
            if none). With the ``collided_*`` flags these name what a craft hit.
    """

    collided_obstacle: BoolArray
    collided_static: BoolArray
    collided_vessel: BoolArray
    clearance_obstacle: FloatArray
    clearance_static: FloatArray
    clearance_vessel: FloatArray
    distance_travelled: FloatArray
    nearest_obstacle: NDArray[np.int64] | None = None
    nearest_static: NDArray[np.int64] | None = None
    nearest_vessel: NDArray[np.int64] | None = None

    @property
    def collided(self) -> BoolArray:
        """(N,) craft that collided with anything this step."""
        return self.collided_obstacle | self.collided_static | self.collided_vessel


class World:
    """Craft, obstacles, radar and communication graph of one scenario.

    Args:
        vessel_params: parameters of each craft (heterogeneous teams allowed).
        static_obstacles: polygons.
        dynamic_obstacles: the fleet of non-cooperative moving obstacles.
        radar: the radar model shared by all craft.
        comms: the communication graph.
        dt: decision period (s).
        substeps: number of integration sub-steps per decision step.
    """

    def __init__(
        self,
        vessel_params: Sequence[VesselParams],
        static_obstacles: Sequence[StaticObstacle],
        dynamic_obstacles: DynamicObstacleFleet,
        radar: Radar,
        comms: CommGraph,
        dt: float = 1.0,
        substeps: int = 10,
    ) -> None:
        if not (dt > 0.0):
            raise ValueError(f"World.dt must be > 0 s, got {dt!r}")
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"World.substeps must be an integer >= 1, got {substeps!r}")
        self.vessel_params = tuple(vessel_params)
        self.n = len(self.vessel_params)
        if self.n == 0:
            raise ValueError("a world needs at least one craft")
        self.static_obstacles = tuple(static_obstacles)
        self.fleet = dynamic_obstacles
        self.radar = radar
        self.comms = comms
        self.dt = float(dt)
        self.substeps = substeps
        self.radii = np.array([p.radius for p in self.vessel_params])
        self.max_speed = np.array([p.max_speed for p in self.vessel_params])
        self.max_yaw_rate = np.array([p.max_yaw_rate for p in self.vessel_params])
        groups: dict[str, list[int]] = {}
        for i, p in enumerate(self.vessel_params):
            groups.setdefault(p.dynamics, []).append(i)
        self._groups: list[tuple[NDArray[np.intp], Dynamics]] = [
            (np.array(idx), make_dynamics(name, [self.vessel_params[i] for i in idx]))
            for name, idx in sorted(groups.items())
        ]
        # Static geometry, concatenated edges with their owner index.
        if self.static_obstacles:
            starts, ends = zip(*(o.edges() for o in self.static_obstacles), strict=True)
            self._edge_a = np.concatenate(starts)
            self._edge_b = np.concatenate(ends)
            self._edge_owner = np.concatenate(
                [np.full(len(o.vertices), k) for k, o in enumerate(self.static_obstacles)]
            )
            self._static_centroids = np.array([o.centroid for o in self.static_obstacles])
            self._static_radii = np.array([o.bounding_radius for o in self.static_obstacles])
        else:
            self._edge_a = self._edge_b = np.zeros((0, 2))
            self._edge_owner = np.zeros(0, dtype=int)
            self._static_centroids = np.zeros((0, 2))
            self._static_radii = np.zeros(0)
        self.time = 0.0
        self.eta = np.zeros((self.n, 3))
        self.nu = np.zeros((self.n, 3))
        self._internal: list[FloatArray] = []
        self.active = np.ones(self.n, dtype=bool)
        self.static_seen = np.zeros((self.n, len(self.static_obstacles)), dtype=bool)
        self._trail: list[FloatArray] = []
        self._obstacle_memo: tuple[DynamicObstacleFleet, float, FloatArray] | None = None

    # ------------------------------------------------------------------ state
    def reset(self, eta: FloatArray, nu: FloatArray) -> None:
        """Place the craft at poses ``eta`` (N, 3) [x, y, psi] with body velocities ``nu`` (N, 3).

        Raises:
            ValueError: a craft starts in contact with an obstacle or another craft.
        """
        eta = np.asarray(eta, dtype=float).reshape(self.n, 3)
        nu = np.asarray(nu, dtype=float).reshape(self.n, 3)
        self.time = 0.0
        self.eta = eta.copy()
        self.nu = nu.copy()
        self._internal = [dyn.initial_internal(self.nu[idx]) for idx, dyn in self._groups]
        self.active = np.ones(self.n, dtype=bool)
        self.static_seen = np.zeros((self.n, len(self.static_obstacles)), dtype=bool)
        self.radar.reset()
        self.comms.reset()
        xy = self.eta[:, :2]
        for k, obstacle in enumerate(self.static_obstacles):
            bad = polygon_distance(xy, obstacle.vertices) <= self.radii
            if np.any(bad):
                raise ValueError(
                    f"craft {int(np.flatnonzero(bad)[0])} starts in contact with static obstacle {k}"
                )
        obstacles = self.obstacle_states()
        if obstacles.shape[0]:
            gap = (
                np.linalg.norm(xy[:, None] - obstacles[None, :, :2], axis=2)
                - self.radii[:, None]
                - self.fleet.radii
            )
            if np.any(gap <= 0.0):
                i, k = np.argwhere(gap <= 0.0)[0]
                raise ValueError(f"craft {int(i)} starts in contact with dynamic obstacle {int(k)}")
        if self.n > 1:
            gap = (
                np.linalg.norm(xy[:, None] - xy[None, :], axis=2) - self.radii[:, None] - self.radii[None, :]
            )
            np.fill_diagonal(gap, np.inf)
            if np.any(gap <= 0.0):
                i, j = np.argwhere(gap <= 0.0)[0]
                raise ValueError(f"craft {int(i)} and {int(j)} start in contact")
        self._trail = [xy.copy()]

    @property
    def trail(self) -> FloatArray:
        """(T + 1, N, 2) craft positions at every decision step since reset (m)."""
        return np.stack(self._trail) if self._trail else np.zeros((0, self.n, 2))

    def obstacle_states(self, time: float | None = None) -> FloatArray:
        """True dynamic-obstacle states (D, 5) [x, y, theta, v, omega] at ``time`` (default now).

        The states are a pure function of the time; the last ones are kept, so the several
        readers of one step (radar, metrics) share one evaluation. Each call returns a copy.
        """
        t = self.time if time is None else time
        memo = self._obstacle_memo
        if memo is not None and memo[0] is self.fleet and memo[1] == t:
            return memo[2].copy()
        states = self.fleet.states_at([t])[0]
        self._obstacle_memo = (self.fleet, t, states)
        return states.copy()

    def velocities(self) -> FloatArray:
        """(N, 2) world-frame velocities of the craft (m/s)."""
        c, s = np.cos(self.eta[:, 2]), np.sin(self.eta[:, 2])
        u, v = self.nu[:, 0], self.nu[:, 1]
        out = np.empty((self.n, 2))
        out[:, 0] = u * c - v * s
        out[:, 1] = u * s + v * c
        return out

    def deactivate(self, mask: BoolArray) -> None:
        """Remove craft from the simulation (they stop and no longer collide)."""
        self.active &= ~np.asarray(mask, dtype=bool)

    # ------------------------------------------------------------------ step
    def step(self, u_ref: FloatArray, r_ref: FloatArray) -> StepReport:
        """Advance one decision step with references held constant.

        Args:
            u_ref: (N,) surge-speed references (m/s), saturated to [0, u_max].
            r_ref: (N,) yaw-rate references (rad/s), saturated to [-r_max, r_max].
        """
        # Saturation (np.minimum/maximum: np.clip's values, without its call overhead).
        u_ref = np.minimum(np.maximum(u_ref, 0.0), self.max_speed)
        r_ref = np.minimum(np.maximum(r_ref, -self.max_yaw_rate), self.max_yaw_rate)
        h = self.dt / self.substeps
        samples = np.empty((self.substeps + 1, self.n, 2))
        frozen = ~self.active
        start = self.eta.copy()
        for g, (idx, dyn) in enumerate(self._groups):
            eta, nu, internal, group_samples = dyn.advance(
                self.eta[idx], self.nu[idx], self._internal[g], u_ref[idx], r_ref[idx], h, self.substeps
            )
            self.eta[idx] = eta
            self.nu[idx] = nu
            self._internal[g] = internal
            samples[:, idx] = group_samples
        if frozen.any():
            self.eta[frozen] = start[frozen]
            self.nu[frozen] = 0.0
            samples[:, frozen] = start[frozen, :2]
        t0 = self.time
        self.time = t0 + self.dt
        times = t0 + h * np.arange(self.substeps + 1)
        report = self._collisions(samples, times)
        self._trail.append(samples[-1].copy())
        return report

    def _collisions(self, samples: FloatArray, times: FloatArray) -> StepReport:
        """Exact clearances over the sub-step samples ``samples`` (K, N, 2) at ``times`` (K,)."""
        n = self.n
        active = self.active
        steps = np.diff(samples, axis=0)
        travelled = np.sqrt(steps[..., 0] ** 2 + steps[..., 1] ** 2).sum(axis=0)
        inf = np.full(n, np.inf)
        none = np.full(n, -1, dtype=np.int64)
        near_obs = near_sta = near_ves = none
        # Dynamic obstacles: min over time of the centre distance, then subtract the radii.
        clearance_obs = inf
        if self.fleet.count:
            obs = self.fleet.states_at(times)
            dx = samples[:, :, None, 0] - obs[:, None, :, 0]  # (K, N, D)
            dy = samples[:, :, None, 1] - obs[:, None, :, 1]
            dmin = np.sqrt((dx * dx + dy * dy).min(axis=0))  # (N, D)
            surface = dmin - self.fleet.radii[None, :]
            near_obs = surface.argmin(axis=1).astype(np.int64)
            clearance_obs = surface.min(axis=1) - self.radii
        # Other craft.
        clearance_ves = inf
        if n > 1:
            dx = samples[:, :, None, 0] - samples[:, None, :, 0]  # (K, N, N)
            dy = samples[:, :, None, 1] - samples[:, None, :, 1]
            gap = np.sqrt((dx * dx + dy * dy).min(axis=0)) - self.radii[:, None] - self.radii[None, :]
            pair_ok = active[:, None] & active[None, :]
            np.fill_diagonal(pair_ok, False)
            gap = np.where(pair_ok, gap, np.inf)
            clearance_ves = gap.min(axis=1)
            near_ves = np.where(np.isfinite(clearance_ves), gap.argmin(axis=1), -1).astype(np.int64)
        # Static polygons: only edges of polygons that can be reached this step.
        clearance_sta = inf
        if self._edge_a.shape[0]:
            reach = self.max_speed * self.dt + self.radii + 1.0
            cx = samples[0, :, None, 0] - self._static_centroids[None, :, 0]
            cy = samples[0, :, None, 1] - self._static_centroids[None, :, 1]
            near = np.sqrt(cx * cx + cy * cy) - self._static_radii[None] <= reach[:, None]  # (N, S)
            if near.any():
                edge_mask = near[:, self._edge_owner]  # (N, E)
                d = point_segment_distance(
                    samples[:, :, None, :], self._edge_a[None, None], self._edge_b[None, None]
                )
                d = np.where(edge_mask[None], d, np.inf).min(axis=0)  # (N, E)
                clearance_sta = d.min(axis=1) - self.radii
                owner = self._edge_owner[d.argmin(axis=1)]
                near_sta = np.where(np.isfinite(clearance_sta), owner, -1).astype(np.int64)
        if not active.all():
            clearance_obs = np.where(active, clearance_obs, np.inf)
            clearance_sta = np.where(active, clearance_sta, np.inf)
            clearance_ves = np.where(active, clearance_ves, np.inf)
            travelled = np.where(active, travelled, 0.0)
        return StepReport(
            collided_obstacle=clearance_obs <= 0.0,
            collided_static=clearance_sta <= 0.0,
            collided_vessel=clearance_ves <= 0.0,
            clearance_obstacle=clearance_obs,
            clearance_static=clearance_sta,
            clearance_vessel=clearance_ves,
            distance_travelled=travelled,
            nearest_obstacle=near_obs,
            nearest_static=near_sta,
            nearest_vessel=near_ves,
        )

    # ------------------------------------------------------------------ sensing and comms
    def scan_radar(self, rng: np.random.Generator) -> list[list[RadarContact]]:
        """Radar fixes for every craft at the current time (empty lists between scans).

        Inactive craft get no contacts. Also marks static obstacles in range as seen.
        """
        xy = self.eta[:, :2]
        if self.static_obstacles and not self.static_seen.all():
            self.static_seen |= static_in_range(
                xy, self.static_obstacles, self.radar.params.max_range, known=self.static_seen
            )
        obstacles = self.obstacle_states()
        contacts = self.radar.scan(self.time, xy, obstacles[:, :2], self.fleet.radii, rng)
        return [c if self.active[i] else [] for i, c in enumerate(contacts)]

    def exchange_broadcasts(
        self, gammas: FloatArray, gamma_dots: FloatArray, rng: np.random.Generator
    ) -> None:
        """Every active craft broadcasts its coordination state; due messages are delivered."""
        messages: list[Broadcast | None] = []
        for i in range(self.n):
            if not self.active[i]:
                messages.append(None)
                continue
            messages.append(
                Broadcast(
                    sender=i,
                    time=self.time,
                    gamma=float(gammas[i]),
                    gamma_dot=float(gamma_dots[i]),
                    position=(float(self.eta[i, 0]), float(self.eta[i, 1])),
                    heading=float(self.eta[i, 2]),
                    speed=float(self.nu[i, 0]),
                )
            )
        self.comms.exchange(messages, rng)
