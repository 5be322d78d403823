"""The source paper's scenarios (docs/design.md §7), rebuilt with explicit numbers.

The paper gives pictures, not coordinates; these layouts reproduce what the pictures show and
are timed so that plain path following meets each obstacle (the scenarios are real tests):

* ``paper_fig1``: three ASCs in a triangle on an L-shaped path (east 350 m, north 300 m,
  50 m fillet), a non-convex island across the first leg, a buoy near the corner, a vessel
  crossing the first leg from starboard and a vessel meeting the team head-on on the second leg.
* ``paper_fig1_no_obstacles``: the same mission with no obstacles (formation-keeping check).
* ``paper_fig6``: one ASC going east and a vessel on a constant turn (v = 1.5723 m/s,
  omega = 0.0312 rad/s, radius 50.4 m) whose arc becomes head-on and stays within the
  safety distance of the ASC's path for about 36 s (> Delta_t_thr = 15 s).
* ``paper_fig7``: three ASCs in a wide triangle meet two long islands (150 m each side) with a
  20 m gap (a bottleneck) centred on the path; the wing craft must re-plan into the gap, where
  the centre craft is, and speed coordination must keep them apart in single file.
"""

from __future__ import annotations

import math

from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

TRIANGLE = (
    VesselSpec(along_offset=8.0, lateral_offset=0.0),
    VesselSpec(along_offset=-8.0, lateral_offset=15.0),
    VesselSpec(along_offset=-8.0, lateral_offset=-15.0),
)

FIG1_PATH = PathSpec(waypoints=((0.0, 0.0), (350.0, 0.0), (350.0, 300.0)), fillet_radius=50.0)

FIG1_ISLAND = StaticObstacleSpec(
    vertices=((110.0, -24.0), (152.0, -20.0), (160.0, 4.0), (142.0, 24.0), (118.0, 18.0), (128.0, 2.0)),
    name="island",
)
FIG1_BUOY = StaticObstacleSpec(
    vertices=((372.0, 80.0), (378.0, 80.0), (378.0, 86.0), (372.0, 86.0)),
    name="buoy",
)


def _fig1_traffic() -> tuple[DynamicObstacleSpec, ...]:
    # Crossing vessel: heads north across x = 240, reaching the path at t ~ 155 s, when asc_0 is there.
    crossing = DynamicObstacleSpec(
        position=(240.0, -232.0),
        heading=math.pi / 2,
        radius=5.0,
        legs=(ObstacleLeg(duration=math.inf, speed=1.5),),
        name="crossing",
    )
    # Head-on vessel on the second leg: heads south along x = 352, meeting the team near y = 150 at t ~ 320 s.
    head_on = DynamicObstacleSpec(
        position=(352.0, 470.0),
        heading=-math.pi / 2,
        radius=5.0,
        legs=(ObstacleLeg(duration=math.inf, speed=1.0),),
        name="head-on",
    )
    return crossing, head_on


def paper_fig1() -> Scenario:
    """Fig. 1: a triangle of three ASCs on an L path with static and moving obstacles."""
    return Scenario(
        name="paper_fig1",
        description=(
            "Three ASCs in triangular formation on an L-shaped path (350 m east, 300 m north, 50 m fillet); "
            "a non-convex island across the first leg, a buoy near the corner, a vessel crossing from "
            "starboard on the first leg and a vessel meeting the team head-on on the second leg."
        ),
        path=FIG1_PATH,
        vessels=TRIANGLE,
        static_obstacles=(FIG1_ISLAND, FIG1_BUOY),
        dynamic_obstacles=_fig1_traffic(),
        mission_speed=1.5,
        max_steps=700,
    )


def paper_fig1_no_obstacles() -> Scenario:
    """Fig. 1's mission with no obstacles: cooperative path following in formation only."""
    return Scenario(
        name="paper_fig1_no_obstacles",
        description="The paper_fig1 mission (three ASCs, triangle, L path) with no obstacles.",
        path=FIG1_PATH,
        vessels=TRIANGLE,
        mission_speed=1.5,
        max_steps=700,
    )


FIG6_TURN_RATE = 0.0312
FIG6_SPEED = 1.5723


def paper_fig6() -> Scenario:
    """Fig. 6: one ASC and a vessel on a constant turn whose arc lies along the ASC's path.

    The target circles counter-clockwise about (135, -R), R = v / omega = 50.4 m, reaching the
    top of the circle (135, 0), heading west (head-on), at t = 90 s when the ASC (1.5 m/s from
    the origin) is there. After 140 s of turning it goes straight (south-west, away).
    """
    radius_of_turn = FIG6_SPEED / FIG6_TURN_RATE
    t_meet = 90.0
    x_meet = 1.5 * t_meet
    phi0 = math.pi / 2 - FIG6_TURN_RATE * t_meet
    start = (x_meet + radius_of_turn * math.cos(phi0), -radius_of_turn + radius_of_turn * math.sin(phi0))
    target = DynamicObstacleSpec(
        position=start,
        heading=phi0 + math.pi / 2,
        radius=5.0,
        legs=(
            ObstacleLeg(duration=140.0, speed=FIG6_SPEED, turn_rate=FIG6_TURN_RATE),
            ObstacleLeg(duration=math.inf, speed=FIG6_SPEED, turn_rate=0.0),
        ),
        name="turning target",
    )
    return Scenario(
        name="paper_fig6",
        description=(
            "One ASC heading east on a 400 m straight path; a vessel on a constant turn "
            "(v = 1.5723 m/s, omega = 0.0312 rad/s) comes round head-on and stays on the ASC's track "
            "for ~36 s: a long conflict that calls for a static virtual obstacle and a re-plan."
        ),
        path=PathSpec(waypoints=((0.0, 0.0), (400.0, 0.0))),
        vessels=(VesselSpec(),),
        dynamic_obstacles=(target,),
        mission_speed=1.5,
        max_steps=400,
    )


def paper_fig7() -> Scenario:
    """Fig. 7: a team in a wide triangle meets a bottleneck between two islands."""
    north = StaticObstacleSpec(
        vertices=((180.0, 10.0), (260.0, 10.0), (250.0, 160.0), (190.0, 165.0)), name="north island"
    )
    south = StaticObstacleSpec(
        vertices=((182.0, -10.0), (188.0, -160.0), (252.0, -158.0), (262.0, -10.0)), name="south island"
    )
    return Scenario(
        name="paper_fig7",
        description=(
            "Three ASCs (centre craft ahead, wing craft 20 m to either side) on a 450 m straight path "
            "through a 20 m gap between two islands: the wing craft must re-plan into the gap, and speed "
            "coordination must keep them from colliding with each other there."
        ),
        path=PathSpec(waypoints=((0.0, 0.0), (450.0, 0.0))),
        vessels=(
            VesselSpec(along_offset=10.0, lateral_offset=0.0),
            VesselSpec(along_offset=-10.0, lateral_offset=20.0),
            VesselSpec(along_offset=-10.0, lateral_offset=-20.0),
        ),
        static_obstacles=(north, south),
        mission_speed=1.5,
        max_steps=500,
    )
