"""Reference IMM backend on filterpy 2.0's ``IMMEstimator`` (cross-check and user option).

Same filter as :mod:`marine_cas_env.tracking.imm` (process model (2), position fixes, Markov
matrix and grid from :class:`~marine_cas_env.tracking.imm.IMMParams`), built from filterpy's
parts: one :class:`filterpy.kalman.IMMEstimator` per track over one EKF per turn rate.

**Why the stock ``ExtendedKalmanFilter`` crashes inside ``IMMEstimator``.** The estimator
calls ``f.predict(u)`` with ``u=None`` and ``f.update(z)`` with the fix only:

* ``ExtendedKalmanFilter.predict_x`` computes ``dot(self.B, u)`` with ``B = 0`` and
  ``u = None``: ``TypeError: unsupported operand type(s) for *: 'int' and 'NoneType'``;
* ``ExtendedKalmanFilter.update(z, HJacobian, Hx, ...)`` requires the measurement Jacobian
  and function: ``TypeError: ... missing 2 required positional arguments``.

The work-around is an EKF subclass (:func:`turn_rate_ekf_class`) whose ``predict_x``
implements model (2) (and sets the Jacobian ``F`` at the prior state and ``Q`` for the step
``dt`` before ``predict`` propagates ``P = F P F^T + Q``), and whose ``update`` supplies
``H`` and ``h(x) = H x`` itself.

The engineering of the numpy core is reproduced around the stock estimator (see
:class:`FilterpyIMM`): gating on the union of the model-matched gates, missed detections as
``mu_j = c_j``, speed folding. What filterpy does not do is left as it is: mixing and
combination treat ``theta`` as a plain number (so the heading is kept *unwrapped* inside the
filters, which keeps all models on one branch, and wrapped only on output), and mode
probabilities are not in the log domain (filterpy floors a likelihood at the smallest float).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import BoolArray, FloatArray, IMMParams, IMMTrackerBase

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def _h_jacobian(x: FloatArray) -> FloatArray:
    """Measurement Jacobian ``H`` (constant: the fix is the position)."""
    del x
    return _H


def _hx(x: FloatArray) -> FloatArray:
    """Measurement function ``h(x) = H x``, shape (2, 1)."""
    return _H @ x


def _import_filterpy() -> Any:
    """Import ``filterpy.kalman`` or raise an ImportError that says how to get it."""
    try:
        import filterpy.kalman as fk
    except ImportError as exc:  # pragma: no cover - exercised only without filterpy
        raise ImportError(
            "the filterpy IMM backend needs filterpy 2.0: install it with `pip install filterpy` "
            "(or `pip install marine-cas-env[reference]`)"
        ) from exc
    return fk


@functools.cache
def turn_rate_ekf_class() -> type:
    """The EKF subclass of one IMM mode (built on first use, so filterpy is imported lazily).

    Instances are ``TurnRateEKF(omega, q_heading, q_speed, sigma)``; set ``ekf.dt`` before
    each ``predict``.
    """
    fk = _import_filterpy()

    class TurnRateEKF(fk.ExtendedKalmanFilter):  # type: ignore[misc, name-defined]
        """EKF of model (2) with a fixed turn rate ``omega`` and step ``dt`` (attribute).

        ``predict_x``: ``F = df/dx`` at the prior state, ``Q = diag(0, 0, q_theta^2 dt, q_v^2 dt)``,
        ``x+ = [x + dt v cos(theta), y + dt v sin(theta), theta + dt omega, v]``.
        ``update(z)``: the stock EKF update with ``H`` and ``h(x) = H x`` supplied.
        """

        def __init__(self, omega: float, q_heading: float, q_speed: float, sigma: float) -> None:
            super().__init__(dim_x=4, dim_z=2)
            self.omega = float(omega)
            self.q_heading2 = float(q_heading) ** 2
            self.q_speed2 = float(q_speed) ** 2
            self.dt = 1.0
            self.R = sigma**2 * np.eye(2)

        def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
            # the class is built at run time: pickle through the module-level rebuilder
            return _rebuild_ekf, (self.__dict__.copy(),)

        def predict_x(self, u: object = None) -> None:
            del u  # IMMEstimator passes None; the model has no control input
            px, py, th, v = (float(e) for e in self.x[:, 0])
            dt = self.dt
            c, s = math.cos(th), math.sin(th)
            self.F = np.array(
                [
                    [1.0, 0.0, -dt * v * s, dt * c],
                    [0.0, 1.0, dt * v * c, dt * s],
                    [0.0, 0.0, 1.0, 0.0],
                    [0.0, 0.0, 0.0, 1.0],
                ]
            )
            self.Q = np.diag([0.0, 0.0, self.q_heading2 * dt, self.q_speed2 * dt])
            self.x = np.array([[px + dt * v * c], [py + dt * v * s], [th + dt * self.omega], [v]])

        def update(  # type: ignore[override]
            self,
            z: ArrayLike,
            HJacobian: Any = None,  # noqa: N803 - filterpy's argument name
            Hx: Any = None,  # noqa: N803 - filterpy's argument name
            R: Any = None,  # noqa: N803 - filterpy's argument name
            args: tuple = (),
            hx_args: tuple = (),
            residual: Any = np.subtract,
        ) -> None:
            super().update(
                np.asarray(z, dtype=float).reshape(2, 1),
                HJacobian if HJacobian is not None else _h_jacobian,
                Hx if Hx is not None else _hx,
                R=R,
                args=args,
                hx_args=hx_args,
                residual=residual,
            )

    return TurnRateEKF


def _rebuild_ekf(state: dict[str, Any]) -> Any:
    """Unpickle a ``TurnRateEKF`` (see :func:`turn_rate_ekf_class`)."""
    cls = turn_rate_ekf_class()
    ekf = cls.__new__(cls)
    ekf.__dict__.update(state)
    return ekf


def require_turn_grid(params: IMMParams) -> None:
    """Raise ``ValueError`` unless ``params.model_set`` is ``"turn_grid"``: the filterpy backend
    implements the fixed turn-rate grid only, not the CT sets (docs/tracking.md, "Model sets")."""
    if params.model_set != "turn_grid":
        raise ValueError(
            f"the filterpy backend supports only IMMParams.model_set='turn_grid', got {params.model_set!r}; "
            "use IMMTracker (numpy) for the CT model sets"
        )


class FilterpyIMM:
    """One track's IMM on filterpy's ``IMMEstimator``, the same cycle as :class:`BatchedIMM`.

    ``predict(dt)`` sets each EKF's ``dt`` and calls ``IMMEstimator.predict`` (mixing and
    model-matched predictions). ``update(z)`` gates the fix (accepted iff
    ``min_j nu_j^T S_j^-1 nu_j <= gate_threshold``), then calls ``IMMEstimator.update`` and
    folds negative speeds; a gated or missing fix sets ``mu = c`` (``IMMEstimator.cbar``).

    Args:
        params: filter parameters.
        x0: initial state ``[x, y, theta, v]``, shape (4,), every model starting from it.
        P0: initial covariance, shape (4, 4).
        mu0: initial mode probabilities, shape (M,); uniform when omitted.
    """

    def __init__(self, params: IMMParams, x0: ArrayLike, P0: ArrayLike, mu0: ArrayLike | None = None) -> None:
        require_turn_grid(params)
        fk = _import_filterpy()
        ekf = turn_rate_ekf_class()
        self.params = params
        self.omega = params.omegas()
        m = self.omega.size
        self._gate = params.gate_threshold
        self._r = params.measurement_sigma**2
        filters = []
        for w in self.omega:
            f = ekf(w, params.q_heading, params.q_speed, params.measurement_sigma)
            f.x = np.asarray(x0, dtype=float).reshape(4, 1).copy()
            f.P = np.asarray(P0, dtype=float).copy()
            filters.append(f)
        mu = np.full(m, 1.0 / m) if mu0 is None else np.asarray(mu0, dtype=float)
        self.imm = fk.IMMEstimator(filters, mu, params.transition_matrix())

    @property
    def filters(self) -> list[Any]:
        """The mode-matched EKFs."""
        return self.imm.filters

    def predict(self, dt: float) -> None:
        """Mixing and model-matched prediction over ``dt`` (s, > 0)."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 (a repeated or decreasing timestamp?), got {dt}")
        for f in self.imm.filters:
            f.dt = float(dt)
        self.imm.predict()

    def update(self, z: ArrayLike | None) -> bool:
        """Fuse fix ``z`` (2,) or, for ``None``, take a missed detection; return whether accepted."""
        if z is not None:
            za = np.asarray(z, dtype=float).reshape(2)
            if not np.all(np.isfinite(za)):
                raise ValueError("position fixes must be finite (got NaN or inf)")
            if self._min_nis(za) <= self._gate:
                self.imm.update(za.reshape(2, 1))
                self._fold()
                return True
        self.imm.mu = self.imm.cbar.copy()
        self.imm._compute_mixing_probabilities()
        self.imm._compute_state_estimate()
        return False

    def step(self, dt: float, z: ArrayLike | None) -> bool:
        """``predict(dt)`` then ``update(z)``."""
        self.predict(dt)
        return self.update(z)

    def _min_nis(self, z: FloatArray) -> float:
        """``min_j nu_j^T S_j^-1 nu_j`` over the model-matched predictions."""
        best = math.inf
        for f in self.imm.filters:
            nu = z - f.x[:2, 0]
            s = f.P[:2, :2] + self._r * np.eye(2)
            best = min(best, float(nu @ np.linalg.solve(s, nu)))
        return best

    def _fold(self) -> None:
        """Map ``v < 0`` to ``(theta + pi, -v)`` in each EKF, ``P <- J P J``, ``J = diag(1, 1, 1, -1)``."""
        folded = False
        for f in self.imm.filters:
            if f.x[3, 0] < 0.0:
                f.x[3, 0] = -f.x[3, 0]
                f.x[2, 0] += math.pi
                j = np.diag([1.0, 1.0, 1.0, -1.0])
                f.P = j @ f.P @ j
                folded = True
        if folded:
            self.imm._compute_state_estimate()

    @property
    def model_states(self) -> FloatArray:
        """Mode-matched states, shape (M, 4) (heading unwrapped)."""
        return np.array([f.x[:, 0] for f in self.imm.filters])

    @property
    def model_covariances(self) -> FloatArray:
        """Mode-matched covariances, shape (M, 4, 4)."""
        return np.array([f.P for f in self.imm.filters])

    @property
    def mode_probabilities(self) -> FloatArray:
        """Mode probabilities, shape (M,)."""
        return np.asarray(self.imm.mu, dtype=float).copy()

    @property
    def omega_hat(self) -> float:
        """``sum_j mu_j omega_j`` (rad/s)."""
        return float(self.mode_probabilities @ self.omega)

    def combined(self) -> tuple[FloatArray, FloatArray]:
        """filterpy's combined (plain-number) state, heading wrapped, and covariance: (4,), (4, 4)."""
        x = np.asarray(self.imm.x, dtype=float).reshape(4).copy()
        x[2] = wrap_angle(x[2])
        return x, np.asarray(self.imm.P, dtype=float).copy()


class FilterpyIMMTracker(IMMTrackerBase):
    """Multi-target IMM tracker on filterpy 2.0 (one :class:`FilterpyIMM` per track).

    Same interface and track management as :class:`~marine_cas_env.tracking.imm.IMMTracker`
    (see :class:`~marine_cas_env.tracking.imm.IMMTrackerBase`); slower, and mixing headings as
    plain numbers. filterpy is imported here, on construction.

    Args:
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`).

    Raises:
        ImportError: when filterpy is not installed (``pip install filterpy``).
    """

    def __init__(
        self, sensor_range: float, measurement_sigma: float, params: IMMParams | None = None
    ) -> None:
        _import_filterpy()
        if params is not None:
            require_turn_grid(params)
        super().__init__(sensor_range, measurement_sigma, params)
        self._filters: list[FilterpyIMM] = []

    def _backend_reset(self) -> None:
        self._filters = []

    def _backend_step(self, dt: float, z: FloatArray, has_fix: BoolArray) -> BoolArray:
        accepted = np.zeros(len(self._filters), dtype=bool)
        for k, f in enumerate(self._filters):
            accepted[k] = f.step(dt, z[k] if has_fix[k] else None)
        return accepted

    def _backend_add(self, x0: FloatArray, P0: FloatArray) -> None:
        self._filters.append(FilterpyIMM(self.params, x0, P0))

    def _backend_remove(self, remove: BoolArray) -> None:
        self._filters = [f for f, r in zip(self._filters, remove, strict=True) if not r]

    def _backend_estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        xs, ps = zip(*(f.combined() for f in self._filters), strict=True)
        mu = np.array([f.mode_probabilities for f in self._filters])
        return np.array(xs), np.array(ps), mu, mu @ self.omega_grid


__all__ = ["FilterpyIMM", "FilterpyIMMTracker", "turn_rate_ekf_class"]
