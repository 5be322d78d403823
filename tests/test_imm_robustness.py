"""IMM robustness: outliers, a target stopping dead, headings across +-pi, long runs, bad input."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import (
    BatchedIMM,
    IMMParams,
    fold_negative_speed,
    least_squares_init,
)
from marine_cas_env.tracking.imm_models import wrap_angles_fast
from tests.test_imm import init_batch, simulate_legs


def _tracked_batch(seed: int = 0, n: int = 3, steps: int = 30) -> tuple[BatchedIMM, np.ndarray, np.ndarray]:
    """A batch of ``n`` constant-turn tracks after ``steps`` fixes, with the truth of the next 20 s."""
    rng = np.random.default_rng(seed)
    params = IMMParams(measurement_sigma=2.0)
    times = np.arange(steps + 20, dtype=float)
    x0 = np.column_stack([rng.uniform(-50, 50, (n, 2)), rng.uniform(-3, 3, n), rng.uniform(1, 3, n)])
    pos, _, _ = simulate_legs(x0, [(1e9, 0.02)], times)
    fixes = pos + rng.normal(0.0, 2.0, pos.shape)
    imm = init_batch(params, times, fixes)
    for k in range(params.init_fixes, steps):
        imm.step(1.0, fixes[:, k])
    return imm, fixes[:, steps:], pos[:, steps:]


def _assert_same_filter(a: BatchedIMM, b: BatchedIMM) -> None:
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P) and np.array_equal(a.log_mu, b.log_mu)


# ----------------------------------------------------------------------------- outliers


def test_forty_sigma_outlier_is_gated_and_changes_nothing() -> None:
    """A 40-sigma fix on track 1 is rejected and leaves every track exactly as a missed detection would."""
    imm, fixes, truth = _tracked_batch()
    with_outlier = copy.deepcopy(imm)
    missed = copy.deepcopy(imm)
    z = fixes[:, 0].copy()
    z[1] = truth[1, 0] + 40.0 * 2.0 * np.array([0.6, -0.8])
    accepted = with_outlier.step(1.0, z)
    assert accepted.tolist() == [True, False, True]
    assert missed.step(1.0, fixes[:, 0], np.array([True, False, True])).tolist() == [True, False, True]
    _assert_same_filter(with_outlier, missed)
    for k in range(1, 20):  # and it stays so
        assert with_outlier.step(1.0, fixes[:, k]).all()
        missed.step(1.0, fixes[:, k])
        _assert_same_filter(with_outlier, missed)
    xc, _ = with_outlier.combined()
    assert np.all(np.hypot(*(xc[:, :2] - truth[:, 19]).T) < 6.0)


def test_outlier_on_the_only_track_returns_a_miss_without_nan() -> None:
    """All fixes gated: nothing is updated, mode probabilities become the predicted ones."""
    imm, fixes, truth = _tracked_batch(n=1)
    ref = copy.deepcopy(imm)
    ref.predict(1.0)
    assert not imm.step(1.0, truth[:, 0] + 80.0)[0]
    _assert_same_filter(imm, ref)
    assert np.all(np.isfinite(imm.x)) and np.all(np.isfinite(imm.P))


# ----------------------------------------------------------------------------- target at rest


def test_target_at_rest_speed_folds_and_converges_to_zero() -> None:
    """A stationary target: v >= 0 always (negative speeds folded), speed -> 0, nothing NaN."""
    rng = np.random.default_rng(4)
    n, sigma = 30, 2.0
    params = IMMParams(measurement_sigma=sigma)
    times = np.arange(300, dtype=float)
    centre = rng.uniform(-100, 100, (n, 2))
    fixes = centre[:, None, :] + rng.normal(0.0, sigma, (n, times.size, 2))
    imm = init_batch(params, times, fixes)
    for k in range(params.init_fixes, times.size):
        imm.step(1.0, fixes[:, k])
        assert np.all(imm.x[..., 3] >= 0.0)  # without the fold, updates drive some v below 0
        assert np.all(np.abs(imm.x[..., 2]) <= math.pi)
        assert np.all(np.isfinite(imm.x)) and np.all(np.isfinite(imm.P))
    xc, pc = imm.combined()
    assert np.median(xc[:, 3]) < 0.15 and np.max(xc[:, 3]) < 0.4
    assert np.sqrt(np.mean(np.sum((xc[:, :2] - centre) ** 2, axis=1))) < sigma
    assert np.all(np.linalg.eigvalsh(imm.P) > 0.0)


def test_target_stopping_dead_is_followed_by_the_tracker() -> None:
    """IMMTracker, defaults: 1.5 m/s for 40 s, then stopped; 60 s later the track sits on it.

    The stop is a speed step the process noise does not expect: the track may be lost (its
    fixes gated) and then deleted and re-initialised from fresh fixes, which is the designed
    recovery. At t = 100 s every target has a track within 3 sigma whose speed is below 0.3 m/s.
    """
    from marine_cas_env.core.contacts import RadarContact
    from marine_cas_env.tracking.imm import IMMTracker

    rng = np.random.default_rng(11)
    n, sigma = 20, 2.0
    times = np.arange(0.0, 101.0)
    heading = rng.uniform(-np.pi, np.pi, n)
    travelled = 1.5 * np.minimum(times, 40.0)
    pos = travelled[None, :, None] * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None, :]
    fixes = pos + rng.normal(0.0, sigma, pos.shape)
    tracker = IMMTracker(1000.0, sigma)
    for k, t in enumerate(times):
        tracker.update(t, [RadarContact(i, t, fixes[i, k], sigma, 5.0) for i in range(n)], np.zeros(2))
        for est in tracker.tracks():
            assert est.speed >= 0.0 and np.all(np.isfinite(est.position))
    tracks = {e.track_id: e for e in tracker.tracks()}
    assert sorted(tracks) == list(range(n))
    for i, est in tracks.items():
        assert np.linalg.norm(est.position - pos[i, -1]) < 3 * sigma
        assert est.speed < 0.3


# ----------------------------------------------------------------------------- headings across +-pi


def _rotated_pair(circular: bool) -> float:
    """Track the same noisy data at heading 0 and rotated by pi (heading +-pi); largest mismatch."""
    rng = np.random.default_rng(5)
    n, sigma = 10, 2.0
    params = IMMParams(measurement_sigma=sigma)
    times = np.arange(120, dtype=float)
    x0 = np.column_stack([np.zeros(n), rng.uniform(-1, 1, n), np.zeros(n), np.full(n, 2.0)])
    pos, _, _ = simulate_legs(x0, [(1e9, 0.0)], times)
    fixes = pos + rng.normal(0.0, sigma, pos.shape)
    a = init_batch(params, times, fixes, circular=circular)
    b = init_batch(params, times, -fixes, circular=circular)  # rotation by pi about the origin
    worst = 0.0
    for k in range(params.init_fixes, times.size):
        a.step(1.0, fixes[:, k])
        b.step(1.0, -fixes[:, k])
        xa, _ = a.combined()
        xb, _ = b.combined()
        worst = max(
            worst,
            float(np.max(np.abs(xa[:, :2] + xb[:, :2]))),
            float(np.max(np.abs(wrap_angle(xa[:, 2] + math.pi - xb[:, 2])))),
            float(np.max(np.abs(xa[:, 3] - xb[:, 3]))),
        )
    return worst


def test_heading_at_pi_is_tracked_like_heading_zero() -> None:
    """Rotating the data by pi rotates the estimate by pi: circular mixing does not see the cut.

    A target heading along -x has model headings jumping between +pi and -pi every step. The
    textbook (plain-number) mixing is shown to break there, so the check can fail.
    """
    assert _rotated_pair(circular=True) < 1e-6
    assert _rotated_pair(circular=False) > 0.1


def test_constant_turn_through_many_wraps() -> None:
    """0.05 rad/s for 400 s (over three turns): the heading stays accurate across every +-pi cut.

    Circular mixing: heading RMSE < 0.2 rad and no spike (max error < 1 rad), headings always
    wrapped; the textbook plain-number mixing spikes to about pi at the cut (so the check can
    fail). Six initial fixes keep initiation failures (a separate concern) out of this test.
    """
    for circular in (True, False):
        rng = np.random.default_rng(6)
        n, sigma = 20, 2.0
        params = IMMParams(measurement_sigma=sigma, init_fixes=6)
        times = np.arange(400, dtype=float)
        x0 = np.column_stack([rng.uniform(-50, 50, (n, 2)), rng.uniform(-np.pi, np.pi, n), np.full(n, 2.5)])
        pos, head, _ = simulate_legs(x0, [(1e9, 0.05)], times)
        fixes = pos + rng.normal(0.0, sigma, pos.shape)
        imm = init_batch(params, times, fixes, circular=circular)
        head_err, pos_err = [], []
        for k in range(params.init_fixes, times.size):
            imm.step(1.0, fixes[:, k])
            assert np.all(np.abs(imm.x[..., 2]) <= math.pi)
            if k >= 40:
                xc, _ = imm.combined()
                head_err.append(wrap_angle(xc[:, 2] - head[:, k]))
                pos_err.append(np.hypot(*(xc[:, :2] - pos[:, k]).T))
        worst = np.max(np.abs(head_err))
        if circular:
            assert np.sqrt(np.mean(np.square(head_err))) < 0.2
            assert worst < 1.0, worst
            assert np.sqrt(np.mean(np.square(pos_err))) < sigma
            assert abs(np.mean(imm.omega_hat) - 0.05) < 0.025
        else:
            assert worst > 2.0, worst


# ----------------------------------------------------------------------------- long runs


def test_hundred_thousand_steps_keep_covariances_symmetric_positive_definite() -> None:
    """10^5 filter steps, batched: 20 tracks x 5000 cycles (up to 25,000 s of simulated time).

    Variable dt (0.05 to 10 s), 30 % missed detections, 1 % outliers (500 m off),
    targets from at rest to 10 m/s, turning up to 0.2 rad/s. After every cycle each P is
    exactly symmetric; every 250 cycles all P are Cholesky-factorable and all states finite.
    """
    rng = np.random.default_rng(8)
    n, sigma = 20, 2.0
    params = IMMParams(measurement_sigma=sigma)
    speed = np.tile([0.0, 0.3, 1.5, 3.0, 6.0, 10.0, 1.0, 2.0, 0.05, 4.0], 2)
    omega = np.tile([0.0, 0.05, -0.03, 0.1, 0.0, -0.08, 0.2, 0.01, 0.0, -0.15], 2)
    state = np.column_stack([np.zeros((n, 2)), rng.uniform(-np.pi, np.pi, n), speed])
    imm = BatchedIMM(params)
    imm.add_tracks(state, np.tile(np.diag([sigma**2, sigma**2, 1.0, 1.0]), (n, 1, 1)))
    n_steps = 5000
    assert n * n_steps == 100_000
    dts = rng.uniform(0.05, 10.0, n_steps)
    noise = rng.normal(0.0, sigma, (n_steps, n, 2))
    miss = rng.random((n_steps, n)) < 0.3
    outlier = rng.random((n_steps, n)) < 0.01
    for k in range(n_steps):
        dt = float(dts[k])
        half = 0.5 * omega * dt
        chord = state[:, 3] * dt * np.sinc(half / np.pi)
        state[:, 0] += chord * np.cos(state[:, 2] + half)
        state[:, 1] += chord * np.sin(state[:, 2] + half)
        state[:, 2] = wrap_angle(state[:, 2] + omega * dt)
        z = state[:, :2] + noise[k] + outlier[k, :, None] * 500.0
        imm.step(dt, z, ~miss[k])
        assert np.array_equal(imm.P, imm.P.transpose(0, 1, 3, 2))
        if k % 250 == 0 or k == n_steps - 1:
            np.linalg.cholesky(imm.P)  # raises LinAlgError if any P is not positive definite
            assert np.all(np.isfinite(imm.x)) and np.all(np.isfinite(imm.log_mu))
    xc, _ = imm.combined()
    assert np.median(np.hypot(*(xc[:, :2] - state[:, :2]).T)) < 3 * sigma
    assert np.all(imm.x[..., 3] >= 0.0)


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("dt", [0.0, -1.0, math.nan, math.inf, np.array([1.0, 0.0]), np.array([1.0, np.nan])])
def test_non_positive_or_non_finite_dt_is_rejected(dt: object) -> None:
    imm, _, _ = _tracked_batch(n=2, steps=5)
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        imm.predict(dt)  # type: ignore[arg-type]


def test_dt_shape_and_per_track_dt() -> None:
    imm, fixes, _ = _tracked_batch(n=2, steps=5)
    with pytest.raises(ValueError, match="shape"):
        imm.predict(np.ones(3))
    twin = copy.deepcopy(imm)
    imm.predict(np.array([1.0, 1.0]))
    twin.predict(1.0)
    np.testing.assert_allclose(imm.x, twin.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(imm.P, twin.P, rtol=0, atol=1e-12)


def test_nan_fixes_are_rejected_only_where_used() -> None:
    imm, fixes, _ = _tracked_batch(n=2, steps=5)
    imm.predict(1.0)
    z = fixes[:, 0].copy()
    z[1, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        imm.update(z)
    with pytest.raises(ValueError, match="finite"):
        imm.update(np.array([[np.inf, 0.0], [0.0, 0.0]]), np.array([True, False]))
    assert imm.update(z, np.array([True, False])).tolist() == [True, False]  # NaN row ignored
    with pytest.raises(ValueError, match="shape"):
        imm.update(z[:1])
    with pytest.raises(ValueError, match="shape"):
        imm.update(z, np.array([True]))


def test_tracker_rejects_repeated_timestamps_and_bad_fixes() -> None:
    from marine_cas_env.core.contacts import RadarContact
    from marine_cas_env.tracking.imm import IMMTracker
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMMTracker

    for tracker in (IMMTracker(300.0, 2.0), FilterpyIMMTracker(300.0, 2.0)):
        tracker.update(0.0, [RadarContact(1, 0.0, np.array([1.0, 2.0]), 2.0, 5.0)], np.zeros(2))
        with pytest.raises(ValueError, match="repeated or decreasing timestamp"):
            tracker.update(0.0, [], np.zeros(2))
        with pytest.raises(ValueError, match="repeated or decreasing timestamp"):
            tracker.update(-1.0, [], np.zeros(2))
        with pytest.raises(ValueError, match="finite"):
            tracker.update(1.0, [RadarContact(1, 1.0, np.array([np.nan, 2.0]), 2.0, 5.0)], np.zeros(2))
        with pytest.raises(ValueError, match="two contacts with id"):
            c = RadarContact(1, 1.0, np.array([1.0, 2.0]), 2.0, 5.0)
            tracker.update(1.0, [c, c], np.zeros(2))
        with pytest.raises(ValueError, match="own_position"):
            tracker.update(1.0, [], np.array([np.inf, 0.0]))
        with pytest.raises(ValueError, match="time must be finite"):
            tracker.update(math.nan, [], np.zeros(2))


def test_filterpy_reference_rejects_bad_dt_and_nan() -> None:
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMM

    ref = FilterpyIMM(IMMParams(), np.array([0.0, 0.0, 0.0, 1.0]), np.eye(4))
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        ref.predict(0.0)
    ref.predict(1.0)
    with pytest.raises(ValueError, match="finite"):
        ref.update(np.array([np.nan, 0.0]))


def test_add_tracks_validates_and_folds() -> None:
    imm = BatchedIMM(IMMParams(n_models=3))
    imm.step(1.0, np.zeros((0, 2)))  # no tracks: nothing to do
    assert imm.combined()[0].shape == (0, 4) and imm.predict_trajectory(5.0, 1.0).shape == (0, 5, 2)
    with pytest.raises(ValueError, match="x0 must be"):
        imm.add_tracks(np.zeros(4), np.eye(4))
    with pytest.raises(ValueError, match="finite"):
        imm.add_tracks(np.array([[np.nan, 0, 0, 1.0]]), np.eye(4)[None])
    with pytest.raises(ValueError, match="mu0"):
        imm.add_tracks(np.zeros((1, 4)), np.eye(4)[None], mu0=[0.5, 0.5, 0.5])
    idx = imm.add_tracks(np.array([[0.0, 0.0, 0.5, -2.0]]), np.eye(4)[None])
    assert idx.tolist() == [0]
    np.testing.assert_allclose(imm.x[0, :, 3], 2.0)
    np.testing.assert_allclose(imm.x[0, :, 2], 0.5 - math.pi)
    imm.add_tracks(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)))
    imm.remove_tracks(np.array([True, False, False]))
    assert imm.n_tracks == 2 and np.all(imm.x[..., 3] == 0.0)
    imm.remove_tracks([0])
    assert imm.n_tracks == 1


# ----------------------------------------------------------------------------- building blocks


def test_fold_negative_speed_is_the_same_motion() -> None:
    """(theta, -v) -> (theta + pi, v) with P -> J P J, J = diag(1, 1, 1, -1): eigenvalues kept."""
    rng = np.random.default_rng(9)
    a = rng.normal(size=(3, 4, 4))
    p = a @ a.transpose(0, 2, 1) + np.eye(4)
    x = np.array([[1.0, 2.0, 3.0, -1.5], [0.0, 0.0, -0.2, 2.0], [5.0, 5.0, math.pi, -0.1]])
    x_new, p_new = x.copy(), p.copy()
    fold_negative_speed(x_new, p_new)
    v_old = x[:, 3, None] * np.column_stack([np.cos(x[:, 2]), np.sin(x[:, 2])])
    v_new = x_new[:, 3, None] * np.column_stack([np.cos(x_new[:, 2]), np.sin(x_new[:, 2])])
    np.testing.assert_allclose(v_new, v_old, atol=1e-12)
    assert np.all(x_new[:, 3] >= 0.0) and np.all(np.abs(x_new[:, 2]) <= math.pi)
    np.testing.assert_allclose(np.linalg.eigvalsh(p_new), np.linalg.eigvalsh(p), rtol=1e-12)
    np.testing.assert_array_equal(p_new[1], p[1])
    assert p_new[0, 0, 3] == -p[0, 0, 3] and p_new[0, 3, 3] == p[0, 3, 3]


def test_fast_wrap_follows_the_wrap_angle_convention() -> None:
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 7.0, -7.0, 1e-17, 100.0, -0.5])
    fast = wrap_angles_fast(a)
    np.testing.assert_allclose(fast, wrap_angle(a), rtol=0, atol=1e-13)
    assert fast[1] == math.pi and fast[2] == math.pi  # (-pi, pi]
    assert np.all((fast > -math.pi) & (fast <= math.pi))


def test_least_squares_init_exact_and_honest() -> None:
    """Exact fixes give the exact state as the noise vanishes; with noise the claimed covariance
    matches the Monte Carlo scatter; a target at rest has a uniform heading."""
    times = np.array([0.0, 1.0, 2.5])
    truth = np.array([3.0, -4.0, 0.7, 6.0])  # at the last fix time
    tau = times - times[-1]
    line = truth[:2] + tau[:, None] * truth[3] * np.array([math.cos(truth[2]), math.sin(truth[2])])
    x0, p0 = least_squares_init(times, line, 1e-3)
    np.testing.assert_allclose(x0, truth, atol=1e-6)
    a = np.column_stack([np.ones(3), tau])
    n_inv = np.linalg.inv(a.T @ a)
    # well resolved (6 m/s against 0.2 m/s of velocity noise): the Gaussian limit
    x0, p0 = least_squares_init(times, line, 0.5)
    assert p0[0, 0] == pytest.approx(0.25 * n_inv[0, 0], rel=1e-3)
    assert p0[3, 3] == pytest.approx(0.25 * n_inv[1, 1], rel=1e-2)
    assert p0[2, 2] == pytest.approx(0.25 * n_inv[1, 1] / 36.0, rel=2e-2)
    assert np.all(np.linalg.eigvalsh(p0) > 0.0)
    rng = np.random.default_rng(10)
    draws = np.array(
        [least_squares_init(times, line + rng.normal(0.0, 0.5, line.shape), 0.5)[0] for _ in range(4000)]
    )
    draws[:, 2] = wrap_angle(draws[:, 2] - truth[2])
    emp = np.cov(draws.T)
    np.testing.assert_allclose(np.diag(emp), np.diag(p0), rtol=0.1)
    # a target at rest: heading uniform (variance pi^2 / 3), speed half-normal E[v] = s sqrt(2 / pi)
    x_rest, p_rest = least_squares_init(times, np.zeros((3, 2)), 0.5)
    s = 0.5 * math.sqrt(n_inv[1, 1])
    assert x_rest[3] == pytest.approx(s * math.sqrt(2.0 / math.pi), rel=1e-6)
    assert p_rest[3, 3] == pytest.approx(s * s * (1.0 - 2.0 / math.pi), rel=1e-6)
    assert p_rest[2, 2] == pytest.approx(math.pi**2 / 3, rel=1e-6)
    assert np.all(np.linalg.eigvalsh(p_rest) > 0.0)
    with pytest.raises(ValueError, match="increasing"):
        least_squares_init([0.0, 0.0, 1.0], np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError, match="n >= 2"):
        least_squares_init([0.0], np.zeros((1, 2)), 1.0)
    with pytest.raises(ValueError, match="sigma"):
        least_squares_init([0.0, 1.0], np.zeros((2, 2)), 0.0)


@pytest.mark.parametrize("model_set", ["turn_grid", "cv_ct", "vs_grid"])
def test_integer_measurement_sigma_gates_like_a_float(model_set: str) -> None:
    """An integer ``measurement_sigma`` (valid input) once broke the gating of a batch in which
    some fixes were rejected: ``R`` was kept as an int and indexed as an array."""
    from marine_cas_env.tracking.imm_ct import make_imm

    results = []
    for sigma in (2, 2.0):
        imm = make_imm(IMMParams(measurement_sigma=sigma, model_set=model_set))
        x0 = np.array([[0.0, 0.0, 0.0, 1.0], [10.0, 0.0, 0.0, 1.0]])
        imm.add_tracks(x0, np.stack([np.diag([1.0, 1.0, 0.01, 0.01])] * 2))
        imm.predict(1.0)
        accepted = imm.update(np.array([[1.0, 0.0], [500.0, 0.0]]))  # the second fix is gated
        results.append((accepted, imm.x.copy(), imm.P.copy()))
    assert results[0][0].tolist() == [True, False]
    for a, b in zip(results[0], results[1], strict=True):
        assert np.array_equal(a, b)
