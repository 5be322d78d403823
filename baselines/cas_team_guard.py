"""Imminent contact with a teammate: the trigger of the last-resort escape for teammates (``cas``,
beyond the paper; docs/cas_additions.md, "Last resort for teammates").

Teammates know each other only from their broadcasts (position, heading, surge speed, time). The
plan-level checks (the teammate yield, the close-quarters stop) act on predictions of plans and
can be late or blind: a craft on a local path crosses its mate's lane, or a craft released from
a close-quarters stop surges into the mate it stopped for. This guard looks only at the next
seconds of motion, from what both craft really do:

* own craft at ``p_o`` with velocity ``v_o = max(u, u_cmd) (cos theta, sin theta)`` (m/s): its
  heading ``theta``, the larger of its surge ``u`` and the surge ``u_cmd`` it is about to command
  (a stopped craft about to start counts as moving);
* teammate at its broadcast position advanced to now, ``p_m = p_B + v_m (t - t_B)``, with
  ``v_m = u_B (cos psi_B, sin psi_B)`` (constant velocity);
* with ``p = p_m - p_o``, ``w = v_o - v_m`` and ``L = 2 R_vh + m`` (``m`` the margin), contact
  at the first time the range drops below ``L``,
  ``t_c = (p.w - sqrt((p.w)^2 - |w|^2 (|p|^2 - L^2))) / |w|^2`` (s; 0 when already within
  ``L`` and closing, none when the discriminant is negative or ``p.w <= 0``); it is imminent
  when ``t_c <= T``.

Who acts (symmetric-safe, from the same geometry on both sides): the craft that gives way by
right of way (:func:`~marine_cas_env.cas.right_of_way.team_priority`: the one that sees the
other to starboard, overtaking, or both in head-on) acts once ``t_c <= T``; the stand-on craft
holds its plan unless ``t_c <= T / 2``, when contact is so close that both act.

How it acts: it **stops** (surge 0). On these slow craft a stop settles within metres (the
run-out ``u^2 / (2 a)``, ``a`` the braking deceleration), while a turn at 10 deg/s takes most
of the horizon; and since both craft of a pair run the same test, a teammate that keeps coming
meets the test itself within ``T / 2`` and stops as well: two stopped craft do not touch. The
one exception is a teammate that is already stopped (slower than ``moving``) when the own craft
is the one that should move on: a stand-on craft, or, when both give way to each other (head-on
or mutual port crossings), the craft of the higher index; it then turns away on the spot (surge
0, full yaw rate away from the teammate's bearing, to starboard when it is dead ahead) until
the motion it is about to command no longer meets the test, and moves on, while the teammate
waits. Without that, two craft stopped for each other would wait until the step limit. (The
velocity-space escape was tried for this and left out: its manoeuvre model flies the turn at the
current speed, zero here, while the craft gathers way during the turn, straight at the
teammate.)

In development runs an escape in velocity space for teammates that were both under way did
worse than stopping: each step's choice skims the edge of the other's velocity obstacle, both
turn at once, and the pair met more often than with no guard at all.

The test uses the surge about to be commanded, not only the current speed: a craft stopped
next to a teammate and released for one step surges a metre closer each time (seen in
development runs as a creep into the teammate), and it is that command the guard withholds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.cas.right_of_way import team_priority

FloatArray = NDArray[np.float64]


def _contact_time(p: FloatArray, w: FloatArray, limit: float) -> float:
    """First time (s) the range of a point at ``p`` (m) seen with relative velocity ``-w``
    (m/s) drops below ``limit`` (m): ``inf`` when it does not, 0 when within and closing."""
    closing = float(p @ w)
    ww = float(w @ w)
    if closing <= 0.0 or ww < 1e-12:
        return math.inf
    excess = float(p @ p) - limit * limit
    if excess <= 0.0:
        return 0.0
    disc = closing * closing - ww * excess
    return math.inf if disc < 0.0 else (closing - math.sqrt(disc)) / ww


@dataclass(frozen=True)
class TeammateContact:
    """One teammate the own craft must act for now.

    Attributes:
        agent: the teammate's agent name.
        time: ``t_c`` (s from now).
        go_round: the teammate is stopped and the own craft moves on round it (it turns away
            on the spot); otherwise the own craft stops.
        bearing: the teammate's bearing relative to the own heading (rad, counter-clockwise,
            in ``[-pi, pi)``).
    """

    agent: str
    time: float
    go_round: bool
    bearing: float


def teammate_contacts(
    own: FloatArray,
    own_index: int,
    commanded_surge: float,
    time: float,
    broadcasts: Mapping[str, Any],
    radius: float,
    horizon: float,
    margin: float,
    moving: float = 0.1,
) -> list[TeammateContact]:
    """The teammates this craft must act for now (see the module docstring).

    Args:
        own: own state ``[x, y, theta, u, v, r]``.
        own_index: the own craft's index (breaks the tie when both give way).
        commanded_surge: the surge reference (m/s) the craft is about to command.
        time: now (s).
        broadcasts: the teammates' latest messages by agent name.
        radius: ``R_vh`` (m), the same for every craft of the team.
        horizon: ``T`` (s).
        margin: ``m`` (m).
        moving: a teammate slower than this (m/s) is stopped.
    """
    speed = max(float(own[3]), float(commanded_surge), 0.0)
    heading = float(own[2])
    v_own = np.array([speed * math.cos(heading), speed * math.sin(heading)])
    limit = 2.0 * radius + margin
    out = []
    for agent, msg in broadcasts.items():
        v_mate = np.array([msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)])
        mate = np.asarray(msg.position, dtype=float) + v_mate * max(time - float(msg.time), 0.0)
        p = mate - own[:2]
        t_contact = _contact_time(p, v_own - v_mate, limit)
        if t_contact > horizon:
            continue
        yields = team_priority(own[:2], heading, mate, float(msg.heading))
        if not (yields or t_contact <= 0.5 * horizon):
            continue
        stopped = msg.speed <= moving
        mate_yields = team_priority(mate, float(msg.heading), own[:2], heading)
        moves_on = not yields or (mate_yields and own_index > int(msg.sender))
        bearing = (math.atan2(p[1], p[0]) - heading + math.pi) % (2.0 * math.pi) - math.pi
        out.append(TeammateContact(agent, t_contact, stopped and moves_on, bearing))
    return out
