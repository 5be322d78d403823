"""Monte Carlo consistency of the IMM, defaults and ``IMMParams.consistent()`` (docs/tracking.md).

Design:

* **Initiation.** 2,000 starts from three fixes 1 s apart, noise 1, 2 and 3 m per axis (cycled),
  headings uniform, speeds uniform in [0.5, 5] m/s. The NEES of the initial state (4 dof)
  averages near 4 and few exceed the chi-square 99 % point (13.28).
* **Manoeuvring targets.** 200 runs per noise level (1, 2 and 3 m): straight 60 s, a turn of
  40 s at a rate drawn per run from +-[0.02, 0.1] rad/s, straight 60 s, the opposite turn for
  40 s, straight 40 s; speeds uniform in [1, 3] m/s; fixes at 1 Hz. Checked: the per-step
  200-run mean NEES on the straight legs (from 20 s into each), and in the turns (from 10 s
  in), the mean NIS (2 dof) against its chi-square band, and how fast the turn-rate estimate
  follows a turn (the median over runs of omega_hat / omega_true reaching 1/2). Each case
  runs with the default parameters and with the ones tuned for consistency.

A track that loses its target (five gated fixes in a row: the tracker would delete it after
``max_unseen`` and start again) is counted and left out of the averages; there must be few.
All runs of one case are one :class:`BatchedIMM`, so the whole file runs in seconds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import BatchedIMM, IMMParams, arc_positions
from marine_cas_env.tracking.initiation import least_squares_init

CHI2_4_99 = float(chi2.ppf(0.99, 4))
LEGS = ((60, 0.0), (40, 1.0), (60, 0.0), (40, -1.0), (40, 0.0))
"""(duration s, turn-rate factor) legs; the factor multiplies the run's turn rate."""


def _init_nees(n: int = 2000, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    times = np.arange(3, dtype=float)
    tau = times - times[-1]
    out = np.empty(n)
    for i in range(n):
        sigma = (1.0, 2.0, 3.0)[i % 3]
        heading, speed = rng.uniform(-math.pi, math.pi), rng.uniform(0.5, 5.0)
        p = rng.uniform(-100.0, 100.0, 2)
        line = p + tau[:, None] * speed * np.array([math.cos(heading), math.sin(heading)])
        x0, p0 = least_squares_init(times, line + rng.normal(0.0, sigma, line.shape), sigma)
        e = x0 - np.array([p[0], p[1], heading, speed])
        e[2] = wrap_angle(e[2])
        out[i] = e @ np.linalg.solve(p0, e)
    return out


def test_initiation_nees_over_many_starts() -> None:
    nees = _init_nees()
    assert 3.0 <= nees.mean() <= 4.5, nees.mean()
    assert np.mean(nees > CHI2_4_99) <= 0.025, np.mean(nees > CHI2_4_99)


def _truth(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact model (1) truth at 1 s: positions (n, K, 2), headings (n, K), rates (n, K), speeds (n,)."""
    rates = rng.uniform(0.02, 0.1, n) * rng.choice([-1.0, 1.0], n)
    state = np.column_stack(
        [rng.uniform(-100, 100, n), rng.uniform(-100, 100, n), rng.uniform(-math.pi, math.pi, n), rng.uniform(1.0, 3.0, n)]
    )
    factor = np.concatenate([np.full(d, f) for d, f in LEGS] + [[LEGS[-1][1]]])
    k_total = factor.size
    pos, head, omega = np.empty((n, k_total, 2)), np.empty((n, k_total)), np.empty((n, k_total))
    for k in range(k_total):
        w = factor[k] * rates
        pos[:, k], head[:, k], omega[:, k] = state[:, :2], wrap_angle(state[:, 2]), w
        state[:, :2] = arc_positions(state, w, np.array([1.0]))[:, 0]
        state[:, 2] += w
    return pos, head, omega, state[:, 3].copy()


def _manoeuvre_monte_carlo(
    sigma: float, n: int = 200, seed: int = 11, params: IMMParams | None = None
) -> dict[str, object]:
    """The manoeuvring-target case at noise ``sigma`` (m) with ``params`` (default: defaults)."""
    rng = np.random.default_rng(seed)
    pos, head, omega, speed = _truth(n, rng)
    fixes = pos + rng.normal(0.0, sigma, pos.shape)
    params = dataclasses.replace(params if params is not None else IMMParams(), measurement_sigma=sigma)
    k0 = params.init_fixes
    inits = [least_squares_init(np.arange(k0, dtype=float), fixes[r, :k0], sigma) for r in range(n)]
    imm = BatchedIMM(params)
    imm.add_tracks(np.array([x for x, _ in inits]), np.array([p for _, p in inits]))
    k_total = pos.shape[1]
    nees, nis, ratio = (np.full((n, k_total), np.nan) for _ in range(3))
    misses = np.zeros(n, dtype=int)
    lost = np.zeros(n, dtype=bool)
    for k in range(k0, k_total):
        imm.predict(1.0)
        z_hat, s = imm.predicted_measurement()
        nu = fixes[:, k] - z_hat
        nis[:, k] = np.einsum("ta,tab,tb->t", nu, np.linalg.inv(s), nu)
        accepted = imm.update(fixes[:, k])
        misses = np.where(accepted, 0, misses + 1)
        lost |= misses >= 5
        xc, pc, _, omega_hat = imm.estimates()
        e = xc - np.column_stack([pos[:, k], head[:, k], speed])
        e[:, 2] = wrap_angle(e[:, 2])
        nees[:, k] = np.einsum("ta,tab,tb->t", e, np.linalg.inv(pc), e)
        ratio[:, k] = np.where(omega[:, k] != 0.0, omega_hat / np.where(omega[:, k] == 0.0, 1.0, omega[:, k]), np.nan)
    good = ~lost
    mean_nees = nees[good].mean(axis=0)
    starts = np.cumsum([0] + [d for d, _ in LEGS])
    straight, turning, delays = [], [], []
    for a, b, (_, f) in zip(starts[:-1], starts[1:], LEGS, strict=True):
        if f == 0.0:
            straight.append(mean_nees[a + 20 : b])
        else:
            turning.append(mean_nees[a + 10 : b])
            half = np.flatnonzero(np.median(ratio[good, a:b], axis=0) >= 0.5)
            delays.append(int(half[0]) if half.size else 10**6)
    late_nis = nis[good, 20:]
    return {
        "lost": float(lost.mean()),
        "straight": np.concatenate(straight),
        "turn": np.concatenate(turning),
        "nis": float(late_nis.mean()),
        "nis_band": tuple(chi2.ppf([0.025, 0.975], 2 * late_nis.size) / late_nis.size),
        "delays": delays,
    }


@pytest.fixture(scope="module", params=[1.0, 2.0, 3.0], ids=["1m", "2m", "3m"])
def manoeuvre(request: pytest.FixtureRequest) -> tuple[float, dict[str, object], dict[str, object]]:
    """(noise, results with the defaults, results with :meth:`IMMParams.consistent`)."""
    sigma = request.param
    return sigma, _manoeuvre_monte_carlo(sigma), _manoeuvre_monte_carlo(sigma, params=IMMParams.consistent())


def test_few_tracks_are_lost(manoeuvre: tuple[float, dict[str, object], dict[str, object]]) -> None:
    _, default, tuned = manoeuvre
    assert default["lost"] <= 0.02 and tuned["lost"] <= 0.02, (default["lost"], tuned["lost"])


def test_straight_leg_nees(manoeuvre: tuple[float, dict[str, object], dict[str, object]]) -> None:
    """Straight legs: the 200-run mean NEES stays at or below its 95 % band [3.62, 4.40] and is
    pessimistic below it (docs/tracking.md). Measured averages at 1, 2 and 3 m: 1.95, 2.12 and
    2.28 with the defaults, 2.39, 2.77 and 3.07 with the tuned parameters."""
    sigma, default, tuned = manoeuvre
    lo, hi = chi2.ppf([0.025, 0.975], 4 * 200) / 200
    assert lo == pytest.approx(3.62, abs=0.01) and hi == pytest.approx(4.40, abs=0.01)
    for r in (default, tuned):
        assert r["straight"].mean() <= hi
        assert np.mean(r["straight"] <= hi) >= 0.85, np.mean(r["straight"] <= hi)
    assert default["straight"].mean() >= 1.7, default["straight"].mean()
    floor = {1.0: 2.2, 2.0: 2.5, 3.0: 2.8}[sigma]
    assert tuned["straight"].mean() >= floor, tuned["straight"].mean()
    assert tuned["straight"].mean() >= default["straight"].mean() + 0.3


def test_turn_nees_and_nis(manoeuvre: tuple[float, dict[str, object], dict[str, object]]) -> None:
    """In turns the defaults stay pessimistic (NEES 2.6-2.8) and the tuned parameters slightly
    optimistic (4.2-4.9: the grid's rates bracket the true one); the NIS averages within 15 %
    of 2 with both."""
    _, default, tuned = manoeuvre
    assert 2.0 <= default["turn"].mean() <= 4.4, default["turn"].mean()
    assert 3.0 <= tuned["turn"].mean() <= 6.4, tuned["turn"].mean()
    for r in (default, tuned):
        assert 1.7 <= r["nis"] <= 2.3, r["nis"]


def test_turn_rate_follows_turns_both_ways(manoeuvre: tuple[float, dict[str, object], dict[str, object]]) -> None:
    """The median omega_hat reaches half the true rate within 8 s (1 m), 11 s (2 m), 13 s (3 m)
    with both parameter sets (measured: 8, 10 and 12 s)."""
    sigma, default, tuned = manoeuvre
    limit = {1.0: 8, 2.0: 11, 3.0: 13}[sigma]
    assert max(default["delays"]) <= limit, default["delays"]
    assert max(tuned["delays"]) <= limit, tuned["delays"]
