"""What one CAS controller keeps between decisions: the unpacked inputs of a step and the maneuver in
progress (a local path or a speed-corrected schedule), and a point-thinning helper."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.cas.speed_correction import SpeedCorrection
from marine_cas_env.guidance.path import SampledPath

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CASInputs:
    """What one decision reads from the env's info dict (:meth:`CASController._unpack`).

    Attributes:
        time: simulation time (s).
        own: own state ``[x, y, theta, u, v, r]``.
        contacts: this step's radar contacts (for the tracker).
        broadcasts: teammates' messages by agent name.
        statics: known polygons, id -> (V, 2) vertices.
    """

    time: float
    own: FloatArray
    contacts: Any
    broadcasts: Mapping[str, Any]
    statics: Mapping[int, FloatArray]


@dataclass
class Maneuver:
    """The avoidance maneuver being executed."""

    kind: str  # "speed" or "replan"
    speed: SpeedCorrection | None = None
    local_path: SampledPath | None = None
    #: The local path continued along the mission path (plan validation): what the craft
    #: follows after the local path's end, for the prediction (same parameter on the local part).
    plan_path: SampledPath | None = None
    local_hint: float = 0.0
    rejoin_gamma: float = 0.0
    virtual_obstacles: list[FloatArray] = field(default_factory=list)
    #: What each of ``virtual_obstacles`` is: ``"sweep"`` (the paper's static virtual obstacle,
    #: the swept conflict) or ``"colreg_barrier"`` (the port-side barrier, beyond the paper).
    virtual_kinds: list[str] = field(default_factory=list)
    goal: FloatArray | None = None
    projection_memo: tuple[tuple[float, float, float], float] | None = None
    local_done: bool = False
    covered: frozenset[int] = frozenset()
    #: The vessel an overtaking lane passes (``overtake_lane``), or None, and its velocity
    #: when the lane was planned (m/s).
    lane_track: int | None = None
    lane_velocity: FloatArray | None = None


def thin_points(points: FloatArray, spacing: float) -> FloatArray:
    """Keep polyline points at least ``spacing`` apart (the ends always kept).

    The swept-disk polygon of a sweep sampled every ``eps / 2`` differs from the exact sweep by
    less than ``eps (1 - cos(asin(1/4)))``, about 3 % of ``eps``, and is much cheaper to build.
    """
    if len(points) <= 2:
        return points
    keep = [0]
    for k in range(1, len(points) - 1):
        if np.hypot(*(points[k] - points[keep[-1]])) >= spacing:
            keep.append(k)
    keep.append(len(points) - 1)
    return points[keep]
