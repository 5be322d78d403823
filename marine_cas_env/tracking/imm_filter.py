"""The batched IMM filter cycle (docs/design.md §4.1): mixing, mode-matched EKFs, mode update.

The models and their parameters are in :mod:`marine_cas_env.tracking.imm_models`.

One cycle (Bar-Shalom, Li and Kirubarajan 2001, section 11.6.6) for all ``T`` tracks and all
``M`` models at once, arrays ``x (T, M, 4)``, ``P (T, M, 4, 4)``, ``log_mu (T, M)``:

1. *Mixing.* ``c_j = sum_i p_ij mu_i`` and ``mu_i|j = p_ij mu_i / c_j`` (log domain,
   log-sum-exp); ``x0_j = sum_i mu_i|j x_i`` with the heading mixed as an angle (weighted
   circular mean ``atan2(sum mu_i|j sin theta_i, sum mu_i|j cos theta_i)``),
   ``P0_j = sum_i mu_i|j (P_i + d_ij d_ij^T)`` with ``d_ij = x_i - x0_j`` and its heading
   component wrapped to (-pi, pi].
2. *Mode-matched filtering.* EKF prediction of each model from ``(x0_j, P0_j)``; then, for a
   track with an accepted fix, innovation ``nu_j = z - H x_j``, ``S_j = H P_j H^T + R``,
   ``K_j = P_j H^T S_j^-1``, ``x_j += K_j nu_j`` and the Joseph form
   ``P_j = (I - K_j H) P_j (I - K_j H)^T + K_j R K_j^T``, symmetrised.
3. *Mode probability update.* ``log mu_j = log c_j + log N(nu_j; 0, S_j) - log sum(...)``;
   with no accepted fix (missed detection or gated fix) ``mu_j = c_j``.
4. *Combination* (output only, never fed back): ``x = sum_j mu_j x_j`` with the heading as a
   circular mean, ``P = sum_j mu_j (P_j + d_j d_j^T)`` with wrapped heading differences, and
   the turn-rate estimate ``omega_hat = sum_j mu_j omega_j``.

Engineering beyond the textbook: mode probabilities in the log domain and floored at
``exp(-230)``, about 1e-100 (so a model is never lost for good, nothing underflows to NaN and
all arithmetic stays clear of slow subnormal numbers); headings wrapped after each step; a negative speed folded to ``v >= 0`` with ``theta + pi`` (the
covariance rows and columns of ``v`` change sign accordingly); chi-square gating; variable
``dt`` per call; predict-only steps for tracks without a fix.

**Gating rule.** A fix is treated as data for a track if its normalised innovation squared
``d2_j = nu_j^T S_j^-1 nu_j`` is at most ``gate_threshold`` for *at least one* model (the
union of the model-matched gates); otherwise it counts as a missed detection for every model
of that track. Rejecting a fix that only some models find implausible would discard exactly
the evidence the mode probabilities need when the target starts or ends a turn, while a true
outlier (e.g. 40 sigma) lies outside every model's gate.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.tracking.imm_models import (
    IMMParams,
    arc_positions,
    finite_positive,
    fold_negative_speed,
    wrap_angles,
    wrap_angles_inplace,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Floor of the log mode probabilities (about 1e-100): keeps every model alive, log-sum-exp
#: finite, and products of mixing weights clear of subnormal numbers.
LOG_MU_FLOOR = -230.0


@dataclass
class _Work:
    """Work arrays of :class:`BatchedIMM` with views into them (identity where never written).

    ``f`` holds the Jacobian ``F`` (only ``F[:2, 2:]`` is rewritten each step); ``a`` holds
    ``I - K H`` (only its first two columns are rewritten).
    """

    f: FloatArray
    a: FloatArray
    f_t: FloatArray
    a_t: FloatArray
    f02: FloatArray
    f03: FloatArray
    f12: FloatArray
    f13: FloatArray
    f_dpos: FloatArray
    a_kh: FloatArray

    @classmethod
    def allocate(cls, shape: tuple[int, ...]) -> _Work:
        """Identity arrays of ``shape`` (T, M, 4, 4) and their views."""
        f = np.broadcast_to(np.eye(4), shape).copy()
        a = f.copy()
        return cls(
            f=f,
            a=a,
            f_t=f.transpose(0, 1, 3, 2),
            a_t=a.transpose(0, 1, 3, 2),
            f02=f[..., 0, 2],
            f03=f[..., 0, 3],
            f12=f[..., 1, 2],
            f13=f[..., 1, 3],
            f_dpos=f[..., :2, 3],
            a_kh=a[..., :, :2],
        )


def checked_starts(x0: ArrayLike, P0: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``(x0, P0)`` of new tracks as float arrays (N, 4) and (N, 4, 4); raises on bad shapes or values."""
    x0a = np.asarray(x0, dtype=float)
    p0a = np.asarray(P0, dtype=float)
    if x0a.ndim != 2 or x0a.shape[1] != 4 or p0a.shape != (x0a.shape[0], 4, 4):
        raise ValueError(f"x0 must be (N, 4) and P0 (N, 4, 4), got {x0a.shape} and {p0a.shape}")
    if not (np.all(np.isfinite(x0a)) and np.all(np.isfinite(p0a))):
        raise ValueError("x0 and P0 must be finite")
    return x0a, p0a


def initial_log_mu(mu0: ArrayLike | None, n: int, m: int) -> FloatArray:
    """(n, m) log mode probabilities of new tracks: uniform, or ``log mu0`` (checked, floored)."""
    if mu0 is None:
        return np.full((n, m), -math.log(m))
    mu = np.broadcast_to(np.asarray(mu0, dtype=float), (n, m))
    if np.any(mu < 0.0) or np.any(np.abs(mu.sum(axis=1) - 1.0) > 1e-9):
        raise ValueError("mu0 must be >= 0 and sum to 1 per track")
    with np.errstate(divide="ignore"):
        return np.maximum(np.log(mu), LOG_MU_FLOOR)


class TrackRows(abc.ABC):
    """Row bookkeeping of the IMM filters (:class:`BatchedIMM`, ``BatchedIMMCT``): tracks are
    rows of ``x``, ``P`` and ``log_mu``, with optional per-row ``groups`` labels and fix
    variances ``measurement_variances``, appended and deleted together."""

    x: FloatArray
    P: FloatArray
    log_mu: FloatArray
    groups: NDArray[np.intp] | None
    measurement_variances: FloatArray | None
    _r: float

    #: Names of further per-row arrays a filter keeps (first axis = tracks), appended, deleted
    #: and copied with the rows (the variable-structure IMM's mask and detector state).
    _extra_rows: tuple[str, ...] = ()

    def _new_extra_rows(self, n: int) -> dict[str, np.ndarray]:
        """The :attr:`_extra_rows` arrays of ``n`` new tracks (none by default)."""
        del n
        return {}

    def _append_rows(
        self,
        xs: FloatArray,
        ps: FloatArray,
        log_mu0: FloatArray,
        group: ArrayLike | None,
        measurement_variance: ArrayLike | None,
    ) -> NDArray[np.intp]:
        """Append tracks with states ``xs`` (N, X) and covariances ``ps`` (N, X, X), every model
        starting there; returns the new rows' indices."""
        n, m = xs.shape[0], log_mu0.shape[1]
        start = self.x.shape[0]
        self.x = np.concatenate([self.x, np.repeat(xs[:, None, :], m, axis=1)])
        self.P = np.concatenate([self.P, np.repeat(ps[:, None, :, :], m, axis=1)])
        self.log_mu = np.concatenate([self.log_mu, log_mu0])
        if group is not None or self.groups is not None:
            old = self.groups if self.groups is not None else np.zeros(start, dtype=np.intp)
            new = np.broadcast_to(np.asarray(0 if group is None else group, dtype=np.intp), (n,))
            self.groups = np.concatenate([old, new])
        if measurement_variance is not None or self.measurement_variances is not None:
            old_r = self.measurement_variances if self.measurement_variances is not None else np.full(start, self._r)
            new_r = np.broadcast_to(
                np.asarray(self._r if measurement_variance is None else measurement_variance, dtype=float), (n,)
            )
            self.measurement_variances = np.concatenate([old_r, new_r])
        for name, rows in self._new_extra_rows(n).items():
            setattr(self, name, np.concatenate([getattr(self, name), rows]))
        return np.arange(start, start + n)

    def load_rows(self, other: TrackRows, rows: NDArray[np.intp]) -> None:
        """Make this (empty, same-parameter) filter hold copies of ``other``'s tracks ``rows``,
        every per-row array included; :meth:`store_rows` writes them back after a step."""
        self.x, self.P, self.log_mu = other.x[rows], other.P[rows], other.log_mu[rows]
        self.groups = None if other.groups is None else other.groups[rows]
        variances = other.measurement_variances
        self.measurement_variances = None if variances is None else variances[rows]
        for name in self._extra_rows:
            setattr(self, name, getattr(other, name)[rows])

    def store_rows(self, rows: NDArray[np.intp], sub: TrackRows) -> None:
        """Write the tracks of ``sub`` (filled by :meth:`load_rows`) back into rows ``rows``."""
        self.x[rows], self.P[rows], self.log_mu[rows] = sub.x, sub.P, sub.log_mu
        for name in self._extra_rows:
            getattr(self, name)[rows] = getattr(sub, name)

    @abc.abstractmethod
    def predict(self, dt: float | ArrayLike) -> None:
        """Mixing and the model-matched predictions by ``dt`` (s), defined by each filter."""

    @abc.abstractmethod
    def update(self, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """Gating and the model-matched updates with the fixes ``z``; returns accepted (T,)."""

    def step(self, dt: float | ArrayLike, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """One IMM cycle: :meth:`predict` by ``dt`` then :meth:`update` with the fixes.

        Returns:
            Which tracks had a fix accepted, shape (T,).
        """
        self.predict(dt)
        return self.update(z, has_fix)

    @property
    def mode_probabilities(self) -> FloatArray:
        """Mode probabilities ``mu_j``, shape (T, M)."""
        mu = np.exp(self.log_mu)
        return mu / mu.sum(axis=1, keepdims=True)

    def remove_tracks(self, remove: ArrayLike) -> None:
        """Delete tracks by boolean mask (T,) or integer indices; the others keep their order."""
        r = np.asarray(remove)
        if r.dtype == np.bool_:
            if r.shape != (self.x.shape[0],):
                raise ValueError(f"boolean mask must have shape ({self.x.shape[0]},), got {r.shape}")
            keep = ~r
        else:
            keep = np.ones(self.x.shape[0], dtype=bool)
            keep[r.astype(np.intp)] = False
        self.x = self.x[keep]
        self.P = self.P[keep]
        self.log_mu = self.log_mu[keep]
        if self.groups is not None:
            self.groups = self.groups[keep]
        if self.measurement_variances is not None:
            self.measurement_variances = self.measurement_variances[keep]
        for name in self._extra_rows:
            setattr(self, name, getattr(self, name)[keep])


class BatchedIMM(TrackRows):
    """IMM of EKFs for ``T`` tracks and ``M`` models as arrays, one numpy pass per step.

    See the module docstring for the equations. The state lives in :attr:`x` ``(T, M, 4)``,
    :attr:`P` ``(T, M, 4, 4)`` and :attr:`log_mu` ``(T, M)``; after :meth:`predict`,
    :attr:`log_mu` holds the predicted mode probabilities ``log c_j`` (the final ones for a
    track without an accepted fix), after :meth:`update` the posterior ones.

    Tracks may carry *group* labels (:attr:`groups`, set through :meth:`add_tracks`): the
    filter equations act on each track alone, and the two steps that look at several tracks
    at once (whether headings need wrapping, and the matrix-vector product of ``omega_hat``)
    are then taken per group, so that each group's numbers are bit-identical to those of a
    bank holding that group only (:class:`~marine_cas_env.tracking.bank.IMMTrackerBank`).

    Args:
        params: filter parameters (default :class:`IMMParams`).
        circular: mix and combine headings as angles (default). ``False`` gives the textbook
            algorithm, which mixes ``theta`` as a plain number exactly like filterpy's
            ``IMMEstimator``; it is meant for cross-checking and is wrong near ``+-pi``.
    """

    def __init__(self, params: IMMParams | None = None, *, circular: bool = True) -> None:
        self.params = params if params is not None else IMMParams()
        self.circular = bool(circular)
        self.omega = self.params.omegas()
        m = self.omega.size
        with np.errstate(divide="ignore"):
            self._log_p = np.log(self.params.transition_matrix())  # -inf where p_ij = 0
        self._r = float(self.params.measurement_sigma) ** 2
        self._r_mat = self._r * np.eye(2)
        self._q2 = 2.0 * np.diag([0.0, 0.0, self.params.q_heading**2, self.params.q_speed**2])
        self._gate = self.params.gate_threshold
        self._eye = np.eye(4)
        self._adj_sign = np.array([[1.0, -1.0], [-1.0, 1.0]])
        self._work: _Work | None = None
        self._dt_cache: tuple[float, FloatArray, FloatArray] | None = None
        self.x = np.zeros((0, m, 4))
        self.P = np.zeros((0, m, 4, 4))
        self.log_mu = np.zeros((0, m))
        self.groups: NDArray[np.intp] | None = None
        # Per-track fix variance sigma^2 (m^2), when tracks of radars with different noise share
        # the bank (None: every track has the params' measurement_sigma^2).
        self.measurement_variances: FloatArray | None = None
        self._rows_cache: tuple[NDArray[np.intp], list[NDArray[np.intp]] | None] | None = None

    def __getstate__(self) -> dict[str, object]:
        """Pickle and deepcopy without the work arrays (their views would not survive a copy)."""
        state = self.__dict__.copy()
        state["_work"] = None
        state["_dt_cache"] = None
        state["_rows_cache"] = None
        return state

    # ------------------------------------------------------------------ bookkeeping
    @property
    def n_tracks(self) -> int:
        """Number ``T`` of tracks."""
        return self.x.shape[0]

    @property
    def n_models(self) -> int:
        """Number ``M`` of models."""
        return self.omega.size

    def add_tracks(
        self,
        x0: ArrayLike,
        P0: ArrayLike,
        mu0: ArrayLike | None = None,
        group: ArrayLike | None = None,
        measurement_variance: ArrayLike | None = None,
    ) -> NDArray[np.intp]:
        """Append tracks, every model starting from the same ``(x0, P0)``.

        Args:
            x0: initial states ``[x, y, theta, v]``, shape (N, 4).
            P0: initial covariances, shape (N, 4, 4), symmetric positive definite.
            mu0: initial mode probabilities, shape (N, M) or (M,); uniform when omitted.
            group: group label of each new track, shape (N,) or scalar (see :attr:`groups`);
                when any track has one, tracks without get group 0.
            measurement_variance: the fix variance ``sigma^2`` (m^2) of each new track, shape
                (N,) or scalar (see :attr:`measurement_variances`); default the params' one.

        Returns:
            Indices of the new tracks, shape (N,).
        """
        x0a, p0a = checked_starts(x0, P0)
        log_mu0 = initial_log_mu(mu0, x0a.shape[0], self.n_models)
        xs = x0a.copy()
        xs[:, 2] = wrap_angles(xs[:, 2])
        ps = 0.5 * (p0a + p0a.transpose(0, 2, 1))
        fold_negative_speed(xs, ps)
        return self._append_rows(xs, ps, log_mu0, group, measurement_variance)

    def _r_terms(self, idx: NDArray[np.intp] | None) -> tuple[float | FloatArray, FloatArray]:
        """``R = sigma^2 I`` of the rows ``idx`` (all when None): the variance as a scalar or
        (t, 1, 1, 1), and ``R`` as (2, 2) or (t, 1, 2, 2); the same numbers either way."""
        r_rows = self.measurement_variances
        if r_rows is None:
            return self._r, self._r_mat
        r = (r_rows if idx is None else r_rows[idx])[:, None, None, None]
        return r, r * np.eye(2)

    # ------------------------------------------------------------------ IMM cycle
    def _check_dt(self, dt: float | ArrayLike) -> float | FloatArray:
        """Validate ``dt``; return it as a float or as an array of shape (T, 1)."""
        if isinstance(dt, (float, int)) and not isinstance(dt, bool):
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f"dt must be finite and > 0 (a repeated or decreasing timestamp?), got {dt}")
            return float(dt)
        d = np.asarray(dt, dtype=float)
        if d.ndim == 0:
            return self._check_dt(float(d))
        if d.shape != (self.n_tracks,):
            raise ValueError(f"dt must be a scalar or have shape ({self.n_tracks},), got {d.shape}")
        if not np.all(np.isfinite(d)) or np.any(d <= 0.0):
            raise ValueError(f"dt must be finite and > 0 (a repeated or decreasing timestamp?), got {d}")
        return d[:, None]

    def _buffers(self) -> _Work:
        """Work arrays of the current shape (reallocated when tracks are added or removed)."""
        if self._work is None or self._work.f.shape != self.P.shape:
            self._work = _Work.allocate(self.P.shape)
        return self._work

    def _dt_terms(self, d: float | FloatArray) -> tuple[FloatArray, FloatArray]:
        """``dt omega_j`` and ``2 Q = 2 diag(0, 0, q_theta^2, q_v^2) dt`` (cached for a repeated dt)."""
        if isinstance(d, float):
            if self._dt_cache is None or self._dt_cache[0] != d:
                self._dt_cache = (d, d * self.omega, self._q2 * d)
            return self._dt_cache[1], self._dt_cache[2]
        return d * self.omega, self._q2 * d[..., None, None]

    def _transition_logs(self) -> FloatArray:
        """``log p_ij`` of the mixing: (M, M) for every track here; the variable-structure IMM
        gives each track the matrix of its model set, (T, M, M)."""
        return self._log_p

    def _mix(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """IMM step 1, mixing: returns ``log c_j`` (T, M), ``x0_j`` (T, M, 4), ``P0_j`` (T, M, 4, 4).

        ``a_ij = log p_ij + log mu_i``; ``log c_j = logsumexp_i a_ij``;
        ``mu_i|j = exp(a_ij - log c_j)``; ``x0_j = sum_i mu_i|j x_i`` (circular mean for theta);
        ``P0_j = sum_i mu_i|j (P_i + d_ij d_ij^T)``, ``d_ij = x_i - x0_j`` (theta wrapped).
        """
        t, m = self.log_mu.shape
        a = self.log_mu[:, :, None] + self._transition_logs()  # (T, i, j)
        log_c = np.logaddexp.reduce(a, axis=1)  # (T, j), stable log-sum-exp
        w = np.exp(a - log_c[:, None, :])  # mu_i|j, (T, i, j)
        w_t = w.transpose(0, 2, 1)  # (T, j, i)
        x = self.x
        if self.circular:
            th = x[..., 2:3]
            mixed = w_t @ np.concatenate((x, np.cos(th), np.sin(th)), axis=-1)
            x0 = mixed[..., :4]
            x0[..., 2] = np.arctan2(mixed[..., 5], mixed[..., 4])
        else:
            x0 = w_t @ x
        d = x[:, :, None, :] - x0[:, None, :, :]  # (T, i, j, 4)
        if self.circular:
            wrap_angles_inplace(d[..., 2], self.groups)
        p0 = (w_t @ self.P.reshape(t, m, 16)).reshape(t, m, 4, 4)
        p0 += (w[..., None] * d).transpose(0, 2, 3, 1) @ d.transpose(0, 2, 1, 3)
        return log_c, x0, p0

    def predict(self, dt: float | ArrayLike) -> None:
        """Mixing (IMM step 1) and the model-matched EKF predictions (first half of step 2).

        ``x_j = f_j(x0_j)`` by model (2) with turn rate ``omega_j``;
        ``P_j = F(x0_j) P0_j F(x0_j)^T + Q`` (symmetrised); ``log_mu <- log c``.

        Args:
            dt: time step (s), > 0: a scalar or one per track, shape (T,).
        """
        d = self._check_dt(dt)
        if self.n_tracks == 0:
            return
        log_c, x0, p0 = self._mix()
        th, v = x0[..., 2], x0[..., 3]
        w = self._buffers()
        d_omega, q = self._dt_terms(d)
        # Jacobian F at x0_j, written in place into the identity buffer:
        # F[:2, 3] = dt [cos(theta), sin(theta)], F[:2, 2] = dt v [-sin(theta), cos(theta)]
        np.cos(th, out=w.f03)
        np.sin(th, out=w.f13)
        w.f_dpos *= d if isinstance(d, float) else d[..., None]
        np.multiply(v, w.f13, out=w.f02)
        np.negative(w.f02, out=w.f02)
        np.multiply(v, w.f03, out=w.f12)
        # model (2): [x, y] += v F[:2, 3], theta += dt omega_j
        x0[..., :2] += v[..., None] * w.f_dpos
        th += d_omega
        wrap_angles_inplace(th, self.groups)
        p1 = w.f @ p0 @ w.f_t
        p1 = p1 + p1.transpose(0, 1, 3, 2)  # symmetrise: P = (P + P^T) / 2 + Q
        p1 += q
        p1 *= 0.5
        self.x, self.P, self.log_mu = x0, p1, log_c

    def update(self, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """Gating, model-matched EKF updates (step 2) and the mode probability update (step 3).

        ``nu_j = z - H x_j``; ``S_j = H P_j H^T + R``; ``d2_j = nu_j^T S_j^-1 nu_j``; the fix is
        accepted iff ``min_j d2_j <= gate_threshold``. For accepted fixes:
        ``K_j = P_j H^T S_j^-1``, ``x_j += K_j nu_j``,
        ``P_j = (I - K_j H) P_j (I - K_j H)^T + K_j R K_j^T`` (symmetrised),
        ``log mu_j = log c_j - d2_j / 2 - log det(S_j) / 2 - log(2 pi)``, normalised by
        log-sum-exp. A negative speed is then folded (:func:`fold_negative_speed`).

        Args:
            z: fixes [x, y] (m), shape (T, 2); rows of tracks without a fix are ignored.
            has_fix: which tracks have a fix, shape (T,); all when omitted.

        Returns:
            Which tracks had their fix accepted (not gated), shape (T,).
        """
        t = self.n_tracks
        za = np.asarray(z, dtype=float)
        if za.shape != (t, 2):
            raise ValueError(f"z must have shape ({t}, 2), got {za.shape}")
        if t == 0:
            return np.zeros(0, dtype=bool)
        if has_fix is None:
            hf = None
            if not math.isfinite(
                float(np.add.reduce(za, axis=None))
            ):  # one reduction: NaN or inf anywhere shows
                raise ValueError("position fixes must be finite (got NaN or inf)")
        else:
            hf = np.asarray(has_fix, dtype=bool)
            if hf.shape != (t,):
                raise ValueError(f"has_fix must have shape ({t},), got {hf.shape}")
            if not np.isfinite(za[hf]).all():
                raise ValueError("position fixes must be finite (got NaN or inf)")
            if not hf.any():
                return np.zeros(t, dtype=bool)
            if hf.all():
                hf = None
        idx = None if hf is None else np.flatnonzero(hf)
        x = self.x if idx is None else self.x[idx]
        p = self.P if idx is None else self.P[idx]
        zf = za if idx is None else za[idx]
        # innovation nu_j, S_j = H P_j H^T + R and S_j^-1 = adj(S_j) / det(S_j)
        pht = p[..., :, :2]  # P_j H^T, (t, M, 4, 2)
        r, r_mat = self._r_terms(idx)
        s = pht[..., :2, :] + r_mat
        det = s[..., 0, 0] * s[..., 1, 1] - s[..., 0, 1] * s[..., 1, 0]
        s_inv = s[..., ::-1, ::-1] * (self._adj_sign / det[..., None, None])
        nu = zf[:, None, :, None] - x[..., :2, None]  # (t, M, 2, 1)
        s_inv_nu = s_inv @ nu
        d2 = (nu * s_inv_nu).sum(axis=(2, 3))  # (t, M)
        d2_min = np.minimum.reduce(d2, axis=1)
        if np.maximum.reduce(d2_min) > self._gate:
            keep = np.flatnonzero(d2_min <= self._gate)
            idx = keep if idx is None else idx[keep]
            x, p, pht, nu = x[keep], p[keep], pht[keep], nu[keep]
            s_inv, s_inv_nu, d2, det = s_inv[keep], s_inv_nu[keep], d2[keep], det[keep]
            if not isinstance(r, float):
                r = r[keep]
        if idx is None:
            accepted = np.empty(t, dtype=bool)
            accepted.fill(True)
        else:
            accepted = np.zeros(t, dtype=bool)
            accepted[idx] = True
            if idx.size == 0:
                return accepted
        # mode-matched EKF updates: K = P H^T S^-1, x + K nu, Joseph form
        k = pht @ s_inv  # (t, M, 4, 2)
        x_new = x + (pht @ s_inv_nu)[..., 0]
        groups = self.groups
        if groups is not None and idx is not None:
            groups = groups[idx]
        wrap_angles_inplace(x_new[..., 2], groups)
        if idx is None:
            w = self._buffers()
            np.subtract(self._eye[:, :2], k, out=w.a_kh)
            a, a_t = w.a, w.a_t
        else:
            a = np.broadcast_to(self._eye, p.shape).copy()
            a[..., :, :2] -= k
            a_t = a.transpose(0, 1, 3, 2)
        p_new = a @ p @ a_t
        p_new += r * (k @ k.transpose(0, 1, 3, 2))
        p_new = p_new + p_new.transpose(0, 1, 3, 2)
        p_new *= 0.5
        # mode probability update (log domain): log mu_j = log c_j + log N(nu_j; 0, S_j) - lse
        log_mu = self.log_mu if idx is None else self.log_mu[idx]
        log_mu = log_mu - 0.5 * (d2 + np.log(det))
        log_mu = self._normalise(log_mu)
        fold_negative_speed(x_new, p_new)
        if idx is None:
            self.x, self.P, self.log_mu = x_new, p_new, log_mu
        else:
            self.x[idx], self.P[idx], self.log_mu[idx] = x_new, p_new, log_mu
        return accepted

    @staticmethod
    def _normalise(log_mu: FloatArray) -> FloatArray:
        """``log mu - logsumexp(log mu)`` per track, floored at :data:`LOG_MU_FLOOR`.

        (Constant terms of the likelihood, such as ``-log(2 pi)``, cancel here.)
        """
        out = log_mu - np.logaddexp.reduce(log_mu, axis=1, keepdims=True)
        return np.maximum(out, LOG_MU_FLOOR, out=out)

    # ------------------------------------------------------------------ outputs (step and
    # mode_probabilities: TrackRows)
    @property
    def omega_hat(self) -> FloatArray:
        """Turn-rate estimate ``omega_hat = sum_j mu_j omega_j`` (rad/s), shape (T,)."""
        return self._omega_hat(self.mode_probabilities)

    def combined(self, mu: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """IMM step 4, combination (output only): ``x = sum mu_j x_j``, ``P = sum mu_j (P_j + d_j d_j^T)``.

        The heading is the circular mean ``atan2(sum mu_j sin theta_j, sum mu_j cos theta_j)``
        and ``d_j = x_j - x`` has its heading wrapped (plain numbers when ``circular=False``).

        Args:
            mu: the mode probabilities (T, M) when already at hand (:attr:`mode_probabilities`
                of the current state); computed when omitted.

        Returns:
            ``(x, P)`` of shapes (T, 4) and (T, 4, 4).
        """
        if mu is None:
            mu = self.mode_probabilities
        xs = self.x
        xc = np.einsum("tm,tma->ta", mu, xs)
        if self.circular:
            th = xs[..., 2]
            xc[:, 2] = np.arctan2((mu * np.sin(th)).sum(axis=1), (mu * np.cos(th)).sum(axis=1))
        d = xs - xc[:, None, :]
        if self.circular:
            d[..., 2] = wrap_angles(d[..., 2])
        pc = np.einsum("tm,tmab->tab", mu, self.P) + np.einsum("tm,tma,tmb->tab", mu, d, d)
        return xc, pc

    def estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """All outputs of the current state in one pass: combined ``x`` (T, 4) and ``P`` (T, 4, 4),
        mode probabilities ``mu`` (T, M) and ``omega_hat = mu @ omega`` (T,).

        The same numbers as :meth:`combined`, :attr:`mode_probabilities` and :attr:`omega_hat`,
        with ``mu`` computed once instead of three times.
        """
        mu = self.mode_probabilities
        x, p = self.combined(mu)
        return x, p, mu, self._omega_hat(mu)

    def _omega_hat(self, mu: FloatArray) -> FloatArray:
        """``mu @ omega`` (T,), per group of rows when there are groups (see :attr:`groups`).

        A matrix-vector product may sum in an order that depends on the number of rows, so
        each group's rows get the product a bank of that group alone would compute.
        """
        rows_by_group = self._group_rows()
        if rows_by_group is None:
            return mu @ self.omega
        out = np.empty(len(mu))
        for rows in rows_by_group:
            out[rows] = mu[rows] @ self.omega
        return out

    def _group_rows(self) -> list[NDArray[np.intp]] | None:
        """Row indices of each group (None for fewer than two groups), cached per :attr:`groups`
        array (which is replaced, never modified in place, when tracks are added or removed)."""
        groups = self.groups
        if groups is None:
            return None
        cache = self._rows_cache
        if cache is not None and cache[0] is groups:
            return cache[1]
        labels = np.unique(groups)
        rows = None if len(labels) < 2 else [np.flatnonzero(groups == g) for g in labels]
        self._rows_cache = (groups, rows)
        return rows

    def predicted_measurement(self) -> tuple[FloatArray, FloatArray]:
        """Mixture prediction of the next fix, to be called between :meth:`predict` and :meth:`update`.

        ``z_hat = sum_j c_j H x_j``; ``S = sum_j c_j (H P_j H^T + R + dz_j dz_j^T)``,
        ``dz_j = H x_j - z_hat``. ``nu^T S^-1 nu`` with ``nu = z - z_hat`` is the IMM's normalised
        innovation squared (NIS), chi-square with 2 dof when the filter is consistent.

        Returns:
            ``(z_hat, S)`` of shapes (T, 2) and (T, 2, 2).
        """
        mu = self.mode_probabilities
        zj = self.x[..., :2]
        zh = np.einsum("tm,tma->ta", mu, zj)
        dz = zj - zh[:, None, :]
        s = np.einsum("tm,tmab->tab", mu, self.P[..., :2, :2] + self._r_terms(None)[1])
        s += np.einsum("tm,tma,tmb->tab", mu, dz, dz)
        return zh, s

    def predict_trajectory(self, horizon: float, dt: float) -> FloatArray:
        """Predicted positions by model (1) from the combined estimate, constant ``v`` and ``omega_hat``.

        Times ``t_k = k dt``, ``k = 1..K``, ``K = floor(horizon / dt)``; exact arc integration
        (:func:`arc_positions`).

        Args:
            horizon: prediction horizon (s), > 0.
            dt: time step of the samples (s), in (0, horizon].

        Returns:
            Positions, shape (T, K, 2).
        """
        h = finite_positive("horizon", horizon)
        step = finite_positive("dt", dt)
        if step > h:
            raise ValueError(f"dt ({dt}) must not exceed the horizon ({horizon})")
        k = int(math.floor(h / step + 1e-9))
        times = step * np.arange(1, k + 1)
        xc, _ = self.combined()
        return arc_positions(xc, self.omega_hat, times)
