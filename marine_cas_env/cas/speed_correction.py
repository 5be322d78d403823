"""Speed correction by a virtual vehicle on the path parameter (docs/design.md §4.5, paper section 4.2).

Temporal deconfliction: the craft keeps its path but changes the rate of its path parameter
``gamma`` so that it reaches the start of the conflict stretch only after the obstacle has left.

* ``gamma0`` the own parameter at ``t0``; ``gamma_g = gamma_i - margin`` where ``gamma_i`` is the
  parameter at which the conflict starts (``P_v(t_i) = P_v(gamma_g)`` in the paper, here the first
  path point that the obstacle's ``eps``-disk overlaps, :class:`ConflictPrediction.gamma_i`);
  ``t_g >= t_f + margin``.
* Virtual vehicle: ``V_d = (gamma_g - gamma0) / (t_g - t0)``,
  ``gamma_d(t) = gamma0 + V_d (t - t0)``.
* Control law: ``v = V_d - k (gamma - gamma_d(t))``, ``k > 0``, saturated to ``[0, v_max]``.
  With ``e = gamma - gamma_d`` and ``gamma_dot = v``: ``e_dot = v - V_d = -k e``, so
  ``e(t) = e(t_s) exp(-k (t - t_s))`` while unsaturated.
* Arrival no earlier than ``t_g``: if ``e > 0`` (the craft ahead of the virtual vehicle), the
  unsaturated law would put it at ``gamma_g + e(t_g) > gamma_g`` at ``t_g``, i.e. early. So while
  ``t < t_g`` the rate is also capped at ``(gamma_g - gamma) / (t_g - t)`` (the rate that
  arrives exactly at ``t_g``) when ``e > 0``, and is 0 at or past ``gamma_g``. The cap equals
  ``V_d - e / (t_g - t)``: it is inactive while ``t_g - t > 1 / k`` (so the exponential decay
  holds there); closer to ``t_g`` it keeps the craft from reaching ``gamma_g`` before ``t_g``.
  For ``e <= 0`` the linear error dynamics never cross zero, ``gamma <= gamma_d <= gamma_g``
  until ``t_g``, and no cap is needed (saturation at ``v_max`` only delays the arrival).
* Stop case: ``gamma_g <= gamma0`` (already at or past the point to stop at): hold,
  ``v = 0`` until ``t_g``.

``rate`` returns ``gamma_dot``, the rate of the path parameter; the caller turns it into a
surge reference ``u = h(gamma) gamma_dot`` (``h = path.speed_factor(gamma)``, 1 on arc-length
paths). After ``t_g`` (:meth:`SpeedCorrection.finished`) the law keeps running beyond ``gamma_g``
(the virtual vehicle continues at ``V_d``; 0 in the stop case) until the supervisor resumes the
mission speed profile, which it does once the obstacle is harmless.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from marine_cas_env.cas.prediction import ConflictPrediction

__all__ = ["SpeedCorrectionParams", "SpeedCorrection"]


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class SpeedCorrectionParams:
    """Parameters of the speed correction.

    Attributes:
        gain: ``k`` of ``v = V_d - k (gamma - gamma_d)`` (1/s, > 0).
        gamma_margin: ``gamma_g = gamma_i - gamma_margin`` (path units, >= 0; m on arc-length
            paths).
        time_margin: ``t_g = t_f + time_margin`` (s, >= 0).
    """

    gain: float = 0.3
    gamma_margin: float = 5.0
    time_margin: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain > 0.0):
            raise ValueError(f"SpeedCorrectionParams.gain must be a finite number > 0, got {self.gain!r}")
        for name in ("gamma_margin", "time_margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"SpeedCorrectionParams.{name} must be a finite number >= 0, got {value!r}")


class SpeedCorrection:
    """The virtual vehicle ``gamma_d(t) = gamma0 + V_d (t - t0)`` and the law that tracks it.

    Args:
        t0: start time (s).
        gamma0: own parameter at ``t0``.
        gamma_g: parameter to reach no earlier than ``t_g``. ``gamma_g <= gamma0`` is the stop
            case (hold at the current parameter until ``t_g``).
        t_g: arrival time (s), ``> t0``.
        max_rate: ``v_max``, the largest ``gamma_dot`` (path units per second, > 0).
        gain: ``k`` (1/s, > 0).

    Raises:
        ValueError: non-finite input, ``t_g <= t0``, ``max_rate <= 0`` or ``gain <= 0``.
    """

    def __init__(
        self, t0: float, gamma0: float, gamma_g: float, t_g: float, max_rate: float, gain: float = 0.3
    ) -> None:
        self.t0 = _finite("t0", t0)
        self.gamma0 = _finite("gamma0", gamma0)
        self.gamma_g = _finite("gamma_g", gamma_g)
        self.t_g = _finite("t_g", t_g)
        self.max_rate = _finite("max_rate", max_rate)
        self.gain = _finite("gain", gain)
        if self.t_g <= self.t0:
            raise ValueError(f"t_g ({self.t_g}) must be later than t0 ({self.t0})")
        if self.max_rate <= 0.0:
            raise ValueError(f"max_rate must be > 0, got {self.max_rate}")
        if self.gain <= 0.0:
            raise ValueError(f"gain must be > 0, got {self.gain}")
        #: Stop case: ``gamma_g <= gamma0``, hold (``v = 0``) until ``t_g``.
        self.is_stop = self.gamma_g <= self.gamma0
        #: ``V_d = (gamma_g - gamma0) / (t_g - t0)`` (0 in the stop case).
        self.v_d = 0.0 if self.is_stop else (self.gamma_g - self.gamma0) / (self.t_g - self.t0)

    @classmethod
    def from_prediction(
        cls,
        prediction: ConflictPrediction,
        t0: float,
        gamma0: float,
        max_rate: float,
        params: SpeedCorrectionParams = SpeedCorrectionParams(),
    ) -> SpeedCorrection:
        """The correction for a predicted conflict: ``gamma_g = gamma_i - margin``,
        ``t_g = t_f + margin``.

        Raises:
            ValueError: the prediction has no collision (no conflict interval), or ``t_g <= t0``.
        """
        if not prediction.collision or prediction.gamma_i is None or prediction.t_f is None:
            raise ValueError("speed correction needs a prediction with a collision (conflict interval)")
        return cls(
            t0=t0,
            gamma0=gamma0,
            gamma_g=prediction.gamma_i - params.gamma_margin,
            t_g=prediction.t_f + params.time_margin,
            max_rate=max_rate,
            gain=params.gain,
        )

    @classmethod
    def stop(
        cls, t0: float, gamma0: float, t_g: float, max_rate: float, gain: float = 0.3
    ) -> SpeedCorrection:
        """The stop case explicitly: hold at ``gamma0`` (``v = 0``) until ``t_g``."""
        return cls(t0, gamma0, gamma0, t_g, max_rate, gain)

    def gamma_d(self, t: float) -> float:
        """Virtual vehicle ``gamma_d(t) = gamma0 + V_d (t - t0)`` (``gamma0`` in the stop case)."""
        return self.gamma0 + self.v_d * (t - self.t0)

    def rate(self, t: float, gamma: float) -> float:
        """``gamma_dot`` command at time ``t`` for the current parameter ``gamma``.

        ``v = clip(V_d - k (gamma - gamma_d(t)), 0, v_max)``; before ``t_g`` also
        ``v <= (gamma_g - gamma) / (t_g - t)`` when ``gamma > gamma_d`` and ``v = 0`` at or past
        ``gamma_g``; ``v = 0`` throughout the stop case.
        """
        if self.is_stop:
            return 0.0
        v = self.v_d - self.gain * (gamma - self.gamma_d(t))
        v = min(max(v, 0.0), self.max_rate)
        if t < self.t_g:
            remaining = self.gamma_g - gamma
            if remaining <= 0.0:
                return 0.0
            if gamma > self.gamma_d(t):
                v = min(v, remaining / (self.t_g - t))
        return v

    def finished(self, t: float) -> bool:
        """The maneuver is over at ``t >= t_g`` (the obstacle has left the conflict stretch)."""
        return t >= self.t_g

    def __repr__(self) -> str:
        return (
            f"SpeedCorrection(t0={self.t0:g}, gamma0={self.gamma0:g}, gamma_g={self.gamma_g:g}, "
            f"t_g={self.t_g:g}, V_d={self.v_d:g}, stop={self.is_stop})"
        )
