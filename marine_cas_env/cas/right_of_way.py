"""Right of way: COLREG encounter classes and the team rule (docs/design.md §4.6, paper section 4.3).

Geometry (docs/design.md §1): project frame x east, y north, headings ``theta`` counter-clockwise
from +x. Relative bearings are maritime, clockwise from the bow, starboard positive, in
(-pi, pi], and come from :func:`marine_cas_env.core.geometry.relative_bearing` (the one
conversion). Symbols:

* ``beta_t`` = bearing of the target seen from own ship (relative to own heading);
* ``beta_o`` = bearing of own ship seen from the target (relative to the target's course);
* ``dc = wrap(target_course - own_heading)``, the course difference.

Sectors (one published set, docs/design.md §4.6; the head-on half-width is chosen as 6 deg, inside the
5..10 deg that the literature uses, and the beam sector edge is 112.5 deg = 22.5 deg abaft the
beam, the sternlight sector of COLREG rule 21):

1. ``NONE`` if velocities are given and the range is opening (``p_r . v_r >= 0``), or if each
   ship is abaft the other's beam (``|beta_t| > 112.5`` and ``|beta_o| > 112.5``: moving apart).
2. ``HEAD_ON`` (rule 14) if ``|beta_t| <= s_h``, ``|beta_o| <= s_h`` and
   ``|wrap(dc - pi)| <= course_tolerance`` (nearly reciprocal courses).
3. ``OVERTAKING`` (rule 13, own ship overtakes, gives way) if own ship is more than 22.5 deg
   abaft the target's beam, ``|beta_o| > 112.5 deg`` (``beta_o`` in (112.5, 247.5) deg as a
   0..360 bearing), and the target is not abaft own's beam; with speeds given the range must
   also be closing (own ship faster along the line of sight).
4. ``OVERTAKEN`` (own ship is being overtaken, stands on): the mirror case, ``|beta_t| > 112.5``.
5. Crossing (rule 15): ``CROSSING_GIVE_WAY`` if the target is on own starboard side,
   ``s_h < beta_t <= 112.5 deg``; ``CROSSING_STAND_ON`` if on the port side,
   ``-112.5 <= beta_t < -s_h``. A target nearly ahead (``|beta_t| <= s_h``) but not head-on is
   crossing ahead, and the target's view decides: own ship on the target's port side
   (``beta_o < 0``) means the target has own ship to port and stands on, so own ship gives way;
   ``beta_o > 0`` means the target has own ship to starboard and gives way, so own ship stands on.

Versus a non-team vessel the team always gives way (:func:`gives_way_to_obstacle`, docs/design.md §4.6);
the class is still computed for the COLREG-compliance metrics and as a bias for the re-planned
side (:func:`preferred_pass_side`). Between team members the paper's rule "priority to the
vehicle on a starboard track" is COLREG rule 15 (:func:`team_priority`).

Nautical sources (Imazu, COLREG papers) use X north, Y east, psi clockwise from north (deg):
``x = Y``, ``y = X``, ``theta = pi/2 - psi`` (:func:`nautical_to_project`,
:func:`project_to_nautical`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.geometry import nautical_to_project as nautical_to_project_rad
from marine_cas_env.core.geometry import relative_bearing, wrap_angle

__all__ = [
    "Encounter",
    "RightOfWayParams",
    "encounter_bearings",
    "classify_encounter",
    "gives_way_to_obstacle",
    "team_priority",
    "preferred_pass_side",
    "nautical_to_project",
    "project_to_nautical",
]


class Encounter(enum.Enum):
    """COLREG encounter class, from own ship's point of view."""

    HEAD_ON = "head_on"
    CROSSING_GIVE_WAY = "crossing_give_way"
    CROSSING_STAND_ON = "crossing_stand_on"
    OVERTAKING = "overtaking"
    OVERTAKEN = "overtaken"
    NONE = "none"


@dataclass(frozen=True)
class RightOfWayParams:
    """Sector limits of the encounter classification (rad).

    Attributes:
        head_on_sector: half-width ``s_h`` of the head-on sector about the bow (default 6 deg).
        head_on_course_tolerance: largest ``|wrap(dc - pi)|`` for nearly reciprocal courses
            (default 12 deg, the most that two bearings within ``+-s_h`` allow).
        abaft_beam: bearing beyond which a ship is abaft the other's beam (default
            112.5 deg = 22.5 deg abaft the beam).
    """

    head_on_sector: float = math.radians(6.0)
    head_on_course_tolerance: float = math.radians(12.0)
    abaft_beam: float = math.radians(112.5)

    def __post_init__(self) -> None:
        for name in ("head_on_sector", "head_on_course_tolerance", "abaft_beam"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < math.pi):
                raise ValueError(f"RightOfWayParams.{name} must be in (0, pi) rad, got {value!r}")
        if self.head_on_sector >= self.abaft_beam:
            raise ValueError(
                f"RightOfWayParams.head_on_sector ({self.head_on_sector}) must be smaller than "
                f"abaft_beam ({self.abaft_beam})"
            )


def encounter_bearings(
    own_position: ArrayLike, own_heading: float, target_position: ArrayLike, target_course: float
) -> tuple[float, float, float]:
    """``(beta_t, beta_o, dc)``: the target's bearing from own ship, own ship's bearing from the
    target (both clockwise from the respective bow, starboard positive, rad) and the course
    difference ``wrap(target_course - own_heading)``."""
    beta_t = float(relative_bearing(own_position, own_heading, target_position))
    beta_o = float(relative_bearing(target_position, target_course, own_position))
    dc = float(wrap_angle(target_course - own_heading))
    return beta_t, beta_o, dc


def classify_encounter(
    own_position: ArrayLike,
    own_heading: float,
    target_position: ArrayLike,
    target_course: float,
    params: RightOfWayParams = RightOfWayParams(),
    *,
    own_speed: float | None = None,
    target_speed: float | None = None,
) -> Encounter:
    """COLREG encounter class of a target, from own ship's point of view (see the module doc).

    Args:
        own_position: own position [x, y] (m, project frame).
        own_heading: own heading (rad, CCW from +x).
        target_position: target position [x, y] (m).
        target_course: target course over ground (rad, CCW from +x).
        params: sector limits.
        own_speed: own speed (m/s). With ``target_speed`` it enables the closing test: an
            opening range gives ``NONE``, and overtaking needs a closing range.
        target_speed: target speed (m/s).
    """
    beta_t, beta_o, dc = encounter_bearings(own_position, own_heading, target_position, target_course)
    if own_speed is not None and target_speed is not None:
        p_r = np.asarray(target_position, dtype=float) - np.asarray(own_position, dtype=float)
        v_r = (
            target_speed * math.cos(target_course) - own_speed * math.cos(own_heading),
            target_speed * math.sin(target_course) - own_speed * math.sin(own_heading),
        )
        if float(p_r[0] * v_r[0] + p_r[1] * v_r[1]) >= 0.0:
            return Encounter.NONE
    return _classify_bearings(beta_t, beta_o, dc, params)


def _classify_bearings(beta_t: float, beta_o: float, dc: float, params: RightOfWayParams) -> Encounter:
    """The sector rules of :func:`classify_encounter` from :func:`encounter_bearings`' output."""
    s_h = params.head_on_sector
    beam = params.abaft_beam
    own_abaft = abs(beta_o) > beam  # own ship abaft the target's beam
    target_abaft = abs(beta_t) > beam  # target abaft own ship's beam
    if own_abaft and target_abaft:
        return Encounter.NONE
    if (
        abs(beta_t) <= s_h
        and abs(beta_o) <= s_h
        and abs(float(wrap_angle(dc - math.pi))) <= params.head_on_course_tolerance
    ):
        return Encounter.HEAD_ON
    if own_abaft:
        return Encounter.OVERTAKING
    if target_abaft:
        return Encounter.OVERTAKEN
    if beta_t > s_h:
        return Encounter.CROSSING_GIVE_WAY
    if beta_t < -s_h:
        return Encounter.CROSSING_STAND_ON
    # Target nearly ahead but not head-on: decided from the target's side.
    return Encounter.CROSSING_GIVE_WAY if beta_o < 0.0 else Encounter.CROSSING_STAND_ON


def gives_way_to_obstacle(encounter: Encounter) -> bool:
    """Whether a team craft gives way to a non-team vessel: always (docs/design.md §4.6, paper 4.3).

    The team's craft are the burdened party whatever the COLREG class (the paper's "primary
    drive for the vehicle is to give right of way to an obstacle"); the class is kept for the
    metrics (e.g. a stand-on situation in which the craft gave way anyway).
    """
    del encounter  # the answer does not depend on the class
    return True


def team_priority(
    own_position: ArrayLike,
    own_heading: float,
    mate_position: ArrayLike,
    mate_heading: float,
    params: RightOfWayParams = RightOfWayParams(),
) -> bool:
    """True if own craft must give way to a teammate (the craft on the starboard track has priority).

    The paper's rule is COLREG rule 15: a craft that sees its mate on its starboard side
    (``s_h < beta_t <= 112.5 deg``) gives way. Completed with the rest of COLREG so that every
    conflicting pair has a burdened craft: head-on (rule 14) both give way (each turns to
    starboard); the overtaking craft gives way (rule 13); and when each sees the other on its
    port side outside the head-on sector (no one has the other to starboard, rule 15 is silent)
    both give way as in head-on. Exactly one craft of a crossing pair gives way (unless each sees
    the other to starboard, then both do). Pure geometry: call it for a mate with a predicted
    conflict.
    """
    beta_t, beta_o, dc = encounter_bearings(own_position, own_heading, mate_position, mate_heading)
    enc = _classify_bearings(beta_t, beta_o, dc, params)  # = classify_encounter(...) (no closing test)
    if enc in (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY, Encounter.OVERTAKING):
        return True
    s_h = params.head_on_sector
    mutual_port = enc is Encounter.CROSSING_STAND_ON and -params.abaft_beam <= beta_o < -s_h and beta_t < -s_h
    return mutual_port


def preferred_pass_side(encounter: Encounter) -> Literal["starboard"] | None:
    """Side to turn to when re-planning, as a bias: ``"starboard"`` (alter course to starboard,
    i.e. turn right) in head-on (rule 14: pass port to port) and when giving way in a crossing
    (rule 15: pass astern of the stand-on vessel; no port turn); ``None`` (no preference)
    otherwise."""
    if encounter in (Encounter.HEAD_ON, Encounter.CROSSING_GIVE_WAY):
        return "starboard"
    return None


def nautical_to_project(
    X: ArrayLike, Y: ArrayLike, psi_deg: ArrayLike
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float, NDArray[np.float64] | float]:
    """Nautical (X north, Y east, psi clockwise from north, deg) to project coordinates.

    ``x = Y``, ``y = X``, ``theta = wrap(pi/2 - radians(psi))`` (rad, CCW from +x, in (-pi, pi]).
    Floats in give floats out; arrays broadcast.
    """
    Xa = np.asarray(X, dtype=float)
    Ya = np.asarray(Y, dtype=float)
    if Xa.ndim == 0 and Ya.ndim == 0 and np.ndim(psi_deg) == 0:
        return nautical_to_project_rad(float(Xa), float(Ya), math.radians(float(psi_deg)))
    theta = wrap_angle(math.pi / 2.0 - np.radians(np.asarray(psi_deg, dtype=float)))
    x = Ya.copy()
    y = Xa.copy()
    return x, y, theta


def project_to_nautical(
    x: ArrayLike, y: ArrayLike, theta: ArrayLike
) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float, NDArray[np.float64] | float]:
    """Inverse of :func:`nautical_to_project`: ``X = y``, ``Y = x``,
    ``psi = degrees(pi/2 - theta)`` mod 360 (deg, in [0, 360))."""
    xa = np.asarray(x, dtype=float)
    ya = np.asarray(y, dtype=float)
    psi = np.mod(np.degrees(math.pi / 2.0 - np.asarray(theta, dtype=float)), 360.0)
    psi = np.where(psi >= 360.0, 0.0, psi)
    X = float(ya) if ya.ndim == 0 else ya.copy()
    Y = float(xa) if xa.ndim == 0 else xa.copy()
    return X, Y, (float(psi) if psi.ndim == 0 else psi)
