"""The 22 Imazu problems (docs/design.md §7) as a scenario generator scaled to an ASC.

The Imazu set is the standard benchmark of ship encounters: one own ship and one to three
target ships, every target on a collision course (all reach the origin at the same time as the
own ship). The table (:data:`IMAZU_TABLE`) is in the nautical convention of its sources: X north,
Y east (NM), course psi clockwise from north (deg), for a time to CPA of 30 min at 12 kn, the own
ship starting at (X, Y) = (-6, 0) heading north with its goal at (6, 0). All targets have the own
ship's speed except those marked ``*`` (0.7 x own speed: a slow ship that the own ship overtakes).

:func:`imazu_scenario` scales the geometry to an ASC: the own ship runs at ``own_speed`` and
reaches the origin (the CPA point) after ``tcpa`` seconds, so lengths scale by
``own_speed * tcpa / 6 NM``. Frames are converted once, by :func:`nautical_to_project`
(x = Y, y = X, theta = pi/2 - psi, docs/design.md §1). Each target's start is computed, not copied
from the rounded table: ``start = cpa_point - v_t * tcpa * (cos theta, sin theta)``; the table's
positions are kept to check the transcription (they agree with the computed starts to the
table's 3-4 digit rounding).

Source differences (kept as transcribed in docs/design.md §7, noted here as the issue asks):

* Cases 8, 12 and 22: published tables disagree. This transcription repeats other cases there:
  case 8 has the same targets as case 5, case 12 the same as case 6 (in the other order), and
  case 22 the same as case 15. Other sources give different three-ship geometries; the repeats
  are kept so that case numbers stay aligned with docs/design.md §7 and its tests.
* Case 2: the target's course is 270 deg (it comes from the east, own starboard, heading west);
  one published table prints 90 deg, which would put the target on a course moving away from
  the CPA point (geometrically wrong for a collision-course benchmark).

Each target is named ``"TS<k> <encounter>"`` with ``<encounter>`` its COLREG class seen from the
own ship at the start (:func:`classify_encounter`): ``head-on``, ``crossing-starboard`` (target
on the own starboard side: the own ship gives way), ``crossing-port`` (own ship stands on),
``overtaking`` (own ship overtakes: it gives way) or ``overtaken``.
"""

from __future__ import annotations

import math
from dataclasses import replace

from marine_cas_env.cas.right_of_way import Encounter, RightOfWayParams
from marine_cas_env.cas.right_of_way import classify_encounter as right_of_way_class
from marine_cas_env.core.comms import CommsParams
from marine_cas_env.core.geometry import nautical_to_project, relative_bearing
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.scenarios.spec import DynamicObstacleSpec, PathSpec, Scenario, VesselSpec

NM = 1852.0
"""One nautical mile (m)."""

TABLE_DISTANCE_NM = 6.0
"""Own-ship run from start to the CPA point in the table (NM): 12 kn for 30 min."""

SLOW_FACTOR = 0.7
"""Speed of the ``*`` targets as a fraction of the own ship's speed."""

ImazuTarget = tuple[float, float, float, bool]
"""(X north NM, Y east NM, psi deg clockwise from north, slow ``*`` target) at the start."""

IMAZU_TABLE: dict[int, tuple[ImazuTarget, ...]] = {
    1: ((6.0, 0.0, 180.0, False),),
    2: ((0.0, 6.0, 270.0, False),),
    3: ((-4.2, 0.0, 0.0, True),),
    4: ((-4.243, -4.243, 45.0, False),),
    5: ((6.0, 0.0, 180.0, False), (0.0, 6.0, -90.0, False)),
    6: ((-5.909, 1.042, -10.0, False), (-4.243, 4.243, -45.0, False)),
    7: ((-4.2, 0.0, 0.0, True), (-4.243, 4.243, -45.0, False)),
    8: ((6.0, 0.0, 180.0, False), (0.0, 6.0, -90.0, False)),  # sources differ; repeats case 5
    9: ((-5.196, 3.0, -30.0, False), (0.0, 6.0, -90.0, False)),
    10: ((0.0, 6.0, -90.0, False), (-5.796, -1.553, 15.0, False)),
    11: ((0.0, -6.0, 90.0, False), (-5.196, 3.0, -30.0, False)),
    12: ((-4.243, 4.243, -45.0, False), (-5.909, 1.042, -10.0, False)),  # sources differ; case 6 reordered
    13: ((6.0, 0.0, 180.0, False), (-5.909, -1.042, 10.0, False), (-4.243, -4.243, 45.0, False)),
    14: ((-5.909, 1.042, -10.0, False), (-4.243, 4.243, -45.0, False), (0.0, 6.0, -90.0, False)),
    15: ((-4.2, 0.0, 0.0, True), (-4.243, 4.243, -45.0, False), (0.0, 6.0, -90.0, False)),
    16: ((-2.970, -2.970, 45.0, True), (0.0, -6.0, 90.0, False), (0.0, 6.0, -90.0, False)),
    17: ((-4.2, 0.0, 0.0, True), (-5.909, -1.042, 10.0, False), (-4.243, 4.243, -45.0, False)),
    18: ((4.243, 4.243, -135.0, False), (-5.796, 1.553, -15.0, False), (-5.196, 3.0, -30.0, False)),
    19: ((-5.796, -1.553, 15.0, False), (-5.796, 1.553, -15.0, False), (4.243, 4.243, -135.0, False)),
    20: ((-4.2, 0.0, 0.0, True), (-5.796, 1.553, -15.0, False), (0.0, 6.0, -90.0, False)),
    21: ((-5.796, 1.553, -15.0, False), (-5.796, -1.553, 15.0, False), (0.0, 6.0, -90.0, False)),
    22: ((-4.2, 0.0, 0.0, True), (-4.243, 4.243, -45.0, False), (0.0, 6.0, -90.0, False)),  # repeats case 15
}
"""docs/design.md §7's transcription of the Imazu problems, nautical frame, TCPA 30 min at 12 kn."""

SOURCE_DIFFERENCES: dict[int, str] = {
    2: "target course 270 deg; one published table prints 90 deg (geometrically wrong)",
    8: "sources differ; this transcription repeats case 5",
    12: "sources differ; this transcription repeats case 6 (targets in the other order)",
    22: "sources differ; this transcription repeats case 15",
}
"""Cases whose geometry differs between published sources (see the module docstring)."""

HEAD_ON_SECTOR = math.radians(10.0)
"""Half-width of the head-on sector (rad): both relative bearings within it (docs/design.md §4.6)."""

ABAFT_BEAM = math.radians(112.5)
"""Relative bearing beyond which a ship is overtaking (22.5 deg abaft the beam, docs/design.md §4.6)."""


def imazu_cases() -> list[int]:
    """The case numbers, 1 to 22."""
    return sorted(IMAZU_TABLE)


_ENCOUNTER_LABELS = {
    Encounter.HEAD_ON: "head-on",
    Encounter.OVERTAKING: "overtaking",
    Encounter.OVERTAKEN: "overtaken",
    Encounter.CROSSING_GIVE_WAY: "crossing-starboard",
    Encounter.CROSSING_STAND_ON: "crossing-port",
}


def classify_encounter(
    own_xy: tuple[float, float], own_heading: float, target_xy: tuple[float, float], target_heading: float
) -> str:
    """COLREG class of a target seen from the own ship, as a label (docs/design.md §4.6).

    The geometry is :func:`marine_cas_env.cas.right_of_way.classify_encounter`'s (with this
    module's 10 deg head-on sector): ``head-on``, ``overtaking``, ``overtaken``,
    ``crossing-starboard`` (target on the own starboard side: give way) or ``crossing-port``
    (stand on). Headings in rad (CCW from x).
    """
    params = RightOfWayParams(head_on_sector=HEAD_ON_SECTOR, head_on_course_tolerance=2 * HEAD_ON_SECTOR)
    encounter = right_of_way_class(own_xy, own_heading, target_xy, target_heading, params)
    if encounter is Encounter.NONE:
        beta = float(relative_bearing(own_xy, own_heading, target_xy))
        return "crossing-starboard" if beta > 0.0 else "crossing-port"
    return _ENCOUNTER_LABELS[encounter]


def imazu_scenario(
    case: int,
    own_speed: float = 1.5,
    tcpa: float = 300.0,
    target_radius: float = 5.0,
    radar: RadarParams | None = None,
    vessel: VesselParams | None = None,
    comms: CommsParams | None = None,
    slow_factor: float = SLOW_FACTOR,
    decision_period: float = 1.0,
    substeps: int = 10,
    max_steps: int | None = None,
    goal_tolerance: float = 3.0,
) -> Scenario:
    """Imazu problem ``case`` (1 to 22) scaled to an ASC.

    The own ship (the single agent ``asc_0``) follows a straight path north from
    ``(0, -D)`` to ``(0, D)``, ``D = own_speed * tcpa`` (m), at the mission speed ``own_speed``;
    it reaches the CPA point (the origin) at ``tcpa``. Each target moves on one straight leg at
    ``own_speed`` (``slow_factor * own_speed`` for ``*`` targets), starting at
    ``-v_t * tcpa * (cos theta, sin theta)`` so that it reaches the origin at ``tcpa`` too.

    Args:
        case: Imazu case number, 1 to 22.
        own_speed: own-ship speed (m/s); the craft's cruise speed is set to it.
        tcpa: time to the CPA (s).
        target_radius: collision radius R_ob of every target (m).
        radar: radar settings (default :class:`RadarParams`).
        vessel: own-craft parameters (default the Otter-class craft); ``max_speed`` must be at
            least ``own_speed``.
        comms: communication settings (irrelevant for one craft; default :class:`CommsParams`).
        slow_factor: speed of the ``*`` targets relative to the own ship.
        decision_period: env step (s).
        substeps: integration sub-steps per env step.
        max_steps: step limit; default the time to run the path, plus 25 %.
        goal_tolerance: finishing tolerance (m).

    Raises:
        ValueError: unknown case, or a non-positive / non-finite speed, TCPA, radius or factor.
    """
    if case not in IMAZU_TABLE:
        raise ValueError(f"unknown Imazu case {case!r}; expected an integer from 1 to 22")
    for label, value in (
        ("own_speed", own_speed),
        ("tcpa", tcpa),
        ("target_radius", target_radius),
        ("slow_factor", slow_factor),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise ValueError(f"imazu_scenario: {label} must be a finite number > 0, got {value!r}")
    own_speed = float(own_speed)
    tcpa = float(tcpa)
    params = vessel if vessel is not None else VesselParams()
    if params.cruise_speed != own_speed:
        if own_speed > params.max_speed:
            raise ValueError(
                f"imazu_scenario: own_speed {own_speed} m/s exceeds the craft's max_speed "
                f"{params.max_speed} m/s"
            )
        params = replace(params, cruise_speed=own_speed)
    run = own_speed * tcpa
    own_x, own_y, own_theta = nautical_to_project(-run, 0.0, 0.0)
    goal_x, goal_y, _ = nautical_to_project(run, 0.0, 0.0)
    targets = []
    for k, (_, _, psi_deg, slow) in enumerate(IMAZU_TABLE[case], start=1):
        _, _, theta = nautical_to_project(0.0, 0.0, math.radians(psi_deg))
        speed = own_speed * (slow_factor if slow else 1.0)
        start = (-speed * tcpa * math.cos(theta), -speed * tcpa * math.sin(theta))
        encounter = classify_encounter((own_x, own_y), own_theta, start, theta)
        targets.append(
            DynamicObstacleSpec(
                position=(float(start[0]), float(start[1])),
                heading=theta,
                radius=float(target_radius),
                legs=(ObstacleLeg(duration=math.inf, speed=speed),),
                name=f"TS{k} {encounter}",
            )
        )
    if max_steps is None:
        max_steps = int(math.ceil(1.25 * 2.0 * tcpa / decision_period))
    note = f" Note: {SOURCE_DIFFERENCES[case]}." if case in SOURCE_DIFFERENCES else ""
    kinds = ", ".join(t.name for t in targets)
    return Scenario(
        name=f"imazu_{case:02d}",
        description=(
            f"Imazu problem {case}: one own ship heading north at {own_speed:g} m/s reaches the CPA point "
            f"(origin) after {tcpa:g} s, as do its {len(targets)} target(s) ({kinds}).{note}"
        ),
        path=PathSpec(waypoints=((own_x, own_y), (goal_x, goal_y))),
        vessels=(VesselSpec(params=params),),
        dynamic_obstacles=tuple(targets),
        mission_speed=own_speed,
        radar=radar if radar is not None else RadarParams(),
        comms=comms if comms is not None else CommsParams(),
        decision_period=decision_period,
        substeps=substeps,
        max_steps=max_steps,
        goal_tolerance=goal_tolerance,
    )


def table_start_project(case: int, own_speed: float = 1.5, tcpa: float = 300.0) -> list[tuple[float, float]]:
    """The table's (rounded) target starts of ``case``, scaled and converted to the project frame (m).

    Used to check the transcription against the computed starts of :func:`imazu_scenario`.
    """
    scale = own_speed * tcpa / TABLE_DISTANCE_NM
    out = []
    for x_north, y_east, psi_deg, _ in IMAZU_TABLE[case]:
        x, y, _ = nautical_to_project(x_north * scale, y_east * scale, math.radians(psi_deg))
        out.append((x, y))
    return out
