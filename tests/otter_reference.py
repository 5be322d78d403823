"""Reference: Fossen's published 6-DOF Otter USV model, written from its equations.

Independent of the package: it imports nothing from ``marine_cas_env``. It rebuilds the model of
Fossen's ``otter.py`` (Python Vehicle Simulator, python_vehicle_simulator 1.0.1, otter.py as of
its 2024-03-11 revision; Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion
Control*, 2nd ed., ch. 3-6) from the physical data: masses, centre of gravity, radii of
gyration, added-mass ratios, hydrostatics, damping time constants, propeller data and the
strip-theory crossflow drag. It drives the model with two constant propeller speeds until the
motion is steady and reports surge speed, turning radius and drift angle.

Fossen's frame (used throughout this file): x forward, y to starboard, z down; the yaw moment
``N = -l1 T1 - l2 T2`` with the left propeller at l1 = -0.395 m and the right one at
l2 = +0.395 m. Propeller 1 is the left (port) one.

Run ``python -m tests.otter_reference`` to print the steady values at the tested propeller
pairs, with the 6-DOF model and with its 3-DOF (surge, sway, yaw) reduction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_ACC = 9.81  # m/s^2
RHO = 1025.0  # kg/m^3, water density of the rigid-body / hydrostatic part
RHO_CROSSFLOW = 1026.0  # kg/m^3, as Fossen's crossflow-drag routine uses

# Hoerner's 2-D crossflow drag coefficient against B / (2 T), digitised curve (Fossen 2021).
HOERNER_B_2T = np.array(
    [0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336,
     0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031]
)  # fmt: skip
HOERNER_CD = np.array(
    [1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796,
     0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593]
)  # fmt: skip


def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def transport(r: np.ndarray) -> np.ndarray:
    """System transformation H(r) = [[I, S(r)^T], [0, I]] (6 x 6), r from CO to the point."""
    h = np.eye(6)
    h[0:3, 3:6] = skew(r).T
    return h


def rot_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body-to-NED rotation R(Theta), zyx Euler angles."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))  # fmt: skip
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rates(phi: float, theta: float) -> np.ndarray:
    """T(Theta) with Theta_dot = T(Theta) omega."""
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


@dataclass
class OtterReference:
    """The Otter model's matrices, built from its physical data (Fossen's numbers)."""

    m_hull: float = 55.0  # kg
    m_payload: float = 25.0  # kg
    length: float = 2.0  # m
    beam: float = 1.08  # m
    beam_pontoon: float = 0.25  # m
    y_pontoon: float = 0.395  # m, centre line to a pontoon's waterline centroid (= propeller arm)
    cw_pontoon: float = 0.75  # waterline area coefficient
    cb_pontoon: float = 0.4  # block coefficient
    t_sway: float = 1.0  # s
    t_yaw: float = 1.0  # s
    u_max: float = 6 * 0.5144  # m/s, top speed used to set X_u
    k_pos: float = 0.02216 / 2  # N s^2, bollard thrust coefficient of one propeller, forward
    k_neg: float = 0.01289 / 2  # N s^2, reverse
    t_prop: float = 0.1  # s, propeller lag

    def __post_init__(self) -> None:
        m, mp = self.m_hull, self.m_payload
        self.m_total = m + mp
        self.r_p = np.array([0.05, 0.0, -0.35])  # payload location (m)
        r_g_hull = np.array([0.2, 0.0, -0.2])
        self.r_g = (m * r_g_hull + mp * self.r_p) / self.m_total  # CG with payload
        radii = np.array([0.4 * self.beam, 0.25 * self.length, 0.25 * self.length])
        s_g, s_p = skew(self.r_g), skew(self.r_p)
        # Inertia dyadic about CO (parallel axes; Fossen uses the hull mass about the combined CG).
        self.inertia = m * np.diag(radii**2) - m * s_g @ s_g - mp * s_p @ s_p
        self.h_g = transport(self.r_g)
        m_rb_cg = np.zeros((6, 6))
        m_rb_cg[0:3, 0:3] = self.m_total * np.eye(3)
        m_rb_cg[3:6, 3:6] = self.inertia
        m_rb = self.h_g.T @ m_rb_cg @ self.h_g
        # Added mass, as ratios of the hull mass / inertia ("best practice" figures).
        i_d = np.diag(self.inertia)
        self.m_a = np.diag([0.1 * m, 1.5 * m, 1.0 * m, 0.2 * i_d[0], 0.8 * i_d[1], 1.7 * i_d[2]])
        self.mass = m_rb + self.m_a
        self.mass_inv = np.linalg.inv(self.mass)

        # Hydrostatics.
        nabla = self.m_total / RHO
        lb, bp, cw, yp = self.length, self.beam_pontoon, self.cw_pontoon, self.y_pontoon
        self.draft = nabla / (2.0 * self.cb_pontoon * bp * lb)
        a_w = cw * lb * bp
        i_t = 2.0 / 12.0 * lb * bp**3 * (6.0 * cw**3 / ((1.0 + cw) * (1.0 + 2.0 * cw))) + 2.0 * a_w * yp**2
        i_l = 0.8 * 2.0 / 12.0 * bp * lb**3
        kb = (5.0 * self.draft / 2.0 - 0.5 * nabla / (lb * bp)) / 3.0
        kg = self.draft - self.r_g[2]
        gm_t = kb + i_t / nabla - kg
        gm_l = kb + i_l / nabla - kg
        g33 = RHO * G_ACC * 2.0 * a_w
        g44 = RHO * G_ACC * nabla * gm_t
        g55 = RHO * G_ACC * nabla * gm_l
        h_f = transport(np.array([-0.2, 0.0, 0.0]))  # centre of flotation
        self.restoring = h_f.T @ np.diag([0.0, 0.0, g33, g44, g55, 0.0]) @ h_f

        # Linear damping from the top speed, time constants and relative damping ratios.
        mm = self.mass
        w3, w4, w5 = (math.sqrt(g / mm[i, i]) for i, g in ((2, g33), (3, g44), (4, g55)))
        x_u = -24.4 * G_ACC / self.u_max
        y_v = -mm[1, 1] / self.t_sway
        z_w = -2 * 0.3 * w3 * mm[2, 2]
        k_p = -2 * 0.2 * w4 * mm[3, 3]
        m_q = -2 * 0.4 * w5 * mm[4, 4]
        n_r = -mm[5, 5] / self.t_yaw
        self.damping = -np.diag([x_u, y_v, z_w, k_p, m_q, n_r])  # D (positive)
        self.cd_2d = float(np.interp(bp / (2.0 * self.draft), HOERNER_B_2T, HOERNER_CD))
        self.n_max = math.sqrt(0.5 * 24.4 * G_ACC / self.k_pos)
        self.n_min = -math.sqrt(0.5 * 13.6 * G_ACC / self.k_neg)

    # -- forces ---------------------------------------------------------------------------------

    def crossflow(self, v: float, r: float) -> tuple[float, float]:
        """Strip-theory crossflow drag (Y, N): 21 strips x_i = -L/2 + i L/20, each of width L/20.

        Y = -sum 0.5 rho T C_d |v + x_i r| (v + x_i r) dx,   N = -sum (same) x_i
        """
        dx = self.length / 20.0
        x = -self.length / 2.0 + dx * np.arange(21)
        w = v + x * r
        q = 0.5 * RHO_CROSSFLOW * self.draft * self.cd_2d * np.abs(w) * w * dx
        return float(-q.sum()), float(-(q * x).sum())

    def coriolis(self, nu: np.ndarray) -> np.ndarray:
        """C(nu) = C_RB(nu) (transported from CG) + C_A(nu) (from the added mass), 6 x 6."""
        w = nu[3:6]
        c_cg = np.zeros((6, 6))
        c_cg[0:3, 0:3] = self.m_total * skew(w)
        c_cg[3:6, 3:6] = -skew(self.inertia @ w)
        c_rb = self.h_g.T @ c_cg @ self.h_g
        a = self.m_a
        p1 = a[0:3, 0:3] @ nu[0:3] + a[0:3, 3:6] @ nu[3:6]
        p2 = a[3:6, 0:3] @ nu[0:3] + a[3:6, 3:6] @ nu[3:6]
        c_a = np.zeros((6, 6))
        c_a[0:3, 3:6] = -skew(p1)
        c_a[3:6, 0:3] = -skew(p1)
        c_a[3:6, 3:6] = -skew(p2)
        return c_rb + c_a

    def thrust(self, n: np.ndarray) -> np.ndarray:
        n = np.clip(n, self.n_min, self.n_max)
        return np.where(n > 0.0, self.k_pos, self.k_neg) * n * np.abs(n)

    def derivative(self, x: np.ndarray, n_cmd: np.ndarray) -> np.ndarray:
        """d/dt of [eta (6), nu (6), n (2)] with the commanded propeller speeds held."""
        eta, nu, n = x[0:6], x[6:12], x[12:14]
        t = self.thrust(n)
        tau = np.zeros(6)
        tau[0] = t[0] + t[1]
        tau[5] = self.y_pontoon * t[0] - self.y_pontoon * t[1]  # -l1 T1 - l2 T2
        damp = -self.damping @ nu
        damp[5] -= 10.0 * self.damping[5, 5] * abs(nu[5]) * nu[5]
        y_cf, n_cf = self.crossflow(nu[1], nu[5])
        rot = rot_zyx(eta[3], eta[4], eta[5])
        f_p = rot.T @ np.array([0.0, 0.0, self.m_payload * G_ACC])
        g0 = np.concatenate([f_p, skew(self.r_p) @ f_p])
        total = tau + damp - self.coriolis(nu) @ nu - self.restoring @ eta + g0
        total[1] += y_cf
        total[5] += n_cf
        out = np.empty(14)
        out[0:3] = rot @ nu[0:3]
        out[3:6] = euler_rates(eta[3], eta[4]) @ nu[3:6]
        out[6:12] = self.mass_inv @ total
        out[12:14] = (n_cmd - n) / self.t_prop
        return out

    def reduced_3dof(self) -> dict[str, float]:
        """Constants of the 3-DOF (surge, sway, yaw) reduction at CO.

        M3 = M[(u, v, r), (u, v, r)]; damping X_u, Y_v, N_r and N_|r|r = 10 N_r; crossflow kept.
        """
        i = [0, 1, 5]
        m3 = self.mass[np.ix_(i, i)]
        d = np.diag(self.damping)
        return {
            "m11": m3[0, 0], "m22": m3[1, 1], "m23": m3[1, 2], "m33": m3[2, 2], "m12": m3[0, 1],
            "x_u": -d[0], "y_v": -d[1], "n_r": -d[5], "n_rr": -10.0 * d[5],
            "draft": self.draft, "cd_2d": self.cd_2d, "n_max": self.n_max, "n_min": self.n_min,
        }  # fmt: skip

    def derivative_3dof(self, x: np.ndarray, n_cmd: np.ndarray) -> np.ndarray:
        """d/dt of [x, y, psi, u, v, r, n1, n2] for the 3-DOF reduction (Fossen's frame)."""
        c = self.reduced_3dof()
        psi, u, v, r = x[2], x[3], x[4], x[5]
        t = self.thrust(x[6:8])
        m3 = self.mass[np.ix_([0, 1, 5], [0, 1, 5])]
        # 3-DOF C(nu) of the total (symmetric) mass matrix: Fossen 2021, eq. 6.43 form.
        a = c["m22"] * v + c["m23"] * r
        cnu = np.array([-a * r, c["m11"] * u * r, a * u - c["m11"] * u * v])
        y_cf, n_cf = self.crossflow(v, r)
        tau = np.array([t[0] + t[1], 0.0, self.y_pontoon * (t[0] - t[1])])
        damp = np.array([c["x_u"] * u, c["y_v"] * v + y_cf, c["n_r"] * r + c["n_rr"] * abs(r) * r + n_cf])
        out = np.empty(8)
        out[0] = u * math.cos(psi) - v * math.sin(psi)
        out[1] = u * math.sin(psi) + v * math.cos(psi)
        out[2] = r
        out[3:6] = np.linalg.solve(m3, tau + damp - cnu)
        out[6:8] = (n_cmd - x[6:8]) / self.t_prop
        return out


@dataclass(frozen=True)
class SteadyTurn:
    """Steady motion under constant propeller speeds."""

    surge: float  # u (m/s)
    sway: float  # v (m/s), Fossen's frame (to starboard)
    yaw_rate: float  # psi_dot (rad/s), Fossen's frame (clockwise)
    radius: float  # horizontal speed / |psi_dot| (m); inf when straight
    drift_deg: float  # |atan2(v, u)| (deg)


def steady_turn(n_left: float, n_right: float, dof: int = 6, dt: float = 0.02, duration: float = 120.0) -> SteadyTurn:
    """Run the model (6-DOF or its 3-DOF reduction) from rest with the propellers at
    ``(n_left, n_right)`` (rad/s) with classical RK4, and read off the steady motion."""
    model = OtterReference()
    n_cmd = np.array([n_left, n_right], dtype=float)
    if dof == 6:
        x = np.zeros(14)
        x[12:14] = n_cmd
        f = model.derivative
    elif dof == 3:
        x = np.zeros(8)
        x[6:8] = n_cmd
        f = model.derivative_3dof
    else:
        raise ValueError(f"dof must be 6 or 3, got {dof!r}")
    for _ in range(int(round(duration / dt))):
        k1 = f(x, n_cmd)
        k2 = f(x + 0.5 * dt * k1, n_cmd)
        k3 = f(x + 0.5 * dt * k2, n_cmd)
        k4 = f(x + dt * k3, n_cmd)
        x = x + dt / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
    if dof == 6:
        u, v = x[6], x[7]
        psi_dot = float(f(x, n_cmd)[5])
        horizontal = float(np.hypot(*(rot_zyx(x[3], x[4], x[5]) @ x[6:9])[:2]))
    else:
        u, v, psi_dot = x[3], x[4], x[5]
        horizontal = float(np.hypot(u, v))
    radius = horizontal / abs(psi_dot) if abs(psi_dot) > 1e-12 else math.inf
    return SteadyTurn(float(u), float(v), psi_dot, radius, abs(math.degrees(math.atan2(v, u))))


def steady_turn_3dof(n_left: float, n_right: float) -> SteadyTurn:
    """Steady motion of the 3-DOF reduction, solved directly: the (u, v, r) with M nu_dot = 0,

    0 = tau + [X_u u, Y_v v + Y_cf, N_r r + N_|r|r |r| r + N_cf] - C(nu) nu,

    with the propellers at their (saturated) commands; Newton's method (scipy ``fsolve``) from
    the straight-line speed. Agrees with :func:`steady_turn` (``dof=3``) to its settling error.
    """
    from scipy.optimize import fsolve

    model = OtterReference()
    n = np.array([n_left, n_right], dtype=float)
    n = np.clip(n, model.n_min, model.n_max)

    def residual(nu: np.ndarray) -> np.ndarray:
        x = np.concatenate([[0.0, 0.0, 0.0], nu, n])
        return model.derivative_3dof(x, n)[3:6]

    # Initial guess: 20 s of the time simulation (Newton from rest can wander off).
    rough = steady_turn(n_left, n_right, dof=3, dt=0.05, duration=20.0)
    guess = np.array([rough.surge, rough.sway, rough.yaw_rate])
    sol, _, ier, msg = fsolve(residual, guess, full_output=True, xtol=1e-11)
    if np.max(np.abs(residual(sol))) > 1e-9:
        raise RuntimeError(f"steady-state solve failed at {(n_left, n_right)}: {msg}")
    u, v, r = (float(z) for z in sol)
    radius = math.hypot(u, v) / abs(r) if abs(r) > 1e-12 else math.inf
    return SteadyTurn(u, v, r, radius, abs(math.degrees(math.atan2(v, u))))


PROPELLER_PAIRS = ((80.0, 100.0), (80.0, 120.0), (40.0, 100.0))
"""(n_left, n_right) rad/s pairs of the comparison (120 rad/s saturates at n_max = 103.9)."""


if __name__ == "__main__":
    print(OtterReference().reduced_3dof())
    for pair in PROPELLER_PAIRS + ((80.0, 80.0), (100.0, 100.0)):
        for dof in (6, 3):
            s = steady_turn(*pair, dof=dof)
            if dof == 3:
                d = steady_turn_3dof(*pair)
                print(f"{pair} 3-DOF solved: u={d.surge:.4f} R={d.radius:.3f} drift={d.drift_deg:.3f}")
            print(f"{pair} {dof}-DOF: u={s.surge:.4f} m/s v={s.sway:+.4f} r={s.yaw_rate:+.4f} "
                  f"R={s.radius:.3f} m drift={s.drift_deg:.2f} deg")  # fmt: skip
