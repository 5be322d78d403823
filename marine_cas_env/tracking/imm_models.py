"""The models of the IMM of EKFs: state, process and measurement models, and their parameters.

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

The filter cycle that runs these models is :mod:`marine_cas_env.tracking.imm_filter`; the
tracker that manages tracks around it is :mod:`marine_cas_env.tracking.imm`
(docs/design.md §4.1, docs/tracking.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.geometry import wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

TWO_PI = 2.0 * math.pi

#: The IMM model sets (:attr:`IMMParams.model_set`, docs/tracking.md "Model sets").
MODEL_SETS = ("turn_grid", "cv_ct", "cv_ct_manoeuvre", "vs_grid")

#: The model sets on the fixed turn-rate grid (the others carry the turn rate as a state).
GRID_SETS = ("turn_grid", "vs_grid")

#: The tuned fields of :meth:`IMMParams.vs_grid` (docs/tracking.md, "Variable structure"); the
#: ``vs_*`` fields' defaults are the tuned values too.
VS_GRID_TUNED: dict[str, object] = {
    "model_set": "vs_grid",
    "stay_probability": 0.99,
    "q_heading": 0.007,
    "q_speed": 0.001,
}

#: The tuned fields of :meth:`IMMParams.vs_grid_fast` (docs/tracking.md, "A faster detector"):
#: :meth:`IMMParams.vs_grid`'s, with the detector made more sensitive.
VS_GRID_FAST_TUNED: dict[str, object] = {
    **VS_GRID_TUNED,
    "vs_heading_floor": 0.0,
    "vs_alert_probability": 0.15,
    "vs_detector_stay_probability": 0.9,
}

#: The tuned fields of :meth:`IMMParams.cv_ct` (docs/tracking.md, "Model sets").
CV_CT_TUNED: dict[str, object] = {
    "model_set": "cv_ct",
    "markov": ((0.99, 0.01), (0.02, 0.98)),
    "q_turn_rate": 0.03,
    "turn_rate_sigma": 0.02,
    "q_heading": 0.001,
    "q_speed": 0.003,
    "init_inflation": 1.5,
}


def wrap_angles(a: FloatArray) -> FloatArray:
    """Wrap an array of angles to (-pi, pi] with :func:`wrap_angle` (array in, array out)."""
    return np.asarray(wrap_angle(a))


def wrap_angles_fast(a: FloatArray) -> FloatArray:
    """Wrap angles to (-pi, pi] as ``pi - ((pi - a) mod 2 pi)``: the convention of
    :func:`wrap_angle` (equal to it up to rounding), in three array operations for the hot path."""
    return math.pi - np.remainder(math.pi - a, TWO_PI)


def wrap_angles_inplace(a: FloatArray, groups: NDArray[np.intp] | None = None) -> None:
    """Wrap the angles of the array view ``a`` to (-pi, pi] in place.

    Angles inside (-pi, pi) are the common case and are left bit-for-bit unchanged; the
    check costs two array operations, the wrap (:func:`wrap_angles_fast`) runs only when needed.
    With ``groups`` (one label per row, the first axis of ``a``), the wrap is decided and
    applied per group of rows, exactly as if each group were an array of its own.
    """
    if np.maximum.reduce(np.abs(a), axis=None, initial=0.0) < math.pi:
        return
    if groups is None:
        a[...] = wrap_angles_fast(a)
        return
    need = np.abs(a).reshape(len(a), -1).max(axis=1) >= math.pi
    for g in np.unique(groups[need]):
        rows = np.flatnonzero(groups == g)
        a[rows] = wrap_angles_fast(a[rows])


def finite_positive(name: str, value: float, *, allow_inf: bool = False) -> float:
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
        init_inflation: factor (>= 1) on the start's heading and speed variances
            (:func:`~marine_cas_env.tracking.initiation.least_squares_init`, ``inflation``):
            1 is the exact posterior moments, 1.5 keeps the start's NEES above the chi-square
            99 % point to at most 2 % (docs/tracking.md, "Initiation").
        max_unseen: a track (or tentative track) without an accepted fix for longer than this
            (s) is deleted.
        model_set: which models the IMM runs (docs/tracking.md, "Model sets"):

            * ``"turn_grid"``: one EKF on ``[x, y, theta, v]`` per fixed turn rate ``omega_j``
              of the grid (``n_models``, ``w_max`` or ``omega_grid``);
            * ``"cv_ct"``: two EKFs on ``[x, y, theta, v, omega]``, a constant-velocity model
              (``omega = 0``) and a coordinated turn whose turn rate ``omega`` is a state
              (:mod:`marine_cas_env.tracking.imm_ct`);
            * ``"cv_ct_manoeuvre"``: those two and a second coordinated turn whose process
              noise is ``manoeuvre_noise_factor`` times larger (the start and end of turns);
            * ``"vs_grid"``: the grid as a variable-structure IMM
              (:mod:`marine_cas_env.tracking.imm_vs`, the ``vs_*`` fields).

            With a CT set, ``n_models``, ``w_max`` and ``omega_grid`` are ignored and ``markov``
            (if given) is 2 x 2 or 3 x 3, models in the order listed.
        q_turn_rate: CT sets only: turn-rate process-noise density ``q_omega``
            (rad/s/sqrt(s)) of the coordinated-turn model: ``omega`` is a random walk whose
            variance grows by ``q_omega^2 dt`` per step.
        turn_rate_sigma: CT sets only: the standard deviation (rad/s) of the turn rate the
            constant-velocity model stands for (its ``omega`` is 0 with this variance and no
            correlation) and of the turn rate a new track starts with. It is what a
            coordinated-turn model receives from the CV model in the IMM's mixing.
        manoeuvre_noise_factor: ``"cv_ct_manoeuvre"`` only: the factor (> 1) on ``q_heading``,
            ``q_speed`` and ``q_turn_rate`` of the third model.
        vs_alert_probability: ``"vs_grid"`` only (docs/tracking.md, "Variable structure"): a
            track on a confirmed straight leg raises the alert (the outputs become the full
            IMM's) when the straight model's background probability ``mu_0`` falls below this,
            in (0, 1).
        vs_confirm_probability: ``"vs_grid"`` only: the turn is confirmed (the straight model
            is mixed again) when ``mu_0`` falls below this, in (0, ``vs_alert_probability``].
        vs_drop_probability: ``"vs_grid"`` only: the turning models leave the estimate after
            ``mu_0`` has been at least this, in (``vs_alert_probability``, 1), for
            ``vs_drop_steps`` accepted fixes in a row.
        vs_drop_steps: ``"vs_grid"`` only: that number of fixes (integer >= 2); after a
            confirmed turn the straight model restarts from their least-squares fit.
        vs_detector_stay_probability: ``"vs_grid"`` only: the stay probability of the Markov
            matrix the background (detecting) IMM uses on straight legs, in (0, 1), spread as
            ``stay_probability``'s; None: the IMM's own matrix.
        vs_straight_q_heading: ``"vs_grid"`` only: the heading process-noise density
            (rad/sqrt(s), > 0, at most ``q_heading``) of the straight model on a confirmed
            straight leg (``q_heading`` elsewhere).
        vs_heading_threshold: ``"vs_grid"`` only: the second trigger of the alert: the
            squared difference of the background IMM's heading and the straight model's, over
            the straight model's heading variance (plus ``vs_heading_floor^2``), exceeds this
            (> 0; 10.8 is the chi-square 99.9 % point of 1 dof).
        vs_heading_floor: ``"vs_grid"`` only: a heading standard deviation (rad, >= 0) added
            in quadrature to the straight model's in that test: the straight model's heading
            variance shrinks as the cube of the leg's length, the background heading's
            wander does not, and without a floor long legs raise ever more false alarms.
        vs_release_steps: ``"vs_grid"`` only: an alert ends after this many accepted fixes in
            a row without a trigger (integer >= 1).

    Defaults: ``model_set = "turn_grid"``, 7 models over +-0.1 rad/s, ``stay_probability = 0.97``,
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
    :meth:`cv_ct` gives the CV + coordinated-turn set (turn rate as a state): straight-leg
    NEES 2.3-3.6 at 1-3 m, turns 3.7-5.5, not a clear improvement on :meth:`consistent`
    (docs/tracking.md, "Model sets"), so it is not the default. :meth:`vs_grid` gives the
    variable-structure grid (the straight model alone on confirmed straight legs): straight-leg
    NEES inside the band at 1-3 m (3.6-3.9), but turns badly overconfident until the detector
    fires (turn NEES 8-16, docs/tracking.md, "Variable structure"); not the default either.
    :meth:`vs_grid_fast` is the same structure with a more sensitive detector: turn NEES
    4.3 / 5.1 / 6.6 at 1 / 2 / 3 m, straight legs 3.32 / 3.59 / 3.87 (below the band at 1 and
    2 m) and straight-leg heading errors 30-38 % larger than the defaults' (docs/tracking.md,
    "A faster detector"); not the default.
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
    init_inflation: float = 1.0
    max_unseen: float = 10.0
    model_set: str = "turn_grid"
    q_turn_rate: float = 0.02
    turn_rate_sigma: float = 0.02
    manoeuvre_noise_factor: float = 10.0
    vs_alert_probability: float = 0.3
    vs_confirm_probability: float = 0.1
    vs_drop_probability: float = 0.6
    vs_drop_steps: int = 6
    vs_detector_stay_probability: float | None = 0.95
    vs_straight_q_heading: float = 0.001
    vs_heading_threshold: float = 10.8
    vs_release_steps: int = 3
    vs_heading_floor: float = 0.03

    def __post_init__(self) -> None:
        if self.model_set not in MODEL_SETS:
            raise ValueError(f"IMMParams.model_set must be one of {MODEL_SETS}, got {self.model_set!r}")
        finite_positive("IMMParams.q_turn_rate", self.q_turn_rate)
        finite_positive("IMMParams.turn_rate_sigma", self.turn_rate_sigma)
        f = finite_positive("IMMParams.manoeuvre_noise_factor", self.manoeuvre_noise_factor)
        if f <= 1.0:
            raise ValueError(f"IMMParams.manoeuvre_noise_factor must be > 1, got {self.manoeuvre_noise_factor!r}")
        grid_set = self.model_set in GRID_SETS
        if grid_set and self.omega_grid is None:
            n = self.n_models
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3 or n % 2 == 0:
                raise ValueError(
                    f"IMMParams.n_models must be an odd integer >= 3 (so the grid contains 0), got {n!r}"
                )
            finite_positive("IMMParams.w_max", self.w_max)
        elif grid_set:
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
        m = self.num_models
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
        finite_positive("IMMParams.q_heading", self.q_heading)
        finite_positive("IMMParams.q_speed", self.q_speed)
        finite_positive("IMMParams.measurement_sigma", self.measurement_sigma)
        finite_positive("IMMParams.gate_threshold", self.gate_threshold, allow_inf=True)
        k = self.init_fixes
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 2:
            raise ValueError(f"IMMParams.init_fixes must be an integer >= 2, got {k!r}")
        finite_positive("IMMParams.max_unseen", self.max_unseen)
        if finite_positive("IMMParams.init_inflation", self.init_inflation) < 1.0:
            raise ValueError(f"IMMParams.init_inflation must be >= 1, got {self.init_inflation!r}")
        self._check_vs_fields()

    def _check_vs_fields(self) -> None:
        """Validate the ``vs_*`` fields (used by ``"vs_grid"``, checked for every set)."""
        names = ["vs_alert_probability", "vs_confirm_probability", "vs_drop_probability"]
        if self.vs_detector_stay_probability is not None:
            names.append("vs_detector_stay_probability")
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not 0.0 < value < 1.0:
                raise ValueError(f"IMMParams.{name} must lie in (0, 1), got {value!r}")
        if not self.vs_confirm_probability <= self.vs_alert_probability < self.vs_drop_probability:
            raise ValueError(
                "IMMParams needs vs_confirm_probability <= vs_alert_probability < vs_drop_probability "
                f"(the hysteresis), got {self.vs_confirm_probability!r}, {self.vs_alert_probability!r}, "
                f"{self.vs_drop_probability!r}"
            )
        finite_positive("IMMParams.vs_heading_threshold", self.vs_heading_threshold)
        fl = self.vs_heading_floor
        if isinstance(fl, bool) or not isinstance(fl, (int, float, np.floating)) or not (math.isfinite(fl) and fl >= 0.0):
            raise ValueError(f"IMMParams.vs_heading_floor must be a finite number >= 0, got {fl!r}")
        r = self.vs_release_steps
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 1:
            raise ValueError(f"IMMParams.vs_release_steps must be an integer >= 1, got {r!r}")
        q_s = finite_positive("IMMParams.vs_straight_q_heading", self.vs_straight_q_heading)
        if self.model_set == "vs_grid" and q_s > self.q_heading:
            raise ValueError(
                f"IMMParams.vs_straight_q_heading must not exceed q_heading ({self.q_heading!r}), "
                f"got {self.vs_straight_q_heading!r}"
            )
        n = self.vs_drop_steps
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f"IMMParams.vs_drop_steps must be an integer >= 2, got {n!r}")

    @classmethod
    def consistent(cls, **overrides: object) -> IMMParams:
        """Parameters tuned for NEES consistency on piecewise-constant targets (docs/tracking.md,
        "Consistency"): ``stay_probability = 0.99``, ``q_heading = 0.005 rad/sqrt(s)``,
        ``q_speed = 0.001 m/s/sqrt(s)``; ``overrides`` replace any field."""
        values: dict[str, object] = {"stay_probability": 0.99, "q_heading": 0.005, "q_speed": 0.001}
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @classmethod
    def cv_ct(cls, **overrides: object) -> IMMParams:
        """The CV + coordinated-turn set with the parameters tuned on Monte Carlo runs
        (docs/tracking.md, "Model sets"): ``model_set = "cv_ct"``, Markov matrix
        ``[[0.99, 0.01], [0.02, 0.98]]`` (CV first), ``q_turn_rate = 0.03 rad/s/sqrt(s)``,
        ``turn_rate_sigma = 0.02 rad/s``, ``q_heading = 0.001 rad/sqrt(s)``,
        ``q_speed = 0.003 m/s/sqrt(s)``, ``init_inflation = 1.5``; ``overrides`` replace any
        field."""
        values: dict[str, object] = dict(CV_CT_TUNED)
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @classmethod
    def vs_grid(cls, **overrides: object) -> IMMParams:
        """The variable-structure IMM on the default grid with the parameters tuned on Monte
        Carlo runs (docs/tracking.md, "Variable structure"): ``model_set = "vs_grid"``,
        ``stay_probability = 0.99``, ``q_heading = 0.007 rad/sqrt(s)`` (``0.001`` for the
        straight model on a straight leg, ``vs_straight_q_heading``),
        ``q_speed = 0.001 m/s/sqrt(s)``, and the ``vs_*`` defaults; ``overrides`` replace any
        field."""
        values: dict[str, object] = dict(VS_GRID_TUNED)
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @classmethod
    def vs_grid_fast(cls, **overrides: object) -> IMMParams:
        """The variable-structure grid with the detector tuned for turns (docs/tracking.md, "A
        faster detector"): :meth:`vs_grid`'s fields with ``vs_heading_floor = 0`` (the heading
        trigger compares with the straight model's own heading variance),
        ``vs_alert_probability = 0.15`` and ``vs_detector_stay_probability = 0.9`` (the
        background turning models restart from the straight model twice as often, so their
        headings show a turn sooner); ``overrides`` replace any field."""
        values: dict[str, object] = dict(VS_GRID_FAST_TUNED)
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def num_models(self) -> int:
        """Number ``M`` of models actually used (length of the grid, or of the CT set)."""
        if self.model_set == "cv_ct":
            return 2
        if self.model_set == "cv_ct_manoeuvre":
            return 3
        return len(self.omega_grid) if self.omega_grid is not None else int(self.n_models)

    @property
    def estimates_turn_rate(self) -> bool:
        """Whether the model set carries the turn rate as a state (the CT sets)."""
        return self.model_set not in GRID_SETS

    def omegas(self) -> FloatArray:
        """Fixed turn rate ``omega_j`` of each model (rad/s), shape (M,).

        For a CT set all entries are 0: the CV model's rate is 0 and the CT models' rates are
        estimated states, not fixed values."""
        if self.estimates_turn_rate:
            return np.zeros(self.num_models)
        if self.omega_grid is not None:
            return np.array(self.omega_grid, dtype=float)
        grid = np.linspace(-self.w_max, self.w_max, int(self.n_models))
        grid[int(self.n_models) // 2] = 0.0
        return grid

    def transition_matrix(self, stay_probability: float | None = None) -> FloatArray:
        """Markov matrix ``p_ij = P(model i -> model j)``, shape (M, M), rows summing to 1:
        ``markov``, or ``stay_probability`` on the diagonal and the rest spread evenly. A
        ``stay_probability`` given here builds that matrix with it instead."""
        if self.markov is not None and stay_probability is None:
            return np.array(self.markov, dtype=float)
        stay = self.stay_probability if stay_probability is None else stay_probability
        m = self.num_models
        off = (1.0 - stay) / (m - 1)
        mat = np.full((m, m), off)
        np.fill_diagonal(mat, stay)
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
    x[..., 2] = wrap_angles(x[..., 2] + np.where(neg, math.pi, 0.0))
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
