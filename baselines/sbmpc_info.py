"""What the ``sbmpc`` controller reads from an info dict, in one place (docs/sbmpc.md, section 1).

The info format (tracks, broadcasts, polygons) is read only here, so a change of that format is
a change of :func:`read_info` alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.env.info import info_view

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int_]

_NO_POINTS = np.empty((0, 2))


@dataclass(frozen=True)
class Perception:
    """Everything the controller reads from one info dict (:func:`read_info`).

    Attributes:
        time: ``t_0`` (s).
        own_state: ``[x, y, theta, u, v, r]`` (m, rad, m/s, rad/s).
        track_ids: contact ids of the tracks (O,).
        track_time: time of each track estimate (O,) (s).
        track_position: estimated positions (O, 2) (m) at ``track_time``.
        track_velocity: estimated velocities (O, 2) (m/s).
        track_radius: obstacle radii (O,) (m).
        track_sigma: largest position standard deviation of each track (O,) (m).
        mate_position: teammates' broadcast positions (M, 2) (m), extrapolated to ``time``.
        mate_heading: broadcast headings (M,) (rad).
        mate_speed: broadcast speeds (M,) (m/s).
        mate_gamma: broadcast path parameters (M,) (m).
        polygons: polygons seen so far, id -> (V, 2) vertices (m).
    """

    time: float
    own_state: FloatArray
    track_ids: IntArray
    track_time: FloatArray
    track_position: FloatArray
    track_velocity: FloatArray
    track_radius: FloatArray
    track_sigma: FloatArray
    mate_position: FloatArray
    mate_heading: FloatArray
    mate_speed: FloatArray
    mate_gamma: FloatArray
    polygons: Mapping[int, FloatArray]


def read_info(info: Mapping[str, Any], full: bool = True) -> Perception:
    """The one place that reads an info dict (own state, tracks, broadcasts, polygons).

    Tracks are :class:`~marine_cas_env.tracking.base.TrackEstimate` objects, broadcasts
    :class:`~marine_cas_env.core.comms.Broadcast` objects; a teammate's position is extrapolated
    from its broadcast time at its broadcast heading and speed. With ``full=False`` (a step
    without a decision) only the time, the own state, the track ids, the teammates' gammas and
    the polygon ids are read; the other arrays are empty.
    """
    info = info_view(info)  # the env's padded arrays as TrackEstimate / Broadcast objects
    now = float(info.get("time", 0.0))
    state = np.asarray(info["own_state"], dtype=float)
    tracks = list(info.get("tracks", ()))
    n = len(tracks)
    ids = np.fromiter((t.track_id for t in tracks), dtype=int, count=n)
    if not full:
        gammas = np.fromiter((b.gamma for b in info.get("broadcasts", {}).values()), dtype=float)
        polys = {int(k): _NO_POINTS for k in info.get("static_obstacles", {})}
        e1, e2 = np.empty(0), np.empty((0, 2))
        return Perception(now, state, ids, e1, e2, e2, e1, e1, e2, e1, e1, gammas, polys)
    t_time = np.fromiter((t.time for t in tracks), dtype=float, count=n)
    pos = np.array([t.position for t in tracks], dtype=float).reshape(n, 2)
    vel = np.array([t.velocity for t in tracks], dtype=float).reshape(n, 2)
    rad = np.fromiter((t.radius for t in tracks), dtype=float, count=n)
    cov = np.array([t.position_cov for t in tracks], dtype=float).reshape(n, 2, 2)
    half_trace = 0.5 * (cov[:, 0, 0] + cov[:, 1, 1])
    half_diff = 0.5 * (cov[:, 0, 0] - cov[:, 1, 1])
    sigma = np.sqrt(np.maximum(half_trace + np.hypot(half_diff, cov[:, 0, 1]), 0.0))  # largest eigenvalue
    msgs = list(info.get("broadcasts", {}).values())
    m = len(msgs)
    m_head = np.fromiter((b.heading for b in msgs), dtype=float, count=m)
    m_speed = np.fromiter((b.speed for b in msgs), dtype=float, count=m)
    m_age = np.fromiter((max(now - b.time, 0.0) for b in msgs), dtype=float, count=m)
    m_pos = np.array([b.position for b in msgs], dtype=float).reshape(m, 2)
    m_pos = m_pos + (m_speed * m_age)[:, None] * np.stack([np.cos(m_head), np.sin(m_head)], axis=1)
    m_gamma = np.fromiter((b.gamma for b in msgs), dtype=float, count=m)
    polygons = {int(k): np.asarray(v, dtype=float) for k, v in info.get("static_obstacles", {}).items()}
    return Perception(now, state, ids, t_time, pos, vel, rad, sigma, m_pos, m_head, m_speed, m_gamma, polygons)
