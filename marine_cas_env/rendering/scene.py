"""What the renderer reads from the env: the fixed geometry of an episode and each frame's snapshot.

:class:`Scene` is built once per episode (paths, polygons, sizes, colours, the view bounds
that keep videos from jumping, the size of the true-scale inset). :class:`Frame` is what moves,
taken once per draw and shared by the main view and the inset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.rendering.style import agent_colour

FloatArray = NDArray[np.float64]


@dataclass
class Scene:
    """What stays fixed over an episode: geometry, colours, view bounds."""

    world: Any
    agents: tuple[str, ...]
    colours: tuple[str, ...]
    lengths: FloatArray
    beams: FloatArray
    radii: FloatArray
    nominal: FloatArray
    formation: tuple[FloatArray, ...]
    polygons: tuple[FloatArray, ...]
    obstacle_radii: FloatArray
    sensor_range: float
    bounds: tuple[float, float, float, float]
    inset_half: float
    scenario: str

    @classmethod
    def from_env(cls, env: Any) -> Scene:
        world = env.world
        n = world.n
        params = world.vessel_params
        lengths = np.array([p.length for p in params], dtype=float)
        beams = np.array([p.beam for p in params], dtype=float)
        radii = np.asarray(world.radii, dtype=float)
        nominal_path = env.nominal_path
        spacing = max(nominal_path.length / 600.0, 0.5)
        nominal, _ = nominal_path.resampled(spacing)
        formation = tuple(p.resampled(max(p.length / 600.0, 0.5))[0] for p in env.vessel_paths)
        polygons = tuple(np.asarray(o.vertices, dtype=float) for o in world.static_obstacles)
        trail = world.trail
        start = trail[0] if trail.shape[0] else world.eta[:, :2]
        core = [nominal, *formation, *polygons, start]
        pts = np.concatenate([np.asarray(c, dtype=float).reshape(-1, 2) for c in core])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        sensor_range = float(getattr(getattr(world.radar, "params", None), "max_range", 0.0) or 0.0)
        fleet = world.fleet
        obstacle_radii = np.asarray(fleet.radii, dtype=float).reshape(-1)
        if fleet.count:
            # Obstacle start positions widen the frame, but only those reasonably near the mission.
            reach = max(sensor_range, 0.5 * float(np.max(hi - lo)), 50.0)
            o0 = fleet.states_at([0.0])[0][:, :2]
            near = np.all((o0 >= lo - reach) & (o0 <= hi + reach), axis=1)
            if near.any():
                o0 = o0[near]
                r = obstacle_radii[near][:, None]
                lo = np.minimum(lo, (o0 - r).min(axis=0))
                hi = np.maximum(hi, (o0 + r).max(axis=0))
        extent = float(np.max(hi - lo))
        margin = max(0.05 * extent, 15.0)
        lo = lo - margin
        hi = hi + margin
        centre = start.mean(axis=0)
        spread = float(np.max(np.linalg.norm(start - centre, axis=1))) if n > 1 else 0.0
        inset_half = max(30.0, 1.3 * spread + 4.0 * float(radii.max()), 6.0 * float(lengths.max()))
        return cls(
            world=world,
            agents=tuple(env.possible_agents),
            colours=tuple(agent_colour(i) for i in range(n)),
            lengths=lengths,
            beams=beams,
            radii=radii,
            nominal=nominal,
            formation=formation,
            polygons=polygons,
            obstacle_radii=obstacle_radii,
            sensor_range=sensor_range,
            bounds=(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])),
            inset_half=inset_half,
            scenario=str(getattr(env.scenario, "name", "scenario")),
        )

    def content_points(self, horizon: float, samples: int = 60) -> FloatArray:
        """Points of everything that will be drawn over the episode (for placing the inset)."""
        parts = [self.nominal, *self.formation, *self.polygons]
        fleet = self.world.fleet
        if fleet.count:
            times = np.linspace(0.0, max(horizon, 0.0), samples)
            parts.append(fleet.states_at(times)[:, :, :2].reshape(-1, 2))
        return np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in parts])


@dataclass
class Frame:
    """A snapshot of what moves, taken once per draw and shared by the main view and the inset."""

    time: float
    eta: FloatArray
    active: NDArray[np.bool_]
    trail: FloatArray
    obstacles: FloatArray
    track_pos: FloatArray
    track_vel: FloatArray
    track_cov: FloatArray
    track_owner: NDArray[np.intp]
    overlays: list[tuple[int, Any]]
    collisions: FloatArray
