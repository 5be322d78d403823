"""Vessel parameters and the navigation state of one craft.

Defaults are the Otter-class USV of docs/design.md §2. Teams may be heterogeneous: every craft
carries its own :class:`VesselParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

DYNAMICS_MODELS = ("kinematic", "otter")


@dataclass(frozen=True)
class VesselParams:
    """Physical and control limits of one autonomous surface craft.

    Attributes:
        length: hull length (m), used for drawing.
        beam: hull beam (m), used for drawing.
        radius: collision radius R_vh (m): the craft is the disk of this radius about its centre.
        cruise_speed: nominal mission surge speed (m/s).
        max_speed: surge-speed limit u_max (m/s); the action's surge reference spans [0, u_max].
        max_yaw_rate: yaw-rate limit r_max (rad/s); the action's yaw-rate reference spans
            [-r_max, r_max].
        max_deceleration: maximum braking deceleration a (m/s^2), used by the dynamic window.
        surge_time_constant: first-order surge lag T_u (s) of the kinematic model.
        yaw_time_constant: first-order yaw-rate lag T_r (s) of the kinematic model.
        dynamics: ``"kinematic"`` (unicycle with first-order lags, default) or ``"otter"``
            (3-DOF Fossen model of the Otter USV).
    """

    length: float = 2.0
    beam: float = 1.08
    radius: float = 1.2
    cruise_speed: float = 1.5
    max_speed: float = 3.0
    max_yaw_rate: float = math.radians(10.0)
    max_deceleration: float = 0.5
    surge_time_constant: float = 1.1
    yaw_time_constant: float = 1.0
    dynamics: str = "kinematic"

    def __post_init__(self) -> None:
        positive = (
            "length",
            "beam",
            "radius",
            "cruise_speed",
            "max_speed",
            "max_yaw_rate",
            "max_deceleration",
            "surge_time_constant",
            "yaw_time_constant",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"VesselParams.{name} must be a finite number > 0, got {value!r}")
        if self.cruise_speed > self.max_speed:
            raise ValueError(
                f"VesselParams.cruise_speed ({self.cruise_speed} m/s) exceeds max_speed ({self.max_speed} m/s)"
            )
        if self.dynamics not in DYNAMICS_MODELS:
            raise ValueError(f"VesselParams.dynamics must be one of {DYNAMICS_MODELS}, got {self.dynamics!r}")

    @property
    def min_turn_radius(self) -> float:
        """Turning radius at cruise speed and full yaw rate, u / r_max (m)."""
        return self.cruise_speed / self.max_yaw_rate
