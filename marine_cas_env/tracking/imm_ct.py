"""The IMM of a constant-velocity model and coordinated turns with the turn rate as a state.

The model sets ``"cv_ct"`` and ``"cv_ct_manoeuvre"`` of :class:`IMMParams` (docs/tracking.md,
"Model sets"). Every model shares the state ``s = [x, y, theta, v, omega]`` (position m,
heading rad, speed m/s, turn rate rad/s). The coordinated turn with polar velocity
(Bar-Shalom, Li and Kirubarajan 2001, section 11.7; Li and Jilkov 2003, "Survey of
maneuvering target tracking, part I", section V) over a step ``T``, with the chord factor
``c = T sinc(omega T / 2) = (2 / omega) sin(omega T / 2)`` and ``a = theta + omega T / 2``::

    x+ = x + v c cos(a),   y+ = y + v c sin(a),   theta+ = theta + omega T,
    v+ = v + w_v,          omega+ = omega + w_omega

exact for constant ``v`` and ``omega`` (model (1) of the paper). Its Jacobian has, besides
the identity, ``dx+/dtheta = -v c sin a``, ``dx+/dv = c cos a``,
``dx+/domega = v (c' cos a - c (T / 2) sin a)`` (``y`` alike with ``cos``/``sin`` swapped and
signs as in the derivative of ``sin a``), ``dtheta+/domega = T``, where
``c' = dc/domega = (T^2 / 2) (h cos h - sin h) / h^2``, ``h = omega T / 2``
(``-(T^2 / 2) (h / 3 - h^3 / 30)`` for ``|h| < 1e-3``). The process noise is a white turn
acceleration of density ``q_omega^2`` plus white heading and speed noise::

    Q[theta, theta] = q_theta^2 T + q_omega^2 T^3 / 3,  Q[theta, omega] = q_omega^2 T^2 / 2,
    Q[omega, omega] = q_omega^2 T,                      Q[v, v] = q_v^2 T.

The constant-velocity (CV) model is the same map with ``omega = 0``: its state has
``omega = 0`` with variance ``turn_rate_sigma^2`` and no correlation with the rest, reset after
every prediction. In the IMM's mixing that is what a turn model receives from the CV model,
so on a straight leg the turn model's turn rate is centred near 0 (its heading then agrees
with the CV model's and mixing spreads no heading), while in a turn the turn rate is
resolved by the fixes within a few steps. The third model of ``"cv_ct_manoeuvre"`` is a
coordinated turn with ``manoeuvre_noise_factor`` times the process noise densities.

The IMM cycle (mixing with the heading as a circular mean, model-matched EKFs with the Joseph
form, mode probabilities in the log domain, the union-of-gates rule, combination) is that of
:mod:`marine_cas_env.tracking.imm_filter`; the combined outputs are the first four
components ``[x, y, theta, v]`` and ``omega_hat = sum_j mu_j omega_j`` (the CV model's 0
included).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.tracking.imm_filter import (
    LOG_MU_FLOOR,
    BatchedIMM,
    TrackRows,
    checked_starts,
    initial_log_mu,
)
from marine_cas_env.tracking.imm_models import (
    IMMParams,
    arc_positions,
    finite_positive,
    wrap_angles,
    wrap_angles_inplace,
)
from marine_cas_env.tracking.imm_vs import BatchedVSIMM

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Dimension of the state ``[x, y, theta, v, omega]``.
NX = 5


def fold_negative_speed5(x: FloatArray, P: FloatArray) -> None:
    """In place: map states with ``v < 0`` to ``(x, y, theta + pi, -v, omega)``, the same motion.

    Jacobian ``J = diag(1, 1, 1, -1, 1)``, so ``P <- J P J``: the off-diagonal entries of row
    and column ``v`` change sign. Shapes ``(..., 5)`` and ``(..., 5, 5)``.
    """
    if x.size == 0 or np.minimum.reduce(x[..., 3], axis=None) >= 0.0:
        return
    neg = x[..., 3] < 0.0
    sign = np.where(neg, -1.0, 1.0)[..., None]
    x[..., 3] = np.abs(x[..., 3])
    x[..., 2] = wrap_angles(x[..., 2] + np.where(neg, math.pi, 0.0))
    diag = P[..., 3, 3].copy()
    P[..., 3, :] *= sign
    P[..., :, 3] *= sign
    P[..., 3, 3] = diag


class BatchedIMMCT(TrackRows):
    """IMM of a CV model and one or two coordinated turns with estimated turn rate, batched.

    The interface is that of :class:`~marine_cas_env.tracking.imm_filter.BatchedIMM` (tracks
    start from 4-dimensional ``[x, y, theta, v]`` states; the outputs are 4-dimensional); the
    state lives in :attr:`x` ``(T, M, 5)``, :attr:`P` ``(T, M, 5, 5)``, :attr:`log_mu`
    ``(T, M)``. See the module docstring for the equations. Groups (:attr:`groups`) decide the
    heading wraps per group, as in ``BatchedIMM``; every other operation acts row by row.

    Args:
        params: filter parameters with ``model_set`` ``"cv_ct"`` or ``"cv_ct_manoeuvre"``.
        circular: mix and combine headings as angles (default).
    """

    def __init__(self, params: IMMParams, *, circular: bool = True) -> None:
        if not params.estimates_turn_rate:
            raise ValueError(
                f"BatchedIMMCT needs model_set 'cv_ct' or 'cv_ct_manoeuvre', got {params.model_set!r}"
            )
        self.params = params
        self.circular = bool(circular)
        m = params.num_models
        self.omega = params.omegas()
        with np.errstate(divide="ignore"):
            self._log_p = np.log(params.transition_matrix())
        self._r = float(params.measurement_sigma) ** 2
        factor = np.ones(m)
        if m == 3:
            factor[2] = params.manoeuvre_noise_factor
        factor2 = factor**2
        self._qth2 = params.q_heading**2 * factor2  # (M,)
        self._qv2 = params.q_speed**2 * factor2
        self._qw2 = params.q_turn_rate**2 * factor2
        self._qw2[0] = 0.0
        self._is_cv = np.zeros(m, dtype=bool)
        self._is_cv[0] = True
        self._w_var = params.turn_rate_sigma**2
        self._gate = params.gate_threshold
        self.x = np.zeros((0, m, NX))
        self.P = np.zeros((0, m, NX, NX))
        self.log_mu = np.zeros((0, m))
        self.groups: NDArray[np.intp] | None = None
        # Per-track fix variance sigma^2 (m^2), as BatchedIMM.measurement_variances.
        self.measurement_variances: FloatArray | None = None

    # ------------------------------------------------------------------ bookkeeping
    @property
    def n_tracks(self) -> int:
        """Number ``T`` of tracks."""
        return self.x.shape[0]

    @property
    def n_models(self) -> int:
        """Number ``M`` of models."""
        return self.x.shape[1]

    def add_tracks(
        self,
        x0: ArrayLike,
        P0: ArrayLike,
        mu0: ArrayLike | None = None,
        group: ArrayLike | None = None,
        measurement_variance: ArrayLike | None = None,
    ) -> NDArray[np.intp]:
        """Append tracks from ``[x, y, theta, v]`` states; every model starts from the same state
        with ``omega = 0`` of variance ``turn_rate_sigma^2``, uncorrelated.

        Args and returns as :meth:`BatchedIMM.add_tracks`.
        """
        x0a, p0a = checked_starts(x0, P0)
        n = x0a.shape[0]
        log_mu0 = initial_log_mu(mu0, n, self.n_models)
        xs = np.zeros((n, NX))
        xs[:, :4] = x0a
        xs[:, 2] = wrap_angles(xs[:, 2])
        ps = np.zeros((n, NX, NX))
        ps[:, :4, :4] = 0.5 * (p0a + p0a.transpose(0, 2, 1))
        ps[:, 4, 4] = self._w_var
        fold_negative_speed5(xs, ps)
        return self._append_rows(xs, ps, log_mu0, group, measurement_variance)

    def _r_of(self, idx: NDArray[np.intp] | None) -> float | FloatArray:
        """Fix variance of the rows ``idx`` (all when None): a scalar, or (t, 1, 1, 1) per track."""
        if self.measurement_variances is None:
            return self._r
        r = self.measurement_variances if idx is None else self.measurement_variances[idx]
        return r[:, None, None, None]

    # ------------------------------------------------------------------ IMM cycle
    def _check_dt(self, dt: float | ArrayLike) -> FloatArray:
        """Validate ``dt``; return it as an array of shape (T, 1)."""
        d = np.asarray(dt, dtype=float)
        if d.ndim == 0:
            d = np.full(self.n_tracks, float(d))
        if d.shape != (self.n_tracks,):
            raise ValueError(f"dt must be a scalar or have shape ({self.n_tracks},), got {d.shape}")
        if not np.all(np.isfinite(d)) or np.any(d <= 0.0):
            raise ValueError(f"dt must be finite and > 0 (a repeated or decreasing timestamp?), got {dt}")
        return d[:, None]

    def _mix(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """IMM mixing: ``log c_j`` (T, M), ``x0_j`` (T, M, 5), ``P0_j`` (T, M, 5, 5) (as BatchedIMM)."""
        a = self.log_mu[:, :, None] + self._log_p  # (T, i, j)
        log_c = np.logaddexp.reduce(a, axis=1)
        w = np.exp(a - log_c[:, None, :])  # mu_i|j, (T, i, j)
        x = self.x
        x0 = (w[..., None] * x[:, :, None, :]).sum(axis=1)  # (T, j, 5)
        if self.circular:
            th = x[..., 2]
            x0[..., 2] = np.arctan2(
                (w * np.sin(th)[:, :, None]).sum(axis=1), (w * np.cos(th)[:, :, None]).sum(axis=1)
            )
        d = x[:, :, None, :] - x0[:, None, :, :]  # (T, i, j, 5)
        if self.circular:
            wrap_angles_inplace(d[..., 2], self.groups)
        p0 = (w[..., None, None] * (self.P[:, :, None] + d[..., :, None] * d[..., None, :])).sum(axis=1)
        return log_c, x0, p0

    def predict(self, dt: float | ArrayLike) -> None:
        """Mixing and the model-matched EKF predictions (module docstring); ``log_mu <- log c``."""
        d = self._check_dt(dt)
        if self.n_tracks == 0:
            return
        log_c, x0, p0 = self._mix()
        cv = self._is_cv
        x0[:, cv, 4] = 0.0
        p0[:, cv, 4, :] = 0.0
        p0[:, cv, :, 4] = 0.0
        th, v, om = x0[..., 2], x0[..., 3], x0[..., 4]
        h = 0.5 * om * d
        sinc = np.sinc(h / math.pi)
        c = d * sinc
        small = np.abs(h) < 1e-3
        h_safe = np.where(small, 1.0, h)
        dc_exact = 0.5 * d**2 * (h_safe * np.cos(h_safe) - np.sin(h_safe)) / h_safe**2
        dc = np.where(small, -0.5 * d**2 * (h / 3.0 - h**3 / 30.0), dc_exact)
        ang = th + h
        ca, sa = np.cos(ang), np.sin(ang)
        f = np.broadcast_to(np.eye(NX), p0.shape).copy()
        f[..., 0, 2] = -v * c * sa
        f[..., 0, 3] = c * ca
        f[..., 0, 4] = v * (dc * ca - c * 0.5 * d * sa)
        f[..., 1, 2] = v * c * ca
        f[..., 1, 3] = c * sa
        f[..., 1, 4] = v * (dc * sa + c * 0.5 * d * ca)
        f[..., 2, 4] = np.broadcast_to(d, th.shape)
        x1 = x0.copy()
        x1[..., 0] += v * c * ca
        x1[..., 1] += v * c * sa
        x1[..., 2] = th + om * d
        wrap_angles_inplace(x1[..., 2], self.groups)
        p1 = f @ p0 @ f.transpose(0, 1, 3, 2)
        p1 = 0.5 * (p1 + p1.transpose(0, 1, 3, 2))
        qw = self._qw2 * d  # (T, M)
        p1[..., 2, 2] += self._qth2 * d + qw * d**2 / 3.0
        p1[..., 2, 4] += 0.5 * qw * d
        p1[..., 4, 2] += 0.5 * qw * d
        p1[..., 4, 4] += qw
        p1[..., 3, 3] += self._qv2 * d
        p1[:, cv, 4, 4] = self._w_var
        self.x, self.P, self.log_mu = x1, p1, log_c

    def update(self, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """Gating, model-matched EKF updates and the mode probability update (as BatchedIMM)."""
        t = self.n_tracks
        za = np.asarray(z, dtype=float)
        if za.shape != (t, 2):
            raise ValueError(f"z must have shape ({t}, 2), got {za.shape}")
        hf = np.ones(t, dtype=bool) if has_fix is None else np.asarray(has_fix, dtype=bool)
        if hf.shape != (t,):
            raise ValueError(f"has_fix must have shape ({t},), got {hf.shape}")
        if not np.isfinite(za[hf]).all():
            raise ValueError("position fixes must be finite (got NaN or inf)")
        idx = np.flatnonzero(hf)
        accepted = np.zeros(t, dtype=bool)
        if idx.size == 0:
            return accepted
        x, p = self.x[idx], self.P[idx]
        r = self._r_of(idx)
        s = p[..., :2, :2] + r * np.eye(2)
        det = s[..., 0, 0] * s[..., 1, 1] - s[..., 0, 1] * s[..., 1, 0]
        s_inv = np.empty_like(s)
        s_inv[..., 0, 0] = s[..., 1, 1] / det
        s_inv[..., 1, 1] = s[..., 0, 0] / det
        s_inv[..., 0, 1] = -s[..., 0, 1] / det
        s_inv[..., 1, 0] = -s[..., 1, 0] / det
        nu = za[idx][:, None, :] - x[..., :2]  # (t, M, 2)
        s_inv_nu = (s_inv * nu[..., None, :]).sum(axis=-1)
        d2 = (nu * s_inv_nu).sum(axis=-1)  # (t, M)
        keep = d2.min(axis=1) <= self._gate
        idx = idx[keep]
        accepted[idx] = True
        if idx.size == 0:
            return accepted
        if not isinstance(r, float):
            r = r[keep]
        x, p, nu, s_inv, s_inv_nu, d2, det = (
            x[keep], p[keep], nu[keep], s_inv[keep], s_inv_nu[keep], d2[keep], det[keep]
        )
        pht = p[..., :, :2]  # (t, M, 5, 2)
        k = pht @ s_inv
        x_new = x + (pht * s_inv_nu[..., None, :]).sum(axis=-1)
        groups = None if self.groups is None else self.groups[idx]
        wrap_angles_inplace(x_new[..., 2], groups)
        a = np.broadcast_to(np.eye(NX), p.shape).copy()
        a[..., :, :2] -= k
        p_new = a @ p @ a.transpose(0, 1, 3, 2) + r * (k @ k.transpose(0, 1, 3, 2))
        p_new = 0.5 * (p_new + p_new.transpose(0, 1, 3, 2))
        log_mu = self.log_mu[idx] - 0.5 * (d2 + np.log(det))
        log_mu = log_mu - np.logaddexp.reduce(log_mu, axis=1, keepdims=True)
        log_mu = np.maximum(log_mu, LOG_MU_FLOOR)
        fold_negative_speed5(x_new, p_new)
        self.x[idx], self.P[idx], self.log_mu[idx] = x_new, p_new, log_mu
        return accepted

    # ------------------------------------------------------------------ outputs (step and
    # mode_probabilities: TrackRows)
    @property
    def omega_hat(self) -> FloatArray:
        """Turn-rate estimate ``sum_j mu_j omega_j`` (rad/s), shape (T,)."""
        return (self.mode_probabilities * self.x[..., 4]).sum(axis=1)

    def combined5(self, mu: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """Combination of the 5-dimensional states: ``x`` (T, 5) and ``P`` (T, 5, 5)."""
        if mu is None:
            mu = self.mode_probabilities
        xs = self.x
        xc = (mu[..., None] * xs).sum(axis=1)
        if self.circular:
            th = xs[..., 2]
            xc[:, 2] = np.arctan2((mu * np.sin(th)).sum(axis=1), (mu * np.cos(th)).sum(axis=1))
        d = xs - xc[:, None, :]
        if self.circular:
            d[..., 2] = wrap_angles(d[..., 2])
        pc = (mu[..., None, None] * (self.P + d[..., :, None] * d[..., None, :])).sum(axis=1)
        return xc, pc

    def combined(self, mu: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """Combined ``[x, y, theta, v]`` (T, 4) and its covariance (T, 4, 4)."""
        xc, pc = self.combined5(mu)
        return xc[:, :4].copy(), pc[:, :4, :4].copy()

    def estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Combined ``x`` (T, 4), ``P`` (T, 4, 4), mode probabilities (T, M), ``omega_hat`` (T,)."""
        mu = self.mode_probabilities
        xc, pc = self.combined5(mu)
        return xc[:, :4].copy(), pc[:, :4, :4].copy(), mu, xc[:, 4].copy()

    def predicted_measurement(self) -> tuple[FloatArray, FloatArray]:
        """Mixture prediction of the next fix ``(z_hat (T, 2), S (T, 2, 2))``, as BatchedIMM's."""
        mu = self.mode_probabilities
        zj = self.x[..., :2]
        zh = (mu[..., None] * zj).sum(axis=1)
        dz = zj - zh[:, None, :]
        s = (mu[..., None, None] * (self.P[..., :2, :2] + dz[..., :, None] * dz[..., None, :])).sum(axis=1)
        r = self._r_of(None)
        return zh, s + (r[:, 0] if not isinstance(r, float) else r) * np.eye(2)

    def predict_trajectory(self, horizon: float, dt: float) -> FloatArray:
        """Positions (T, K, 2) by model (1) from the combined state with ``omega_hat``, as BatchedIMM's."""
        h = finite_positive("horizon", horizon)
        step = finite_positive("dt", dt)
        if step > h:
            raise ValueError(f"dt ({dt}) must not exceed the horizon ({horizon})")
        k = int(math.floor(h / step + 1e-9))
        times = step * np.arange(1, k + 1)
        xc, _ = self.combined5()
        return arc_positions(xc[:, :4], xc[:, 4], times)


def make_imm(params: IMMParams | None = None, *, circular: bool = True) -> BatchedIMM | BatchedIMMCT:
    """The batched IMM of ``params.model_set``: :class:`BatchedIMMCT` for a CT set,
    :class:`~marine_cas_env.tracking.imm_vs.BatchedVSIMM` for ``"vs_grid"``,
    :class:`~marine_cas_env.tracking.imm_filter.BatchedIMM` for ``"turn_grid"``."""
    p = params if params is not None else IMMParams()
    if p.estimates_turn_rate:
        return BatchedIMMCT(p, circular=circular)
    if p.model_set == "vs_grid":
        return BatchedVSIMM(p, circular=circular)
    return BatchedIMM(p, circular=circular)


__all__ = ["NX", "BatchedIMMCT", "fold_negative_speed5", "make_imm"]
