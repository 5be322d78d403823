"""Scenario description as plain frozen dataclasses (what a scenario file will deserialise into).

A :class:`Scenario` fully describes one mission: the nominal path, the team (parameters and
formation offsets of each craft), static and dynamic obstacles, radar and communication
settings, timing, and optional randomisation drawn at reset from the env's seeded generator.
Angles are radians here; scenario files (a later issue) use degrees in fields marked ``_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from marine_cas_env.core.comms import CommsParams
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.scenarios import limits as lim

Point = tuple[float, float]


@dataclass(frozen=True)
class PathSpec:
    """Nominal path p0(gamma): waypoints (m) joined by straight legs and circular fillets.

    Attributes:
        waypoints: at least two (x, y) points (m).
        fillet_radius: radius of the circular fillet at each interior waypoint (m); 0 = sharp.
    """

    waypoints: tuple[Point, ...]
    fillet_radius: float = 0.0


@dataclass(frozen=True)
class VesselSpec:
    """One craft of the team.

    Attributes:
        params: physical and control limits.
        along_offset: formation along-track offset m_i (m, positive ahead).
        lateral_offset: formation lateral offset d_i (m, positive to port/left of the path).
        start_gamma: path parameter of the start point on the craft's own formation path (m).
        start_speed: initial surge speed (m/s); None = the mission speed.
    """

    params: VesselParams = field(default_factory=VesselParams)
    along_offset: float = 0.0
    lateral_offset: float = 0.0
    start_gamma: float = 0.0
    start_speed: float | None = None


@dataclass(frozen=True)
class StaticObstacleSpec:
    """A static polygon obstacle (vertices in order, m); may be non-convex, must be simple."""

    vertices: tuple[Point, ...]
    name: str = ""


@dataclass(frozen=True)
class DynamicObstacleSpec:
    """A non-cooperative vessel moving on piecewise-constant (v, omega) legs.

    Attributes:
        position: initial (x, y) (m).
        heading: initial heading theta (rad, counter-clockwise from +x).
        radius: collision radius R_ob (m).
        legs: motion legs; the last leg continues forever.
        name: label for plots.
    """

    position: Point
    heading: float
    radius: float
    legs: tuple[ObstacleLeg, ...]
    name: str = ""


@dataclass(frozen=True)
class Scenario:
    """A complete mission.

    Attributes:
        name: registry name.
        description: one paragraph for humans.
        path: the nominal path p0.
        vessels: the team; agent ``asc_i`` is ``vessels[i]``.
        static_obstacles: polygons.
        dynamic_obstacles: moving obstacles.
        mission_speed: team speed along the path v_L (m/s).
        radar: radar settings.
        comms: communication settings.
        decision_period: env step length dt (s).
        substeps: integration sub-steps per env step.
        max_steps: truncation limit (env steps).
        goal_tolerance: a craft has finished when gamma_i >= L - goal_tolerance (m).
        start_position_jitter: std of a Gaussian perturbation of each craft's start position (m).
        start_heading_jitter: std of a Gaussian perturbation of each start heading (rad).
        obstacle_position_jitter: std of a Gaussian perturbation of each dynamic obstacle's start (m).
    """

    name: str
    description: str
    path: PathSpec
    vessels: tuple[VesselSpec, ...]
    static_obstacles: tuple[StaticObstacleSpec, ...] = ()
    dynamic_obstacles: tuple[DynamicObstacleSpec, ...] = ()
    mission_speed: float = 1.5
    radar: RadarParams = field(default_factory=RadarParams)
    comms: CommsParams = field(default_factory=CommsParams)
    decision_period: float = 1.0
    substeps: int = 10
    max_steps: int = 600
    goal_tolerance: float = 3.0
    start_position_jitter: float = 0.0
    start_heading_jitter: float = 0.0
    obstacle_position_jitter: float = 0.0

    def __post_init__(self) -> None:
        if not self.vessels:
            raise ValueError(f"scenario {self.name!r}: needs at least one vessel")
        if len(self.path.waypoints) < 2:
            raise ValueError(f"scenario {self.name!r}: path needs at least two waypoints")
        checks = {
            "mission_speed": self.mission_speed > 0.0,
            "decision_period": self.decision_period > 0.0,
            "goal_tolerance": self.goal_tolerance > 0.0,
            "start_position_jitter": self.start_position_jitter >= 0.0,
            "start_heading_jitter": self.start_heading_jitter >= 0.0,
            "obstacle_position_jitter": self.obstacle_position_jitter >= 0.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise ValueError(f"scenario {self.name!r}: invalid {name} = {value!r}")
        for name, top in (("substeps", lim.MAX_SUBSTEPS), ("max_steps", lim.MAX_EPISODE_STEPS)):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= top):
                raise ValueError(
                    f"scenario {self.name!r}: {name} must be an integer in [1, {top}] "
                    f"(docs/reliability.md, limits), got {value!r}"
                )
        for name, top in (
            ("mission_speed", lim.MAX_SPEED),
            ("decision_period", lim.MAX_DECISION_PERIOD),
        ):
            if getattr(self, name) > top:
                raise ValueError(
                    f"scenario {self.name!r}: {name} must be <= {top:g} (docs/reliability.md, limits), "
                    f"got {getattr(self, name)!r}"
                )
        groups = [("path.waypoints", self.path.waypoints)]
        groups += [(f"static_obstacles[{k}].vertices", o.vertices) for k, o in enumerate(self.static_obstacles)]
        groups.append(("dynamic_obstacles[].position", [o.position for o in self.dynamic_obstacles]))
        for what, pts in groups:
            a = np.asarray(pts, dtype=float)
            if a.size and not (np.isfinite(a).all() and np.abs(a).max() <= lim.MAX_COORDINATE):
                raise ValueError(
                    f"scenario {self.name!r}: {what}: every coordinate must be finite with |x|, |y| <= "
                    f"{lim.MAX_COORDINATE:g} m (docs/reliability.md, limits)"
                )
        w = np.asarray(self.path.waypoints, dtype=float)
        length = float(np.hypot(*np.diff(w, axis=0).T).sum())
        if length > lim.MAX_PATH_LENGTH:
            raise ValueError(
                f"scenario {self.name!r}: path.waypoints: the legs add up to {length:.6g} m; the limit is "
                f"{lim.MAX_PATH_LENGTH:g} m (docs/reliability.md, limits)"
            )
        for i, v in enumerate(self.vessels):
            if self.mission_speed > v.params.max_speed:
                raise ValueError(
                    f"scenario {self.name!r}: mission_speed {self.mission_speed} m/s exceeds vessel {i}'s "
                    f"max_speed {v.params.max_speed} m/s"
                )

    @property
    def n_vessels(self) -> int:
        """Team size."""
        return len(self.vessels)
