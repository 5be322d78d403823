"""IMM trackers (numpy and filterpy backends): initiation, deletion, outputs, parameters."""

from __future__ import annotations

import dataclasses
import math
import pickle
import sys

import numpy as np
import pytest

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import Tracker, TrackEstimate
from marine_cas_env.tracking.imm import IMMParams, IMMTracker
from marine_cas_env.tracking.imm_filterpy import FilterpyIMMTracker
from marine_cas_env.tracking.initiation import least_squares_init

BACKENDS = [IMMTracker, FilterpyIMMTracker]


def _contact(cid: int, t: float, pos: tuple[float, float], radius: float = 4.0) -> RadarContact:
    return RadarContact(cid, t, np.array(pos, dtype=float), 1.0, radius)


def _straight(cid: int, t: float, v: float = 2.0, y0: float = 0.0) -> RadarContact:
    """A target on y = y0 moving east at v."""
    return _contact(cid, t, (v * t, y0))


@pytest.mark.parametrize("cls", BACKENDS)
def test_tracker_protocol_and_initiation_after_init_fixes(cls: type) -> None:
    tracker = cls(500.0, 1.0)
    assert isinstance(tracker, Tracker)
    tracker.reset(np.random.default_rng(0))
    own = np.zeros(2)
    tracker.update(0.0, [_straight(7, 0.0), _straight(3, 0.0, y0=50.0)], own)
    assert tracker.tracks() == []
    tracker.update(1.0, [_straight(7, 1.0), _straight(3, 1.0, y0=50.0)], own)
    assert tracker.tracks() == []
    tracker.update(2.0, [_straight(7, 2.0), _straight(3, 2.0, y0=50.0)], own)
    tracks = tracker.tracks()
    assert [e.track_id for e in tracks] == [3, 7]  # ordered by id
    est = tracks[1]
    assert isinstance(est, TrackEstimate)
    assert est.time == 2.0 and est.last_seen == 2.0 and est.radius == 4.0
    # The track starts from the least-squares initiation of its three fixes (the posterior
    # mean: on the fitted line, heading exact, speed a little below the fitted 2 m/s).
    x0, _ = least_squares_init([0.0, 1.0, 2.0], [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]], 1.0)
    np.testing.assert_allclose(est.position, x0[:2], atol=1e-9)
    assert est.position[1] == pytest.approx(0.0, abs=1e-9) and abs(est.position[0] - 4.0) < 0.5
    np.testing.assert_allclose(est.velocity, [x0[3], 0.0], atol=1e-9)
    assert 1.5 < est.speed < 2.0 and est.course == pytest.approx(0.0, abs=1e-9)
    m = IMMParams().num_models
    assert est.extras["mode_probabilities"].shape == (m,)
    assert est.extras["mode_probabilities"].sum() == pytest.approx(1.0)
    np.testing.assert_allclose(est.extras["omega_grid"], IMMParams().omegas())
    assert est.extras["speed"] == pytest.approx(x0[3]) and est.extras["heading"] == pytest.approx(0.0, abs=1e-9)
    assert est.extras["state_cov"].shape == (4, 4)
    np.testing.assert_array_equal(est.position_cov, est.extras["state_cov"][:2, :2])
    assert est.turn_rate == pytest.approx(float(est.extras["mode_probabilities"] @ IMMParams().omegas()))
    for k in range(3, 30):
        tracker.update(float(k), [_straight(7, float(k)), _straight(3, float(k), y0=50.0)], own)
    est = tracker.tracks()[1]
    np.testing.assert_allclose(est.position, [58.0, 0.0], atol=0.5)
    assert est.speed == pytest.approx(2.0, abs=0.1) and abs(est.turn_rate) < 0.02


@pytest.mark.parametrize("cls", BACKENDS)
def test_deletion_when_unseen_for_max_unseen(cls: type) -> None:
    tracker = cls(500.0, 1.0, IMMParams(max_unseen=5.0))
    own = np.zeros(2)
    for k in range(4):
        tracker.update(float(k), [_straight(1, float(k))], own)
    assert len(tracker.tracks()) == 1
    for k in range(4, 9):  # predict-only steps: 5 s unseen is still within max_unseen
        tracker.update(float(k), [], own)
        est = tracker.tracks()[0]
        assert est.last_seen == 3.0 and est.time == float(k)
        np.testing.assert_allclose(est.position, [2.0 * k, 0.0], atol=0.5)
    tracker.update(9.0, [], own)
    assert tracker.tracks() == []


@pytest.mark.parametrize("cls", BACKENDS)
def test_deletion_beyond_sensor_range_and_reinitiation(cls: type) -> None:
    tracker = cls(100.0, 1.0)
    for k in range(5):
        tracker.update(float(k), [_straight(2, float(k))], np.zeros(2))
    assert len(tracker.tracks()) == 1
    tracker.update(5.0, [_straight(2, 5.0)], np.array([300.0, 0.0]))  # the own craft jumped away
    assert tracker.tracks() == []
    # the contact is still reported: a new tentative track, confirmed after init_fixes fixes
    tracker.update(6.0, [_straight(2, 6.0)], np.zeros(2))
    tracker.update(7.0, [_straight(2, 7.0)], np.zeros(2))
    assert tracker.tracks() == []
    tracker.update(8.0, [_straight(2, 8.0)], np.zeros(2))
    assert [e.track_id for e in tracker.tracks()] == [2]


@pytest.mark.parametrize("cls", BACKENDS)
def test_gated_fixes_do_not_count_as_seen_and_a_lost_track_recovers(cls: type) -> None:
    """A target that jumps 200 m: its fixes are gated, the track is deleted, then restarted."""
    tracker = cls(1000.0, 1.0, IMMParams(max_unseen=4.0))
    own = np.zeros(2)
    for k in range(10):
        tracker.update(float(k), [_straight(5, float(k))], own)
    for k in range(10, 20):
        tracker.update(float(k), [_contact(5, float(k), (2.0 * k, 200.0))], own)
        tracks = tracker.tracks()
        if k <= 13:  # gated: predicted only, last_seen stays at the last accepted fix
            assert len(tracks) == 1 and tracks[0].last_seen == 9.0
        elif k <= 15:  # deleted at 14 s (unseen 5 s > 4 s); fixes 14, 15 are tentative
            assert tracks == []
    est = tracker.tracks()[0]
    assert est.last_seen == 19.0
    np.testing.assert_allclose(est.position, [38.0, 200.0], atol=1.0)


@pytest.mark.parametrize("cls", BACKENDS)
def test_tentative_fixes_restart_after_a_long_gap_and_expire(cls: type) -> None:
    tracker = cls(500.0, 1.0, IMMParams(max_unseen=3.0))
    own = np.zeros(2)
    tracker.update(0.0, [_straight(1, 0.0)], own)
    tracker.update(1.0, [_straight(1, 1.0)], own)
    tracker.update(6.0, [_straight(1, 6.0)], own)  # gap 5 s > 3 s: collection restarts
    assert tracker.tracks() == []
    tracker.update(7.0, [_straight(1, 7.0)], own)
    assert tracker.tracks() == []
    tracker.update(8.0, [_straight(1, 8.0)], own)
    assert [e.track_id for e in tracker.tracks()] == [1]
    x0, _ = least_squares_init([6.0, 7.0, 8.0], [[12.0, 0.0], [14.0, 0.0], [16.0, 0.0]], 1.0)
    np.testing.assert_allclose(tracker.tracks()[0].velocity, [x0[3], 0.0], atol=1e-9)


@pytest.mark.parametrize("cls", BACKENDS)
def test_trackers_pickle_and_continue_identically(cls: type) -> None:
    """Subprocess vector envs copy trackers by pickling: the copy must behave like the original."""
    tracker = cls(500.0, 1.0)
    for k in range(6):
        tracker.update(float(k), [_straight(1, float(k))], np.zeros(2))
    twin = pickle.loads(pickle.dumps(tracker))
    for k in range(6, 10):
        for t in (tracker, twin):
            t.update(float(k), [_contact(1, float(k), (2.0 * k, 0.1 * k))], np.zeros(2))
    a, b = tracker.tracks()[0], twin.tracks()[0]
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.extras["state_cov"], b.extras["state_cov"])


@pytest.mark.parametrize("cls", BACKENDS)
def test_reset_clears_everything(cls: type) -> None:
    tracker = cls(500.0, 1.0)
    for k in range(4):
        tracker.update(float(k), [_straight(1, float(k))], np.zeros(2))
    tracker.reset(np.random.default_rng(1))
    assert tracker.tracks() == []
    tracker.update(0.0, [_straight(1, 0.0)], np.zeros(2))  # time may restart after reset
    assert tracker.tracks() == []


def test_measurement_sigma_argument_replaces_params_sigma() -> None:
    tracker = IMMTracker(500.0, 0.7, IMMParams(measurement_sigma=5.0, n_models=9))
    assert tracker.params.measurement_sigma == 0.7 and tracker.params.n_models == 9
    assert tracker.imm.params.measurement_sigma == 0.7
    with pytest.raises(ValueError, match="measurement_sigma"):
        IMMTracker(500.0, 0.0)
    with pytest.raises(ValueError, match="sensor_range"):
        IMMTracker(-1.0, 1.0)


def test_many_tracks_share_one_batched_core() -> None:
    tracker = IMMTracker(1000.0, 1.0)
    own = np.zeros(2)
    for k in range(5):
        contacts = [_straight(i, float(k), v=1.0 + 0.1 * i, y0=10.0 * i) for i in range(12)]
        tracker.update(float(k), contacts, own)
    assert tracker.imm.n_tracks == 12
    assert tracker.imm.x.shape == (12, IMMParams().num_models, 4)
    for k in range(5, 8):  # every other contact disappears
        contacts = [_straight(i, float(k), v=1.0 + 0.1 * i, y0=10.0 * i) for i in range(0, 12, 2)]
        tracker.update(float(k), contacts, own)
    tracker.update(20.0, [_straight(i, 20.0, v=1.0 + 0.1 * i, y0=10.0 * i) for i in range(0, 12, 2)], own)
    assert [e.track_id for e in tracker.tracks()] == list(range(0, 12, 2))
    assert tracker.imm.n_tracks == 6


# ----------------------------------------------------------------------------- filterpy specifics


def test_stock_filterpy_ekf_crashes_inside_imm_estimator() -> None:
    """Why the backend needs its EKF subclass: the stock EKF cannot run inside IMMEstimator."""
    from filterpy.kalman import ExtendedKalmanFilter, IMMEstimator

    from marine_cas_env.tracking.imm_filterpy import turn_rate_ekf_class

    imm = IMMEstimator([ExtendedKalmanFilter(4, 2), ExtendedKalmanFilter(4, 2)], [0.5, 0.5], np.eye(2))
    with pytest.raises(TypeError):
        imm.predict()  # dot(B, None) in predict_x
    with pytest.raises(TypeError, match="HJacobian"):
        imm.update(np.zeros((2, 1)))
    ekf = turn_rate_ekf_class()
    fixed = IMMEstimator(
        [ekf(0.0, 0.01, 0.01, 1.0), ekf(0.1, 0.01, 0.01, 1.0)], [0.5, 0.5], np.eye(2) * 0.9 + 0.05
    )
    for f in fixed.filters:
        f.x = np.array([[0.0], [0.0], [0.0], [1.0]])
    fixed.predict()
    fixed.update(np.array([[1.0], [0.0]]))
    assert np.all(np.isfinite(fixed.x))


def test_filterpy_backend_import_error_is_clear(monkeypatch: pytest.MonkeyPatch) -> None:
    from marine_cas_env.tracking import imm_filterpy

    monkeypatch.setitem(sys.modules, "filterpy", None)
    monkeypatch.setitem(sys.modules, "filterpy.kalman", None)
    imm_filterpy.turn_rate_ekf_class.cache_clear()
    try:
        with pytest.raises(ImportError, match="pip install filterpy"):
            FilterpyIMMTracker(300.0, 2.0)
    finally:
        imm_filterpy.turn_rate_ekf_class.cache_clear()


# ----------------------------------------------------------------------------- parameters


def test_default_params_grid_and_markov_matrix() -> None:
    p = IMMParams()
    grid = p.omegas()
    assert grid.size == 7 and grid[3] == 0.0
    np.testing.assert_allclose(grid, np.linspace(-0.1, 0.1, 7))
    mk = p.transition_matrix()
    np.testing.assert_allclose(mk.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.diag(mk), 0.97)
    np.testing.assert_allclose(mk[0, 1:], 0.005)
    tuned = IMMParams.consistent(measurement_sigma=3.0)
    assert (tuned.stay_probability, tuned.q_heading, tuned.q_speed) == (0.99, 0.005, 0.001)
    assert tuned.measurement_sigma == 3.0 and tuned.n_models == p.n_models
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.n_models = 5  # type: ignore[misc]


def test_explicit_grid_and_markov_matrix() -> None:
    p = IMMParams(omega_grid=[-0.2, 0.0, 0.05], markov=[[0.9, 0.1, 0.0], [0.05, 0.9, 0.05], [0.0, 0.1, 0.9]])
    assert p.omega_grid == (-0.2, 0.0, 0.05) and p.num_models == 3
    assert isinstance(p.markov, tuple) and p.transition_matrix()[2, 1] == 0.1
    hash(p)  # frozen and hashable


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_models": 4}, "n_models must be an odd integer >= 3"),
        ({"n_models": 1}, "n_models must be an odd integer >= 3"),
        ({"n_models": 7.0}, "n_models must be an odd integer >= 3"),
        ({"n_models": True}, "n_models must be an odd integer >= 3"),
        ({"w_max": 0.0}, "w_max must be a finite positive number"),
        ({"w_max": math.inf}, "w_max must be a finite positive number"),
        ({"omega_grid": [0.1, 0.0]}, "strictly increasing"),
        ({"omega_grid": [0.1, 0.2]}, "must contain the turn rate 0"),
        ({"omega_grid": [0.0]}, ">= 2 turn rates"),
        ({"omega_grid": [0.0, math.nan]}, "finite and strictly increasing"),
        ({"stay_probability": 1.0}, r"stay_probability must lie in \(0, 1\)"),
        ({"stay_probability": 0.0}, r"stay_probability must lie in \(0, 1\)"),
        ({"markov": np.eye(3)}, r"markov must have shape \(7, 7\)"),
        ({"markov": np.full((7, 7), 0.2)}, "rows must sum to 1"),
        ({"omega_grid": [-0.1, 0.0], "markov": [[1.0, 0.0], [1.0, 0.0]]}, "all-zero column"),
        ({"omega_grid": [-0.1, 0.0], "markov": [[1.5, -0.5], [0.5, 0.5]]}, "finite and >= 0"),
        ({"q_heading": 0.0}, "q_heading must be a finite positive number"),
        ({"q_speed": -0.1}, "q_speed must be a finite positive number"),
        ({"measurement_sigma": math.nan}, "measurement_sigma must be a finite positive number"),
        ({"gate_threshold": 0.0}, "gate_threshold must be a positive number"),
        ({"gate_threshold": "13.8"}, "gate_threshold must be a positive number"),
        ({"init_fixes": 1}, "init_fixes must be an integer >= 2"),
        ({"max_unseen": 0.0}, "max_unseen must be a finite positive number"),
    ],
)
def test_params_are_validated(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        IMMParams(**kwargs)


def test_gate_may_be_disabled() -> None:
    assert IMMParams(gate_threshold=math.inf).gate_threshold == math.inf
