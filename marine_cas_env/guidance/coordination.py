"""Path-parameter (gamma) coordination of a team, after Ghabcheloo et al. (2009).

Each craft i follows its own formation path ``p_i(gamma)``
(:func:`~marine_cas_env.guidance.path.formation_path`) and moves its path parameter with

    gamma_dot_i = v_L + v_c,i,
    v_c,i = -k_c tanh( sum_{j in N_i} (gamma_i - gamma_j) / gamma_s ),

where ``v_L`` is the mission (leader) speed along gamma (m/s), ``N_i`` the neighbours whose gamma
craft i receives over the communication graph, ``k_c`` the coordination gain (m/s) and
``gamma_s`` an error scale (m; ``gamma_s = 1`` is the law of docs/design.md §3 exactly). The tanh
bounds the correction, ``|v_c,i| < k_c``, so a craft never has to exceed ``v_L + k_c`` along
gamma to catch up. The formation holds when all gamma_i are equal. For an undirected connected
graph the correction is a gradient flow of the disagreement and the gamma errors decay to zero.

The surge reference that realises ``gamma_dot_i`` on path i is ``u_d,i = h_i(gamma_i) gamma_dot_i``
with ``h_i = |dp_i/dgamma|`` (1 on straight legs), saturated to ``[0, u_max]``.

Reference: R. Ghabcheloo, A. P. Aguiar, A. Pascoal, C. Silvestre, I. Kaminer, J. Hespanha,
"Coordinated path-following in the presence of communication losses and time delays",
SIAM J. Control Optim. 48(1), 2009.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["CoordinationParams", "coordination_correction", "desired_surge"]


@dataclass(frozen=True)
class CoordinationParams:
    """Gains of the gamma coordination law.

    Attributes:
        gain: ``k_c`` (m/s), the saturation level of the correction; >= 0 (0 disables
            coordination). docs/design.md §3 suggests 0.2 to 1 m/s.
        error_scale: ``gamma_s`` (m) > 0, the summed gamma error at which the correction reaches
            ``tanh(1) = 76 %`` of ``k_c``; the slope at zero error is ``k_c / gamma_s`` (1/s).
    """

    gain: float = 0.5
    error_scale: float = 1.0

    def __post_init__(self) -> None:
        if not (isinstance(self.gain, (int, float)) and math.isfinite(self.gain) and self.gain >= 0.0):
            raise ValueError(f"CoordinationParams.gain (k_c, m/s) must be finite and >= 0, got {self.gain!r}")
        if not (
            isinstance(self.error_scale, (int, float))
            and math.isfinite(self.error_scale)
            and self.error_scale > 0.0
        ):
            raise ValueError(
                f"CoordinationParams.error_scale (m) must be finite and > 0, got {self.error_scale!r}"
            )


def coordination_correction(
    gamma_i: float, neighbour_gammas: Sequence[float], params: CoordinationParams
) -> float:
    """Speed correction ``v_c,i = -k_c tanh( sum_j (gamma_i - gamma_j) / gamma_s )`` (m/s).

    Args:
        gamma_i: this craft's path parameter (m).
        neighbour_gammas: the gammas last received from its neighbours (m); empty: no correction.
        params: the gains ``k_c`` and ``gamma_s``.

    Returns:
        ``v_c,i`` in ``(-k_c, k_c)``: negative when the craft is ahead of its neighbours (it slows
        down), positive when behind. Odd in the errors: negating every gamma negates it.

    Raises:
        ValueError: a non-finite gamma.
    """
    g = float(gamma_i)
    total = 0.0
    for gj in neighbour_gammas:
        total += g - float(gj)
    if not math.isfinite(total):
        raise ValueError(f"gammas must be finite, got gamma_i={gamma_i!r}, neighbours={neighbour_gammas!r}")
    return -params.gain * math.tanh(total / params.error_scale)


def desired_surge(h: float, mission_speed: float, v_c: float, max_speed: float) -> float:
    """Surge-speed reference ``u_d = clip( h (v_L + v_c), 0, u_max )`` (m/s).

    Args:
        h: speed factor ``h_i = |dp_i/dgamma|`` of the craft's path at its gamma (>= 0).
        mission_speed: ``v_L``, the nominal rate of gamma (m/s).
        v_c: the coordination correction (m/s), from :func:`coordination_correction`.
        max_speed: ``u_max`` (m/s), >= 0.

    Raises:
        ValueError: a negative ``h`` or ``max_speed``, or a non-finite input.
    """
    values = (h, mission_speed, v_c, max_speed)
    if not all(math.isfinite(float(v)) for v in values):
        raise ValueError(f"desired_surge inputs must be finite, got h={h}, v_L={mission_speed}, v_c={v_c}")
    if h < 0.0 or max_speed < 0.0:
        raise ValueError(f"h and max_speed must be >= 0, got h={h}, max_speed={max_speed}")
    return min(max(float(h) * (float(mission_speed) + float(v_c)), 0.0), float(max_speed))
