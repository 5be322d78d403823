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

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.comms import Broadcast, CommGraph
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.dynamics import Dynamics, make_dynamics
from marine_cas_env.core.geometry import polygon_distance
from marine_cas_env.core.obstacles import DynamicObstacleFleet, StaticObstacle
from marine_cas_env.core.radar_batch import scan_worlds
from marine_cas_env.core.sensor import Radar
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.core.world_batch import StepReport, WorldBatch

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["StepReport", "World"]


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
        self._edge_tables: tuple[NDArray[np.intp], NDArray[np.intp]] | None = None
        self._pairs: tuple[int, NDArray[np.intp], NDArray[np.intp]] | None = None
        self._trail: list[FloatArray] = []
        self._obstacle_memo: tuple[DynamicObstacleFleet, float, FloatArray] | None = None
        self._batch: WorldBatch | None = None  # this world alone, laid out on its first step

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

        The step is :class:`~marine_cas_env.core.world_batch.WorldBatch` with this world alone:
        the same code steps many worlds at once in the vector env, with the same result.

        Args:
            u_ref: (N,) surge-speed references (m/s), saturated to [0, u_max].
            r_ref: (N,) yaw-rate references (rad/s), saturated to [-r_max, r_max].
        """
        if self._batch is None:
            self._batch = WorldBatch([self])
        return self._batch.step([u_ref], [r_ref])[0]

    # ------------------------------------------------------------------ sensing and comms
    def scan_radar(self, rng: np.random.Generator) -> list[list[RadarContact]]:
        """Radar fixes for every craft at the current time (empty lists between scans).

        Inactive craft get no contacts. Also marks static obstacles in range as seen.
        """
        return scan_worlds([self], [rng])[0]

    def _static_edge_tables(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """First edge (in ``_edge_a``/``_edge_b``) and edge count of each static polygon."""
        tables = self._edge_tables
        if tables is None:
            count = np.array([len(o.vertices) for o in self.static_obstacles], dtype=np.intp)
            tables = self._edge_tables = (np.cumsum(count) - count, count)
        return tables

    def _radar_pairs(self, d: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(craft, obstacle) index of each of the ``n d`` radar pairs, rows ordered (craft, obstacle)."""
        pairs = self._pairs
        if pairs is None or pairs[0] != d:
            craft, obstacle = np.divmod(np.arange(self.n * d), d)
            pairs = self._pairs = (d, craft, obstacle)
        return pairs[1], pairs[2]

    def exchange_broadcasts(
        self, gammas: FloatArray, gamma_dots: FloatArray, rng: np.random.Generator
    ) -> None:
        """Every active craft broadcasts its coordination state; due messages are delivered."""
        t = self.time
        eta = self.eta.tolist()  # Python floats, as float() of each entry
        messages: list[Broadcast | None] = [
            Broadcast(
                sender=i,
                time=t,
                gamma=g,
                gamma_dot=g_dot,
                position=(pose[0], pose[1]),
                heading=pose[2],
                speed=speed,
            )
            if live
            else None
            for i, (live, g, g_dot, pose, speed) in enumerate(
                zip(
                    self.active.tolist(),
                    np.asarray(gammas, dtype=float).tolist(),
                    np.asarray(gamma_dots, dtype=float).tolist(),
                    eta,
                    self.nu[:, 0].tolist(),
                    strict=True,
                )
            )
        ]
        self.comms.exchange(messages, rng)
