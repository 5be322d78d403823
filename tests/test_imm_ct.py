"""The CV + coordinated-turn IMM (``model_set`` "cv_ct" / "cv_ct_manoeuvre", tracking/imm_ct.py).

Analytical checks of the coordinated-turn model (exact arc, Jacobian, process noise, the
small-turn-rate series), noise-free convergence to the true turn rate, bad input, and the
filterpy backend's refusal of the CT sets. The Monte Carlo consistency of the tuned set is
in ``tests/test_imm_consistency.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.imm import IMMParams, IMMTracker, arc_positions
from marine_cas_env.tracking.imm_ct import BatchedIMMCT, make_imm
from marine_cas_env.tracking.imm_filter import BatchedIMM

DT = 1.3


def _ct_predict(params: IMMParams, x5: np.ndarray, p5: np.ndarray, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    """One prediction of the CT model (index 1) from ``(x5, p5)`` held by every model."""
    f = BatchedIMMCT(params)
    m = params.num_models
    f.x = np.repeat(x5[None, None, :], m, axis=1).copy()
    f.P = np.repeat(p5[None, None], m, axis=1).copy()
    f.log_mu = np.log(np.full((1, m), 1.0 / m))
    f.predict(dt)
    return f.x[0, 1], f.P[0, 1]


@pytest.mark.parametrize("omega", [0.08, -0.3, 1e-5, 0.0])
def test_ct_prediction_is_the_exact_arc(omega: float) -> None:
    params = IMMParams(model_set="cv_ct")
    x = np.array([3.0, -2.0, 2.9, 1.7, omega])
    x1, _ = _ct_predict(params, x, np.eye(5) * 1e-12)
    expect = arc_positions(x[None, :4], np.array([omega]), np.array([DT]))[0, 0]
    np.testing.assert_allclose(x1[:2], expect, rtol=0, atol=1e-12)
    assert x1[2] == pytest.approx(math.remainder(x[2] + omega * DT, 2 * math.pi), abs=1e-12)
    assert x1[3] == x[3] and x1[4] == x[4]


@pytest.mark.parametrize("omega", [0.08, -0.3, 4e-4, 0.0])
def test_ct_covariance_is_jacobian_propagation_plus_q(omega: float) -> None:
    """``P+ = F P F^T + Q`` with ``F`` by central differences and ``Q`` from the docstring."""
    params = IMMParams(model_set="cv_ct", q_heading=0.01, q_speed=0.02, q_turn_rate=0.03)
    x = np.array([1.0, 2.0, 0.7, 2.0, omega])
    jac = np.zeros((5, 5))
    for i in range(5):
        h = np.zeros(5)
        h[i] = 1e-6
        jac[:, i] = (_ct_predict(params, x + h, np.eye(5) * 1e-14)[0] - _ct_predict(params, x - h, np.eye(5) * 1e-14)[0]) / 2e-6
    p0 = np.diag([1.0, 2.0, 0.3, 0.4, 0.01])
    p0[0, 2] = p0[2, 0] = 0.1
    _, p1 = _ct_predict(params, x, p0)
    qw, t = 0.03**2, DT
    q = np.zeros((5, 5))
    q[2, 2] = 0.01**2 * t + qw * t**3 / 3
    q[2, 4] = q[4, 2] = qw * t**2 / 2
    q[4, 4] = qw * t
    q[3, 3] = 0.02**2 * t
    np.testing.assert_allclose(p1, jac @ p0 @ jac.T + q, rtol=0, atol=1e-7)


def test_small_turn_rate_series_is_continuous() -> None:
    """The Jacobian's series branch (|omega dt / 2| < 1e-3) meets the exact branch."""
    params = IMMParams(model_set="cv_ct")
    p0 = np.diag([1.0, 1.0, 0.1, 0.1, 0.01])
    x = np.array([0.0, 0.0, 0.4, 2.0, 0.0])
    below = _ct_predict(params, x + np.array([0, 0, 0, 0, 2 * 0.999e-3 / DT]), p0)[1]
    above = _ct_predict(params, x + np.array([0, 0, 0, 0, 2 * 1.001e-3 / DT]), p0)[1]
    np.testing.assert_allclose(below, above, rtol=0, atol=1e-5)


def test_cv_model_has_zero_turn_rate_uncorrelated() -> None:
    params = IMMParams(model_set="cv_ct", turn_rate_sigma=0.04)
    f = BatchedIMMCT(params)
    f.add_tracks(np.array([[0.0, 0.0, 0.5, 2.0]]), np.diag([4.0, 4.0, 0.1, 0.1])[None])
    f.x[0, 1, 4] = 0.2  # the CT model believes in a turn
    f.predict(1.0)
    assert f.x[0, 0, 4] == 0.0 and f.P[0, 0, 4, 4] == pytest.approx(0.04**2)
    assert np.all(f.P[0, 0, 4, :4] == 0.0) and np.all(f.P[0, 0, :4, 4] == 0.0)


@pytest.mark.parametrize("model_set", ["cv_ct", "cv_ct_manoeuvre"])
def test_noise_free_circle_gives_the_true_turn_rate(model_set: str) -> None:
    """Fixes on an exact circle (0.06 rad/s, 2 m/s) with a tiny assumed noise: omega_hat,
    heading and speed converge to the truth and the CT model takes the probability."""
    omega, v, th0 = 0.06, 2.0, 0.3
    times = np.arange(0.0, 120.0)
    start = np.array([[10.0, -5.0, th0, v]])
    pos = arc_positions(start, np.array([omega]), times)[0]
    tracker = IMMTracker(1e4, 0.05, IMMParams(model_set=model_set))
    assert isinstance(tracker.imm, BatchedIMMCT)
    tracker.reset(np.random.default_rng(0))
    for t, p in zip(times, pos, strict=True):
        tracker.update(float(t), [RadarContact(1, float(t), p, 0.05, 2.0)], np.zeros(2))
    (est,) = tracker.tracks()
    assert np.all(np.abs(tracker.imm.x[0, 1:, 4] - omega) < 1e-3)  # every CT model's own rate
    # omega_hat = sum_j mu_j omega_j: the CV model's probability (kept > 0 by the Markov matrix)
    # pulls it toward 0 by that share
    mu_cv = est.extras["mode_probabilities"][0]
    assert est.turn_rate == pytest.approx((1.0 - mu_cv) * omega, abs=1e-3)
    assert est.extras["speed"] == pytest.approx(v, abs=1e-2)
    heading = th0 + omega * times[-1]
    assert abs(math.remainder(est.extras["heading"] - heading, 2 * math.pi)) < 1e-2
    np.testing.assert_allclose(est.position, pos[-1], atol=0.1)
    assert est.extras["mode_probabilities"][0] < 0.1  # CV is not the model of a circle


def test_noise_free_line_gives_zero_turn_rate() -> None:
    times = np.arange(0.0, 80.0)
    pos = np.column_stack([1.5 * times, -0.5 * times])
    tracker = IMMTracker(1e4, 0.05, IMMParams.cv_ct())
    tracker.reset(np.random.default_rng(0))
    for t, p in zip(times, pos, strict=True):
        tracker.update(float(t), [RadarContact(1, float(t), p, 0.05, 2.0)], np.zeros(2))
    (est,) = tracker.tracks()
    assert abs(est.turn_rate) < 1e-3
    np.testing.assert_allclose(est.velocity, [1.5, -0.5], atol=1e-2)


def test_make_imm_picks_the_class_of_the_model_set() -> None:
    assert isinstance(make_imm(IMMParams()), BatchedIMM)
    assert isinstance(make_imm(IMMParams.cv_ct()), BatchedIMMCT)
    assert make_imm(IMMParams(model_set="cv_ct_manoeuvre")).n_models == 3
    assert IMMParams.cv_ct().num_models == 2 and np.all(IMMParams.cv_ct().omegas() == 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"model_set": "ct"}, "model_set must be one of"),
        ({"model_set": "cv_ct", "q_turn_rate": 0.0}, "q_turn_rate"),
        ({"model_set": "cv_ct", "turn_rate_sigma": -1.0}, "turn_rate_sigma"),
        ({"model_set": "cv_ct_manoeuvre", "manoeuvre_noise_factor": 1.0}, "manoeuvre_noise_factor must be > 1"),
        ({"model_set": "cv_ct", "markov": ((0.9, 0.1, 0.0),) * 3}, r"shape \(2, 2\) for 2 models"),
    ],
)
def test_bad_ct_parameters_are_named(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        IMMParams(**kwargs)  # type: ignore[arg-type]


def test_ct_filter_rejects_grid_params_and_bad_inputs() -> None:
    with pytest.raises(ValueError, match="needs model_set 'cv_ct'"):
        BatchedIMMCT(IMMParams())
    f = make_imm(IMMParams.cv_ct())
    with pytest.raises(ValueError, match=r"x0 must be \(N, 4\)"):
        f.add_tracks(np.zeros((1, 5)), np.zeros((1, 5, 5)))
    f.add_tracks(np.zeros((1, 4)), np.eye(4)[None])
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        f.predict(0.0)
    with pytest.raises(ValueError, match="finite"):
        f.update(np.array([[np.nan, 0.0]]))


def test_filterpy_backend_refuses_the_ct_sets() -> None:
    pytest.importorskip("filterpy")
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMM, FilterpyIMMTracker

    with pytest.raises(ValueError, match="supports only IMMParams.model_set='turn_grid'"):
        FilterpyIMMTracker(300.0, 2.0, IMMParams.cv_ct())
    with pytest.raises(ValueError, match="supports only"):
        FilterpyIMM(dataclasses.replace(IMMParams.cv_ct()), np.zeros(4), np.eye(4))


def test_start_inflation_scales_heading_and_speed_only() -> None:
    from marine_cas_env.tracking.initiation import least_squares_init

    times = np.arange(3.0)
    fixes = np.array([[0.0, 0.0], [1.2, 0.4], [2.1, 1.1]])
    x1, p1 = least_squares_init(times, fixes, 0.5)
    x2, p2 = least_squares_init(times, fixes, 0.5, 1.5)
    np.testing.assert_array_equal(x1, x2)
    d = np.array([1.0, 1.0, math.sqrt(1.5), math.sqrt(1.5)])
    np.testing.assert_allclose(p2, p1 * np.outer(d, d), rtol=1e-15, atol=0)
    assert np.all(np.linalg.eigvalsh(p2) > 0.0)
    with pytest.raises(ValueError, match="inflation must be a finite number >= 1"):
        least_squares_init(times, fixes, 0.5, 0.9)
    with pytest.raises(ValueError, match="init_inflation must be >= 1"):
        IMMParams(init_inflation=0.5)
