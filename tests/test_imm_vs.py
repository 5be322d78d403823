"""The variable-structure IMM (``model_set = "vs_grid"``, docs/tracking.md "Variable structure"):
the modes, the masks, the unmixed straight model, the restart, bookkeeping and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from marine_cas_env.tracking.bank import IMMTrackerBank
from marine_cas_env.tracking.imm import IMMParams
from marine_cas_env.tracking.imm_ct import make_imm
from marine_cas_env.tracking.imm_models import arc_positions
from marine_cas_env.tracking.imm_vs import ALERT, MANOEUVRE, STRAIGHT, BatchedVSIMM
from marine_cas_env.tracking.initiation import least_squares_init
from tests.test_tracker_bank import RANGE, SIGMA, _scan

NOISE = 2.0


def _target(legs: list[tuple[int, float]], rng: np.random.Generator) -> np.ndarray:
    """Fixes at 1 s of a 2 m/s target on ``legs`` of (duration s, turn rate rad/s), 2 m noise."""
    state = np.array([[0.0, 0.0, 0.3, 2.0]])
    out = []
    for duration, w in legs:
        for _ in range(duration):
            out.append(state[0, :2].copy())
            state[:, :2] = arc_positions(state, np.array([w]), np.array([1.0]))[:, 0]
            state[0, 2] += w
    return np.array(out) + rng.normal(0.0, NOISE, (len(out), 2))


def _filter(fixes: np.ndarray) -> BatchedVSIMM:
    imm = make_imm(IMMParams.vs_grid(measurement_sigma=NOISE))
    assert isinstance(imm, BatchedVSIMM)
    x0, p0 = least_squares_init(np.arange(3.0), fixes[:3], NOISE)
    imm.add_tracks(x0[None], p0[None])
    return imm


def test_straight_leg_runs_the_straight_model_alone_without_mixing() -> None:
    fixes = _target([(120, 0.0)], np.random.default_rng(1))
    imm = _filter(fixes)
    params = imm.params
    modes = []
    mid = imm._mid
    for k in range(3, len(fixes)):
        before = imm.vs_mode[0]
        x_prev, p_prev = imm.x[0, mid].copy(), imm.P[0, mid].copy()
        imm.predict(1.0)
        if before == STRAIGHT:
            # the straight model's own EKF prediction: nothing mixed in, heading noise q_s
            th, v = x_prev[2], x_prev[3]
            f = np.eye(4)
            f[0, 2], f[0, 3] = -v * math.sin(th), math.cos(th)
            f[1, 2], f[1, 3] = v * math.cos(th), math.sin(th)
            expected_x = x_prev + np.array([v * math.cos(th), v * math.sin(th), 0.0, 0.0])
            expected_p = f @ p_prev @ f.T + np.diag([0.0, 0.0, params.vs_straight_q_heading**2, params.q_speed**2])
            np.testing.assert_allclose(imm.x[0, mid], expected_x, rtol=0, atol=1e-12)
            np.testing.assert_allclose(imm.P[0, mid], expected_p, rtol=1e-12, atol=1e-15)
        imm.update(fixes[k][None])
        modes.append(int(imm.vs_mode[0]))
        if imm.vs_mode[0] == STRAIGHT:
            x, p, mu, omega_hat = imm.estimates()
            assert np.array_equal(imm.active[0], imm.omega == 0.0)
            assert np.array_equal(mu[0], (imm.omega == 0.0).astype(float)) and omega_hat[0] == 0.0
            np.testing.assert_allclose(x[0], imm.x[0, mid], rtol=0, atol=1e-12)
            np.testing.assert_allclose(p[0], imm.P[0, mid], rtol=0, atol=1e-12)
            # the background probabilities still run (the detector)
            assert np.all(imm.background_probabilities[0] > 0.0)
    modes_a = np.array(modes)
    assert modes_a[0] == MANOEUVRE  # a new track starts with every model
    assert np.mean(modes_a[60:] == STRAIGHT) > 0.6, np.bincount(modes_a, minlength=3)


def test_turn_raises_the_alert_confirms_it_and_restarts_the_straight_model_after_it() -> None:
    fixes = _target([(80, 0.0), (40, 0.08), (80, 0.0)], np.random.default_rng(4))
    imm = _filter(fixes)
    mid = imm._mid
    modes = np.full(len(fixes), -1)
    restarts = 0
    for k in range(3, len(fixes)):
        before = int(imm.vs_mode[0])
        imm.step(1.0, fixes[k][None])
        modes[k] = imm.vs_mode[0]
        if before == MANOEUVRE and modes[k] == STRAIGHT:
            restarts += 1
            # the restart is the least-squares fit of the fixes of the confirming run
            assert np.array_equal(imm.vs_fixes[0], fixes[k - imm.params.vs_drop_steps + 1 : k + 1])
            x0, p0 = least_squares_init(imm.vs_fix_times[0], imm.vs_fixes[0], NOISE)
            assert np.array_equal(imm.x[0, mid], x0) and np.array_equal(imm.P[0, mid], p0)
            np.testing.assert_allclose(np.diff(imm.vs_fix_times[0]), 1.0, atol=1e-9)
    assert np.mean(modes[50:80] == STRAIGHT) > 0.5  # the first leg is straight (some alerts)
    first_alarm = 80 + int(np.flatnonzero(modes[80:] != STRAIGHT)[0])
    assert first_alarm < 95, first_alarm  # the turn is detected within 15 s
    assert np.all(modes[100:120] == MANOEUVRE)  # and confirmed
    assert ALERT in modes[80:first_alarm + 5] or modes[first_alarm] == ALERT
    assert np.mean(modes[170:] == STRAIGHT) > 0.8 and restarts >= 1  # back after the turn


def test_remove_tracks_keeps_the_per_track_state_with_its_rows() -> None:
    rng = np.random.default_rng(2)
    imm = make_imm(IMMParams.vs_grid(measurement_sigma=NOISE))
    x0 = np.array([[0.0, 0.0, 0.0, 1.0], [50.0, 0.0, 1.0, 2.0], [0.0, 50.0, -1.0, 1.5]])
    imm.add_tracks(x0, np.stack([np.diag([4.0, 4.0, 0.05, 0.05])] * 3))
    for k in range(40):
        z = imm.combined()[0][:, :2] + rng.normal(0.0, NOISE, (3, 2))
        imm.step(1.0, z, np.array([True, k % 3 != 0, True]))
    state = {name: getattr(imm, name).copy() for name in imm._extra_rows}
    imm.remove_tracks(np.array([False, True, False]))
    for name, value in state.items():
        assert np.array_equal(getattr(imm, name), value[[0, 2]]), name
    imm.add_tracks(x0[:1], np.eye(4)[None])
    assert imm.vs_mode[-1] == MANOEUVRE and imm.vs_count[-1] == 0 and imm.vs_clock[-1] == 0.0
    assert all(len(getattr(imm, name)) == 3 for name in imm._extra_rows)


def test_the_bank_test_scenario_switches_modes() -> None:
    """tests/test_tracker_bank.py checks vs_grid bit for bit on this scenario: it must switch."""
    rng = np.random.default_rng(7)
    bank = IMMTrackerBank(3, RANGE, SIGMA, IMMParams.vs_grid())
    seen: set[int] = set()
    for k in range(120):
        contacts, own = _scan(rng, float(k), 3)
        bank.update(float(k), contacts, own, [True, k < 80, True])
        seen |= {int(m) for m in bank.imm.vs_mode}  # type: ignore[union-attr]
    assert {STRAIGHT, MANOEUVRE} <= seen, seen


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vs_alert_probability": 1.0}, "vs_alert_probability must lie in"),
        ({"vs_confirm_probability": 0.5, "vs_alert_probability": 0.3}, "vs_confirm_probability <= vs_alert"),
        ({"vs_drop_probability": 0.2}, "vs_alert_probability < vs_drop_probability"),
        ({"vs_drop_steps": 1}, "vs_drop_steps must be an integer >= 2"),
        ({"vs_release_steps": 0}, "vs_release_steps must be an integer >= 1"),
        ({"vs_heading_threshold": -1.0}, "vs_heading_threshold"),
        ({"vs_detector_stay_probability": 0.0}, "vs_detector_stay_probability must lie in"),
        ({"vs_straight_q_heading": 0.05}, "vs_straight_q_heading must not exceed q_heading"),
        ({"vs_straight_q_heading": float("nan")}, "vs_straight_q_heading"),
    ],
)
def test_bad_vs_parameters_are_named(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        IMMParams.vs_grid(**kwargs)


def test_vs_class_and_backends_check_the_model_set() -> None:
    assert isinstance(make_imm(IMMParams.vs_grid()), BatchedVSIMM)
    assert IMMParams.vs_grid().num_models == 7 and not IMMParams.vs_grid().estimates_turn_rate
    with pytest.raises(ValueError, match="needs model_set 'vs_grid'"):
        BatchedVSIMM(IMMParams())
    # the grid sets' other fields do not care about the vs_* relation
    assert IMMParams(q_heading=0.0005).model_set == "turn_grid"
    pytest.importorskip("filterpy")
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMMTracker

    with pytest.raises(ValueError, match="supports only IMMParams.model_set='turn_grid', got 'vs_grid'"):
        FilterpyIMMTracker(300.0, 2.0, dataclasses.replace(IMMParams.vs_grid()))
