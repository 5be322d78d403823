"""The variable-structure IMM on the turn-rate grid, ``IMMParams.model_set = "vs_grid"``.

docs/tracking.md, "Variable structure" has the design, its measurements and its limits. The
idea is the variable-structure IMM of X. R. Li and Y. Bar-Shalom ("Multiple-model estimation
with variable structure", IEEE Trans. Automatic Control 41(4), 1996): the set of models that
take part in the estimate changes with time. Each track runs the grid of
:class:`~marine_cas_env.tracking.imm_filter.BatchedIMM` and is in one of three modes
(:attr:`BatchedVSIMM.vs_mode`):

* ``STRAIGHT``: a confirmed straight leg. The estimate is the straight model's (``omega_0 =
  0``) alone: the turning models have mode probability 0 in the outputs (:attr:`active`, the
  per-track model mask, holds the straight model only) and nothing is mixed into the straight
  model (its mixing input is its own ``(x_0, P_0)``), so no heading spread or turning model's
  covariance reaches it. The turning models keep running in the background as the manoeuvre
  detector: each cycle they are mixed from the straight model and from themselves (with the
  detector's Markov matrix, stay probability ``vs_detector_stay_probability``), i.e.
  re-initialised from the straight model at the rate of the Markov prior, and the IMM's mode
  probabilities ``mu_j`` (the *background* probabilities) accumulate their likelihoods
  against the straight model's: a recursive likelihood-ratio test of "a turn has begun".
* ``ALERT``: the detector fired: ``mu_0 < p_alert`` (``vs_alert_probability``), or the
  background IMM's heading ``theta_bar`` (the circular mean of the models' headings with the
  background probabilities) leaves the straight model's claimed spread,
  ``(theta_bar - theta_0)^2 / P_0[theta, theta] > h_theta`` (``vs_heading_threshold``; a slow
  turn moves the turning models' headings away from the straight model's long before it
  moves the probabilities). The outputs are the full IMM combination (every model active),
  but the straight model is still not mixed, so a false alarm leaves it untouched. The alert
  ends after ``n_r`` (``vs_release_steps``) accepted fixes in a row without a trigger.
* ``MANOEUVRE``: the turn is confirmed, ``mu_0 < p_confirm`` (``vs_confirm_probability``): the
  full IMM of the grid (the standard Markov matrix, mixing into every model).

**Back to STRAIGHT**: after ``n_d`` (``vs_drop_steps``) accepted fixes in a row with
``mu_0 >= p_drop`` (``vs_drop_probability``). From ``ALERT`` the straight model is kept as it
is. From ``MANOEUVRE`` it is **restarted** from the straight-line least-squares fit of exactly
those ``n_d`` fixes (:func:`~marine_cas_env.tracking.initiation.least_squares_init`, the
Bayesian polar posterior of the track start, without inflation): in the turn the straight
model was fed by mixing from the turning models, and the covariance it carries out of the turn
contains their spread, which would make it pessimistic for a long time (the heading
information of a straight leg grows only as the cube of its length); the fit of the fixes that
confirmed the leg is the honest posterior given that the leg is straight.

On a confirmed straight leg (``STRAIGHT`` and ``ALERT``) the straight model's heading noise
density is ``q_s`` (``vs_straight_q_heading``) instead of ``q_theta``: the leg is straight by
the detector's verdict, and a turn is the turning models' business.

The hysteresis is in the thresholds (``p_confirm <= p_alert < p_drop``) and in the runs of
``n_r`` and ``n_d`` fixes.
Every operation is row by row (per-track mode, masks and fix buffers), so tracks of different
craft in one bank switch independently and a bank gives each track the numbers of a filter
holding it alone. A new track starts in ``MANOEUVRE`` (its heading is not yet known well
enough to call a leg straight).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.tracking.imm_filter import BatchedIMM, BoolArray, FloatArray
from marine_cas_env.tracking.imm_models import IMMParams
from marine_cas_env.tracking.initiation import least_squares_init

#: Values of :attr:`BatchedVSIMM.vs_mode`.
STRAIGHT, ALERT, MANOEUVRE = 0, 1, 2


class BatchedVSIMM(BatchedIMM):
    """The variable-structure IMM of ``model_set = "vs_grid"`` (module docstring), batched.

    The interface and the state of :class:`~marine_cas_env.tracking.imm_filter.BatchedIMM`;
    :attr:`log_mu` holds the background mode probabilities, :attr:`mode_probabilities` the
    output ones (masked by :attr:`active`). Further per-track arrays (appended, deleted and
    copied with the rows, see ``TrackRows._extra_rows``):

    * :attr:`vs_mode` (T,) int8: ``STRAIGHT``, ``ALERT`` or ``MANOEUVRE``;
    * :attr:`vs_count` (T,) int: in ``ALERT`` the accepted fixes in a row without an alarm, in
      ``MANOEUVRE`` those with ``mu_0 >= p_drop``;
    * :attr:`vs_clock` (T,): the track's time (s) since its start, advanced by ``dt``;
    * :attr:`vs_fix_times` (T, n_d), :attr:`vs_fixes` (T, n_d, 2): its last ``n_d`` accepted
      fixes and their times, oldest first (the fit of a restart).

    Args:
        params: filter parameters with ``model_set = "vs_grid"``.
        circular: mix and combine headings as angles (default).
    """

    _extra_rows = ("vs_mode", "vs_count", "vs_clock", "vs_fix_times", "vs_fixes")

    def __init__(self, params: IMMParams, *, circular: bool = True) -> None:
        if params.model_set != "vs_grid":
            raise ValueError(f"BatchedVSIMM needs model_set 'vs_grid', got {params.model_set!r}")
        super().__init__(params, circular=circular)
        m = self.omega.size
        self._mid = int(np.flatnonzero(self.omega == 0.0)[0])
        self._turning = np.ones(m, dtype=bool)
        self._turning[self._mid] = False
        stay = params.vs_detector_stay_probability
        if stay is None:
            self._log_p_detector = self._log_p
        else:
            with np.errstate(divide="ignore"):
                self._log_p_detector = np.log(params.transition_matrix(stay))
        self._log_alert = math.log(params.vs_alert_probability)
        self._log_confirm = math.log(params.vs_confirm_probability)
        self._log_drop = math.log(params.vs_drop_probability)
        self._heading_threshold = params.vs_heading_threshold
        self._heading_floor2 = params.vs_heading_floor**2
        self._n_release = params.vs_release_steps
        self._n_drop = params.vs_drop_steps
        # q_theta^2 - q_s^2: taken off the straight model's predicted heading variance.
        self._dq_heading = params.q_heading**2 - params.vs_straight_q_heading**2
        self.vs_mode = np.zeros(0, dtype=np.int8)
        self.vs_count = np.zeros(0, dtype=np.intp)
        self.vs_clock = np.zeros(0)
        self.vs_fix_times = np.zeros((0, self._n_drop))
        self.vs_fixes = np.zeros((0, self._n_drop, 2))

    def _new_extra_rows(self, n: int) -> dict[str, np.ndarray]:
        """New tracks start in ``MANOEUVRE`` with an empty fix buffer."""
        return {
            "vs_mode": np.full(n, MANOEUVRE, dtype=np.int8),
            "vs_count": np.zeros(n, dtype=np.intp),
            "vs_clock": np.zeros(n),
            "vs_fix_times": np.zeros((n, self._n_drop)),
            "vs_fixes": np.zeros((n, self._n_drop, 2)),
        }

    # ------------------------------------------------------------------ masks
    @property
    def straight_only(self) -> BoolArray:
        """Which tracks are in ``STRAIGHT`` (the straight model alone), shape (T,)."""
        return self.vs_mode == STRAIGHT

    @property
    def active(self) -> BoolArray:
        """The per-track model mask (T, M): the models in the outputs (the straight model alone
        in ``STRAIGHT``, every model otherwise)."""
        mask = np.ones(self.log_mu.shape, dtype=bool)
        mask[self.straight_only] = ~self._turning
        return mask

    @property
    def background_probabilities(self) -> FloatArray:
        """The IMM's mode probabilities of every model, the detector's included, shape (T, M)."""
        return super().mode_probabilities

    @property
    def mode_probabilities(self) -> FloatArray:
        """Output mode probabilities (T, M): 0 for the models outside :attr:`active`."""
        mu = super().mode_probabilities
        alone = self.straight_only
        if alone.any():
            mu[alone] = np.where(self._turning, 0.0, 1.0)
        return mu

    # ------------------------------------------------------------------ IMM cycle
    def _transition_logs(self) -> FloatArray:
        """The detector's Markov matrix for tracks in ``STRAIGHT`` and ``ALERT``, the standard
        one in ``MANOEUVRE``: (T, M, M), or (M, M) when all use the standard one."""
        detecting = self.vs_mode != MANOEUVRE
        if self._log_p_detector is self._log_p or not detecting.any():
            return self._log_p
        return np.where(detecting[:, None, None], self._log_p_detector, self._log_p)

    def _mix(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """IMM mixing; in ``STRAIGHT`` and ``ALERT`` the straight model's input is its own state."""
        log_c, x0, p0 = super()._mix()
        unmixed = np.flatnonzero(self.vs_mode != MANOEUVRE)
        if unmixed.size:
            mid = self._mid
            x0[unmixed, mid] = self.x[unmixed, mid]
            p0[unmixed, mid] = self.P[unmixed, mid]
        return log_c, x0, p0

    def predict(self, dt: float | ArrayLike) -> None:
        """:meth:`BatchedIMM.predict`; in ``STRAIGHT`` and ``ALERT`` the straight model's heading
        variance grows by ``q_s^2 dt`` (``vs_straight_q_heading``) instead of ``q_theta^2 dt``;
        each track's clock advances by ``dt``."""
        super().predict(dt)
        if self.n_tracks == 0:
            return
        d = self._check_dt(dt)
        unmixed = np.flatnonzero(self.vs_mode != MANOEUVRE)
        if unmixed.size and self._dq_heading != 0.0:
            d_rows = d if isinstance(d, float) else d[unmixed, 0]
            self.P[unmixed, self._mid, 2, 2] -= self._dq_heading * d_rows
        self.vs_clock = self.vs_clock + (d if isinstance(d, float) else d[:, 0])

    def update(self, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """:meth:`BatchedIMM.update`, then the switches of the modes (module docstring) for the
        tracks whose fix was accepted."""
        accepted = super().update(z, has_fix)
        rows = np.flatnonzero(accepted)
        if rows.size == 0:
            return accepted
        za = np.asarray(z, dtype=float)
        self.vs_fixes[rows, :-1] = self.vs_fixes[rows, 1:]
        self.vs_fixes[rows, -1] = za[rows]
        self.vs_fix_times[rows, :-1] = self.vs_fix_times[rows, 1:]
        self.vs_fix_times[rows, -1] = self.vs_clock[rows]
        log_mu0 = self.log_mu[rows, self._mid]
        alarm = (log_mu0 < self._log_alert) | (self._heading_statistic(rows) > self._heading_threshold)
        mode = self.vs_mode[rows]
        count = self.vs_count[rows]
        # STRAIGHT -> ALERT on an alarm
        new_mode = np.where((mode == STRAIGHT) & alarm, ALERT, mode)
        # ALERT -> MANOEUVRE (mu_0 < p_confirm), or -> STRAIGHT after n_r fixes in a row
        # without an alarm
        alert = mode == ALERT
        confirm = alert & (log_mu0 < self._log_confirm)
        calm = np.where(alarm, 0, count + 1)
        release = alert & ~confirm & (calm >= self._n_release)
        new_mode = np.where(confirm, MANOEUVRE, np.where(release, STRAIGHT, new_mode))
        # MANOEUVRE -> STRAIGHT after n_d fixes in a row with mu_0 >= p_drop, the straight model
        # restarted from their fit
        manoeuvre = mode == MANOEUVRE
        confident = np.where(log_mu0 >= self._log_drop, count + 1, 0)
        drop = manoeuvre & (confident >= self._n_drop)
        new_mode = np.where(drop, STRAIGHT, new_mode)
        still_alert = alert & ~confirm & ~release
        self.vs_count[rows] = np.where(still_alert, calm, np.where(manoeuvre & ~drop, confident, 0))
        self.vs_mode[rows] = new_mode
        self._restart_straight(rows[drop])
        return accepted

    def _heading_statistic(self, rows: NDArray[np.intp]) -> FloatArray:
        """``(theta_bar - theta_0)^2 / (P_0[theta, theta] + sigma_f^2)`` of ``rows``: the
        background IMM's heading (the circular mean ``theta_bar`` of the models' headings with
        the background probabilities) against the straight model's ``theta_0`` (difference
        wrapped to (-pi, pi]), over the straight model's heading variance and the floor
        ``sigma_f^2`` (``vs_heading_floor``)."""
        mid = self._mid
        mu = np.exp(self.log_mu[rows])
        mu /= mu.sum(axis=1, keepdims=True)
        th = self.x[rows, :, 2]
        mean = np.arctan2((mu * np.sin(th)).sum(axis=1), (mu * np.cos(th)).sum(axis=1))
        diff = np.remainder(mean - th[:, mid] + math.pi, 2.0 * math.pi) - math.pi
        return diff * diff / (self.P[rows, mid, 2, 2] + self._heading_floor2)

    def _restart_straight(self, rows: NDArray[np.intp]) -> None:
        """The straight model of ``rows`` from the least-squares fit of their buffered fixes."""
        mid = self._mid
        for r in rows:
            var = self._r if self.measurement_variances is None else float(self.measurement_variances[r])
            x0, p0 = least_squares_init(self.vs_fix_times[r], self.vs_fixes[r], math.sqrt(var))
            self.x[r, mid] = x0
            self.P[r, mid] = p0


__all__ = ["ALERT", "MANOEUVRE", "STRAIGHT", "BatchedVSIMM"]
