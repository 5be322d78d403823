"""IMM of EKFs: cross-check against filterpy, Monte Carlo consistency, manoeuvre following, outputs.

The helpers at the top (truth simulation by exact arcs) are shared by the other
``tests/test_imm_*.py`` files.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import BatchedIMM, IMMParams, arc_positions, least_squares_init

# ----------------------------------------------------------------------------- truth helpers


def simulate_legs(
    x0: np.ndarray, legs: list[tuple[float, float]], times: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact model (1) truth at ``times`` for targets starting at ``x0`` (N, 4) at t = 0.

    ``legs`` are ``(duration, omega)`` pieces of constant speed and turn rate (the last one
    extends to the end). Returns positions (N, K, 2), headings (N, K) (wrapped) and the true
    turn rate (K,).
    """
    n, k = x0.shape[0], times.size
    pos = np.empty((n, k, 2))
    head = np.empty((n, k))
    omega = np.empty(k)
    starts = np.cumsum([0.0] + [d for d, _ in legs[:-1]])
    state = x0.copy()
    t_prev = 0.0
    leg = 0
    for i, t in enumerate(times):
        while leg + 1 < len(legs) and t >= starts[leg + 1]:
            # advance to the start of the next leg
            dt = starts[leg + 1] - t_prev
            w = legs[leg][1]
            state[:, :2] = arc_positions(state, np.full(n, w), np.array([dt]))[:, 0]
            state[:, 2] += w * dt
            t_prev = starts[leg + 1]
            leg += 1
        dt = t - t_prev
        w = legs[leg][1]
        pos[:, i] = arc_positions(state, np.full(n, w), np.array([dt]))[:, 0] if dt > 0 else state[:, :2]
        head[:, i] = wrap_angle(state[:, 2] + w * dt)
        omega[i] = w
    return pos, head, omega


def init_batch(params: IMMParams, times: np.ndarray, fixes: np.ndarray, circular: bool = True) -> BatchedIMM:
    """A BatchedIMM with one track per row of ``fixes`` (N, K, 2), started from the first fixes."""
    n0 = params.init_fixes
    sigma = params.measurement_sigma
    init = [least_squares_init(times[:n0], fixes[r, :n0], sigma) for r in range(fixes.shape[0])]
    imm = BatchedIMM(params, circular=circular)
    imm.add_tracks(np.array([x for x, _ in init]), np.array([p for _, p in init]))
    return imm


def mixture_nis(imm: BatchedIMM, z: np.ndarray) -> np.ndarray:
    """IMM normalised innovation squared of fixes ``z`` (T, 2), between predict and update."""
    zh, s = imm.predicted_measurement()
    nu = z - zh
    return np.einsum("ta,tab,tb->t", nu, np.linalg.inv(s), nu)


# ----------------------------------------------------------------------------- cross-check


def _crosscheck_sequence(seed: int) -> tuple[IMMParams, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A sequence without outliers or heading wrap: variable dt, missed detections, a turn."""
    rng = np.random.default_rng(seed)
    dts = rng.choice([0.5, 1.0, 1.0, 2.0], size=80)
    times = np.concatenate([[0.0], np.cumsum(dts)])
    x0 = np.array([[10.0, -20.0, 0.4, 2.0]])
    pos, head, _ = simulate_legs(x0, [(40.0, 0.0), (40.0, 0.03), (1e9, -0.02)], times)
    fixes = pos[0] + rng.normal(0.0, 1.5, pos[0].shape)
    miss = rng.random(times.size) < 0.15
    params = IMMParams(n_models=7, measurement_sigma=1.5)
    return params, times, fixes, miss, head[0]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_textbook_batched_imm_matches_filterpy_step_by_step(seed: int) -> None:
    """``BatchedIMM(circular=False)`` is filterpy's algorithm: same states, covariances, mu to 1e-9.

    Plain-number mixing (filterpy) and circular mixing differ at third order in the heading
    spread, so the comparison uses the textbook mode of the numpy core, on a sequence where
    neither a heading wrap nor a speed fold happens (checked), with missed detections and a
    variable time step.
    """
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMM

    params, times, fixes, miss, _ = _crosscheck_sequence(seed)
    x0 = np.array([fixes[0, 0], fixes[0, 1], 0.4, 2.0])
    p0 = np.diag([1.5**2, 1.5**2, 0.05, 0.1])
    ours = BatchedIMM(params, circular=False)
    ours.add_tracks(x0[None], p0[None])
    ref = FilterpyIMM(params, x0, p0)
    for k in range(1, times.size):
        dt = float(times[k] - times[k - 1])
        ours.predict(dt)
        ref.predict(dt)
        np.testing.assert_allclose(ours.x[0], ref.model_states, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.P[0], ref.model_covariances, rtol=0, atol=1e-9)
        acc = ours.update(fixes[k][None], np.array([not miss[k]]))
        acc_ref = ref.update(None if miss[k] else fixes[k])
        assert bool(acc[0]) == acc_ref == (not miss[k])
        np.testing.assert_allclose(ours.x[0], ref.model_states, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.P[0], ref.model_covariances, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.mode_probabilities[0], ref.mode_probabilities, rtol=0, atol=1e-9)
        xc, pc = ours.combined()
        xr, pr = ref.combined()
        np.testing.assert_allclose(xc[0], xr, rtol=0, atol=1e-9)
        np.testing.assert_allclose(pc[0], pr, rtol=0, atol=1e-9)
        assert ours.omega_hat[0] == pytest.approx(ref.omega_hat, abs=1e-12)
        # the premise of the comparison: no fold, no wrap
        assert np.all(ours.x[0, :, 3] > 0.0) and np.all(np.abs(ours.x[0, :, 2]) < 3.0)


def test_circular_mixing_is_close_to_textbook_away_from_wrap() -> None:
    """Away from +-pi circular and plain-number mixing give nearly, not exactly, the same estimate.

    (Which is why the 1e-9 cross-check above runs the numpy core in its textbook mode.)
    """
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMM

    params, times, fixes, miss, _ = _crosscheck_sequence(0)
    x0 = np.array([fixes[0, 0], fixes[0, 1], 0.4, 2.0])
    p0 = np.diag([1.5**2, 1.5**2, 0.05, 0.1])
    ours = BatchedIMM(params)
    ours.add_tracks(x0[None], p0[None])
    ref = FilterpyIMM(params, x0, p0)
    worst = np.zeros(4)
    for k in range(1, times.size):
        dt = float(times[k] - times[k - 1])
        ours.step(dt, fixes[k][None], np.array([not miss[k]]))
        ref.step(dt, None if miss[k] else fixes[k])
        xc, _ = ours.combined()
        xr, _ = ref.combined()
        mu_diff = np.max(np.abs(ours.mode_probabilities[0] - ref.mode_probabilities))
        diff = [np.max(np.abs(xc[0, :2] - xr[:2])), abs(xc[0, 2] - xr[2]), abs(xc[0, 3] - xr[3]), mu_diff]
        worst = np.maximum(worst, diff)
    assert np.all(worst < [0.02, 0.015, 1e-3, 0.01]), worst
    assert worst[0] > 1e-6


def test_tracker_backends_agree() -> None:
    """IMMTracker (textbook mixing) and FilterpyIMMTracker give the same tracks to 1e-9."""
    from marine_cas_env.core.contacts import RadarContact
    from marine_cas_env.tracking.imm import IMMTracker
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMMTracker

    rng = np.random.default_rng(7)
    times = np.arange(0.0, 60.0, 1.0)
    x0 = np.array([[0.0, 0.0, 0.3, 4.0], [50.0, 80.0, -1.2, 3.0]])
    pos, _, _ = simulate_legs(x0, [(20.0, 0.0), (1e9, 0.04)], times)
    fixes = pos + rng.normal(0.0, 0.3, pos.shape)
    ours = IMMTracker(500.0, 0.3, IMMParams(n_models=5), circular_mixing=False)
    ref = FilterpyIMMTracker(500.0, 0.3, IMMParams(n_models=5))
    own = np.zeros(2)
    for k, t in enumerate(times):
        contacts = [RadarContact(i, float(t), fixes[i, k], 0.3, 5.0) for i in range(2) if (k + i) % 9 != 4]
        ours.update(float(t), contacts, own)
        ref.update(float(t), contacts, own)
        a, b = ours.tracks(), ref.tracks()
        assert [e.track_id for e in a] == [e.track_id for e in b]
        for ea, eb in zip(a, b, strict=True):
            np.testing.assert_allclose(ea.position, eb.position, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ea.velocity, eb.velocity, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ea.position_cov, eb.position_cov, rtol=0, atol=1e-9)
            np.testing.assert_allclose(ea.extras["state_cov"], eb.extras["state_cov"], rtol=0, atol=1e-9)
            np.testing.assert_allclose(
                ea.extras["mode_probabilities"], eb.extras["mode_probabilities"], rtol=0, atol=1e-9
            )
            assert ea.turn_rate == pytest.approx(eb.turn_rate, abs=1e-12)
            assert ea.last_seen == eb.last_seen
    assert len(ours.tracks()) == 2
    assert np.all(ours.imm.x[..., 3] > 0.0)


# ----------------------------------------------------------------------------- Monte Carlo

#: Truth of the Monte Carlo case of docs/design.md §4.1.
OMEGA_TRUE, V_TRUE, SIGMA = 0.0312, 1.5723, 3.0
#: Tuned parameters of the consistency test: 21 models (docs/design.md §4.1), a high stay probability
#: (reduces the bias of omega_hat toward the grid centre), a slowly drifting speed.
TUNED = IMMParams(n_models=21, stay_probability=0.99, q_heading=0.01, q_speed=0.005, measurement_sigma=SIGMA)


def _constant_turn_monte_carlo(params: IMMParams, n_runs: int = 50, n_steps: int = 101, seed: int = 2024):
    """50 seeded runs of the constant-turn target as 50 tracks of one BatchedIMM."""
    rng = np.random.default_rng(seed)
    times = np.arange(n_steps, dtype=float)
    x0 = np.column_stack(
        [rng.uniform(-100, 100, n_runs), rng.uniform(-100, 100, n_runs), rng.uniform(-np.pi, np.pi, n_runs)]
    )
    x0 = np.column_stack([x0, np.full(n_runs, V_TRUE)])
    pos, _, _ = simulate_legs(x0, [(1e9, OMEGA_TRUE)], times)
    fixes = pos + rng.normal(0.0, SIGMA, pos.shape)
    imm = init_batch(params, times, fixes)
    nis = np.full((n_runs, n_steps), np.nan)
    speed_rmse = np.full(n_steps, np.nan)
    omega_rmse = np.full(n_steps, np.nan)
    gated = 0
    for k in range(params.init_fixes, n_steps):
        imm.predict(1.0)
        nis[:, k] = mixture_nis(imm, fixes[:, k])
        gated += int(np.sum(~imm.update(fixes[:, k])))
        xc, _ = imm.combined()
        speed_rmse[k] = np.sqrt(np.mean((xc[:, 3] - V_TRUE) ** 2))
        omega_rmse[k] = np.sqrt(np.mean((imm.omega_hat - OMEGA_TRUE) ** 2))
    # a consistent filter gates about 0.1 % of good fixes (99.9 % gate)
    assert gated <= 0.005 * n_runs * (n_steps - params.init_fixes), gated
    return nis, speed_rmse, omega_rmse


def _nis_bands(nis: np.ndarray) -> tuple[float, tuple[float, float], float]:
    """Average NIS after a 10 s burn-in, its 95 % band, and the share of steps in the per-step band.

    The average over N runs and K steps has the band ``chi2(2 N K) / (N K)``; the per-step
    average over the N runs has the band ``chi2(2 N) / N``.
    """
    late = nis[:, 10:]
    n_runs = nis.shape[0]
    lo, hi = chi2.ppf([0.025, 0.975], 2 * late.size) / late.size
    lo1, hi1 = chi2.ppf([0.025, 0.975], 2 * n_runs) / n_runs
    per_step = late.mean(axis=0)
    return float(late.mean()), (float(lo), float(hi)), float(np.mean((per_step >= lo1) & (per_step <= hi1)))


def test_constant_turn_monte_carlo_is_consistent() -> None:
    """The docs/design.md §4.1 case, 50 runs, tuned parameters (21 models, stay 0.99, q_theta 0.01, q_v 0.005).

    Average NIS inside its 95 % chi-square band (and the per-step 50-run average inside its
    band for at least 90 % of the steps, 95 % expected); speed RMSE <= 0.1 m/s after 30 s and
    <= 0.05 m/s after 60 s; turn-rate RMSE <= 0.015 rad/s after 60 s (and up to 100 s).
    """
    nis, speed_rmse, omega_rmse = _constant_turn_monte_carlo(TUNED)
    mean, (lo, hi), share = _nis_bands(nis)
    assert lo <= mean <= hi, (mean, lo, hi)
    assert share >= 0.9, share
    assert speed_rmse[30] <= 0.1, speed_rmse[30]
    assert np.nanmax(speed_rmse[60:]) <= 0.05, speed_rmse[60]
    assert omega_rmse[60] <= 0.015, omega_rmse[60]
    assert np.nanmax(omega_rmse[60:]) <= 0.015
    assert np.all(np.isfinite(nis[:, TUNED.init_fixes :]))


def test_constant_turn_monte_carlo_with_defaults() -> None:
    """Defaults (7 models, stay 0.97, q_theta 0.01, q_v 0.015) meet the speed targets.

    Their NIS is slightly conservative (the mixing of 7 models with stay 0.97 widens the
    predicted spread): the average lies within 10 % below 2 (1.89 measured since the honest
    initiation, 1.90-1.95 with the former overconfident one) and not above the band, and the
    per-step averages are in their band for at least 90 % of the steps. Their turn-rate RMSE
    at 60 s is biased toward the grid centre (docs/design.md §4.1) and only asserted <= 0.02 rad/s.
    """
    params = IMMParams(measurement_sigma=SIGMA)
    nis, speed_rmse, omega_rmse = _constant_turn_monte_carlo(params)
    mean, (_, hi), share = _nis_bands(nis)
    assert 0.9 * 2.0 <= mean <= hi, mean
    assert share >= 0.9, share
    assert speed_rmse[30] <= 0.1, speed_rmse[30]
    assert np.nanmax(speed_rmse[60:]) <= 0.05, speed_rmse[60]
    assert omega_rmse[60] <= 0.02, omega_rmse[60]


def test_dominant_mode_follows_a_manoeuvre() -> None:
    """Straight 60 s, turn at 0.06 rad/s for 60 s, straight 60 s (defaults: 7 models, 0.97).

    Stated delay: 20 s after each change of the true turn rate, the dominant mode (largest
    mu_j) is within one grid step (1/30 rad/s) of the truth in at least 95 % of the samples
    (50 runs), and its median delay to lock is at most 20 s.
    """
    params = IMMParams(measurement_sigma=SIGMA)
    rng = np.random.default_rng(3)
    n_runs, w = 50, 0.06
    times = np.arange(181, dtype=float)
    x0 = np.column_stack([np.zeros(n_runs), np.zeros(n_runs), rng.uniform(-np.pi, np.pi, n_runs)])
    x0 = np.column_stack([x0, np.full(n_runs, 1.5)])
    pos, _, omega_true = simulate_legs(x0, [(60.0, 0.0), (60.0, w), (60.0, 0.0)], times)
    fixes = pos + rng.normal(0.0, SIGMA, pos.shape)
    imm = init_batch(params, times, fixes)
    dominant = np.zeros((n_runs, times.size))
    for k in range(params.init_fixes, times.size):
        imm.step(1.0, fixes[:, k])
        dominant[:, k] = imm.omega[np.argmax(imm.log_mu, axis=1)]
    step = imm.omega[1] - imm.omega[0]
    delay = 20
    for start, end in [(60, 120), (120, 181)]:
        ok = np.abs(dominant[:, start:end] - omega_true[start:end]) <= step + 1e-9
        assert ok[:, delay:].mean() >= 0.95, (start, ok[:, delay:].mean())
        lock = np.array([0 if ok[r].all() else np.flatnonzero(~ok[r])[-1] + 1 for r in range(n_runs)])
        assert np.median(lock) <= delay
    # and on the first straight leg, after the transient of the initialisation
    assert (np.abs(dominant[:, 30:60]) <= step + 1e-9).mean() >= 0.95


# ----------------------------------------------------------------------------- outputs


def test_predict_trajectory_is_exact_arc() -> None:
    """Model (1) with constant v and omega_hat: positions on the exact circle, and on a line at 0."""
    params = IMMParams(
        omega_grid=(-0.1, 0.0, 0.1), markov=((0.98, 0.01, 0.01), (0.01, 0.98, 0.01), (0.0, 0.02, 0.98))
    )
    imm = BatchedIMM(params)
    imm.add_tracks(np.array([[1.0, 2.0, 0.5, 2.0], [0.0, 0.0, -3.0, 1.0]]), np.tile(np.eye(4), (2, 1, 1)))
    imm.log_mu[0] = np.log([1e-300, 1e-300, 1.0])  # track 0 turns at 0.1 rad/s
    imm.log_mu[1] = np.log([0.25, 0.5, 0.25])  # track 1: omega_hat = 0
    traj = imm.predict_trajectory(30.0, 0.5)
    assert traj.shape == (2, 60, 2)
    omega = imm.omega_hat
    assert omega[0] == pytest.approx(0.1, abs=1e-12) and omega[1] == pytest.approx(0.0, abs=1e-15)
    # track 0: centre of the circle at p + (v / omega) [-sin theta, cos theta]
    xc, _ = imm.combined()
    r = xc[0, 3] / omega[0]
    centre = xc[0, :2] + r * np.array([-math.sin(xc[0, 2]), math.cos(xc[0, 2])])
    np.testing.assert_allclose(np.linalg.norm(traj[0] - centre, axis=1), abs(r), rtol=1e-12)
    t = 0.5 * np.arange(1, 61)
    ang = xc[0, 2] + omega[0] * t
    np.testing.assert_allclose(traj[0, :, 0], centre[0] + r * np.sin(ang), atol=1e-9)
    # track 1: a straight line at speed v
    step = traj[1, 1:] - traj[1, :-1]
    np.testing.assert_allclose(np.linalg.norm(step, axis=1), 0.5 * xc[1, 3], rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(step[:, 1], step[:, 0]), xc[1, 2], atol=1e-12)
    with pytest.raises(ValueError, match="horizon"):
        imm.predict_trajectory(0.0, 1.0)
    with pytest.raises(ValueError, match="dt"):
        imm.predict_trajectory(10.0, -1.0)
    with pytest.raises(ValueError, match="exceed"):
        imm.predict_trajectory(1.0, 2.0)


def test_omega_hat_and_mode_probabilities() -> None:
    """omega_hat = sum mu_j omega_j; mu sums to 1; the grid is linspace(-w_max, w_max, M) with 0."""
    imm = BatchedIMM(IMMParams(n_models=5, w_max=0.2))
    np.testing.assert_allclose(imm.omega, [-0.2, -0.1, 0.0, 0.1, 0.2])
    assert imm.omega[2] == 0.0
    imm.add_tracks(np.array([[0.0, 0.0, 0.0, 1.0]]), np.eye(4)[None], mu0=[0.1, 0.1, 0.2, 0.2, 0.4])
    assert imm.omega_hat[0] == pytest.approx(0.1 * -0.2 + 0.1 * -0.1 + 0.2 * 0.1 + 0.4 * 0.2)
    for _ in range(5):
        imm.step(1.0, np.array([[1.0, 0.1]]))
        assert imm.mode_probabilities.sum() == pytest.approx(1.0, abs=1e-12)


def test_combined_heading_is_a_circular_mean() -> None:
    """Two equally likely models at pi - 0.1 and -pi + 0.1 combine to pi, not to 0."""
    imm = BatchedIMM(IMMParams(omega_grid=(-0.1, 0.0, 0.1)))
    imm.add_tracks(np.array([[0.0, 0.0, 0.0, 1.0]]), np.eye(4)[None], mu0=[0.5, 0.0, 0.5])
    imm.x[0, 0, 2] = math.pi - 0.1
    imm.x[0, 2, 2] = -math.pi + 0.1
    xc, pc = imm.combined()
    assert abs(wrap_angle(xc[0, 2] - math.pi)) < 1e-12
    # spread term of the heading: 0.1^2 plus the model variance 1, not (pi - 0.1)^2
    assert pc[0, 2, 2] == pytest.approx(1.0 + 0.01, rel=1e-9)


def test_mode_probabilities_survive_a_huge_innovation_without_gate() -> None:
    """Log domain: a fix 10^4 sigma off (gate disabled) gives finite mu, no NaN, no lost model."""
    imm = BatchedIMM(IMMParams(n_models=5, gate_threshold=math.inf))
    imm.add_tracks(np.array([[0.0, 0.0, 0.0, 1.0]]), np.diag([1.0, 1.0, 0.01, 0.01])[None])
    assert imm.step(1.0, np.array([[2e4, 0.0]]))[0]
    assert np.all(np.isfinite(imm.log_mu)) and np.all(np.isfinite(imm.x)) and np.all(np.isfinite(imm.P))
    assert np.all(imm.mode_probabilities > 0.0)
    assert imm.mode_probabilities.sum() == pytest.approx(1.0)
