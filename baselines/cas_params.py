"""Parameters of the scripted CAS (:class:`CASParams`) and the switches that give ``cas_paper``.

Every addition beyond the paper is a switch documented in docs/cas_additions.md; the paper as
published is ``CASParams(**PAPER_SWITCHES_OFF)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.cas_escape import EscapeParams
from marine_cas_env.cas.colreg_barrier import BarrierParams
from marine_cas_env.cas.potential_field import (
    FieldParams,
    inflate_polygon,
)
from marine_cas_env.cas.prediction import (
    PredictionParams,
)
from marine_cas_env.cas.speed_correction import SpeedCorrectionParams
from marine_cas_env.guidance.follower import FollowerParams
from marine_cas_env.tracking.imm import IMMParams

FloatArray = NDArray[np.float64]

TEAMMATE_TRACK_OFFSET = 1_000_000
"""Track ids of teammates in the supervisor: ``TEAMMATE_TRACK_OFFSET + index``."""

INFLATED_CACHE: dict[tuple[bytes, float], FloatArray] = {}
"""Inflated polygons by (vertex bytes, margin): a pure function of its key, shared by controllers."""


def inflate_cached(vertices: FloatArray, margin: float) -> FloatArray:
    key = (np.ascontiguousarray(vertices, dtype=float).tobytes(), float(margin))
    out = INFLATED_CACHE.get(key)
    if out is None:
        if len(INFLATED_CACHE) > 4096:
            INFLATED_CACHE.clear()
        out = INFLATED_CACHE[key] = inflate_polygon(vertices, margin)
    return out


@dataclass(frozen=True)
class CASParams:
    """Settings of the CAS policy.

    Attributes:
        prediction: TVDW settings (safety horizon zeta, margin, k_sigma, time step).
        threshold: Delta_t_thr (s): shorter conflicts get speed correction, longer re-planning.
        speed_correction: virtual-vehicle gain and margins.
        potential_field: harmonic potential field settings; panels of at most 4 m and a 1 m
            streamline step (coarser than the field's defaults: same paths on the paper
            scenarios, about 1.5x cheaper episodes).
        follower: path-following and coordination gains.
        imm: the craft's own IMM settings.
        static_margin: margin added to R_vh when inflating static polygons (m).
        rejoin_margin: how far beyond the conflict's end (gamma_f) the re-planned path rejoins (m).
        close_quarters: a craft stops while a teammate ahead of its beam is within this
            clearance (m) and closing (a last-resort rule beyond the paper, for re-planned paths
            that converge).
        imminent: while a re-planned path is followed, a collision with a moving obstacle
            predicted on it within this time (s) triggers a new re-plan ...
        replan_interval: ... at most once per this many seconds (s).
        sweep_margin: the static virtual obstacle covers the obstacle's predicted positions over
            ``[t_i - sweep_margin, t_f + sweep_margin]`` (s), within the window.
        max_replan_length: largest path length searched around obstacles (m).
        local_path_done: the re-planned path is complete within this distance of its end (m).
        colreg_bias: beyond the paper (docs/design.md §4.6 option): when re-planning for a head-on or a
            crossing give-way vessel, close the port side of its virtual obstacle with a barrier
            (:mod:`marine_cas_env.cas.colreg_barrier`) so that the craft passes to starboard
            (port to port, astern of the stand-on vessel).
        barrier: size of that barrier.

    Additions beyond the paper (``docs/cas_additions.md``; each a switch, all off in
    ``cas_paper``):

    Attributes:
        plan_validation: the plan being executed is predicted at the rate the craft really
            commands (a teammate yield or a close-quarters stop included) and, once a local path
            is complete, along the mission path again; a plan that stops being clear for any
            track, handled or not, triggers a new decision (at most every ``replan_interval``).
        multi_vessel: a new local path is checked against every track (vessels, and the
            teammates this craft yields to) and the known polygons before it is used; those it
            would meet get their own virtual obstacle and the path is planned again (up to
            ``replan_iterations`` times).
        static_safety: a local path whose clearance to a known polygon (not inflated) is below
            ``R_vh + static_clearance`` is rejected (a leaking streamline).
        overtake: a conflict that does not clear within the window (a slower vessel ahead on the
            same course) is resolved by re-planning, never by waiting behind it.
        overtake_reach: the virtual obstacle of a slower vessel ahead on the mission path
            reaches beyond the dynamic window to where the craft is clear ahead of it, and the
            local path rejoins there (:meth:`CASController._overtake_reach`): the craft passes it
            in one maneuver instead of rejoining beside it and re-planning again. That virtual
            obstacle is ``overtake_clearance`` (m) wider than ``eps``.
        overtake_lane: a slower vessel ahead on the mission path is passed in a lane parallel to
            the path (:func:`~marine_cas_env.cas.overtake.overtaking_lane`; COLREG rule 13, on
            the side the craft is already on), back on the path once ``eps + rejoin_margin``
            ahead of it, when that lane is clear of the polygons and of every other track; else
            the field's re-plan.
        continue_length: with ``plan_validation``, the prediction of a plan on a local path
            continues along the mission path this far (m) past the local path's end.
        tangential_rejoin: the local path rejoins the mission path ahead of the conflict with a
            lead-in of at most ``rejoin_max_angle`` to the path
            (:func:`~marine_cas_env.cas.plan_check.tangential_rejoin`).
        team_replan: a re-planned local path keeps clear of every teammate, not only of those
            this craft yields to: the new path is checked against all teammates' predicted
            tracks (with ``team_clearance``) and planned again around those it meets. The craft
            that leaves its lane is the one that knows it does; its teammates predict it along
            its broadcast velocity and cannot see the turn coming.
        emergency: when contact is predicted within ``emergency_horizon`` on the plan being
            executed (after any new decision of this step), the velocity-space escape of
            :mod:`baselines.cas_emergency` is commanded instead, for at least ``emergency_hold``.
        escape_static_hard: with ``emergency``, the escape never takes a velocity whose
            manoeuvre enters a known polygon (inflated by ``R_vh``, a 0.5 m margin and the
            run-out of a stop) within ``emergency_horizon``, not even as the least-bad one; with
            every velocity but zero blocked it stops (:mod:`baselines.cas_emergency`).
        motion_arc: with ``emergency``, the craft's actual motion in the last-resort trigger is
            predicted at its current yaw rate as well as speed and heading (an arc), not
            straight on (:meth:`CASController._motion_conflicts`).
        team_emergency: with ``emergency``, the escape also starts when contact with a
            teammate is imminent on the motion about to be commanded (constant velocity from
            its broadcast, within ``team_emergency_horizon``, closer than ``2 R_vh +
            team_emergency_margin``): the craft that gives way by right of way escapes, the other
            holds its plan unless contact is within half that horizon
            (:mod:`baselines.cas_team_guard`).
        team_emergency_horizon: see ``team_emergency`` (s).
        team_emergency_margin: see ``team_emergency`` (m).
        replan_iterations: see ``multi_vessel``.
        close_quarters_closing: the close-quarters stop needs the range to close faster than this
            (m/s); at 0 (the value of ``cas_paper``) two craft stopped nose to nose, their
            broadcast speeds not quite zero, keep each other stopped for good.
        team_clearance: extra clearance (m) to the teammates in that check: a local path that
            passes a teammate's predicted track closer than ``eps`` plus this is planned again
            around it (the teammate may slow down or turn while the path is followed).
        static_clearance: see ``static_safety`` (m).
        rejoin_max_angle: see ``tangential_rejoin`` (rad).
        rejoin_join_distance: the streamline is cut where it comes this close to the path (m).
        rejoin_lead: shortest lead-in along the path after the join (m).
        emergency_horizon: see ``emergency`` (s).
        emergency_hold: see ``emergency`` (s).
        escape_commit: with ``emergency``, the escape is the committed one of
            :mod:`baselines.cas_escape` (whole manoeuvres scored over twice
            ``emergency_horizon`` against every track, safety first, the chosen course and speed
            kept for at least ``escape.hold`` while safe) instead of the velocity obstacle's
            one-step choice (:mod:`baselines.cas_emergency`).
            The known polygons are always a hard constraint of that escape, so
            ``escape_static_hard`` only acts with ``escape_commit`` off.
        escape: settings of that escape (its ``horizon`` is set to twice ``emergency_horizon``).
        escape_hysteresis: with ``emergency``, the escape ends only when the plan is clear of
            every vessel and polygon over ``escape_exit_horizon`` (s; it starts at
            ``emergency_horizon``) for ``emergency_hold`` seconds.
        escape_exit_horizon: see ``escape_hysteresis`` (s).
        yield_wait_limit: a teammate yield that has held the craft below a quarter of the mission
            speed for more than ``yield_max_wait`` seconds is dropped, and no new yield to that
            teammate starts for ``yield_skip_time`` seconds: the craft goes on, and the teammate
            guard (``team_emergency``) keeps the two apart. Without it, a craft whose local path
            crosses the lanes of teammates that the coordination slows down (they wait for
            it) waits for each in turn, and the team with it.
        team_follow: no teammate yield to a teammate ahead on nearly the same course (one the
            craft overtakes by COLREG rule 13's geometry): the coordination keeps the spacing of
            craft that follow each other, and the close-quarters stop and the teammate guard act
            when they close. The yield, timed on the passage of a teammate predicted at its
            current speed, held the craft behind a teammate that the coordination slowed down
            to wait for it: a column of craft crawled.
        yield_max_wait: see ``yield_wait_limit`` (s).
        yield_skip_time: see ``yield_wait_limit`` (s).
    """

    prediction: PredictionParams = field(default_factory=PredictionParams)
    threshold: float = 15.0
    speed_correction: SpeedCorrectionParams = field(default_factory=SpeedCorrectionParams)
    potential_field: FieldParams = dataclass_field(
        default_factory=lambda: FieldParams(max_panel_length=4.0, step=1.0)
    )
    follower: FollowerParams = field(default_factory=FollowerParams)
    imm: IMMParams = field(default_factory=IMMParams)
    static_margin: float = 4.0
    rejoin_margin: float = 15.0
    sweep_margin: float = 10.0
    close_quarters: float = 6.0
    imminent: float = 20.0
    replan_interval: float = 5.0
    local_path_done: float = 3.0
    colreg_bias: bool = True
    barrier: BarrierParams = field(default_factory=BarrierParams)
    plan_validation: bool = True
    multi_vessel: bool = True
    static_safety: bool = True
    overtake: bool = True
    tangential_rejoin: bool = True
    team_replan: bool = True
    overtake_reach: bool = True
    overtake_lane: bool = True
    overtake_clearance: float = 5.0
    continue_length: float = 300.0
    emergency: bool = True
    escape_static_hard: bool = True
    motion_arc: bool = True
    team_emergency: bool = True
    team_emergency_horizon: float = 6.0
    team_emergency_margin: float = 3.0
    replan_iterations: int = 2
    team_clearance: float = 4.0
    close_quarters_closing: float = 0.05
    static_clearance: float = 0.5
    rejoin_max_angle: float = math.radians(30.0)
    rejoin_join_distance: float = 8.0
    rejoin_lead: float = 8.0
    emergency_horizon: float = 12.0
    emergency_hold: float = 3.0
    escape_commit: bool = True
    escape: EscapeParams = field(default_factory=EscapeParams)
    escape_hysteresis: bool = True
    escape_exit_horizon: float = 18.0
    yield_wait_limit: bool = True
    team_follow: bool = True
    yield_max_wait: float = 20.0
    yield_skip_time: float = 30.0

    def __post_init__(self) -> None:
        positive = {
            "threshold": self.threshold,
            "rejoin_max_angle": self.rejoin_max_angle,
            "rejoin_join_distance": self.rejoin_join_distance,
            "rejoin_lead": self.rejoin_lead,
            "emergency_horizon": self.emergency_horizon,
            "team_emergency_horizon": self.team_emergency_horizon,
            "escape_exit_horizon": self.escape_exit_horizon,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"CASParams.{name} must be a finite number > 0, got {value!r}")
        for name in (
            "static_clearance",
            "emergency_hold",
            "replan_interval",
            "team_clearance",
            "overtake_clearance",
            "continue_length",
            "close_quarters_closing",
            "team_emergency_margin",
            "yield_max_wait",
            "yield_skip_time",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"CASParams.{name} must be a finite number >= 0, got {value!r}")
        if self.rejoin_max_angle >= 0.5 * math.pi:
            raise ValueError(f"CASParams.rejoin_max_angle must be below pi/2, got {self.rejoin_max_angle!r}")
        if int(self.replan_iterations) != self.replan_iterations or self.replan_iterations < 0:
            raise ValueError(
                f"CASParams.replan_iterations must be an integer >= 0, got {self.replan_iterations!r}"
            )


PAPER_SWITCHES_OFF: dict[str, Any] = {
    "colreg_bias": False,
    "plan_validation": False,
    "multi_vessel": False,
    "static_safety": False,
    "overtake": False,
    "tangential_rejoin": False,
    "team_replan": False,
    "overtake_reach": False,
    "overtake_lane": False,
    "emergency": False,
    "escape_static_hard": False,
    "team_emergency": False,
    "motion_arc": False,
    "escape_commit": False,
    "escape_hysteresis": False,
    "yield_wait_limit": False,
    "team_follow": False,
    "close_quarters_closing": 0.0,
}
"""The additions beyond the paper, all off: ``cas_paper`` is ``CASParams(**PAPER_SWITCHES_OFF)``."""
