"""Where the craft touched something, recovered from a finished episode's trail.

The world detects collisions at integration sub-steps; the trail keeps one position per
decision step. :func:`infer_collision_points` places each contact at the sampled closest
approach, for the trajectory plots and the frame renderer's red crosses.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CollisionPoint:
    """A contact recovered from the trail.

    Attributes:
        agent: the craft's agent id.
        position: its position at the closest sampled approach (m).
        time: the time of that sample (s).
        clearance: surface-to-surface clearance at that sample (m; <= 0 is contact).
        kind: ``"obstacle"``, ``"static"`` or ``"vessel"``.
    """

    agent: str
    position: FloatArray
    time: float
    clearance: float
    kind: str


def _clearances(env: Any) -> tuple[FloatArray, FloatArray, dict[str, FloatArray]]:
    """Trail (T+1, N, 2), sample times (T+1,) and per-kind clearances (T+1, N) at the samples."""
    from marine_cas_env.core.geometry import polygon_distance

    world = env.world
    trail = world.trail
    t_count, n = trail.shape[:2]
    times = np.arange(t_count) * world.dt
    radii = np.asarray(world.radii, dtype=float)
    kinds: dict[str, FloatArray] = {}
    fleet = world.fleet
    if fleet.count:
        obs = fleet.states_at(times)[:, :, :2]
        d = np.linalg.norm(trail[:, :, None, :] - obs[:, None, :, :], axis=3)
        kinds["obstacle"] = (d - radii[None, :, None] - np.asarray(fleet.radii)[None, None, :]).min(axis=2)
    if world.static_obstacles:
        flat = trail.reshape(-1, 2)
        d = np.min([polygon_distance(flat, o.vertices) for o in world.static_obstacles], axis=0)
        kinds["static"] = d.reshape(t_count, n) - radii[None, :]
    if n > 1:
        d = np.linalg.norm(trail[:, :, None, :] - trail[:, None, :, :], axis=3)
        gap = d - radii[None, :, None] - radii[None, None, :]
        idx = np.arange(n)
        gap[:, idx, idx] = np.inf
        kinds["vessel"] = gap.min(axis=2)
    return trail, times, kinds


def infer_collision_points(env: Any) -> list[CollisionPoint]:
    """Where the craft that the episode metrics report as collided touched something.

    Collisions are detected by the world at integration sub-steps; the trail holds one
    position per decision step, so the contact is placed at the sampled closest approach of
    each run of samples within half a step's travel of contact. Craft that did not collide
    (per ``env.metrics.collided``) get no point.
    """
    metrics = getattr(env, "metrics", None)
    collided = sorted(getattr(metrics, "collided", ()) or ())
    if not collided:
        return []
    world = env.world
    trail, times, kinds = _clearances(env)
    if not kinds or trail.shape[0] == 0:
        return []
    names = list(kinds)
    stacked = np.stack([kinds[k] for k in names])  # (K, T+1, N)
    clearance = stacked.min(axis=0)
    which = stacked.argmin(axis=0)
    max_obstacle_speed = 0.0
    if world.fleet.count:
        max_obstacle_speed = float(np.max(np.abs(world.fleet.states_at(times)[:, :, 3]), initial=0.0))
    out: list[CollisionPoint] = []
    for agent in collided:
        if agent not in env.possible_agents:
            continue
        i = env.possible_agents.index(agent)
        c = clearance[:, i]
        tol = 0.5 * world.dt * (float(world.max_speed[i]) + max_obstacle_speed)
        close = c <= tol
        runs: list[tuple[int, int]] = []
        k = 0
        while k < len(c):
            if close[k]:
                j = k
                while j + 1 < len(c) and close[j + 1]:
                    j += 1
                runs.append((k, j))
                k = j + 1
            else:
                k += 1
        if not runs:
            runs = [(0, len(c) - 1)]
        for a, b in runs:
            m = a + int(np.argmin(c[a : b + 1]))
            out.append(
                CollisionPoint(
                    agent=agent,
                    position=trail[m, i].copy(),
                    time=float(times[m]),
                    clearance=float(c[m]),
                    kind=names[int(which[m, i])],
                )
            )
    return out
