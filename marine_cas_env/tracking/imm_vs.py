"""The variable-structure IMM on the turn-rate grid, ``IMMParams.model_set = "vs_grid"``.

docs/tracking.md, "Variable structure" has the design and its measurements. The idea is the
variable-structure IMM of X. R. Li and Y. Bar-Shalom ("Multiple-model estimation with
variable structure", IEEE Trans. Automatic Control 41(4), 1996): the set of models that take
part in the IMM cycle changes with time. Here each track switches between two model sets of
the grid of :class:`~marine_cas_env.tracking.imm_filter.BatchedIMM`:

* **all models** (the grid IMM unchanged), and
* **the straight model alone** (``omega_0 = 0``): the turning models have mode probability 0
  and take no part in the mixing, the gating or the combination. The IMM cycle restricted to
  one model is that model's EKF: the restricted Markov matrix is ``[[1]]``, so ``c_0 = 1``,
  ``x0_0 = x_0`` and ``P0_0 = P_0`` (no heading spread or turning models' covariance is mixed
  in).

The active-model mask is per track (:attr:`BatchedVSIMM.active`, (T, M)), so tracks of
different craft in one bank switch independently, and every operation on it is row by row:
a bank of many tracks gives each track the numbers of a filter holding it alone.

**Dropping the turning models** (all -> straight): after an accepted fix, a track whose
straight model has had probability ``mu_0 >= p_drop`` (``vs_drop_probability``) for
``n_drop`` (``vs_drop_steps``) accepted fixes in a row keeps only its straight model, with the
straight model's own ``(x_0, P_0)``.

**Manoeuvre detector** (straight -> all): the straight model's innovations
``nu_k = z_k - H x_0`` and their covariances ``S_k = H P_0 H^T + R`` are summed with a
forgetting factor ``lambda`` (``vs_forgetting``)::

    g_k = lambda g_{k-1} + nu_k,      G_k = lambda^2 G_{k-1} + S_k,      D_k = g_k^T G_k^-1 g_k

(reset to 0 when the turning models are dropped). While the straight model is right its
innovations are white, zero-mean with covariance ``S_k``, so ``g_k ~ N(0, G_k)`` and ``D_k`` is
chi-square with 2 degrees of freedom at every step. A turn makes the innovations lean to one
side (the lateral offset ``v omega t^2 / 2`` that the straight model's small heading gain
follows only slowly), so ``D_k`` grows like the square of the summed offset. When
``D_k > h`` (``vs_detect_threshold``) the turning models re-enter: each is re-initialised from
the straight model, ``x_j = x_0``, ``P_j = P_0 + sigma_r^2 e_theta e_theta^T``
(``sigma_r = vs_reinit_heading_sigma``, the heading the straight model lags behind at
detection), with mode probabilities ``mu_0 = p_r`` (``vs_reactivation_straight``) and
``(1 - p_r) / (M - 1)`` for each turning model. The hysteresis is the pair of different
criteria: a chi-square exceedance to enter the full set, a run of ``n_drop`` confident fixes
to leave it.

A new track starts with all models (its heading is not yet known well enough to call a leg
straight).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.tracking.imm_filter import BatchedIMM, BoolArray, FloatArray
from marine_cas_env.tracking.imm_models import IMMParams


class BatchedVSIMM(BatchedIMM):
    """The variable-structure IMM of ``model_set = "vs_grid"`` (module docstring), batched.

    The interface and the state of :class:`~marine_cas_env.tracking.imm_filter.BatchedIMM`, plus
    per-track arrays (appended, deleted and copied with the rows):

    * :attr:`active` (T, M) bool: the models in the track's IMM cycle (all, or the straight
      model alone);
    * :attr:`vs_g` (T, 2), :attr:`vs_G` (T, 2, 2): the detector's innovation sums;
    * :attr:`vs_confident` (T,) int: accepted fixes in a row with ``mu_0 >= p_drop``.

    Args:
        params: filter parameters with ``model_set = "vs_grid"``.
        circular: mix and combine headings as angles (default).
    """

    _extra_rows = ("active", "vs_g", "vs_G", "vs_confident")

    def __init__(self, params: IMMParams, *, circular: bool = True) -> None:
        if params.model_set != "vs_grid":
            raise ValueError(f"BatchedVSIMM needs model_set 'vs_grid', got {params.model_set!r}")
        super().__init__(params, circular=circular)
        m = self.omega.size
        self._mid = int(np.flatnonzero(self.omega == 0.0)[0])
        self._turning = np.ones(m, dtype=bool)
        self._turning[self._mid] = False
        p_r = params.vs_reactivation_straight
        mu_r = np.full(m, (1.0 - p_r) / (m - 1))
        mu_r[self._mid] = p_r
        self._log_mu_reactivated = np.log(mu_r)
        self._reinit_var = params.vs_reinit_heading_sigma**2
        self._lam = params.vs_forgetting
        self._threshold = params.vs_detect_threshold
        self._p_drop = params.vs_drop_probability
        self._n_drop = params.vs_drop_steps
        self.active = np.zeros((0, m), dtype=bool)
        self.vs_g = np.zeros((0, 2))
        self.vs_G = np.zeros((0, 2, 2))
        self.vs_confident = np.zeros(0, dtype=np.intp)

    def _new_extra_rows(self, n: int) -> dict[str, np.ndarray]:
        """New tracks start with every model active and the detector at 0."""
        return {
            "active": np.ones((n, self.omega.size), dtype=bool),
            "vs_g": np.zeros((n, 2)),
            "vs_G": np.zeros((n, 2, 2)),
            "vs_confident": np.zeros(n, dtype=np.intp),
        }

    @property
    def straight_only(self) -> BoolArray:
        """Which tracks run the straight model alone, shape (T,)."""
        return ~self.active[:, self._turning].any(axis=1)

    # ------------------------------------------------------------------ IMM cycle
    def _mix(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Mixing with the restricted Markov matrix of each track's model set.

        A track with the straight model alone has ``mu_j = 0`` (``log_mu = -inf``) for the
        turning models, so the full matrix already gives ``mu_0|j = 1`` and ``x0_j = x_0``,
        ``P0_j = P_0`` for every ``j`` (the turning models' predictions are then those of the
        straight state, finite and unused); only ``c`` changes: ``c_0 = 1``, ``c_j = 0``.
        """
        log_c, x0, p0 = super()._mix()
        alone = self.straight_only
        if alone.any():
            log_c[alone] = np.where(self._turning, -np.inf, 0.0)
        return log_c, x0, p0

    def _gating_distances(self, d2: FloatArray, idx: NDArray[np.intp] | None) -> FloatArray:
        """Inactive models take no part in the union of the gates."""
        active = self.active if idx is None else self.active[idx]
        return np.where(active, d2, np.inf)

    def update(self, z: ArrayLike, has_fix: ArrayLike | None = None) -> BoolArray:
        """The detector on this step's fixes, the re-activation of the turning models where it
        fires, :meth:`BatchedIMM.update`, then the drop of the turning models (module
        docstring).

        The detector sees every fix of a track running its straight model alone, gated or
        not (a fix outside the straight model's gate is strong evidence of a manoeuvre), and
        fires before the update, so that the fix that shows the turn is already fused by the
        re-initialised turning models.
        """
        t = self.n_tracks
        za = np.asarray(z, dtype=float)
        if t and za.shape == (t, 2):
            hf = np.ones(t, dtype=bool) if has_fix is None else np.asarray(has_fix, dtype=bool)
            if hf.shape == (t,):
                rows = np.flatnonzero(hf & self.straight_only)
                if rows.size and np.isfinite(za[rows]).all():
                    self._detect(rows, za[rows])
        accepted = super().update(z, has_fix)
        alone = self.straight_only
        if alone.any():  # the floor of the normalisation lifted the inactive models' -inf
            self.log_mu[alone] = np.where(self._turning, -np.inf, 0.0)
        full = np.flatnonzero(accepted & ~alone)
        if full.size:
            confident = self.log_mu[full, self._mid] >= math.log(self._p_drop)
            self.vs_confident[full] = np.where(confident, self.vs_confident[full] + 1, 0)
            self._drop(full[self.vs_confident[full] >= self._n_drop])
        return accepted

    def _detect(self, rows: NDArray[np.intp], z: FloatArray) -> None:
        """The innovation-sum test ``D = g^T G^-1 g`` of the straight model on the fixes ``z``
        of ``rows`` (straight-only tracks, predicted); re-activates where ``D > h``."""
        mid = self._mid
        if self.measurement_variances is None:
            r: float | FloatArray = self._r
        else:
            r = self.measurement_variances[rows, None, None]
        g = self._lam * self.vs_g[rows] + (z - self.x[rows, mid, :2])
        big_g = self._lam**2 * self.vs_G[rows] + self.P[rows, mid, :2, :2] + r * np.eye(2)
        self.vs_g[rows], self.vs_G[rows] = g, big_g
        det = big_g[:, 0, 0] * big_g[:, 1, 1] - big_g[:, 0, 1] * big_g[:, 1, 0]
        stat = (
            big_g[:, 1, 1] * g[:, 0] ** 2 - 2.0 * big_g[:, 0, 1] * g[:, 0] * g[:, 1] + big_g[:, 0, 0] * g[:, 1] ** 2
        ) / det
        self._activate(rows[stat > self._threshold])

    def _activate(self, rows: NDArray[np.intp]) -> None:
        """The turning models re-enter, re-initialised from the straight model's prediction."""
        if rows.size == 0:
            return
        mid = self._mid
        self.x[rows] = self.x[rows, mid][:, None, :]
        p = np.repeat(self.P[rows, mid][:, None], self.omega.size, axis=1)
        p[:, self._turning, 2, 2] += self._reinit_var
        self.P[rows] = p
        self.log_mu[rows] = self._log_mu_reactivated
        self.active[rows] = True
        self.vs_confident[rows] = 0

    def _drop(self, rows: NDArray[np.intp]) -> None:
        """The turning models leave the mixing; the detector starts from 0."""
        if rows.size == 0:
            return
        self.log_mu[rows] = np.where(self._turning, -np.inf, 0.0)
        self.active[rows] = ~self._turning
        self.vs_g[rows] = 0.0
        self.vs_G[rows] = 0.0
        self.vs_confident[rows] = 0


__all__ = ["BatchedVSIMM"]
