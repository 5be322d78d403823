"""A seeded random scenario generator (docs/design.md §7): team, formation, path, clutter and traffic.

``random_scenario(seed, params)`` draws every choice from ``np.random.default_rng(seed)`` (no global
generator), so one seed always gives the same :class:`~marine_cas_env.scenarios.spec.Scenario`.
What is drawn, in order:

1. **Team and formation**: team size in ``params.team_size``; formation ``line-abreast``,
   ``column`` or ``wedge`` (a triangle: leader ahead, pairs behind on alternating sides) with a
   spacing in ``params.formation_spacing``, offsets centred on the nominal path.
2. **Path**: ``straight``, ``L`` (one 90 deg turn, left or right) or ``zigzag`` (3 to 5 legs,
   alternating turns of 30 to 60 deg) of about ``params.path_length`` metres, starting at the
   origin on a random course. Fillets are sized for the formation:
   ``R = max(25 m, 2 max_i(|d_i|, |m_i|) + 10 m)``, so no offset path folds and the outer craft's
   path speed factor stays below about 1.6; legs are lengthened where a fillet needs room. The
   mission speed is drawn in ``params.mission_speed`` and capped so that every craft's speed on
   the fillets, ``v_L h_i``, stays within 95 % of its ``max_speed``.
3. **Static clutter**: ``params.static_count`` polygons, convex (vertices on a stretched circle)
   or non-convex (star-shaped, alternating long and short radii; always simple), of bounding
   radius in ``params.static_size``, centred beside or on the path between 20 % and 85 % of its
   length, at least ``params.start_clearance`` from every start position and every goal point,
   and not overlapping each other. A polygon that cannot be placed in 50 tries is dropped.
4. **Dynamic traffic**: ``round(density * L / 1000)`` vessels (density in obstacles per km of
   path, drawn in ``params.traffic_density``), each of an encounter type drawn from
   ``params.encounter_types``:

   * ``head-on``: course reciprocal to the path's (within ``head_on_course_deg``);
   * ``crossing-starboard``: comes from the team's starboard side (the team gives way), course
     ``psi + alpha``, alpha in ``crossing_angle_deg``;
   * ``crossing-port``: the mirror image (the team stands on);
   * ``overtaking``: the team overtakes a slow vessel going the same way;
   * ``overtaken``: a fast vessel overtakes the team from behind.

   Each vessel is aimed at one craft (chosen at random): it reaches that craft's formation point
   ``p_k(g_m)`` (plus a lateral miss of at most ``miss_distance``) at the time ``t_m = g_m / v_L``
   the team gets there, ``g_m`` a point of a straight part of the path between
   ``params.meeting_fraction`` of its length, so every encounter really happens. Its start is
   ``aim - v_t t_m (cos theta, sin theta)``; placements that start within ``start_clearance`` of a
   craft or whose track meets a static polygon are redrawn (a vessel that cannot be placed in 50
   tries is dropped). Its :attr:`~marine_cas_env.scenarios.spec.DynamicObstacleSpec.name` is its
   encounter type; :func:`encounter_types` reads them back.
5. **Sensor**: radar range, noise sigma and detection probability from their ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.geometry import polygon_distance
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.guidance.path import WaypointPath
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

FloatArray = NDArray[np.float64]

ENCOUNTER_TYPES: tuple[str, ...] = (
    "head-on",
    "crossing-starboard",
    "crossing-port",
    "overtaking",
    "overtaken",
)
"""Encounter types of generated traffic (also the obstacle names)."""

FORMATIONS: tuple[str, ...] = ("line-abreast", "column", "wedge")
"""Formations of generated teams (``wedge`` is the triangle)."""

PATH_SHAPES: tuple[str, ...] = ("straight", "L", "zigzag")
"""Path shapes of generated missions."""

MIN_FILLET = 25.0
"""Smallest fillet radius of a generated path (m)."""

_TRIES = 50
_STRAIGHT_BEFORE = 80.0  # m of straight path required before a meeting point
_STRAIGHT_AFTER = 20.0  # m of straight path required after it

Range = tuple[float, float]


@dataclass(frozen=True)
class RandomScenarioParams:
    """Ranges the generator draws from (uniformly unless said otherwise).

    Attributes:
        team_size: (min, max) number of craft, inclusive.
        formations: formations to choose from (subset of :data:`FORMATIONS`).
        formation_spacing: distance between neighbouring craft (m).
        path_shapes: path shapes to choose from (subset of :data:`PATH_SHAPES`).
        path_length: approximate nominal path length (m); legs grow where fillets need room.
        zigzag_legs: (min, max) number of legs of a zigzag path.
        zigzag_turn_deg: magnitude of each zigzag turn (deg).
        mission_speed: team speed along the path v_L (m/s), capped by the craft limits.
        static_count: (min, max) number of static polygons, inclusive.
        static_size: bounding radius of a polygon (m).
        nonconvex_probability: probability that a polygon is non-convex.
        static_lateral_extent: polygons are centred up to this far (m) beyond the formation's
            half-width on either side of the path (0 = only on the path).
        traffic_density: dynamic obstacles per km of path.
        encounter_types: encounter types to choose from (subset of :data:`ENCOUNTER_TYPES`).
        obstacle_radius: radius R_ob of a dynamic obstacle (m).
        meeting_fraction: where on the path (fraction of its length) the traffic meets the team.
        miss_distance: largest lateral miss of the aim point (m); 0 = dead-on collision courses.
        crossing_speed_ratio: head-on and crossing vessel speed / mission speed.
        overtaking_speed_ratio: speed / mission speed of a vessel the team overtakes (< 1).
        overtaken_speed_ratio: speed / mission speed of a vessel overtaking the team (> 1).
        head_on_course_deg: largest deviation of a head-on vessel's course from reciprocal (deg).
        crossing_angle_deg: course of a crossing vessel relative to the path's (deg, magnitude).
        overtake_course_deg: largest course deviation of overtaking / overtaken vessels (deg).
        radar_range: radar range R_s (m).
        radar_noise_sigma: radar noise per axis (m).
        detection_probability: radar detection probability per scan.
        start_clearance: smallest distance (m) between a craft's start (or goal) and any obstacle.
        vessel: parameters of every craft.
        max_steps_factor: step limit = factor * path time + 60 steps.
        decision_period: env step (s).
    """

    team_size: tuple[int, int] = (1, 6)
    formations: tuple[str, ...] = FORMATIONS
    formation_spacing: Range = (12.0, 25.0)
    path_shapes: tuple[str, ...] = PATH_SHAPES
    path_length: Range = (500.0, 1000.0)
    zigzag_legs: tuple[int, int] = (3, 5)
    zigzag_turn_deg: Range = (30.0, 60.0)
    mission_speed: Range = (1.0, 1.8)
    static_count: tuple[int, int] = (0, 4)
    static_size: Range = (6.0, 30.0)
    nonconvex_probability: float = 0.5
    static_lateral_extent: float = 60.0
    traffic_density: Range = (0.5, 5.0)
    encounter_types: tuple[str, ...] = ENCOUNTER_TYPES
    obstacle_radius: Range = (3.0, 10.0)
    meeting_fraction: Range = (0.2, 0.85)
    miss_distance: float = 3.0
    crossing_speed_ratio: Range = (0.6, 1.3)
    overtaking_speed_ratio: Range = (0.3, 0.6)
    overtaken_speed_ratio: Range = (1.5, 2.2)
    head_on_course_deg: float = 6.0
    crossing_angle_deg: Range = (50.0, 130.0)
    overtake_course_deg: float = 15.0
    radar_range: Range = (150.0, 400.0)
    radar_noise_sigma: Range = (0.5, 4.0)
    detection_probability: Range = (0.9, 1.0)
    start_clearance: float = 30.0
    vessel: VesselParams = field(default_factory=VesselParams)
    max_steps_factor: float = 1.6
    decision_period: float = 1.0

    def __post_init__(self) -> None:
        def fail(name: str, expected: str) -> None:
            raise ValueError(f"RandomScenarioParams.{name}: expected {expected}, got {getattr(self, name)!r}")

        int_ranges = {"team_size": 1, "zigzag_legs": 2, "static_count": 0}
        for name, low in int_ranges.items():
            lo, hi = getattr(self, name)
            if not (isinstance(lo, int) and isinstance(hi, int) and low <= lo <= hi):
                fail(name, f"(min, max) integers with {low} <= min <= max")
        positive_ranges = (
            "formation_spacing",
            "path_length",
            "mission_speed",
            "static_size",
            "obstacle_radius",
            "crossing_speed_ratio",
            "overtaking_speed_ratio",
            "overtaken_speed_ratio",
            "radar_range",
        )
        for name in positive_ranges:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                fail(name, "(min, max) finite numbers with 0 < min <= max")
        for name, low, high in (
            ("traffic_density", 0.0, math.inf),
            ("radar_noise_sigma", 0.0, math.inf),
            ("meeting_fraction", 0.0, 1.0),
            ("zigzag_turn_deg", 1.0, 89.0),
            ("crossing_angle_deg", 10.0, 170.0),
        ):
            lo, hi = getattr(self, name)
            if not (low <= lo <= hi <= high):
                fail(name, f"(min, max) with {low:g} <= min <= max <= {high:g}")
        lo, hi = self.detection_probability
        if not (0.0 < lo <= hi <= 1.0):
            fail("detection_probability", "(min, max) with 0 < min <= max <= 1")
        if self.overtaking_speed_ratio[1] >= 1.0:
            fail("overtaking_speed_ratio", "ratios < 1 (the team must be faster)")
        if self.overtaken_speed_ratio[0] <= 1.0:
            fail("overtaken_speed_ratio", "ratios > 1 (the vessel must be faster)")
        for name, allowed in (
            ("formations", FORMATIONS),
            ("path_shapes", PATH_SHAPES),
            ("encounter_types", ENCOUNTER_TYPES),
        ):
            chosen = getattr(self, name)
            if not chosen or any(c not in allowed for c in chosen):
                fail(name, f"a non-empty tuple of {allowed}")
        for name in ("miss_distance", "static_lateral_extent", "start_clearance"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                fail(name, "a finite number >= 0")
        if not (0.0 <= self.nonconvex_probability <= 1.0):
            fail("nonconvex_probability", "a probability in [0, 1]")
        for name in ("head_on_course_deg", "overtake_course_deg"):
            if not (0.0 <= getattr(self, name) <= 20.0):
                fail(name, "a number in [0, 20] deg")
        if not (self.max_steps_factor >= 1.0 and self.decision_period > 0.0):
            fail("max_steps_factor", "a factor >= 1 (and decision_period > 0)")


# ------------------------------------------------------------------------------------ formation


def formation_offsets(formation: str, n: int, spacing: float) -> list[tuple[float, float]]:
    """(along, lateral) offsets (m) of ``n`` craft, centred on the path (lateral + = port).

    ``line-abreast``: side by side; ``column``: one behind the other, leader first; ``wedge``:
    leader ahead, then pairs ``spacing`` further back and out on alternating sides (port first).
    """
    if formation == "line-abreast":
        return [(0.0, (i - (n - 1) / 2.0) * spacing) for i in range(n)]
    if formation == "column":
        return [(((n - 1) / 2.0 - i) * spacing, 0.0) for i in range(n)]
    if formation == "wedge":
        raw = []
        for i in range(n):
            rank = (i + 1) // 2
            side = 1.0 if i % 2 == 1 else -1.0
            raw.append((-rank * spacing, side * rank * spacing if i else 0.0))
        mean_along = sum(a for a, _ in raw) / n
        return [(a - mean_along, d) for a, d in raw]
    raise ValueError(f"unknown formation {formation!r}; expected one of {FORMATIONS}")


def _path_waypoints(
    rng: np.random.Generator, shape: str, length: float, radius: float, params: RandomScenarioParams
) -> list[tuple[float, float]]:
    """Waypoints from the origin on a random course; legs long enough for fillets of ``radius``."""
    course = float(rng.uniform(-math.pi, math.pi))
    if shape == "straight":
        headings = [course]
        lengths = [length]
    elif shape == "L":
        turn = math.pi / 2 * (1.0 if rng.random() < 0.5 else -1.0)
        first = float(rng.uniform(0.35, 0.65)) * length
        need = radius * math.tan(abs(turn) / 2.0) + 30.0
        headings = [course, course + turn]
        lengths = [max(first, need), max(length - first, need)]
    elif shape == "zigzag":
        legs = int(rng.integers(params.zigzag_legs[0], params.zigzag_legs[1] + 1))
        sign = 1.0 if rng.random() < 0.5 else -1.0
        turns = [
            sign * (-1.0) ** k * math.radians(rng.uniform(*params.zigzag_turn_deg)) for k in range(legs - 1)
        ]
        headings = [course]
        for t in turns:
            headings.append(headings[-1] + t)
        tangents = [radius * math.tan(abs(t) / 2.0) for t in turns]
        lengths = []
        for k in range(legs):
            # A fillet may use the whole of an end leg but only half of an interior leg (WaypointPath).
            if k == 0:
                need = tangents[0]
            elif k == legs - 1:
                need = tangents[-1]
            else:
                need = 2.0 * max(tangents[k - 1], tangents[k])
            share = length / legs * float(rng.uniform(0.8, 1.2))
            lengths.append(max(share, need + _STRAIGHT_BEFORE + _STRAIGHT_AFTER + 30.0))
    else:
        raise ValueError(f"unknown path shape {shape!r}; expected one of {PATH_SHAPES}")
    points = [(0.0, 0.0)]
    for h, leg in zip(headings, lengths, strict=True):
        x, y = points[-1]
        points.append((round(x + leg * math.cos(h), 3), round(y + leg * math.sin(h), 3)))
    return points


def _formation_point(path: WaypointPath, gamma: float, along: float, lateral: float) -> FloatArray:
    """``p_i(gamma) = p0 + m t0 + d n0`` (docs/design.md §3)."""
    p = path.point(gamma)
    psi = float(path.heading(gamma))
    c, s = math.cos(psi), math.sin(psi)
    return np.array([p[0] + along * c - lateral * s, p[1] + along * s + lateral * c])


def _max_speed_factor(path: WaypointPath, offsets: list[tuple[float, float]]) -> float:
    """Largest ``h_i = sqrt((1 - d kappa)^2 + (m kappa)^2)`` over the path and the team."""
    kappa = np.abs(np.asarray(path.curvature(path.parameter_grid(2.0)), dtype=float)).max()
    return max(math.hypot(1.0 + abs(d) * kappa, abs(m) * kappa) for m, d in offsets)


# ------------------------------------------------------------------------------------- clutter


def _polygon(rng: np.random.Generator, centre: FloatArray, size: float, nonconvex: bool) -> FloatArray:
    """A simple polygon of bounding radius about ``size`` around ``centre``.

    Convex: 5-9 vertices on a circle at sorted random angles (gaps < 120 deg), stretched and
    rotated (an affine map keeps it convex). Non-convex: a star-shaped polygon with 6-12 vertices
    at sorted angles, radii alternating between ``size`` and 35-65 % of it (sorted angles around
    an interior point always give a simple polygon).
    """
    if nonconvex:
        k = int(rng.integers(6, 13))
        base = np.sort(rng.uniform(0.0, 2.0 * math.pi, k))
        angles = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False) + 0.3 * (base - base.mean()) / k
        radii = np.where(np.arange(k) % 2 == 0, size, size * rng.uniform(0.35, 0.65, k))
        pts = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    else:
        k = int(rng.integers(5, 10))
        angles = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False) + rng.uniform(-0.35, 0.35, k) * (
            math.pi / k
        )
        aspect = float(rng.uniform(0.5, 1.0))
        pts = np.stack([size * np.cos(angles), aspect * size * np.sin(angles)], axis=1)
    rot = float(rng.uniform(-math.pi, math.pi))
    c, s = math.cos(rot), math.sin(rot)
    pts = pts @ np.array([[c, s], [-s, c]])
    return np.round(pts + centre, 3)


def _place_statics(
    rng: np.random.Generator,
    path: WaypointPath,
    offsets: list[tuple[float, float]],
    keep_clear: FloatArray,
    params: RandomScenarioParams,
) -> list[StaticObstacleSpec]:
    """Static polygons beside or on the path, clear of ``keep_clear`` points and of each other."""
    count = int(rng.integers(params.static_count[0], params.static_count[1] + 1))
    half_width = max(abs(d) for _, d in offsets)
    placed: list[tuple[FloatArray, float]] = []
    out: list[StaticObstacleSpec] = []
    for _ in range(count):
        for _try in range(_TRIES):
            size = float(rng.uniform(*params.static_size))
            gamma = float(rng.uniform(0.2, 0.85)) * path.length
            lateral = float(rng.uniform(-1.0, 1.0)) * (half_width + params.static_lateral_extent)
            centre = _formation_point(path, gamma, 0.0, lateral)
            nonconvex = bool(rng.random() < params.nonconvex_probability)
            poly = _polygon(rng, centre, size, nonconvex)
            clear = polygon_distance(keep_clear, poly).min() >= params.start_clearance
            apart = all(np.linalg.norm(centre - c) >= size + r + 10.0 for c, r in placed)
            if clear and apart:
                placed.append((centre, size))
                kind = "non-convex" if nonconvex else "convex"
                out.append(
                    StaticObstacleSpec(
                        vertices=tuple((float(x), float(y)) for x, y in poly),
                        name=f"{kind} island {len(out) + 1}",
                    )
                )
                break
    return out


# ------------------------------------------------------------------------------------- traffic


def _meeting_intervals(path: WaypointPath, params: RandomScenarioParams) -> list[tuple[float, float]]:
    """Parameter intervals where traffic may meet the team.

    Inside ``params.meeting_fraction`` of the path and on a straight part with at least
    ``_STRAIGHT_BEFORE`` m of straight path before and ``_STRAIGHT_AFTER`` m after.
    """
    lo, hi = (f * path.length for f in params.meeting_fraction)
    bps = np.asarray(path.breakpoints(), dtype=float)
    out = []
    for a, b in zip(bps[:-1], bps[1:], strict=True):
        if b - a <= 0.0 or float(path.curvature(0.5 * (a + b))) != 0.0:
            continue
        start, end = max(a + _STRAIGHT_BEFORE, lo), min(b - _STRAIGHT_AFTER, hi)
        if end > start:
            out.append((start, end))
    return out


def _meeting_gamma(rng: np.random.Generator, intervals: list[tuple[float, float]]) -> float | None:
    """A path parameter drawn uniformly over the meeting intervals (None if there are none)."""
    total = sum(b - a for a, b in intervals)
    if total <= 0.0:
        return None
    x = float(rng.uniform(0.0, total))
    for a, b in intervals:
        if x <= b - a:
            return a + x
        x -= b - a
    return intervals[-1][1]


def _encounter_course(
    rng: np.random.Generator, kind: str, params: RandomScenarioParams
) -> tuple[float, float]:
    """(course relative to the path heading (rad), speed ratio) of one encounter type."""
    if kind == "head-on":
        dev = math.radians(params.head_on_course_deg)
        return math.pi + float(rng.uniform(-dev, dev)), float(rng.uniform(*params.crossing_speed_ratio))
    if kind in ("crossing-starboard", "crossing-port"):
        # Coming from starboard means moving to port: course psi + alpha, alpha > 0.
        alpha = math.radians(float(rng.uniform(*params.crossing_angle_deg)))
        sign = 1.0 if kind == "crossing-starboard" else -1.0
        return sign * alpha, float(rng.uniform(*params.crossing_speed_ratio))
    dev = math.radians(params.overtake_course_deg)
    ratio_range = params.overtaking_speed_ratio if kind == "overtaking" else params.overtaken_speed_ratio
    return float(rng.uniform(-dev, dev)), float(rng.uniform(*ratio_range))


def _place_traffic(
    rng: np.random.Generator,
    path: WaypointPath,
    offsets: list[tuple[float, float]],
    starts: FloatArray,
    statics: list[StaticObstacleSpec],
    speed: float,
    count: int,
    params: RandomScenarioParams,
) -> list[DynamicObstacleSpec]:
    """``count`` vessels aimed at the team's formation points (module docstring, step 4)."""
    polys = [np.array(s.vertices, dtype=float) for s in statics]
    out: list[DynamicObstacleSpec] = []
    intervals = _meeting_intervals(path, params)
    for _ in range(count):
        kind = str(rng.choice(list(params.encounter_types)))
        for _try in range(_TRIES):
            radius = round(float(rng.uniform(*params.obstacle_radius)), 2)
            g_meet = _meeting_gamma(rng, intervals)
            if g_meet is None:
                break
            target_craft = int(rng.integers(len(offsets)))
            rel_course, ratio = _encounter_course(rng, kind, params)
            miss = float(rng.uniform(-params.miss_distance, params.miss_distance))
            t_meet = g_meet / speed
            heading = float(path.heading(g_meet)) + rel_course
            heading = math.atan2(math.sin(heading), math.cos(heading))
            v_t = round(speed * ratio, 4)
            u = np.array([math.cos(heading), math.sin(heading)])
            normal = np.array([-u[1], u[0]])
            aim = _formation_point(path, g_meet, *offsets[target_craft]) + miss * normal
            start = np.round(aim - v_t * t_meet * u, 3)
            gap = np.linalg.norm(starts - start, axis=1) - params.vessel.radius - radius
            if gap.min() < params.start_clearance:
                continue
            track = start + np.outer(np.arange(0.0, t_meet + 120.0, 5.0) * v_t, u)
            if any(polygon_distance(track, poly).min() <= radius + 2.0 for poly in polys):
                continue
            out.append(
                DynamicObstacleSpec(
                    position=(float(start[0]), float(start[1])),
                    heading=heading,
                    radius=radius,
                    legs=(ObstacleLeg(duration=math.inf, speed=v_t),),
                    name=kind,
                )
            )
            break
    return out


# ------------------------------------------------------------------------------------ generator


def random_scenario(
    seed: int, params: RandomScenarioParams | None = None, name: str | None = None
) -> Scenario:
    """The random scenario of ``seed`` (the same seed and params always give the same scenario).

    Args:
        seed: a non-negative integer; the only source of randomness (``np.random.default_rng``).
        params: the ranges to draw from (default :class:`RandomScenarioParams`).
        name: scenario name (default ``"random_<seed>"``).

    Raises:
        ValueError: a negative or non-integer seed.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"random_scenario: seed must be a non-negative integer, got {seed!r}")
    p = params if params is not None else RandomScenarioParams()
    rng = np.random.default_rng(int(seed))

    n = int(rng.integers(p.team_size[0], p.team_size[1] + 1))
    formation = str(rng.choice(list(p.formations)))
    spacing = round(float(rng.uniform(*p.formation_spacing)), 2)
    offsets = formation_offsets(formation, n, spacing)
    extent = max(max(abs(m), abs(d)) for m, d in offsets)
    fillet = round(max(MIN_FILLET, 2.0 * extent + 10.0), 2)

    shape = str(rng.choice(list(p.path_shapes)))
    target_length = float(rng.uniform(*p.path_length))
    waypoints = _path_waypoints(rng, shape, target_length, fillet, p)
    path_spec = PathSpec(waypoints=tuple(waypoints), fillet_radius=fillet if len(waypoints) > 2 else 0.0)
    path = WaypointPath(np.array(path_spec.waypoints), path_spec.fillet_radius)

    h_max = _max_speed_factor(path, offsets)
    speed_cap = 0.95 * p.vessel.max_speed / h_max
    speed = round(min(float(rng.uniform(*p.mission_speed)), speed_cap, p.vessel.max_speed), 3)

    starts = np.array([_formation_point(path, 0.0, m, d) for m, d in offsets])
    ends = np.array(
        [_formation_point(path, g, m, d) for m, d in offsets for g in (path.length - 30.0, path.length)]
    )
    statics = _place_statics(rng, path, offsets, np.concatenate([starts, ends]), p)

    density = round(float(rng.uniform(*p.traffic_density)), 3)
    count = int(round(density * path.length / 1000.0))
    traffic = _place_traffic(rng, path, offsets, starts, statics, speed, count, p)

    radar = RadarParams(
        max_range=round(float(rng.uniform(*p.radar_range)), 1),
        period=1.0,
        noise_sigma=round(float(rng.uniform(*p.radar_noise_sigma)), 3),
        detection_probability=round(float(rng.uniform(*p.detection_probability)), 4),
    )
    vessels = tuple(VesselSpec(params=p.vessel, along_offset=m, lateral_offset=d) for m, d in offsets)
    max_steps = int(math.ceil(p.max_steps_factor * path.length / speed / p.decision_period)) + 60
    kinds = ", ".join(o.name for o in traffic) or "none"
    description = (
        f"Random scenario (seed {seed}): {n} ASC{'s' if n > 1 else ''} in {formation} formation "
        f"(spacing {spacing:g} m) on a {shape} path of {path.length:.0f} m "
        f"(fillet {path_spec.fillet_radius:g} m) "
        f"at {speed:g} m/s; {len(statics)} static polygon(s); {len(traffic)} vessel(s) at {density:g} per km "
        f"(encounters: {kinds}); radar range {radar.max_range:g} m, noise {radar.noise_sigma:g} m, "
        f"detection probability {radar.detection_probability:g}."
    )
    return Scenario(
        name=name if name is not None else f"random_{seed}",
        description=description,
        path=path_spec,
        vessels=vessels,
        static_obstacles=tuple(statics),
        dynamic_obstacles=tuple(traffic),
        mission_speed=speed,
        radar=radar,
        decision_period=p.decision_period,
        max_steps=max_steps,
    )


def encounter_types(scenario: Scenario) -> tuple[str, ...]:
    """Encounter types of a generated scenario's traffic (the obstacle names that are types)."""
    return tuple(o.name for o in scenario.dynamic_obstacles if o.name in ENCOUNTER_TYPES)
