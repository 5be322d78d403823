"""Vessel dynamics behind one interface, batched over vessels.

Every model advances a batch of ``n`` vessels that share the model by one fixed sub-step ``dt``
(s). Heterogeneous teams are allowed: per-vessel limits are stored as ``(n,)`` arrays.

Conventions (docs/design.md §1), shared by all models:

* ``eta`` (n, 3) = [x, y, psi]: world position (m, x east, y north) and heading psi (rad,
  counter-clockwise from +x, wrapped to (-pi, pi] on output).
* ``nu`` (n, 3) = [u, v, r]: body velocities, surge u (m/s, forward), sway v (m/s, positive to
  port/left), yaw rate r (rad/s, counter-clockwise positive).
* ``internal`` (n, n_internal): actuator states (none for the kinematic model; the two propeller
  speeds [n_L, n_R] in rad/s for the Otter).
* ``u_ref`` (n,) in [0, u_max] (m/s) and ``r_ref`` (n,) in [-r_max, r_max] (rad/s): the references
  from the action. The caller saturates them; the models saturate them again.
* Kinematics (all models)::

      x_dot   = u cos(psi) - v sin(psi)
      y_dot   = u sin(psi) + v cos(psi)
      psi_dot = r

``step`` never mutates its inputs: it returns new ``(eta, nu, internal)`` arrays.

Models:

* :class:`KinematicLagDynamics` (``"kinematic"``, default): the paper's unicycle (eq. 1, v = 0)
  with first-order lags on u and r, discretised exactly.
* :class:`OtterDynamics` (``"otter"``): 3-DOF surge-sway-yaw Fossen model of the Otter USV with
  two propellers, a propeller lag and a low-level (u, r) controller, integrated with RK4 (or Heun).

:func:`make_dynamics` builds a model by name; :data:`DYNAMICS_REGISTRY` maps names to classes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.core.otter_hull import OtterConstants, crossflow_drag, crossflow_sway_and_slope
from marine_cas_env.core.vessel import VesselParams

FloatArray = NDArray[np.float64]
"""Float arrays; shapes are given in each docstring."""

__all__ = [
    "DYNAMICS_REGISTRY",
    "Dynamics",
    "FloatArray",
    "KinematicLagDynamics",
    "OtterConstants",
    "OtterDynamics",
    "make_dynamics",
]


@runtime_checkable
class Dynamics(Protocol):
    """Interface of a batched vessel-dynamics model.

    Attributes:
        name: registry name of the model (``"kinematic"``, ``"otter"``).
        n_internal: number of actuator states per vessel (0 for the kinematic model, 2 propeller
            speeds for the Otter).
        n: number of vessels in the batch.
    """

    name: str
    n_internal: int
    n: int

    def initial_internal(self, nu: FloatArray) -> FloatArray:
        """Actuator state consistent with steady motion at ``nu``.

        Args:
            nu: (n, 3) body velocities [u (m/s), v (m/s), r (rad/s)].

        Returns:
            (n, n_internal) actuator state.
        """
        ...

    def step(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance all vessels by one fixed sub-step.

        Args:
            eta: (n, 3) poses [x (m), y (m), psi (rad)].
            nu: (n, 3) body velocities [u (m/s), v (m/s), r (rad/s)].
            internal: (n, n_internal) actuator states.
            u_ref: (n,) surge-speed references (m/s), saturated to [0, u_max].
            r_ref: (n,) yaw-rate references (rad/s), saturated to [-r_max, r_max].
            dt: sub-step length (s), > 0.

        Returns:
            New ``(eta, nu, internal)`` arrays of the same shapes; psi wrapped to (-pi, pi].
        """
        ...

    def advance(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
        substeps: int,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Advance ``substeps`` fixed sub-steps of ``dt`` with the references held.

        Returns:
            ``(eta, nu, internal, samples)`` with ``samples`` (substeps + 1, n, 2) the positions
            at the start and after every sub-step.
        """
        ...


def advance_by_steps(
    model: Dynamics,
    eta: FloatArray,
    nu: FloatArray,
    internal: FloatArray,
    u_ref: FloatArray,
    r_ref: FloatArray,
    dt: float,
    substeps: int,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Generic :meth:`Dynamics.advance`: ``substeps`` calls of ``model.step``."""
    samples = np.empty((substeps + 1, eta.shape[0], 2))
    samples[0] = eta[:, :2]
    for k in range(1, substeps + 1):
        eta, nu, internal = model.step(eta, nu, internal, u_ref, r_ref, dt)
        samples[k] = eta[:, :2]
    return eta, nu, internal, samples


def _limits(params: Sequence[VesselParams], model: str) -> tuple[FloatArray, FloatArray]:
    """Per-vessel (u_max, r_max) arrays, each (n,); checks the parameter types."""
    params = list(params)
    for i, p in enumerate(params):
        if not isinstance(p, VesselParams):
            raise TypeError(f"{model}: params[{i}] must be a VesselParams, got {type(p).__name__}")
    u_max = np.array([p.max_speed for p in params], dtype=float)
    r_max = np.array([p.max_yaw_rate for p in params], dtype=float)
    return u_max, r_max


def _check_inputs(
    model: str,
    n: int,
    n_internal: int,
    eta: FloatArray,
    nu: FloatArray,
    internal: FloatArray,
    u_ref: FloatArray,
    r_ref: FloatArray,
    dt: float,
) -> None:
    """Cheap shape checks of a ``step`` call (tuple comparisons only)."""
    if eta.shape != (n, 3) or nu.shape != (n, 3):
        raise ValueError(f"{model}.step: eta and nu must have shape ({n}, 3), got {eta.shape} and {nu.shape}")
    if internal.shape != (n, n_internal):
        raise ValueError(f"{model}.step: internal must have shape ({n}, {n_internal}), got {internal.shape}")
    if u_ref.shape != (n,) or r_ref.shape != (n,):
        raise ValueError(
            f"{model}.step: u_ref and r_ref must have shape ({n},), got {u_ref.shape} and {r_ref.shape}"
        )
    if not dt > 0.0:
        raise ValueError(f"{model}.step: dt must be > 0, got {dt!r}")


# ---------------------------------------------------------------------------------------------
# Kinematic unicycle with first-order lags
# ---------------------------------------------------------------------------------------------


class KinematicLagDynamics:
    """Kinematic unicycle (paper eq. 1, v = 0) with first-order lags and saturations.

    Per vessel, with references saturated to u_ref in [0, u_max] and r_ref in [-r_max, r_max]::

        T_u u_dot = u_ref - u          (surge lag, T_u = VesselParams.surge_time_constant, s)
        T_r r_dot = r_ref - r          (yaw-rate lag, T_r = VesselParams.yaw_time_constant, s)
        x_dot = u cos(psi),  y_dot = u sin(psi),  psi_dot = r,  v = 0

    Discretisation over one sub-step dt, references held constant (exact for the lags)::

        a_u = exp(-dt / T_u),                    a_r = exp(-dt / T_r)
        u+  = u_ref + (u - u_ref) a_u,           r+  = r_ref + (r - r_ref) a_r
        s   = u_ref dt + (u - u_ref) T_u (1 - a_u)        (distance run, exact, m)
        dpsi = r_ref dt + (r - r_ref) T_r (1 - a_r)       (heading change, exact, rad)

    The position moves along the circular arc of length ``s`` and turn ``dpsi`` (the exact path
    for constant u and r, i.e. for the sub-step's mean u and r)::

        x+ = x + s sinc(dpsi / 2) cos(psi + dpsi / 2)
        y+ = y + s sinc(dpsi / 2) sin(psi + dpsi / 2),    psi+ = wrap(psi + dpsi)

    with sinc(a) = sin(a) / a. Heading and distance are exact; in steady motion the pose is
    exact, and during transients the position error per sub-step is O(u_dot r dt^3) (about 1e-5 m
    for dt = 0.1 s). The incoming u and r are saturated to the limits first; the output sway v
    is always 0 (a non-zero incoming v is discarded).
    """

    name: str = "kinematic"
    n_internal: int = 0

    def __init__(self, params: Sequence[VesselParams]) -> None:
        """Build the model for the vessels ``params`` (one :class:`VesselParams` each)."""
        self.u_max, self.r_max = _limits(params, self.name)
        params = list(params)
        self.n: int = len(params)
        self.t_u: FloatArray = np.array([p.surge_time_constant for p in params], dtype=float)
        self.t_r: FloatArray = np.array([p.yaw_time_constant for p in params], dtype=float)
        self._cache_dt: float | None = None
        self._a_u = self._a_r = self._b_u = self._b_r = np.zeros(self.n)

    def _coefficients(self, dt: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Lag factors (a_u, a_r, T_u (1 - a_u), T_r (1 - a_r)) for ``dt``, cached per dt."""
        if dt != self._cache_dt:
            self._a_u = np.exp(-dt / self.t_u)
            self._a_r = np.exp(-dt / self.t_r)
            self._b_u = self.t_u * (1.0 - self._a_u)
            self._b_r = self.t_r * (1.0 - self._a_r)
            self._cache_dt = dt
        return self._a_u, self._a_r, self._b_u, self._b_r

    def initial_internal(self, nu: FloatArray) -> FloatArray:
        """No actuator state: returns an (n, 0) array."""
        nu = np.asarray(nu, dtype=float)
        if nu.shape != (self.n, 3):
            raise ValueError(
                f"{self.name}.initial_internal: nu must have shape ({self.n}, 3), got {nu.shape}"
            )
        return np.zeros((self.n, 0))

    def step(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance one sub-step ``dt`` (s); see the class docstring for the equations and shapes."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        internal = np.asarray(internal, dtype=float)
        u_ref = np.asarray(u_ref, dtype=float)
        r_ref = np.asarray(r_ref, dtype=float)
        _check_inputs(self.name, self.n, 0, eta, nu, internal, u_ref, r_ref, dt)
        a_u, a_r, b_u, b_r = self._coefficients(float(dt))
        u_max, r_max = self.u_max, self.r_max

        ur = np.minimum(np.maximum(u_ref, 0.0), u_max)
        rr = np.minimum(np.maximum(r_ref, -r_max), r_max)
        du = np.minimum(np.maximum(nu[:, 0], 0.0), u_max) - ur
        dr = np.minimum(np.maximum(nu[:, 2], -r_max), r_max) - rr

        s = ur * dt + du * b_u
        dpsi = rr * dt + dr * b_r
        half = 0.5 * dpsi
        # s * sin(half) / half, with the removable singularity at half = 0.
        chord = s * np.sinc(half * (1.0 / math.pi))
        mid = eta[:, 2] + half

        eta_new = np.empty_like(eta)
        eta_new[:, 0] = eta[:, 0] + chord * np.cos(mid)
        eta_new[:, 1] = eta[:, 1] + chord * np.sin(mid)
        eta_new[:, 2] = wrap_angle(eta[:, 2] + dpsi)
        nu_new = np.zeros_like(nu)
        nu_new[:, 0] = ur + du * a_u
        nu_new[:, 2] = rr + dr * a_r
        return eta_new, nu_new, np.zeros((self.n, 0))

    def advance(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
        substeps: int,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``substeps`` sub-steps at once, vectorised over the sub-steps.

        With the references held, the lag states are closed-form at every sub-step boundary
        ``t_k = k dt``: ``u_k = u_ref + (u_0 - u_ref) a_u^k``, ``r_k = r_ref + (r_0 - r_ref) a_r^k``,
        so the per-sub-step distances ``s_k`` and turns ``dpsi_k`` of :meth:`step` are computed for
        all k together and the arc chords summed: the same discretisation as ``substeps`` calls of
        :meth:`step` (equal to rounding), in a handful of array operations.
        """
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        u_ref = np.asarray(u_ref, dtype=float)
        r_ref = np.asarray(r_ref, dtype=float)
        _check_inputs(self.name, self.n, 0, eta, nu, np.asarray(internal, dtype=float), u_ref, r_ref, dt)
        a_u, a_r, b_u, b_r = self._coefficients(float(dt))
        ur = np.minimum(np.maximum(u_ref, 0.0), self.u_max)
        rr = np.minimum(np.maximum(r_ref, -self.r_max), self.r_max)
        du0 = np.minimum(np.maximum(nu[:, 0], 0.0), self.u_max) - ur
        dr0 = np.minimum(np.maximum(nu[:, 2], -self.r_max), self.r_max) - rr
        k = np.arange(substeps + 1, dtype=float)[:, None]  # (K+1, 1)
        pow_u = a_u[None, :] ** k  # (K+1, n)
        pow_r = a_r[None, :] ** k
        du = du0 * pow_u  # deviation from the reference at each boundary
        dr = dr0 * pow_r
        s_k = ur * dt + du[:-1] * b_u  # (K, n)
        # Heading at each boundary: psi_0 + r_ref t_k + dr0 T_r (1 - a_r^k).
        psi = eta[:, 2] + rr * (k * dt) + dr0 * (self.t_r * (1.0 - pow_r))
        dpsi = np.diff(psi, axis=0)
        half = 0.5 * dpsi
        chord = s_k * np.sinc(half * (1.0 / math.pi))
        mid = psi[:-1] + half
        samples = np.empty((substeps + 1, self.n, 2))
        samples[0] = eta[:, :2]
        samples[1:, :, 0] = eta[:, 0] + np.cumsum(chord * np.cos(mid), axis=0)
        samples[1:, :, 1] = eta[:, 1] + np.cumsum(chord * np.sin(mid), axis=0)
        eta_new = np.empty_like(eta)
        eta_new[:, :2] = samples[-1]
        eta_new[:, 2] = wrap_angle(psi[-1])
        nu_new = np.zeros_like(nu)
        nu_new[:, 0] = ur + du[-1]
        nu_new[:, 2] = rr + dr[-1]
        return eta_new, nu_new, np.zeros((self.n, 0)), samples


# ---------------------------------------------------------------------------------------------
# Otter USV: 3-DOF Fossen model
# ---------------------------------------------------------------------------------------------


class OtterDynamics:
    """3-DOF surge-sway-yaw Fossen model of the Otter USV, with propellers and a controller.

    State per vessel: eta = [x, y, psi], nu = [u, v, r], internal = [n_L, n_R] (propeller
    speeds, rad/s). Equations of motion (Fossen 2021, the surge-sway-yaw reduction of Fossen's
    6-DOF Otter model; docs/dynamics.md), in this project's body frame::

        M nu_dot + C(nu) nu + D(nu) nu = tau + tau_cf,   tau = [tau_X, 0, tau_N]

        M = [[m11, 0,   0  ],
             [0,   m22, m23],
             [0,   m23, m33]]

        C(nu) = [[0,               0,        -(m22 v + m23 r)],
                 [0,               0,         m11 u          ],
                 [m22 v + m23 r,  -m11 u,     0              ]]

        D(nu) nu = -[X_u u,  Y_v v,  N_r r + N_|r|r |r| r]

        tau_cf = [0, Y_cf(v, r), N_cf(v, r)]   (strip-theory crossflow drag, see
                                                :func:`~marine_cas_env.core.otter_hull.crossflow_drag`)

    C(nu) is the 3-DOF Coriolis-centripetal matrix (rigid body + added mass) of a symmetric M
    with zero surge coupling (Fossen 2021, section 6.5 with M = M_RB + M_A, m23 = m32). Written out,
    C(nu) nu = [-(m22 v + m23 r) r,  m11 u r,  (m22 - m11) u v + m23 u r]; the last term
    includes the (destabilising) Munk moment (m22 - m11) u v, which the controller's speed-
    scheduled yaw gain and the crossflow drag overcome.

    Frame conversion: Fossen's body frame has sway to starboard and yaw clockwise. With
    T = diag(1, -1, -1) (nu_ours = T nu_Fossen) the mass matrix T M T, the damping and the
    vector C(nu) nu and the crossflow drag are unchanged in form, but the propeller yaw moment changes sign: Fossen's
    tau_N = arm (T_L - T_R) becomes, here, tau_N = arm (T_R - T_L) (right propeller pushing
    harder turns the boat counter-clockwise, to port).

    Propellers (L = port, R = starboard), thrust and lag::

        T_i = k(n_i) n_i |n_i|,  k = k_forward if n_i > 0 else k_reverse   (N)
        tau_X = T_L + T_R,       tau_N = arm (T_R - T_L)
        t_prop n_i_dot = n_cmd_i - n_i,   n_cmd_i in [n_min, n_max]

    Low-level controller (evaluated once per integration step, held over it), with references saturated
    to u_ref in [0, u_max] and r_ref in [-r_max, r_max] (VesselParams.max_speed, max_yaw_rate)::

        v_ss    : root of  -m11 u r_ref + Y_v v + Y_cf(v, r_ref) = 0   (steady sway of the turn)
        tau_X_d = -X_u u_ref + C_X(u, v_ss, r_ref) + k_u (u_ref - u)
        tau_N_d = -N_r r_ref - N_|r|r |r_ref| r_ref - N_cf(v_ss, r_ref) + C_N(u, v_ss, r_ref)
                  + k_r(u) (r_ref - r)
        k_r(u)  = k_r0 + k_r2 u^2

    v_ss is found by three Newton steps from the linear root m11 u r_ref / Y_v (the sway
    balance is monotone in v, so Newton converges from there; three steps reach ~1e-9 m/s).

    with u the measured surge speed: feed-forward of the steady-state damping at the reference
    and of the Coriolis-centripetal and crossflow forces of the steady turn (C_X, C_N = the surge and yaw
    components of C(nu) nu above, at (u, v_ss, r_ref)), plus proportional feedback. The
    feed-forward is the exact steady-state force balance, so the steady tracking error in u and
    r is zero without integral action while the propellers are unsaturated, and the yaw rate is
    still tracked when the surge force saturates (u settles below u_ref). The measured sway v is
    deliberately not fed back: compensating the measured Munk moment through the propeller
    lag destabilises the yaw loop at speed. Note that at high speed a steady turn needs a yaw
    moment *against* the turn (the Munk moment exceeds the yaw damping): the hull is
    directionally unstable there and only the feedback keeps it straight.

    Thrust allocation with yaw priority::

        c = tau_X_d / 2,  d = tau_N_d / (2 arm)         (T_L = c - d, T_R = c + d)
        d  clipped to +-(T_max - T_min) / 2
        c  clipped to [T_min + |d|, T_max - |d|]
        n_cmd_i = sign(T_i) sqrt(|T_i| / k(T_i)),  clipped to [n_min, n_max]

    where T_max = k_forward n_max^2, T_min = -k_reverse n_min^2: when both cannot be met the
    yaw moment is kept and the surge force reduced (turning matters more for avoidance).

    The controller output is held over each integration step, and the state [eta, nu] is
    integrated with classical RK4 (or Heun, RK2), batched over vessels, with the propeller
    speeds [n_L, n_R] taken exactly from their linear lag at every stage; a
    sub-step longer than ``max_step`` (default 0.1 s) is split into equal integration steps.

    The Otter ignores VesselParams' lag constants (its physics set them; the open-loop time
    constants are about m11 / -X_u = 1.1 s in surge and m33 / -N_r = 1 s in yaw, the propeller
    lag 0.1 s) but saturates the references with max_speed and max_yaw_rate. Under full thrust
    the top speed is 2 k_forward n_max^2 / -X_u = 3.08 m/s. All vessels of one instance share the constants.
    """

    name: str = "otter"
    n_internal: int = 2

    def __init__(
        self,
        params: Sequence[VesselParams],
        constants: OtterConstants | None = None,
        method: Literal["rk4", "heun"] = "rk4",
        max_step: float = 0.1,
    ) -> None:
        """Build the model.

        Args:
            params: one :class:`VesselParams` per vessel (only max_speed and max_yaw_rate used).
            constants: hull, propeller and controller constants (default: Fossen's Otter, docs/dynamics.md).
            method: integrator per sub-step, ``"rk4"`` (default) or ``"heun"``.
            max_step: longest integration step (s). A sub-step ``dt`` longer than this is split
                into ceil(dt / max_step) equal steps, each with its own controller update (the
                controller runs at the integration rate). Steps above ~0.3 s make the sampled
                yaw loop and the quadratic yaw damping numerically unstable.
        """
        self.u_max, self.r_max = _limits(params, self.name)
        self.n: int = len(list(params))
        self.constants: OtterConstants = constants if constants is not None else OtterConstants()
        if not isinstance(self.constants, OtterConstants):
            raise TypeError(f"constants must be an OtterConstants, got {type(constants).__name__}")
        if method not in ("rk4", "heun"):
            raise ValueError(f"method must be 'rk4' or 'heun', got {method!r}")
        self.method: str = method
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise ValueError(f"max_step must be a finite number > 0, got {max_step!r}")
        self.max_step: float = float(max_step)
        c = self.constants
        det = c.m22 * c.m33 - c.m23 * c.m23
        # Inverse of the sway-yaw block [[m22, m23], [m23, m33]].
        self._i22 = c.m33 / det
        self._i23 = -c.m23 / det
        self._i33 = c.m22 / det
        self._t_max = c.max_thrust
        self._t_min = c.min_thrust

    # -- propellers and controller --------------------------------------------------------------

    def thrust(self, n_prop: FloatArray) -> FloatArray:
        """Propeller thrust T = k(n) n |n| (N) for speeds ``n_prop`` (rad/s), any shape."""
        c = self.constants
        n_prop = np.asarray(n_prop, dtype=float)
        return np.where(n_prop > 0.0, c.k_forward, c.k_reverse) * n_prop * np.abs(n_prop)

    def _coriolis_xn(self, nu: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Surge and yaw components of C(nu) nu, each (n,)."""
        c = self.constants
        u, v, r = nu[:, 0], nu[:, 1], nu[:, 2]
        a = c.m22 * v + c.m23 * r
        return -a * r, a * u - c.m11 * u * v

    def allocate(self, tau_x: FloatArray, tau_n: FloatArray) -> FloatArray:
        """Propeller commands for demanded surge force and yaw moment (yaw priority).

        Args:
            tau_x: (n,) surge force demand (N).
            tau_n: (n,) yaw moment demand (N m), counter-clockwise positive.

        Returns:
            (n, 2) commanded propeller speeds [n_L, n_R] (rad/s), within [n_min, n_max].
        """
        c = self.constants
        half_span = 0.5 * (self._t_max - self._t_min)
        d = np.minimum(np.maximum(np.asarray(tau_n, dtype=float) / (2.0 * c.arm), -half_span), half_span)
        ad = np.abs(d)
        cm = np.minimum(np.maximum(0.5 * np.asarray(tau_x, dtype=float), self._t_min + ad), self._t_max - ad)
        thrusts = np.stack([cm - d, cm + d], axis=-1)
        k = np.where(thrusts > 0.0, c.k_forward, c.k_reverse)
        n_cmd = np.sign(thrusts) * np.sqrt(np.abs(thrusts) / k)
        return np.minimum(np.maximum(n_cmd, c.n_min), c.n_max)

    def control(self, nu: FloatArray, u_ref: FloatArray, r_ref: FloatArray) -> FloatArray:
        """Low-level controller: (u_ref, r_ref) -> propeller commands (n, 2) in rad/s.

        See the class docstring for the control law. References are saturated here.
        """
        c = self.constants
        ur = np.minimum(np.maximum(np.asarray(u_ref, dtype=float), 0.0), self.u_max)
        rr = np.minimum(np.maximum(np.asarray(r_ref, dtype=float), -self.r_max), self.r_max)
        u = nu[:, 0]
        v_ss = self.steady_sway(u, rr)
        a = c.m22 * v_ss + c.m23 * rr
        cx = -a * rr
        cn = (a - c.m11 * v_ss) * u
        _, n_cf = crossflow_drag(c, v_ss, rr)
        tau_x = -c.x_u * ur + cx + c.k_u * (ur - u)
        k_r = c.k_r0 + c.k_r2 * (u * u)
        tau_n = -(c.n_r + c.n_rr * np.abs(rr)) * rr - n_cf + cn + k_r * (rr - nu[:, 2])
        return self.allocate(tau_x, tau_n)

    def steady_sway(self, u: FloatArray, r: FloatArray, iterations: int = 3) -> FloatArray:
        """Steady sway v (m/s) of a turn at surge u (m/s) and yaw rate r (rad/s), each (n,).

        Root of the sway balance g(v) = -m11 u r + Y_v v + Y_cf(v, r) = 0 by Newton's method
        from the linear root m11 u r / Y_v; g is decreasing in v (g' = Y_v + dY_cf/dv <= Y_v).
        """
        c = self.constants
        v = (c.m11 / c.y_v) * u * r
        if c.n_strips == 0:
            return v
        for _ in range(iterations):
            y_cf, slope = crossflow_sway_and_slope(c, v, r)
            v = v - (c.y_v * v + y_cf - c.m11 * u * r) / (c.y_v + slope)
        return v

    # -- interface --------------------------------------------------------------------------------

    def initial_internal(self, nu: FloatArray) -> FloatArray:
        """Propeller speeds (n, 2) that hold the steady motion ``nu`` (n, 3).

        Solves tau = C(nu) nu + D(nu) nu - tau_cf for tau_X and tau_N (the sway balance is not
        actuated: a steady turn needs nu[:, 1] = :meth:`steady_sway`), then allocates and saturates as the controller does.
        """
        c = self.constants
        nu = np.asarray(nu, dtype=float)
        if nu.shape != (self.n, 3):
            raise ValueError(
                f"{self.name}.initial_internal: nu must have shape ({self.n}, 3), got {nu.shape}"
            )
        cx, cn = self._coriolis_xn(nu)
        r = nu[:, 2]
        tau_x = cx - c.x_u * nu[:, 0]
        _, n_cf = crossflow_drag(c, nu[:, 1], r)
        tau_n = cn - (c.n_r + c.n_rr * np.abs(r)) * r - n_cf
        return self.allocate(tau_x, tau_n)

    def derivatives(self, state: FloatArray, n_cmd: FloatArray) -> FloatArray:
        """Time derivative of the stacked state (n, 8) = [x, y, psi, u, v, r, n_L, n_R].

        ``n_cmd`` (n, 2) is the commanded propeller speed (rad/s), held constant.
        """
        c = self.constants
        psi, u, v, r = state[:, 2], state[:, 3], state[:, 4], state[:, 5]
        n_prop = state[:, 6:8]
        t_prop = np.where(n_prop > 0.0, c.k_forward, c.k_reverse) * n_prop * np.abs(n_prop)
        t_l, t_r = t_prop[:, 0], t_prop[:, 1]
        a = c.m22 * v + c.m23 * r
        y_cf, n_cf = crossflow_drag(c, v, r)
        # Generalised force minus Coriolis and damping: f = tau + tau_cf - C(nu) nu - D(nu) nu.
        f_x = t_l + t_r + a * r + c.x_u * u
        f_y = -c.m11 * u * r + c.y_v * v + y_cf
        f_n = c.arm * (t_r - t_l) - a * u + c.m11 * u * v + (c.n_r + c.n_rr * np.abs(r)) * r + n_cf
        cos_psi, sin_psi = np.cos(psi), np.sin(psi)
        out = np.empty_like(state)
        out[:, 0] = u * cos_psi - v * sin_psi
        out[:, 1] = u * sin_psi + v * cos_psi
        out[:, 2] = r
        out[:, 3] = f_x * (1.0 / c.m11)
        out[:, 4] = self._i22 * f_y + self._i23 * f_n
        out[:, 5] = self._i23 * f_y + self._i33 * f_n
        out[:, 6:8] = (n_cmd - n_prop) * (1.0 / c.t_prop)
        return out

    def step_propellers(
        self, eta: FloatArray, nu: FloatArray, internal: FloatArray, n_cmd: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance one sub-step with direct propeller commands ``n_cmd`` (n, 2) in rad/s.

        Bypasses the controller (the commands are clipped to [n_min, n_max]); otherwise as
        :meth:`step`.
        """
        c = self.constants
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        internal = np.asarray(internal, dtype=float)
        n_cmd = np.minimum(np.maximum(np.asarray(n_cmd, dtype=float), c.n_min), c.n_max)
        if n_cmd.shape != (self.n, 2):
            raise ValueError(f"{self.name}: n_cmd must have shape ({self.n}, 2), got {n_cmd.shape}")
        zeros = np.zeros(self.n)
        _check_inputs(self.name, self.n, 2, eta, nu, internal, zeros, zeros, dt)
        n_sub, h = self._split(float(dt))
        for _ in range(n_sub):
            eta, nu, internal = self._integrate(eta, nu, internal, n_cmd, h)
        return eta, nu, internal

    def step(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Advance one sub-step ``dt`` (s); see the class docstring for the equations and shapes."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        internal = np.asarray(internal, dtype=float)
        u_ref = np.asarray(u_ref, dtype=float)
        r_ref = np.asarray(r_ref, dtype=float)
        _check_inputs(self.name, self.n, 2, eta, nu, internal, u_ref, r_ref, dt)
        n_sub, h = self._split(float(dt))
        for _ in range(n_sub):
            eta, nu, internal = self._integrate(eta, nu, internal, self.control(nu, u_ref, r_ref), h)
        return eta, nu, internal

    def advance(
        self,
        eta: FloatArray,
        nu: FloatArray,
        internal: FloatArray,
        u_ref: FloatArray,
        r_ref: FloatArray,
        dt: float,
        substeps: int,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """``substeps`` calls of :meth:`step` (the controller acts at every sub-step)."""
        return advance_by_steps(self, eta, nu, internal, u_ref, r_ref, dt, substeps)

    def _split(self, dt: float) -> tuple[int, float]:
        """Number and length (s) of the integration steps that make up a sub-step ``dt``."""
        n_sub = max(1, math.ceil(dt / self.max_step - 1e-9))
        return n_sub, dt / n_sub

    def _integrate(
        self, eta: FloatArray, nu: FloatArray, internal: FloatArray, n_cmd: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """One RK4 / Heun step of the stacked state with ``n_cmd`` held.

        The propeller lag is linear with n_cmd held, so the propeller speeds are taken exactly,
        n(t + c h) = n_cmd + (n(t) - n_cmd) exp(-c h / t_prop), at every stage (c = 0, 1/2, 1)
        and at the end of the step; RK4 / Heun integrates the hull with that thrust history.
        (The 0.1 s propeller lag equals the 0.1 s step: a plain RK4 step of it would be the
        largest error of the scheme.)
        """
        state = np.concatenate([eta, nu, internal], axis=1)
        f = self.derivatives
        gap = internal - n_cmd
        n_end = n_cmd + gap * math.exp(-dt / self.constants.t_prop)
        k1 = f(state, n_cmd)
        if self.method == "rk4":
            n_mid = n_cmd + gap * math.exp(-0.5 * dt / self.constants.t_prop)
            s2 = state + (0.5 * dt) * k1
            s2[:, 6:8] = n_mid
            k2 = f(s2, n_cmd)
            s3 = state + (0.5 * dt) * k2
            s3[:, 6:8] = n_mid
            k3 = f(s3, n_cmd)
            s4 = state + dt * k3
            s4[:, 6:8] = n_end
            k4 = f(s4, n_cmd)
            new = state[:, 0:6] + (dt / 6.0) * (k1[:, 0:6] + 2.0 * (k2[:, 0:6] + k3[:, 0:6]) + k4[:, 0:6])
        else:
            s2 = state + dt * k1
            s2[:, 6:8] = n_end
            k2 = f(s2, n_cmd)
            new = state[:, 0:6] + (0.5 * dt) * (k1[:, 0:6] + k2[:, 0:6])
        eta_new = new[:, 0:3].copy()
        eta_new[:, 2] = wrap_angle(eta_new[:, 2])
        return eta_new, new[:, 3:6].copy(), n_end


# ---------------------------------------------------------------------------------------------
# Factory
# ---------------------------------------------------------------------------------------------

DYNAMICS_REGISTRY: dict[str, type[KinematicLagDynamics] | type[OtterDynamics]] = {
    KinematicLagDynamics.name: KinematicLagDynamics,
    OtterDynamics.name: OtterDynamics,
}
"""Dynamics models by name (the names of ``VesselParams.dynamics``)."""


def make_dynamics(name: str, params: Sequence[VesselParams]) -> Dynamics:
    """Build the dynamics model ``name`` for the vessels ``params``.

    The vessels' own ``VesselParams.dynamics`` field is not checked here: the caller groups
    vessels by that field and calls this once per group.

    Raises:
        ValueError: ``name`` is not in :data:`DYNAMICS_REGISTRY` (the message lists valid names).
    """
    try:
        cls = DYNAMICS_REGISTRY[name]
    except (KeyError, TypeError):
        valid = ", ".join(repr(k) for k in DYNAMICS_REGISTRY)
        raise ValueError(f"unknown dynamics model {name!r}; valid names: {valid}") from None
    return cls(params)
