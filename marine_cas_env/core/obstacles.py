"""Static polygon obstacles and non-cooperative dynamic obstacles on piecewise (v, omega) legs.

Dynamic obstacles move by the paper's kinematic model (1):
``x_dot = v cos(theta), y_dot = v sin(theta), theta_dot = omega`` with piecewise-constant
(v, omega). Over a leg the motion integrates exactly: for ``omega != 0``
``x(t) = x0 + (v / omega) (sin(theta0 + omega t) - sin(theta0))``,
``y(t) = y0 - (v / omega) (cos(theta0 + omega t) - cos(theta0))``; for ``omega = 0`` a line.
They do not react to the team.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import polygon_area, polygon_simplicity_problem, wrap_angle

FloatArray = NDArray[np.float64]


class StaticObstacle:
    """A static polygon (island, pier, buoy), possibly non-convex, vertices in order.

    Attributes:
        obstacle_id: id reported by the radar.
        vertices: (V, 2) polygon vertices (m), stored counter-clockwise.
        centroid: vertex mean (m), used for range pre-filtering.
        bounding_radius: largest vertex distance from ``centroid`` (m).
    """

    def __init__(self, obstacle_id: int, vertices: ArrayLike) -> None:
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(
                f"static obstacle {obstacle_id}: vertices must have shape (V>=3, 2), got {v.shape}"
            )
        if not np.all(np.isfinite(v)):
            raise ValueError(f"static obstacle {obstacle_id}: vertices contain NaN or inf")
        problem = polygon_simplicity_problem(v)
        if problem is not None:
            raise ValueError(f"static obstacle {obstacle_id}: polygon is not simple: {problem}")
        area = polygon_area(v)
        if abs(area) < 1e-9:
            raise ValueError(f"static obstacle {obstacle_id}: polygon has zero area")
        if area < 0.0:
            v = v[::-1].copy()
        self.obstacle_id = obstacle_id
        self.vertices: FloatArray = v
        self.vertices.setflags(write=False)
        self.centroid: FloatArray = v.mean(axis=0)
        self.bounding_radius = float(np.max(np.linalg.norm(v - self.centroid, axis=1)))

    def edges(self) -> tuple[FloatArray, FloatArray]:
        """Edge start and end points, each (V, 2)."""
        return self.vertices, np.roll(self.vertices, -1, axis=0)


@dataclass(frozen=True)
class ObstacleLeg:
    """One leg of a dynamic obstacle's motion: constant speed and turn rate for a duration.

    Attributes:
        duration: leg length in time (s); ``math.inf`` for the last leg.
        speed: speed over ground v (m/s), >= 0.
        turn_rate: omega (rad/s), counter-clockwise positive.
    """

    duration: float
    speed: float
    turn_rate: float = 0.0

    def __post_init__(self) -> None:
        if not (self.duration > 0.0):
            raise ValueError(f"ObstacleLeg.duration must be > 0 s, got {self.duration!r}")
        if not (math.isfinite(self.speed) and self.speed >= 0.0):
            raise ValueError(f"ObstacleLeg.speed must be a finite number >= 0 m/s, got {self.speed!r}")
        if not math.isfinite(self.turn_rate):
            raise ValueError(f"ObstacleLeg.turn_rate must be finite (rad/s), got {self.turn_rate!r}")


class DynamicObstacleFleet:
    """All dynamic obstacles of a world, propagated exactly and in batch.

    Each obstacle i starts at ``(x0_i, y0_i, theta0_i)`` at t = 0 and follows its legs; after
    the last leg it keeps the last leg's (v, omega). :meth:`states_at` evaluates the exact
    pose at any times, batched over obstacles.
    """

    def __init__(
        self,
        initial_poses: ArrayLike,
        radii: ArrayLike,
        legs: Sequence[Sequence[ObstacleLeg]],
    ) -> None:
        poses = np.asarray(initial_poses, dtype=float).reshape(-1, 3)
        self.count = poses.shape[0]
        self.radii: FloatArray = np.asarray(radii, dtype=float).reshape(self.count)
        if len(legs) != self.count:
            raise ValueError(f"got {len(legs)} leg lists for {self.count} dynamic obstacles")
        if np.any(self.radii <= 0.0):
            raise ValueError("dynamic obstacle radii must be > 0 m")
        max_legs = max((len(leg_list) for leg_list in legs), default=1)
        # Per obstacle and leg: start time, start pose, speed, turn rate. Padded legs repeat the last one.
        self._t_start = np.full((self.count, max_legs), np.inf)
        self._pose_start = np.zeros((self.count, max_legs, 3))
        self._speed = np.zeros((self.count, max_legs))
        self._omega = np.zeros((self.count, max_legs))
        for i, leg_list in enumerate(legs):
            if len(leg_list) == 0:
                raise ValueError(f"dynamic obstacle {i} needs at least one leg")
            pose = poses[i].copy()
            t = 0.0
            for k, leg in enumerate(leg_list):
                self._t_start[i, k] = t
                self._pose_start[i, k] = pose
                self._speed[i, k] = leg.speed
                self._omega[i, k] = leg.turn_rate
                if math.isfinite(leg.duration) and k < len(leg_list) - 1:
                    pose = self._advance(pose, leg.speed, leg.turn_rate, leg.duration)
                    t += leg.duration
                else:
                    break

    @staticmethod
    def _advance(pose: FloatArray, v: float, omega: float, tau: float) -> FloatArray:
        x, y, th = pose
        if abs(omega) < 1e-12:
            return np.array([x + v * tau * math.cos(th), y + v * tau * math.sin(th), th])
        th1 = th + omega * tau
        return np.array(
            [
                x + (v / omega) * (math.sin(th1) - math.sin(th)),
                y - (v / omega) * (math.cos(th1) - math.cos(th)),
                float(wrap_angle(th1)),
            ]
        )

    def states_at(self, times: ArrayLike) -> FloatArray:
        """Exact states at the given times.

        ``times`` (K,) in s; returns (K, D, 5) with columns [x, y, theta, v, omega].
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if self.count == 0:
            return np.zeros((t.shape[0], 0, 5))
        return fleet_states(self._t_start, self._pose_start, self._speed, self._omega, t[:, None])


def fleet_states(
    t_start: FloatArray, pose_start: FloatArray, speed: FloatArray, omega: FloatArray, t: FloatArray
) -> FloatArray:
    """Exact obstacle states from leg tables, the kernel of :meth:`DynamicObstacleFleet.states_at`.

    Args:
        t_start: (D, L) leg start times (s; ``inf`` for padding legs, which never start).
        pose_start: (D, L, 3) pose [x, y, theta] at each leg's start.
        speed, omega: (D, L) each leg's v (m/s) and omega (rad/s).
        t: (K, D) evaluation time of each obstacle, or (K, 1) one time for all (s).

    Returns:
        (K, D, 5) states [x, y, theta, v, omega]: on the active leg (the last one started),
        ``theta = theta0 + omega tau`` and the exact arc (or line for ``|omega| < 1e-12``) of
        the module docstring, with ``tau = t - t_start``. Every operation is elementwise, so an
        obstacle's state does not depend on which other obstacles share the call (the batched
        world step stacks the fleets of many worlds here).
    """
    count = t_start.shape[0]
    k = t.shape[0]
    if t_start.shape[1] == 1:
        # One leg each (the common case): the active leg is leg 0 at every time; the same
        # values as the gathers below, as (1, D) rows that broadcast against the times.
        t0 = t_start[None, :, 0]
        pose0 = pose_start[None, :, 0]  # (1, D, 3)
        v = speed[None, :, 0]
        w = omega[None, :, 0]
    else:
        # Index of the active leg: last leg whose start time <= t.
        active = (t_start[None, :, :] <= t[:, :, None]).sum(axis=2) - 1  # (K, D)
        active = np.maximum(active, 0)
        d_idx = np.arange(count)[None, :]
        t0 = t_start[d_idx, active]
        pose0 = pose_start[d_idx, active]  # (K, D, 3)
        v = speed[d_idx, active]
        w = omega[d_idx, active]
    tau = t - t0
    th0 = pose0[..., 2]
    th1 = th0 + w * tau
    straight = np.abs(w) < 1e-12
    safe_w = np.where(straight, 1.0, w)
    dx_turn = (v / safe_w) * (np.sin(th1) - np.sin(th0))
    dy_turn = -(v / safe_w) * (np.cos(th1) - np.cos(th0))
    dx = np.where(straight, v * tau * np.cos(th0), dx_turn)
    dy = np.where(straight, v * tau * np.sin(th0), dy_turn)
    out = np.empty((k, count, 5))
    out[..., 0] = pose0[..., 0] + dx
    out[..., 1] = pose0[..., 1] + dy
    out[..., 2] = wrap_angle(th1)
    out[..., 3] = v
    out[..., 4] = w
    return out
