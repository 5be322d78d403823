"""Speed correction by the virtual vehicle on the path parameter (docs/design.md §4.5, paper 4.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from marine_cas_env.cas.prediction import OwnPlan, predict_conflict, propagate_obstacle
from marine_cas_env.cas.speed_correction import SpeedCorrection, SpeedCorrectionParams
from marine_cas_env.guidance.path import WaypointPath
from marine_cas_env.tracking.base import TrackEstimate


def simulate(sc: SpeedCorrection, gamma_start: float, t_end: float, dt: float = 1e-3, actuator=1.0):
    """Euler integration of gamma_dot = actuator * rate(t, gamma); returns (t, gamma) arrays."""
    n = round((t_end - sc.t0) / dt)
    ts = sc.t0 + dt * np.arange(n + 1)
    gs = np.empty(n + 1)
    g = gamma_start
    for k in range(n + 1):
        gs[k] = g
        g += dt * actuator * sc.rate(ts[k], g)
    return ts, gs


def test_virtual_vehicle_definition():
    sc = SpeedCorrection(t0=10.0, gamma0=20.0, gamma_g=80.0, t_g=110.0, max_rate=3.0, gain=0.3)
    assert sc.v_d == pytest.approx(0.6)
    assert sc.gamma_d(10.0) == pytest.approx(20.0)
    assert sc.gamma_d(60.0) == pytest.approx(50.0)
    assert sc.gamma_d(110.0) == pytest.approx(80.0)
    # On the virtual vehicle the command is V_d; off it, V_d - k e.
    assert sc.rate(60.0, 50.0) == pytest.approx(0.6)
    assert sc.rate(60.0, 48.0) == pytest.approx(0.6 + 0.3 * 2.0)
    assert sc.rate(60.0, 51.0) == pytest.approx(0.6 - 0.3 * 1.0)
    assert not sc.is_stop


@pytest.mark.parametrize("e0", [-4.0, -1.0, 0.5, 1.5])
def test_gamma_error_decays_exponentially(e0):
    k = 0.3
    sc = SpeedCorrection(t0=0.0, gamma0=0.0, gamma_g=60.0, t_g=100.0, max_rate=3.0, gain=k)
    ts, gs = simulate(sc, sc.gamma0 + e0, t_end=20.0)
    err = gs - np.array([sc.gamma_d(t) for t in ts])
    expected = e0 * np.exp(-k * ts)
    np.testing.assert_allclose(err, expected, atol=2e-3 * abs(e0))
    assert abs(err[-1]) < abs(e0) * 0.01  # exp(-6) = 0.0025


@pytest.mark.parametrize(
    "e0, actuator", [(0.0, 1.0), (-8.0, 1.0), (1.0, 1.0), (1.9, 1.0), (0.0, 1.25), (0.0, 0.9)]
)
def test_arrival_at_gamma_g_no_earlier_than_t_g(e0, actuator):
    """Also with an actuator that over- or under-delivers the commanded rate."""
    sc = SpeedCorrection(t0=0.0, gamma0=0.0, gamma_g=40.0, t_g=50.0, max_rate=3.0, gain=0.3)
    dt = 1e-3
    ts, gs = simulate(sc, e0, t_end=60.0, dt=dt, actuator=actuator)
    before = ts < sc.t_g - 2 * dt
    assert np.all(gs[before] < sc.gamma_g + 1e-9)
    if actuator >= 1.0:
        # It does get there, at t_g (to the integration step).
        g_at_tg = gs[np.searchsorted(ts, sc.t_g)]
        assert g_at_tg == pytest.approx(sc.gamma_g, abs=0.05)


def test_arrival_with_a_first_order_surge_lag():
    """gamma_dot follows the command with a 1.1 s lag (the env's kinematic model): still not early."""
    sc = SpeedCorrection(t0=0.0, gamma0=0.0, gamma_g=40.0, t_g=50.0, max_rate=3.0, gain=0.3)
    dt, lag = 1e-3, 1.1
    g, v, t = 0.0, 1.5, 0.0  # the craft was running at 1.5 (faster than V_d = 0.8)
    first_arrival = math.inf
    while t < 60.0:
        v += dt / lag * (sc.rate(t, g) - v)
        g += dt * v
        t += dt
        if g >= sc.gamma_g - 1e-6 and first_arrival == math.inf:
            first_arrival = t
    # The lag lets the craft overshoot the virtual vehicle at first; the law still holds it back.
    assert first_arrival >= sc.t_g - 0.01


def test_saturation():
    sc = SpeedCorrection(t0=0.0, gamma0=0.0, gamma_g=100.0, t_g=50.0, max_rate=1.5, gain=0.5)
    assert sc.v_d == pytest.approx(2.0)  # faster than the craft can go
    assert sc.rate(10.0, 0.0) == pytest.approx(1.5)  # far behind: v_max
    assert sc.rate(10.0, 60.0) == 0.0  # far ahead: never negative
    for t in np.linspace(0.0, 49.0, 50):
        for g in np.linspace(-20.0, 120.0, 57):
            assert 0.0 <= sc.rate(t, g) <= 1.5
    # Saturated, the craft arrives late, never early.
    ts, gs = simulate(sc, 0.0, t_end=80.0, dt=1e-2)
    arrival = ts[np.argmax(gs >= sc.gamma_g)]
    assert arrival >= sc.t_g
    assert arrival == pytest.approx(100.0 / 1.5, abs=0.05)


def test_stop_case():
    sc = SpeedCorrection(t0=5.0, gamma0=30.0, gamma_g=25.0, t_g=40.0, max_rate=2.0)
    assert sc.is_stop and sc.v_d == 0.0
    for t in (5.0, 20.0, 39.9):
        for g in (28.0, 30.0, 31.0):
            assert sc.rate(t, g) == 0.0
    assert not sc.finished(39.9)
    assert sc.finished(40.0)
    explicit = SpeedCorrection.stop(t0=5.0, gamma0=30.0, t_g=40.0, max_rate=2.0)
    assert explicit.is_stop and explicit.rate(10.0, 30.0) == 0.0
    # Exactly at the stop point is also the stop case.
    assert SpeedCorrection(0.0, 10.0, 10.0, 5.0, 1.0).is_stop


def test_finished_and_after_t_g():
    sc = SpeedCorrection(t0=0.0, gamma0=0.0, gamma_g=30.0, t_g=30.0, max_rate=3.0)
    assert not sc.finished(29.99) and sc.finished(30.0)
    # After t_g the virtual vehicle goes on at V_d.
    assert sc.rate(40.0, 40.0) == pytest.approx(1.0)
    # Before t_g, at gamma_g: hold.
    assert sc.rate(20.0, 30.0) == 0.0


def test_validation():
    with pytest.raises(ValueError):
        SpeedCorrection(0.0, 0.0, 10.0, 0.0, 1.0)  # t_g <= t0
    with pytest.raises(ValueError):
        SpeedCorrection(0.0, 0.0, 10.0, 5.0, 0.0)  # max_rate <= 0
    with pytest.raises(ValueError):
        SpeedCorrection(0.0, 0.0, 10.0, 5.0, 1.0, gain=0.0)
    with pytest.raises(ValueError):
        SpeedCorrection(0.0, float("nan"), 10.0, 5.0, 1.0)
    with pytest.raises(ValueError):
        SpeedCorrectionParams(gain=-1.0)
    with pytest.raises(ValueError):
        SpeedCorrectionParams(time_margin=-1.0)


def _crossing():
    path = WaypointPath([[0.0, 0.0], [500.0, 0.0]])
    plan = OwnPlan(path, 0.0, 1.5)
    tr = TrackEstimate(3, 0.0, np.array([50.0, -40.0]), np.array([0.0, 1.5]), np.eye(2), 2.0)
    return path, plan, tr, predict_conflict(tr, plan, 0.0, 1.5, 1.2, 0.5)


def test_from_prediction_and_it_resolves_the_crossing():
    path, plan, tr, pred = _crossing()
    params = SpeedCorrectionParams(gain=0.3, gamma_margin=5.0, time_margin=5.0)
    sc = SpeedCorrection.from_prediction(pred, t0=0.0, gamma0=0.0, max_rate=3.0, params=params)
    assert sc.gamma_g == pytest.approx(pred.gamma_i - 5.0)
    assert sc.t_g == pytest.approx(pred.t_f + 5.0)
    # Fly it: the craft follows gamma_dot = rate, the target goes straight on.
    ts, gs = simulate(sc, 0.0, t_end=80.0, dt=1e-2)
    own = path.point(gs)
    obs = propagate_obstacle(tr.position, tr.course, tr.speed, 0.0, ts)
    assert np.min(np.linalg.norm(own - obs, axis=1)) >= pred.eps


def test_from_prediction_needs_a_conflict():
    path = WaypointPath([[0.0, 0.0], [500.0, 0.0]])
    plan = OwnPlan(path, 0.0, 1.5)
    tr = TrackEstimate(3, 0.0, np.array([-50.0, -40.0]), np.array([-1.0, -1.5]), np.eye(2), 2.0)
    pred = predict_conflict(tr, plan, 0.0, 1.5, 1.2, 0.5)
    assert not pred.collision
    with pytest.raises(ValueError):
        SpeedCorrection.from_prediction(pred, 0.0, 0.0, 3.0)


def test_from_prediction_inside_the_margin_is_the_stop_case():
    _, _, _, pred = _crossing()
    sc = SpeedCorrection.from_prediction(pred, t0=0.0, gamma0=pred.gamma_i - 2.0, max_rate=3.0)
    assert sc.is_stop and sc.rate(1.0, pred.gamma_i - 2.0) == 0.0
