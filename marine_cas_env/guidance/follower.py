"""Cooperative path following of one craft: projection + gamma coordination + LOS.

Per decision step, from what the craft legitimately knows (own pose, own path, teammates'
broadcast gammas):

1. ``gamma_i``: projection of the craft on the path it is following (its formation path, or a
   re-planned local path handed in by an avoider), searched in a window about the last value;
2. ``v_c,i = -k_c tanh(sum_j (gamma_i - gamma_j) / gamma_s)`` (:mod:`.coordination`);
3. ``u_d = clip(h_i (v_L + v_c,i), 0, u_max)`` with ``h_i = |dp_i/dgamma|``;
4. ``r_d = sat(k_psi wrap(chi_d - theta) + u kappa)``, ``chi_d = psi_P - atan(e / Delta)`` (:mod:`.los`).

The avoiders reuse this class: they replace the path (re-planning) or the speed (speed
correction) while coordination keeps running, as the paper's supervisor prescribes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.guidance.coordination import CoordinationParams, coordination_correction, desired_surge
from marine_cas_env.guidance.los import LOSParams, los_yaw_rate
from marine_cas_env.guidance.path import Path, PathProjection

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FollowerParams:
    """Gains of cooperative path following.

    Attributes:
        los: line-of-sight guidance gains.
        coordination: gamma coordination gains.
        projection_window: half-width of the gamma window searched each step (m).
    """

    los: LOSParams = field(default_factory=LOSParams)
    coordination: CoordinationParams = field(default_factory=CoordinationParams)
    projection_window: float = 60.0


@dataclass(frozen=True)
class FollowerCommand:
    """References computed by the follower, with the quantities behind them.

    Attributes:
        surge: surge-speed reference u_d (m/s).
        yaw_rate: yaw-rate reference r_d (rad/s).
        projection: the craft's projection on the path followed.
        coordination_speed: v_c,i (m/s).
    """

    surge: float
    yaw_rate: float
    projection: PathProjection
    coordination_speed: float


class CooperativePathFollower:
    """Path following with gamma coordination for one craft.

    Args:
        path: the craft's formation path p_i(gamma).
        mission_speed: v_L (m/s).
        max_speed: u_max (m/s).
        max_yaw_rate: r_max (rad/s).
        params: gains.
    """

    def __init__(
        self,
        path: Path,
        mission_speed: float,
        max_speed: float,
        max_yaw_rate: float,
        params: FollowerParams | None = None,
    ) -> None:
        self.path = path
        self.mission_speed = mission_speed
        self.max_speed = max_speed
        self.max_yaw_rate = max_yaw_rate
        self.params = params or FollowerParams()
        self._hint: float | None = None

    def reset(self, gamma: float | None = None) -> None:
        """Forget the projection hint (``gamma`` seeds it, e.g. the start parameter)."""
        self._hint = gamma

    def project(
        self, position: FloatArray, path: Path | None = None, hint: float | None = None
    ) -> PathProjection:
        """Projection on ``path`` (default the formation path, whose hint is remembered)."""
        target = path or self.path
        if target is self.path:
            proj = target.project(position, s_hint=self._hint, window=self.params.projection_window)
            self._hint = proj.s
            return proj
        return target.project(
            position, s_hint=hint, window=None if hint is None else self.params.projection_window
        )

    def command(
        self,
        own_state: FloatArray,
        neighbour_gammas: Sequence[float],
        local_path: Path | None = None,
        local_hint: float | None = None,
        speed_override: float | None = None,
    ) -> FollowerCommand:
        """References for this step.

        Args:
            own_state: [x, y, heading, u, v, r].
            neighbour_gammas: gammas received from teammates (m).
            local_path: a re-planned path to steer along instead of the formation path.
            local_hint: projection hint on ``local_path``.
            speed_override: a surge reference imposed by an avoider (m/s); coordination is
                still computed and reported.
        """
        position = own_state[:2]
        mission = self.project(position)
        v_c = coordination_correction(mission.s, neighbour_gammas, self.params.coordination)
        surge = desired_surge(mission.speed_factor, self.mission_speed, v_c, self.max_speed)
        if speed_override is not None:
            surge = min(max(float(speed_override), 0.0), self.max_speed)
        steer = mission if local_path is None else self.project(position, local_path, local_hint)
        r = los_yaw_rate(steer, float(own_state[2]), float(own_state[3]), self.params.los, self.max_yaw_rate)
        return FollowerCommand(surge=surge, yaw_rate=r, projection=steer, coordination_speed=v_c)
