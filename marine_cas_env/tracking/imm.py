"""Batched interacting multiple model (IMM) estimator of extended Kalman filters (docs/design.md §4.1).

Each track carries a bank of ``M`` EKFs, one per turn rate ``omega_j`` of a fixed grid that
includes 0. Every model shares the state ``s = [x, y, theta, v]`` (position in m, heading in
rad counter-clockwise from +x, speed in m/s) and the paper's process model (2), with the time
step ``dt`` of the call (the paper's ``t_s``)::

    x+     = x + dt v cos(theta)
    y+     = y + dt v sin(theta)
    theta+ = theta + dt omega_j + w_theta,   w_theta ~ N(0, q_theta^2 dt)
    v+     = v + w_v,                        w_v     ~ N(0, q_v^2 dt)

    F = [[1, 0, -dt v sin(theta), dt cos(theta)],
         [0, 1,  dt v cos(theta), dt sin(theta)],
         [0, 0,  1,               0            ],
         [0, 0,  0,               1            ]],   Q = diag(0, 0, q_theta^2 dt, q_v^2 dt)

and position fixes ``z = H s + n``, ``H = [[1, 0, 0, 0], [0, 1, 0, 0]]``,
``R = sigma^2 I_2``.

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
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.base import TrackEstimate
from marine_cas_env.tracking.initiation import least_squares_init
from marine_cas_env.tracking.management import (
    check_update_inputs,
    collect_tentative,
    make_estimates,
    parse_fixes,
    stale_rows,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Floor of the log mode probabilities (about 1e-100): keeps every model alive, log-sum-exp
#: finite, and products of mixing weights clear of subnormal numbers.
LOG_MU_FLOOR = -230.0
_TWO_PI = 2.0 * math.pi


def _wrap(a: FloatArray) -> FloatArray:
    """Wrap an array of angles to (-pi, pi] with :func:`wrap_angle` (array in, array out)."""
    return np.asarray(wrap_angle(a))


def _wrap_fast(a: FloatArray) -> FloatArray:
    """Wrap angles to (-pi, pi] as ``pi - ((pi - a) mod 2 pi)``: the convention of
    :func:`wrap_angle` (equal to it up to rounding), in three array operations for the hot path."""
    return math.pi - np.remainder(math.pi - a, _TWO_PI)


def _wrap_inplace(a: FloatArray, groups: NDArray[np.intp] | None = None) -> None:
    """Wrap the angles of the array view ``a`` to (-pi, pi] in place.

    Angles inside (-pi, pi) are the common case and are left bit-for-bit unchanged; the
    check costs two array operations, the wrap (:func:`_wrap_fast`) runs only when needed.
    With ``groups`` (one label per row, the first axis of ``a``), the wrap is decided and
    applied per group of rows, exactly as if each group were an array of its own.
    """
    if np.maximum.reduce(np.abs(a), axis=None, initial=0.0) < math.pi:
        return
    if groups is None:
        a[...] = _wrap_fast(a)
        return
    need = np.abs(a).reshape(len(a), -1).max(axis=1) >= math.pi
    for g in np.unique(groups[need]):
        rows = np.flatnonzero(groups == g)
        a[rows] = _wrap_fast(a[rows])


def _finite_positive(name: str, value: float, *, allow_inf: bool = False) -> float:
    """Return ``float(value)`` or raise ``ValueError`` unless it is a positive number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    v = float(value)
    if math.isnan(v) or v <= 0.0 or (math.isinf(v) and not allow_inf):
        kind = "a positive number" if allow_inf else "a finite positive number"
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    return v


@dataclass(frozen=True)
class IMMParams:
    """Parameters of the IMM of EKFs (docs/design.md §4.1). All fields are validated on construction.

    Attributes:
        n_models: number ``M`` of turn-rate models, odd and >= 3, so that the grid
            ``linspace(-w_max, w_max, M)`` contains 0. Ignored when ``omega_grid`` is given.
        w_max: largest turn rate of the grid (rad/s, > 0). Ignored when ``omega_grid`` is given.
        omega_grid: explicit, strictly increasing grid of turn rates ``omega_j`` (rad/s) with at
            least 2 entries, one of them 0. Overrides ``n_models`` and ``w_max``.
        stay_probability: ``p_jj`` of the Markov matrix, in (0, 1); the rest of each row,
            ``1 - p_jj``, is spread evenly over the other ``M - 1`` models. Ignored when
            ``markov`` is given.
        markov: explicit ``M x M`` Markov matrix, ``markov[i][j] = P(model i -> model j)``,
            entries >= 0, rows summing to 1, no all-zero column. Overrides ``stay_probability``.
        q_heading: heading process-noise density ``q_theta`` (rad/sqrt(s)): heading variance
            grows by ``q_theta^2 dt`` per step on top of ``dt omega_j``.
        q_speed: speed process-noise density ``q_v`` (m/s/sqrt(s)): speed variance grows by
            ``q_v^2 dt`` per step.
        measurement_sigma: standard deviation of a position fix per axis (m). The trackers
            overwrite it with their ``measurement_sigma`` argument.
        gate_threshold: chi-square gate on the normalised innovation squared (2 dof); 13.8 is
            the 99.9 % point. ``math.inf`` disables gating.
        init_fixes: number of fixes of a contact (>= 2) fitted by least squares to start a track.
        max_unseen: a track (or tentative track) without an accepted fix for longer than this
            (s) is deleted.

    Defaults: 7 models over +-0.1 rad/s, ``stay_probability = 0.97``,
    ``q_heading = 0.01 rad/sqrt(s)`` and ``q_speed = 0.015 m/s/sqrt(s)`` (a slowly drifting
    speed: 0.15 m/s over 100 s). They are pessimistic on targets that move on
    piecewise-constant legs, as the env's obstacles do: over 200 Monte Carlo runs (1-3 m noise,
    tests/test_imm_consistency.py) the straight-leg NEES averages 1.9-2.3 against its band
    [3.62, 4.40], 2.5-2.8 in turns, the NIS 1.91-1.95. :meth:`consistent` gives the parameters
    tuned for consistency (straight-leg NEES 2.4-3.0, turns 4.1-4.8, the same turn-rate
    responsiveness). Neither reaches the band: the NIS shows R is right, the position is
    within 25 % of consistent, and the pessimism is in the heading, whose variance is mostly the
    spread of the models' headings under the Markov prior (docs/tracking.md, "Why the straight
    legs are pessimistic"). The tuned set is not the default: with it the CAS collided in
    Imazu runs the defaults pass (docs/tracking.md, "Effect on the CAS"). With the design page's
    Monte Carlo case (``tests/test_imm.py``) the defaults give a speed RMSE of about 0.09 m/s
    at 30 s and 0.04 m/s at 60 s, an average NIS within 5 % of 2; the turn-rate estimate at
    ``stay_probability = 0.97`` is biased toward 0 (RMSE 0.01 to 0.018 rad/s at 60 s);
    ``stay_probability = 0.99`` with 21 models brings it to about 0.007 rad/s.
    """

    n_models: int = 7
    w_max: float = 0.1
    omega_grid: tuple[float, ...] | None = None
    stay_probability: float = 0.97
    markov: tuple[tuple[float, ...], ...] | None = None
    q_heading: float = 0.01
    q_speed: float = 0.015
    measurement_sigma: float = 2.0
    gate_threshold: float = 13.8
    init_fixes: int = 3
    max_unseen: float = 10.0

    def __post_init__(self) -> None:
        if self.omega_grid is None:
            n = self.n_models
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3 or n % 2 == 0:
                raise ValueError(
                    f"IMMParams.n_models must be an odd integer >= 3 (so the grid contains 0), got {n!r}"
                )
            _finite_positive("IMMParams.w_max", self.w_max)
        else:
            grid = np.asarray(self.omega_grid, dtype=float)
            if grid.ndim != 1 or grid.size < 2:
                raise ValueError(
                    f"IMMParams.omega_grid must be a 1-D sequence of >= 2 turn rates, got {grid}"
                )
            if not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0.0):
                raise ValueError(f"IMMParams.omega_grid must be finite and strictly increasing, got {grid}")
            if not np.any(np.abs(grid) <= 1e-12):
                raise ValueError(f"IMMParams.omega_grid must contain the turn rate 0, got {grid}")
            object.__setattr__(self, "omega_grid", tuple(float(w) for w in grid))
        m = len(self.omega_grid) if self.omega_grid is not None else int(self.n_models)
        if self.markov is None:
            p = self.stay_probability
            if isinstance(p, bool) or not isinstance(p, (int, float, np.floating)) or not 0.0 < p < 1.0:
                raise ValueError(f"IMMParams.stay_probability must lie in (0, 1), got {p!r}")
        else:
            mk = np.asarray(self.markov, dtype=float)
            if mk.shape != (m, m):
                raise ValueError(
                    f"IMMParams.markov must have shape ({m}, {m}) for {m} models, got {mk.shape}"
                )
            if not np.all(np.isfinite(mk)) or np.any(mk < 0.0):
                raise ValueError("IMMParams.markov entries must be finite and >= 0")
            if np.any(np.abs(mk.sum(axis=1) - 1.0) > 1e-9):
                raise ValueError(f"IMMParams.markov rows must sum to 1, got row sums {mk.sum(axis=1)}")
            if np.any(mk.max(axis=0) <= 0.0):
                raise ValueError("IMMParams.markov must not have an all-zero column (unreachable model)")
            object.__setattr__(self, "markov", tuple(tuple(float(e) for e in row) for row in mk))
        _finite_positive("IMMParams.q_heading", self.q_heading)
        _finite_positive("IMMParams.q_speed", self.q_speed)
        _finite_positive("IMMParams.measurement_sigma", self.measurement_sigma)
        _finite_positive("IMMParams.gate_threshold", self.gate_threshold, allow_inf=True)
        k = self.init_fixes
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
            raise ValueError(f"IMMParams.init_fixes must be an integer >= 2, got {k!r}")
        _finite_positive("IMMParams.max_unseen", self.max_unseen)

    @classmethod
    def consistent(cls, **overrides: object) -> IMMParams:
        """Parameters tuned for NEES consistency on piecewise-constant targets (docs/tracking.md,
        "Consistency"): ``stay_probability = 0.99``, ``q_heading = 0.005 rad/sqrt(s)``,
        ``q_speed = 0.001 m/s/sqrt(s)``; ``overrides`` replace any field."""
        values: dict[str, object] = {"stay_probability": 0.99, "q_heading": 0.005, "q_speed": 0.001}
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def num_models(self) -> int:
        """Number ``M`` of models actually used (length of the grid)."""
        return len(self.omega_grid) if self.omega_grid is not None else int(self.n_models)

    def omegas(self) -> FloatArray:
        """Turn-rate grid ``omega_j`` (rad/s), shape (M,)."""
        if self.omega_grid is not None:
            return np.array(self.omega_grid, dtype=float)
        grid = np.linspace(-self.w_max, self.w_max, int(self.n_models))
        grid[int(self.n_models) // 2] = 0.0
        return grid

    def transition_matrix(self) -> FloatArray:
        """Markov matrix ``p_ij = P(model i -> model j)``, shape (M, M), rows summing to 1."""
        if self.markov is not None:
            return np.array(self.markov, dtype=float)
        m = self.num_models
        off = (1.0 - self.stay_probability) / (m - 1)
        mat = np.full((m, m), off)
        np.fill_diagonal(mat, self.stay_probability)
        return mat


def fold_negative_speed(x: FloatArray, P: FloatArray) -> None:
    """In place: map states with ``v < 0`` to ``(x, y, theta + pi, -v)``, same motion.

    The map has Jacobian ``J = diag(1, 1, 1, -1)``, so ``P <- J P J``: the off-diagonal
    entries of row and column ``v`` change sign. Shapes ``(..., 4)`` and ``(..., 4, 4)``.
    """
    if x.size == 0 or np.minimum.reduce(x[..., 3], axis=None) >= 0.0:
        return
    neg = x[..., 3] < 0.0
    sign = np.where(neg, -1.0, 1.0)
    x[..., 3] = np.abs(x[..., 3])
    x[..., 2] = _wrap(x[..., 2] + np.where(neg, math.pi, 0.0))
    P[..., 3, :3] *= sign[..., None]
    P[..., :3, 3] *= sign[..., None]


def arc_positions(state: FloatArray, omega: FloatArray, times: FloatArray) -> FloatArray:
    """Positions along model (1) (constant ``v`` and ``omega``), exact arc integration.

    ``p(t) = p + v t sinc(omega t / 2) [cos(theta + omega t / 2), sin(theta + omega t / 2)]``
    (the chord of the arc; ``sinc(a) = sin(a) / a``, 1 at 0, so ``omega = 0`` is a line).

    Args:
        state: ``[x, y, theta, v]`` per track, shape (T, 4).
        omega: turn rate per track (rad/s), shape (T,).
        times: times ahead (s), shape (K,).

    Returns:
        Positions, shape (T, K, 2).
    """
    half = 0.5 * omega[:, None] * times[None, :]
    chord = state[:, 3, None] * times[None, :] * np.sinc(half / math.pi)
    ang = state[:, 2, None] + half
    out = np.empty((state.shape[0], times.size, 2))
    out[..., 0] = state[:, 0, None] + chord * np.cos(ang)
    out[..., 1] = state[:, 1, None] + chord * np.sin(ang)
    return out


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


class BatchedIMM:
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
        self._r = self.params.measurement_sigma**2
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
        self, x0: ArrayLike, P0: ArrayLike, mu0: ArrayLike | None = None, group: ArrayLike | None = None
    ) -> NDArray[np.intp]:
        """Append tracks, every model starting from the same ``(x0, P0)``.

        Args:
            x0: initial states ``[x, y, theta, v]``, shape (N, 4).
            P0: initial covariances, shape (N, 4, 4), symmetric positive definite.
            mu0: initial mode probabilities, shape (N, M) or (M,); uniform when omitted.
            group: group label of each new track, shape (N,) or scalar (see :attr:`groups`);
                when any track has one, tracks without get group 0.

        Returns:
            Indices of the new tracks, shape (N,).
        """
        x0a = np.asarray(x0, dtype=float)
        p0a = np.asarray(P0, dtype=float)
        if x0a.ndim != 2 or x0a.shape[1] != 4 or p0a.shape != (x0a.shape[0], 4, 4):
            raise ValueError(f"x0 must be (N, 4) and P0 (N, 4, 4), got {x0a.shape} and {p0a.shape}")
        if not (np.all(np.isfinite(x0a)) and np.all(np.isfinite(p0a))):
            raise ValueError("x0 and P0 must be finite")
        n, m = x0a.shape[0], self.n_models
        if mu0 is None:
            log_mu0 = np.full((n, m), -math.log(m))
        else:
            mu = np.broadcast_to(np.asarray(mu0, dtype=float), (n, m))
            if np.any(mu < 0.0) or np.any(np.abs(mu.sum(axis=1) - 1.0) > 1e-9):
                raise ValueError("mu0 must be >= 0 and sum to 1 per track")
            with np.errstate(divide="ignore"):
                log_mu0 = np.maximum(np.log(mu), LOG_MU_FLOOR)
        xs = x0a.copy()
        xs[:, 2] = _wrap(xs[:, 2])
        ps = 0.5 * (p0a + p0a.transpose(0, 2, 1))
        fold_negative_speed(xs, ps)
        start = self.n_tracks
        self.x = np.concatenate([self.x, np.repeat(xs[:, None, :], m, axis=1)])
        self.P = np.concatenate([self.P, np.repeat(ps[:, None, :, :], m, axis=1)])
        self.log_mu = np.concatenate([self.log_mu, log_mu0])
        if group is not None or self.groups is not None:
            old = self.groups if self.groups is not None else np.zeros(start, dtype=np.intp)
            new = np.broadcast_to(np.asarray(0 if group is None else group, dtype=np.intp), (n,))
            self.groups = np.concatenate([old, new])
        return np.arange(start, start + n)

    def remove_tracks(self, remove: ArrayLike) -> None:
        """Delete tracks by boolean mask (T,) or integer indices; the others keep their order."""
        r = np.asarray(remove)
        if r.dtype == np.bool_:
            if r.shape != (self.n_tracks,):
                raise ValueError(f"boolean mask must have shape ({self.n_tracks},), got {r.shape}")
            keep = ~r
        else:
            keep = np.ones(self.n_tracks, dtype=bool)
            keep[r.astype(np.intp)] = False
        self.x = self.x[keep]
        self.P = self.P[keep]
        self.log_mu = self.log_mu[keep]
        if self.groups is not None:
            self.groups = self.groups[keep]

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

    def _mix(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """IMM step 1, mixing: returns ``log c_j`` (T, M), ``x0_j`` (T, M, 4), ``P0_j`` (T, M, 4, 4).

        ``a_ij = log p_ij + log mu_i``; ``log c_j = logsumexp_i a_ij``;
        ``mu_i|j = exp(a_ij - log c_j)``; ``x0_j = sum_i mu_i|j x_i`` (circular mean for theta);
        ``P0_j = sum_i mu_i|j (P_i + d_ij d_ij^T)``, ``d_ij = x_i - x0_j`` (theta wrapped).
        """
        t, m = self.log_mu.shape
        a = self.log_mu[:, :, None] + self._log_p  # (T, i, j)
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
            _wrap_inplace(d[..., 2], self.groups)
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
        _wrap_inplace(th, self.groups)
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
        s = pht[..., :2, :] + self._r_mat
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
        _wrap_inplace(x_new[..., 2], groups)
        if idx is None:
            w = self._buffers()
            np.subtract(self._eye[:, :2], k, out=w.a_kh)
            a, a_t = w.a, w.a_t
        else:
            a = np.broadcast_to(self._eye, p.shape).copy()
            a[..., :, :2] -= k
            a_t = a.transpose(0, 1, 3, 2)
        p_new = a @ p @ a_t
        p_new += self._r * (k @ k.transpose(0, 1, 3, 2))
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

    def step(self, dt: float | ArrayLike, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """One IMM cycle: :meth:`predict` by ``dt`` then :meth:`update` with the fixes.

        Returns:
            Which tracks had a fix accepted, shape (T,).
        """
        self.predict(dt)
        return self.update(z, has_fix)

    # ------------------------------------------------------------------ outputs
    @property
    def mode_probabilities(self) -> FloatArray:
        """Mode probabilities ``mu_j``, shape (T, M)."""
        mu = np.exp(self.log_mu)
        return mu / mu.sum(axis=1, keepdims=True)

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
            d[..., 2] = _wrap(d[..., 2])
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
        s = np.einsum("tm,tmab->tab", mu, self.P[..., :2, :2] + self._r * np.eye(2))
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
        h = _finite_positive("horizon", horizon)
        step = _finite_positive("dt", dt)
        if step > h:
            raise ValueError(f"dt ({dt}) must not exceed the horizon ({horizon})")
        k = int(math.floor(h / step + 1e-9))
        times = step * np.arange(1, k + 1)
        xc, _ = self.combined()
        return arc_positions(xc, self.omega_hat, times)


class IMMTrackerBase(abc.ABC):
    """Track management shared by the IMM trackers (numpy and filterpy backends).

    Per contact id (perfect association): a *tentative* track collects fixes until it has
    ``params.init_fixes`` of them (a gap longer than ``max_unseen`` restarts the collection),
    then a confirmed track starts from :func:`~marine_cas_env.tracking.initiation.least_squares_init` with uniform mode
    probabilities. Each :meth:`update` advances all confirmed tracks to ``time`` (predict-only
    for those without a fix), fuses the fixes, then deletes tracks whose last *accepted* fix is
    older than ``max_unseen`` (a gated fix does not count as seen) or whose estimated position
    lies beyond ``sensor_range`` of ``own_position``. A deleted contact that is still reported
    starts a new tentative track, so a lost track recovers.

    Fixes are fused at the ``time`` of the call (the radar's contacts carry the same time).
    The filter's measurement noise is ``measurement_sigma`` (it replaces
    ``params.measurement_sigma``).

    Args:
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`).
    """

    def __init__(
        self, sensor_range: float, measurement_sigma: float, params: IMMParams | None = None
    ) -> None:
        self.sensor_range = _finite_positive("sensor_range", sensor_range)
        sigma = _finite_positive("measurement_sigma", measurement_sigma)
        self.params = replace(params if params is not None else IMMParams(), measurement_sigma=sigma)
        self.omega_grid = self.params.omegas()
        self._time: float | None = None
        self._ids: list[int] = []
        self._last_seen: list[float] = []
        self._radius: list[float] = []
        self._tentative: dict[int, list[tuple[float, FloatArray, float]]] = {}
        self._cache: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None

    # -------------------------------------------------------------- backend hooks
    @abc.abstractmethod
    def _backend_reset(self) -> None:
        """Drop all confirmed tracks."""

    @abc.abstractmethod
    def _backend_step(self, dt: float, z: FloatArray, has_fix: BoolArray) -> BoolArray:
        """Advance all tracks by ``dt`` and fuse ``z`` (T, 2) where ``has_fix``; return accepted (T,)."""

    @abc.abstractmethod
    def _backend_add(self, x0: FloatArray, P0: FloatArray) -> None:
        """Append one track from ``x0`` (4,) and ``P0`` (4, 4)."""

    @abc.abstractmethod
    def _backend_remove(self, remove: BoolArray) -> None:
        """Delete the tracks where ``remove`` (T,) is true."""

    @abc.abstractmethod
    def _backend_estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Combined ``x`` (T, 4), ``P`` (T, 4, 4), mode probabilities (T, M), ``omega_hat`` (T,)."""

    # -------------------------------------------------------------- Tracker protocol
    def reset(self, rng: np.random.Generator) -> None:
        """Clear all tracks (``rng`` is unused: the filter draws no random numbers)."""
        del rng
        self._time = None
        self._ids, self._last_seen, self._radius = [], [], []
        self._tentative = {}
        self._backend_reset()
        self._cache = None

    def update(
        self, time: float, contacts: Sequence[RadarContact], own_position: NDArray[np.float64]
    ) -> None:
        """Advance all tracks to ``time``, fuse ``contacts``, start and delete tracks.

        Raises:
            ValueError: on a repeated or decreasing ``time``, a non-finite fix or own position,
                or two contacts with the same id.
        """
        t, own = check_update_inputs(time, self._time, own_position)
        fixes = parse_fixes(t, contacts)
        if self._ids and self._time is not None:
            self._fuse(t, t - self._time, fixes)
        self._time = t
        self._delete_stale(t, own)
        self._collect_tentative(t, fixes, own)

    def tracks(self) -> list[TrackEstimate]:
        """Current estimates of the confirmed tracks, ordered by track id."""
        if not self._ids:
            return []
        return make_estimates(
            range(len(self._ids)),
            self._ids,
            float(self._time),  # type: ignore[arg-type]
            self._radius,
            self._last_seen,
            self._estimates(),
            self.omega_grid,
        )

    # -------------------------------------------------------------- internals
    def _estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`_backend_estimates`, cached until the next change of the tracks.

        One update needs them twice (range check of :meth:`_delete_stale`, then
        :meth:`tracks`); every backend call that changes a track clears the cache.
        """
        cache = getattr(self, "_cache", None)
        if cache is None:
            cache = self._cache = self._backend_estimates()
        return cache

    def _fuse(self, t: float, dt: float, fixes: dict[int, RadarContact]) -> None:
        """Advance the confirmed tracks and fuse their fixes; refresh last_seen where accepted."""
        n = len(self._ids)
        z = np.zeros((n, 2))
        has_fix = np.zeros(n, dtype=bool)
        for k, tid in enumerate(self._ids):
            c = fixes.get(tid)
            if c is not None:
                z[k] = c.position
                has_fix[k] = True
                self._radius[k] = float(c.radius)
        self._cache = None
        accepted = self._backend_step(dt, z, has_fix)
        for k in np.flatnonzero(accepted):
            self._last_seen[k] = t

    def _delete_stale(self, t: float, own: FloatArray) -> None:
        """Delete tracks unseen for longer than ``max_unseen`` or beyond ``sensor_range``."""
        if not self._ids:
            return
        x = self._estimates()[0]
        remove = stale_rows(t, self._last_seen, x, own, self.params.max_unseen, self.sensor_range)
        if not remove.any():
            return
        self._cache = None
        self._backend_remove(remove)
        keep = np.flatnonzero(~remove)
        self._ids = [self._ids[k] for k in keep]
        self._last_seen = [self._last_seen[k] for k in keep]
        self._radius = [self._radius[k] for k in keep]

    def _collect_tentative(self, t: float, fixes: dict[int, RadarContact], own: FloatArray) -> None:
        """Collect fixes of unconfirmed contacts; confirm after ``init_fixes``; drop stale ones."""
        new = collect_tentative(
            self._tentative,
            fixes,
            set(self._ids),
            t,
            own,
            self.params.measurement_sigma,
            self.params.init_fixes,
            self.params.max_unseen,
            self.sensor_range,
        )
        for track in new:
            self._cache = None
            self._backend_add(track.x0, track.P0)
            self._ids.append(track.contact_id)
            self._last_seen.append(t)
            self._radius.append(track.radius)


class IMMTracker(IMMTrackerBase):
    """Multi-target IMM tracker on the batched numpy core (:class:`BatchedIMM`).

    All confirmed tracks of the tracker live in one :class:`BatchedIMM`; adding or deleting a
    track reallocates its arrays. See :class:`IMMTrackerBase` for track management.

    Args:
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`).
        circular_mixing: mix headings as angles (default); ``False`` is the textbook algorithm,
            for cross-checks only.
    """

    def __init__(
        self,
        sensor_range: float,
        measurement_sigma: float,
        params: IMMParams | None = None,
        *,
        circular_mixing: bool = True,
    ) -> None:
        super().__init__(sensor_range, measurement_sigma, params)
        self._circular = circular_mixing
        self.imm = BatchedIMM(self.params, circular=circular_mixing)

    def _backend_reset(self) -> None:
        self.imm = BatchedIMM(self.params, circular=self._circular)

    def _backend_step(self, dt: float, z: FloatArray, has_fix: BoolArray) -> BoolArray:
        return self.imm.step(dt, z, has_fix)

    def _backend_add(self, x0: FloatArray, P0: FloatArray) -> None:
        self.imm.add_tracks(x0[None, :], P0[None, :, :])

    def _backend_remove(self, remove: BoolArray) -> None:
        self.imm.remove_tracks(remove)

    def _backend_estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return self.imm.estimates()


__all__ = [
    "BatchedIMM",
    "IMMParams",
    "IMMTracker",
    "IMMTrackerBase",
    "arc_positions",
    "fold_negative_speed",
    "least_squares_init",
]
