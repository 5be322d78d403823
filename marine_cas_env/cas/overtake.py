"""An overtaking lane past a slower vessel ahead on the mission path (beyond the paper).

COLREG rule 13 lets the overtaking craft pass on either side and keep clear until it is past
and clear. The harmonic field of the paper's re-plan bulges far around the long virtual
obstacle of a vessel that is followed for minutes, and the dynamic window (``v0 / a + zeta``)
ends long before the craft is past: the local path rejoins beside the vessel and the next
decision re-plans, often to the other side. :func:`overtaking_lane` builds the pass directly
(``docs/cas_additions.md``, "Overtaking a slower vessel"): a lead-out to a lane parallel to the
path, the lane, and a lead-in back to the path once the craft is ``lead`` metres ahead of the
vessel, both leads at ``max_angle`` to the path.

Symbols (path parameter ``s`` in metres, tangent ``T(s)``, left normal ``n(s)``):

* ``e_o = (p_o - P(gamma)) . n(gamma)``: the craft's lateral offset; ``s_v`` the vessel's
  projection on the path, ``e_v = (p_v - P(s_v)) . n(s_v)`` its offset and ``v_a = v . T(s_v)``
  its speed along the path;
* side ``sigma = +1`` (pass to port of the vessel, the path's left) if ``e_o > e_v``, else
  ``-1`` (to starboard); lane offset ``d = e_v + sigma (eps + clearance)``;
* lead-out to ``P(g_a) + d n(g_a)``, ``g_a = gamma + |d - e_o| / tan(max_angle)``, of length
  ``L_1``; lead-in from ``P(g_b) + d n(g_b)`` to ``P(g_j)``, ``g_j = g_b + |d| / tan(max_angle)``,
  of length ``L_2 = |d| / sin(max_angle)``;
* at speed ``u`` the craft is at ``P(g_j)`` at ``T_j = (L_1 + g_b - g_a + L_2) / u``; the
  vessel, at constant velocity, at ``s_v + v_a T_j``. Requiring ``g_j - s_v - v_a T_j >= lead``:
  ``g_b = max(g_a, (lead + s_v - (g_j - g_b) + v_a (L_1 + L_2 - g_a) / u) / (1 - v_a / u))``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.guidance.path import Path

FloatArray = NDArray[np.float64]

__all__ = ["overtaking_lane"]


def _normal(path: Path, s: float) -> FloatArray:
    t = np.asarray(path.tangent(s), dtype=float).reshape(2)
    return np.array([-t[1], t[0]])


def overtaking_lane(
    path: Path,
    gamma: float,
    own_position: ArrayLike,
    vessel_position: ArrayLike,
    vessel_velocity: ArrayLike,
    speed: float,
    eps: float,
    clearance: float,
    lead: float,
    max_angle: float,
    tail: float,
    spacing: float = 2.0,
) -> tuple[FloatArray, float] | None:
    """The overtaking local path and its rejoin parameter, or None where it does not apply.

    Args:
        path: the mission path.
        gamma: the craft's path parameter (m).
        own_position: the craft's position (m, (2,)).
        vessel_position, vessel_velocity: the vessel's track (m, m/s, (2,)).
        speed: the craft's speed along the local path ``u`` (m/s, > 0).
        eps: the conflict distance of the prediction (m).
        clearance: extra lateral distance of the lane beyond ``eps`` (m).
        lead: how far ahead of the vessel the craft must be when it is back on the path (m).
        max_angle: angle of both leads to the path (rad, in (0, pi/2)).
        tail: length of path appended after the join, so the local path ends along it (m).
        spacing: vertex spacing along the lane (m).

    Returns:
        ``(points, g_j)``: the vertices (M, 2) from the craft to ``P(g_j + tail)`` and the
        rejoin parameter ``g_j``; None if the vessel is not ahead (``s_v <= gamma``), does not
        move along the path (``v_a <= 0``), is not slower than ``0.95 u``, or the pass would not
        end before the end of the path.
    """
    own = np.asarray(own_position, dtype=float).reshape(2)
    pv = np.asarray(vessel_position, dtype=float).reshape(2)
    vv = np.asarray(vessel_velocity, dtype=float).reshape(2)
    if not (speed > 0.0) or not (0.0 < max_angle < 0.5 * math.pi):
        raise ValueError(f"overtaking_lane: need speed > 0 and 0 < max_angle < pi/2, got {speed!r}, {max_angle!r}")
    s_v = float(path.project(pv).s)
    v_a = float(vv @ np.asarray(path.tangent(s_v), dtype=float).reshape(2))
    if s_v <= gamma or v_a <= 0.0 or v_a > 0.95 * speed:
        return None
    e_o = float((own - np.asarray(path.point(gamma), dtype=float).reshape(2)) @ _normal(path, gamma))
    e_v = float((pv - np.asarray(path.point(s_v), dtype=float).reshape(2)) @ _normal(path, s_v))
    sigma = 1.0 if e_o > e_v else -1.0
    d = e_v + sigma * (eps + clearance)
    tan_a = math.tan(max_angle)
    g_a = gamma + abs(d - e_o) / tan_a
    l_1 = math.hypot(g_a - gamma, d - e_o)
    run_in = abs(d) / tan_a
    l_2 = abs(d) / math.sin(max_angle)
    ratio = v_a / speed
    g_b = max(g_a, (lead + s_v - run_in + ratio * (l_1 + l_2 - g_a)) / (1.0 - ratio))
    g_j = g_b + run_in
    if g_j + tail >= path.length:
        return None
    n_lane = max(2, math.ceil((g_b - g_a) / spacing) + 1)
    lane_s = np.linspace(g_a, g_b, n_lane)
    lane = np.array([np.asarray(path.point(s), dtype=float).reshape(2) + d * _normal(path, float(s)) for s in lane_s])
    end = [np.asarray(path.point(g_j), dtype=float).reshape(2), np.asarray(path.point(g_j + tail), dtype=float).reshape(2)]
    points = np.vstack([own[None, :], lane, np.array(end)])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6])
    return points[keep], g_j
