"""Line-of-sight (LOS) path-following guidance (docs/design.md §3).

Given the projection of the craft on its path (closest point q at parameter s, path direction
``psi_P``, signed cross-track error ``e``, positive to the left/port, and curvature ``kappa``):

    chi_d = psi_P - atan(e / Delta)                        (desired course, rad)
    r_d   = sat( k_psi wrap(chi_d - theta) + u kappa , r_max )   (yaw-rate reference, rad/s)

``Delta`` is the lookahead distance (m; docs/design.md §3: 2 to 5 boat lengths) and ``k_psi`` the heading
gain (1/s). A craft left of the path (``e > 0``) is steered right, towards it; far from the path
the course approaches ``psi_P -+ pi/2`` (straight at the path), on it ``chi_d = psi_P``. The
optional curvature feed-forward ``u kappa`` is the yaw rate that keeps a craft moving at surge
``u`` on a path of curvature ``kappa``: it removes the steady-state cross-track error in turns.
With kinematics ``e_dot = u sin(theta - psi_P)`` on a straight leg and a heading that tracks
``chi_d``, ``e_dot = -u e / sqrt(e^2 + Delta^2)``: e decays to 0 (exponentially, rate u/Delta,
near the path).

The law only needs a :class:`~marine_cas_env.guidance.path.PathProjection`, so it works on any
:class:`~marine_cas_env.guidance.path.Path`: the nominal waypoint path, formation-offset paths
and re-planned local paths alike; the path's corners appear as jumps of ``psi_P`` (sharp corners)
or as curvature (fillets, sampled curves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.guidance.path import PathProjection

__all__ = ["LOSParams", "los_course", "los_yaw_rate"]


def _wrap(angle: float) -> float:
    """Wrap to (-pi, pi] with :func:`marine_cas_env.core.geometry.wrap_angle`, as a float."""
    return float(wrap_angle(angle))


@dataclass(frozen=True)
class LOSParams:
    """Gains of the LOS law.

    Attributes:
        lookahead: ``Delta`` (m) > 0. Smaller converges faster but overshoots more; docs/design.md §3
            suggests 2 to 5 boat lengths (default 8 m for the 2 m Otter).
        heading_gain: ``k_psi`` (1/s) > 0, the proportional gain on the course error.
        curvature_feedforward: add ``u kappa`` to the yaw-rate reference.
    """

    lookahead: float = 8.0
    heading_gain: float = 0.8
    curvature_feedforward: bool = True

    def __post_init__(self) -> None:
        for name in ("lookahead", "heading_gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"LOSParams.{name} must be a finite number > 0, got {value!r}")
        if not isinstance(self.curvature_feedforward, bool):
            raise ValueError(
                f"LOSParams.curvature_feedforward must be a bool, got {self.curvature_feedforward!r}"
            )


def los_course(projection: PathProjection, lookahead: float) -> float:
    """Desired course ``chi_d = wrap(psi_P - atan(e / Delta))`` (rad).

    Args:
        projection: the craft's projection on its path (``heading`` = psi_P, ``cross_track`` = e).
        lookahead: ``Delta`` (m) > 0.

    Raises:
        ValueError: a lookahead that is not finite and > 0.
    """
    if not (math.isfinite(lookahead) and lookahead > 0.0):
        raise ValueError(f"lookahead must be a finite number > 0, got {lookahead!r}")
    return _wrap(projection.heading - math.atan(projection.cross_track / lookahead))


def los_yaw_rate(
    projection: PathProjection,
    heading: float,
    surge_speed: float,
    params: LOSParams,
    max_yaw_rate: float,
) -> float:
    """Yaw-rate reference ``r_d = sat(k_psi wrap(chi_d - theta) + u kappa, r_max)`` (rad/s).

    Args:
        projection: the craft's projection on its path.
        heading: the craft's heading ``theta`` (rad, CCW from +x). Use the course over ground
            instead where sideslip or current matter.
        surge_speed: ``u`` (m/s), for the curvature feed-forward ``u kappa``.
        params: LOS gains.
        max_yaw_rate: ``r_max`` (rad/s) > 0; the result lies in ``[-r_max, r_max]``.

    Raises:
        ValueError: a ``max_yaw_rate`` that is not finite and > 0, or a non-finite heading / speed.
    """
    if not (math.isfinite(max_yaw_rate) and max_yaw_rate > 0.0):
        raise ValueError(f"max_yaw_rate must be a finite number > 0, got {max_yaw_rate!r}")
    if not (math.isfinite(heading) and math.isfinite(surge_speed)):
        raise ValueError(f"heading and surge_speed must be finite, got {heading!r}, {surge_speed!r}")
    chi_d = los_course(projection, params.lookahead)
    r = params.heading_gain * _wrap(chi_d - heading)
    if params.curvature_feedforward:
        r += surge_speed * projection.curvature
    return min(max(r, -max_yaw_rate), max_yaw_rate)
