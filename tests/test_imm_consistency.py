"""Monte Carlo consistency of the IMM, defaults and ``IMMParams.consistent()`` (docs/tracking.md).

Design (the runs themselves are in ``tests/imm_monte_carlo.py``):

* **Initiation.** 3,000 starts from three fixes 1 s apart, noise 1, 2 and 3 m per axis (cycled),
  headings uniform, speeds uniform in [0.5, 5] m/s. The NEES of the initial state (4 dof)
  averages near 4 and few exceed the chi-square 99 % point (13.28), checked per noise level.
* **Manoeuvring targets.** 200 runs per noise level (1, 2 and 3 m): straight 60 s, a turn of
  40 s at a rate drawn per run from +-[0.02, 0.1] rad/s, straight 60 s, the opposite turn for
  40 s, straight 40 s; speeds uniform in [1, 3] m/s; fixes at 1 Hz. Checked: the per-step
  200-run mean NEES on the straight legs (from 20 s into each) and in the turns (from 10 s
  in), its components, the mean NIS (2 dof), and how fast the turn-rate estimate follows a
  turn (the median over runs of omega_hat / omega_true reaching 1/2). Each case runs with
  the default parameters and with the ones tuned for consistency.
* **The cause of the straight-leg pessimism**, isolated: the measurement model is right (NIS
  within 6 % of 2), the position components are near 1, the heading is pessimistic by a
  factor of 3 to 9 and most of its variance is the IMM's spread-of-means term; with the
  models barely mixing (``stay_probability = 0.9999``) every straight-leg component is near 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import IMMParams
from marine_cas_env.tracking.initiation import least_squares_init
from tests.imm_monte_carlo import NEES_BAND_200, STICKY_STAY, MonteCarloResult, manoeuvre_monte_carlo

CHI2_4_99 = float(chi2.ppf(0.99, 4))
NOISES = (1.0, 2.0, 3.0)


def _init_nees(n: int = 3000, seed: int = 7, inflation: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """NEES of ``n`` starts and the noise of each (1, 2, 3 m cycled), with the start's
    ``inflation`` (:func:`least_squares_init`)."""
    rng = np.random.default_rng(seed)
    times = np.arange(3, dtype=float)
    tau = times - times[-1]
    out = np.empty(n)
    sigmas = np.array([NOISES[i % 3] for i in range(n)])
    for i in range(n):
        sigma = float(sigmas[i])
        heading, speed = rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 5.0)
        p = rng.uniform(-100.0, 100.0, 2)
        line = p + tau[:, None] * speed * np.array([math.cos(heading), math.sin(heading)])
        x0, p0 = least_squares_init(times, line + rng.normal(0.0, sigma, line.shape), sigma, inflation)
        e = x0 - np.array([p[0], p[1], heading, speed])
        e[2] = wrap_angle(e[2])
        out[i] = e @ np.linalg.solve(p0, e)
    return out, sigmas


def test_initiation_nees_over_many_starts() -> None:
    """Mean NEES 3.8-4.0 at every noise level; above the 99 % point (measured over 6,000 starts
    per level, docs/tracking.md): 1.7 % at 1 m, 2.4 % at 2 m, 2.9 % at 3 m. The bounds leave
    the sampling spread of 1,000 starts (about 0.5 %)."""
    nees, sigmas = _init_nees()
    assert 3.0 <= nees.mean() <= 4.5, nees.mean()
    for sigma, tail in zip(NOISES, (0.025, 0.032, 0.04), strict=True):
        sel = nees[sigmas == sigma]
        assert 3.0 <= sel.mean() <= 4.5, (sigma, sel.mean())
        assert np.mean(sel > CHI2_4_99) <= tail, (sigma, np.mean(sel > CHI2_4_99))


@pytest.fixture(scope="module", params=NOISES, ids=["1m", "2m", "3m"])
def manoeuvre(request: pytest.FixtureRequest) -> tuple[float, MonteCarloResult, MonteCarloResult]:
    """(noise, results with the defaults, results with :meth:`IMMParams.consistent`)."""
    sigma = request.param
    return sigma, manoeuvre_monte_carlo(sigma), manoeuvre_monte_carlo(sigma, params=IMMParams.consistent())


def test_few_tracks_are_lost(manoeuvre: tuple[float, MonteCarloResult, MonteCarloResult]) -> None:
    _, default, tuned = manoeuvre
    assert default.lost <= 0.02 and tuned.lost <= 0.02, (default.lost, tuned.lost)


def test_straight_leg_nees(manoeuvre: tuple[float, MonteCarloResult, MonteCarloResult]) -> None:
    """Straight legs: the 200-run mean NEES stays at or below its 95 % band [3.62, 4.40] and is
    pessimistic below it (docs/tracking.md). Measured averages at 1, 2 and 3 m: 1.95, 2.12 and
    2.28 with the defaults, 2.39, 2.77 and 3.07 with the tuned parameters."""
    sigma, default, tuned = manoeuvre
    lo, hi = NEES_BAND_200
    assert lo == pytest.approx(3.62, abs=0.01) and hi == pytest.approx(4.40, abs=0.01)
    for r in (default, tuned):
        assert r.straight.mean() <= hi
        assert np.mean(r.straight <= hi) >= 0.85, np.mean(r.straight <= hi)
    assert default.straight.mean() >= 1.7, default.straight.mean()
    floor = {1.0: 2.2, 2.0: 2.5, 3.0: 2.8}[sigma]
    assert tuned.straight.mean() >= floor, tuned.straight.mean()
    assert tuned.straight.mean() >= default.straight.mean() + 0.3


def test_straight_leg_components_locate_the_pessimism(
    manoeuvre: tuple[float, MonteCarloResult, MonteCarloResult],
) -> None:
    """Per component ``e_i^2 / P_ii`` on the straight legs: the position (which sets the CAS's
    margin) is within 30 % of 1 with both sets; the heading is 3 to 9 times too uncertain, and
    more than half of its variance is the spread of the models' headings (docs/tracking.md,
    "Why the straight legs are pessimistic"); the tuned ``q_speed`` makes the speed honest."""
    _, default, tuned = manoeuvre
    for r in (default, tuned):
        assert np.all((r.components[:2] >= 0.7) & (r.components[:2] <= 1.05)), r.components
        assert r.components[2] <= 0.45, r.components
        assert r.spread_share >= 0.6, r.spread_share
    assert default.components[3] <= 0.5, default.components
    assert 0.6 <= tuned.components[3] <= 1.15, tuned.components


def test_without_mode_switching_the_straight_legs_are_consistent() -> None:
    """With the models barely mixing (``stay_probability = 0.9999``) every straight-leg component
    is within 25 % of 1 and the mean NEES in or near its band (measured 3.76): the EKF, the initiation and R are consistent,
    and the pessimism of the usable sets is the price of mode switching. (The turns then break
    down: NEES above 10.)"""
    r = manoeuvre_monte_carlo(2.0, params=IMMParams.consistent(stay_probability=STICKY_STAY))
    assert np.all((r.components >= 0.75) & (r.components <= 1.35)), r.components
    assert 3.4 <= r.straight.mean() <= 4.8, r.straight.mean()
    assert r.turn.mean() >= 8.0, r.turn.mean()


def test_turn_nees_and_nis(manoeuvre: tuple[float, MonteCarloResult, MonteCarloResult]) -> None:
    """In turns the defaults stay pessimistic (NEES 2.5-2.8) and the tuned parameters slightly
    optimistic (4.1-4.9: the grid's rates bracket the true one); the NIS averages within 6 %
    of 2 with both, so the measurement noise the filter assumes is the one the radar draws."""
    _, default, tuned = manoeuvre
    assert 2.0 <= default.turn.mean() <= 4.4, default.turn.mean()
    assert 3.0 <= tuned.turn.mean() <= 6.4, tuned.turn.mean()
    for r in (default, tuned):
        assert 1.88 <= r.nis <= 2.12, r.nis


def test_turn_rate_follows_turns_both_ways(manoeuvre: tuple[float, MonteCarloResult, MonteCarloResult]) -> None:
    """The median omega_hat reaches half the true rate within 8 s (1 m), 11 s (2 m), 13 s (3 m)
    with both parameter sets (measured: 8, 10 and 12 s)."""
    sigma, default, tuned = manoeuvre
    limit = {1.0: 8, 2.0: 11, 3.0: 13}[sigma]
    assert max(default.delays) <= limit, default.delays
    assert max(tuned.delays) <= limit, tuned.delays
