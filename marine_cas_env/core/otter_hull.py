"""Constants of the Otter USV's 3-DOF model and its strip-theory crossflow drag.

The numbers are the surge-sway-yaw reduction of Fossen's published 6-DOF Otter model (Python
Vehicle Simulator, package python_vehicle_simulator 1.0.1, ``otter.py`` in its revision of
2024-03-11), derived in ``docs/dynamics.md`` section "Parameter set". They are given in this
project's body frame (sway to port, yaw counter-clockwise); the frame change T = diag(1, -1, -1)
leaves every constant here and the form of the crossflow drag unchanged (docs/dynamics.md,
"Frame").

:class:`OtterConstants` holds hull, propeller and controller constants; :func:`crossflow_drag`
evaluates the crossflow sway force and yaw moment for a batch of vessels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["OtterConstants", "crossflow_drag"]


@dataclass(frozen=True)
class OtterConstants:
    """Constants of the 3-DOF Otter USV model and of its low-level controller.

    Hull (rigid body + added mass about the hull origin CO, and damping), from Fossen's model:
    mass 55 kg + 25 kg payload, CG at x_g = 0.153 m, yaw radius of gyration L / 4, added mass
    0.1 m (surge), 1.5 m (sway), 1.7 I_z (yaw); docs/dynamics.md "Parameter set".

    Attributes:
        m11: surge inertia, rigid body + added mass (kg). 80 + 5.5 = 85.5.
        m22: sway inertia, rigid body + added mass (kg). 80 + 82.5 = 162.5.
        m23: sway-yaw coupling inertia M[1, 2] = M[2, 1] = (m + m_p) x_g (kg m). 80 * 0.153125.
        m33: yaw inertia, rigid body + added mass (kg m^2).
        x_u: linear surge damping X_u (N s/m), < 0: -24.4 g / U_max with U_max = 6 knots.
        y_v: linear sway damping Y_v (N s/m), < 0: -m22 / T_sway, T_sway = 1 s.
        n_r: linear yaw damping N_r (N m s), < 0: -m33 / T_yaw, T_yaw = 1 s.
        n_rr: quadratic yaw damping N_|r|r (N m s^2): yaw moment n_rr |r| r, = 10 N_r, <= 0.
        length: hull length for the crossflow strips (m).
        draft: draft T of the crossflow strips (m): nabla / (2 C_b B_pontoon L), with nabla =
            80 / 1025 m^3, C_b = 0.4, B_pontoon = 0.25 m.
        cd_2d: 2-D crossflow drag coefficient (Hoerner's curve at B_pontoon / (2 T) = 0.64).
        rho_crossflow: water density of the crossflow drag (kg/m^3), 1026 as Fossen uses.
        n_strips: number of crossflow strips, at x_i = -L/2 + i L / (n_strips - 1), each of
            width L / (n_strips - 1) (Fossen's quadrature: 21 strips of width L / 20). 0 turns
            the crossflow drag off.
        k_forward: propeller thrust coefficient for n > 0 (N s^2): T = k n |n|.
        k_reverse: propeller thrust coefficient for n < 0 (N s^2).
        n_max: maximum propeller speed (rad/s), > 0: sqrt(24.4 g / 2 / k_forward).
        n_min: minimum (full reverse) propeller speed (rad/s), < 0: -sqrt(13.6 g / 2 / k_reverse).
        arm: lateral distance of each propeller from the centre line (m).
        t_prop: propeller-speed time constant (s): t_prop n_dot = n_cmd - n.
        k_u: surge feedback gain of the low-level controller (N per m/s).
        k_r0: yaw-rate feedback gain at zero speed (N m s/rad).
        k_r2: speed-scheduled part of the yaw-rate gain (N m s^3/(rad m^2)): the controller uses
            k_r(u) = k_r0 + k_r2 u^2. The Munk moment (m22 - m11) u v makes straight-line motion
            yaw-unstable at speed; the scheduled gain keeps the sway-yaw-propeller loop damped
            over u in [0, 3.1] m/s (docs/dynamics.md, "Closed loop").
    """

    m11: float = 85.5
    m22: float = 162.5
    m23: float = 12.25
    m33: float = 42.65145
    x_u: float = -77.55443
    y_v: float = -162.5
    n_r: float = -42.65145
    n_rr: float = -426.5145
    length: float = 2.0
    draft: float = 0.1951220
    cd_2d: float = 1.004184
    rho_crossflow: float = 1026.0
    n_strips: int = 21
    k_forward: float = 0.01108
    k_reverse: float = 0.006445
    n_max: float = 103.9309
    n_min: float = -101.7367
    arm: float = 0.395
    t_prop: float = 0.1
    k_u: float = 100.0
    k_r0: float = 50.0
    k_r2: float = 33.0
    _strips: tuple[FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        positive = ("m11", "m22", "m33", "k_forward", "k_reverse", "n_max", "arm", "t_prop",
                    "length", "draft", "rho_crossflow")  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"OtterConstants.{name} must be a finite number > 0, got {value!r}")
        for name in ("x_u", "y_v", "n_r"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value < 0.0):
                raise ValueError(f"OtterConstants.{name} must be a finite number < 0, got {value!r}")
        for name in ("n_rr", "n_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value <= 0.0):
                raise ValueError(f"OtterConstants.{name} must be a finite number <= 0, got {value!r}")
        for name in ("k_u", "k_r0", "k_r2", "m23", "cd_2d"):
            value = getattr(self, name)
            if not math.isfinite(value) or (name != "m23" and value < 0.0):
                raise ValueError(f"OtterConstants.{name} is invalid: {value!r}")
        if not isinstance(self.n_strips, int) or isinstance(self.n_strips, bool) or self.n_strips == 1 or self.n_strips < 0:
            raise ValueError(f"OtterConstants.n_strips must be 0 (no crossflow) or an int >= 2, got {self.n_strips!r}")
        if self.m22 * self.m33 - self.m23**2 <= 0.0:
            raise ValueError("OtterConstants: the mass matrix must be positive definite")
        if self.n_strips:
            dx = self.length / (self.n_strips - 1)
            x = -0.5 * self.length + dx * np.arange(self.n_strips)
            c = 0.5 * self.rho_crossflow * self.draft * self.cd_2d * dx
            weights = np.full(self.n_strips, c)
        else:
            x = weights = np.zeros(0)
        object.__setattr__(self, "_strips", (x, weights))

    @property
    def strips(self) -> tuple[FloatArray, FloatArray]:
        """Strip positions x_i (m) and weights c_i = rho T C_d dx / 2 (kg/m), each (n_strips,)."""
        return self._strips

    @property
    def max_thrust(self) -> float:
        """Largest forward thrust of one propeller, k_forward n_max^2 (N)."""
        return self.k_forward * self.n_max**2

    @property
    def min_thrust(self) -> float:
        """Largest reverse thrust of one propeller (negative), -k_reverse n_min^2 (N)."""
        return -self.k_reverse * self.n_min**2

    @property
    def top_speed(self) -> float:
        """Straight-line speed under full forward thrust, 2 k_forward n_max^2 / -X_u (m/s)."""
        return 2.0 * self.max_thrust / -self.x_u


def crossflow_drag(constants: OtterConstants, v: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Crossflow drag by strip theory: sway force Y_cf (N) and yaw moment N_cf (N m), each (n,).

    Each strip at x_i (m, forward of CO) sees the crossflow w_i = v + x_i r and carries the 2-D
    drag of Hoerner's coefficient::

        Y_cf = -sum_i c_i |w_i| w_i,    N_cf = -sum_i c_i x_i |w_i| w_i,
        c_i  = rho T C_d dx / 2

    (Fossen 2021, section 6.7; docs/dynamics.md "Crossflow drag"). The form is the same in
    Fossen's frame and in ours (it is odd in (v, r)). Elementwise sums only (no BLAS call).

    Args:
        constants: the hull constants (strip geometry, draft, drag coefficient).
        v: (n,) sway velocities (m/s).
        r: (n,) yaw rates (rad/s).
    """
    x, c = constants.strips
    if x.size == 0:
        zero = np.zeros(np.shape(v))
        return zero, zero
    w = v[:, None] + r[:, None] * x
    q = np.abs(w) * w
    return -(q * c).sum(axis=1), -(q * (c * x)).sum(axis=1)


def crossflow_sway_and_slope(constants: OtterConstants, v: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Y_cf (N) and its slope d Y_cf / d v = -sum_i 2 c_i |v + x_i r| (N s/m, <= 0), each (n,)."""
    x, c = constants.strips
    if x.size == 0:
        zero = np.zeros(np.shape(v))
        return zero, zero
    w = v[:, None] + r[:, None] * x
    aw = np.abs(w) * c
    return -(aw * w).sum(axis=1), -2.0 * aw.sum(axis=1)
