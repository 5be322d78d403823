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

How it acts: it **stops** (surge 0) when that clears the contact, i.e. when the teammate, on
its constant velocity, stays at least ``L`` from the point where the own craft comes to rest,
``p_o + (u^2 / (2 a)) (cos theta, sin theta)`` (``a`` the braking deceleration), over ``T``, and
the teammate is under way (faster than ``moving``): on these slow craft a stop settles within
metres and leaves the stand-on craft a still obstacle to pass, while a turn at 10 deg/s takes
most of the horizon. Otherwise (stopping does not clear, or the teammate is itself stopped, so
that two stopped craft would wait for each other forever) it takes the velocity-space escape
(:mod:`baselines.cas_emergency`), with reciprocal velocity obstacles for teammates when both act.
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
        both: ``t_c <= T / 2``: both craft act.
        stop_clears: stopping clears the contact and the teammate is under way.
    """

    agent: str
    time: float
    both: bool
    stop_clears: bool


def teammate_contacts(
    own: FloatArray,
    commanded_surge: float,
    time: float,
    broadcasts: Mapping[str, Any],
    radius: float,
    max_deceleration: float,
    horizon: float,
    margin: float,
    moving: float = 0.1,
) -> list[TeammateContact]:
    """The teammates this craft must act for now (see the module docstring).

    Args:
        own: own state ``[x, y, theta, u, v, r]``.
        commanded_surge: the surge reference (m/s) the craft is about to command.
        time: now (s).
        broadcasts: the teammates' latest messages by agent name.
        radius: ``R_vh`` (m), the same for every craft of the team.
        max_deceleration: ``a`` (m/s^2, > 0).
        horizon: ``T`` (s).
        margin: ``m`` (m).
        moving: a teammate slower than this (m/s) is stopped.
    """
    u = max(float(own[3]), 0.0)
    speed = max(u, float(commanded_surge))
    c, s = math.cos(float(own[2])), math.sin(float(own[2]))
    v_own = np.array([speed * c, speed * s])
    rest = (u * u / (2.0 * max_deceleration)) * np.array([c, s])
    limit = 2.0 * radius + margin
    out = []
    for agent, msg in broadcasts.items():
        v_mate = np.array([msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)])
        p = np.asarray(msg.position, dtype=float) + v_mate * max(time - float(msg.time), 0.0) - own[:2]
        t_contact = _contact_time(p, v_own - v_mate, limit)
        if t_contact > horizon:
            continue
        both = t_contact <= 0.5 * horizon
        if both or team_priority(own[:2], float(own[2]), p + own[:2], float(msg.heading)):
            stop_clears = msg.speed > moving and _contact_time(p - rest, -v_mate, limit) > horizon
            out.append(TeammateContact(agent, t_contact, both, stop_clears))
    return out
