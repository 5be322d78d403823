"""Monte Carlo consistency of the CV + coordinated-turn IMM, ``IMMParams.cv_ct()`` (docs/tracking.md).

Design (runs in ``tests/imm_monte_carlo.py``; seed 11 here, the parameters were tuned on seeds
2026 and 2027, the start's inflation on seeds 99 and 123):

* **Manoeuvring targets**, 200 runs per case: noise 1 and 3 m per axis; straight 60 s, a turn
  of 40 s, straight 60 s, the opposite turn (so both ways), straight 40 s; the run's turn rate
  drawn from a slow band (0.02-0.04 rad/s) or a fast one (0.06-0.1 rad/s).
* **Tolerances**, stated against the chi-square bands:

  - NIS (2 dof): the mean over all runs and steps from 20 s on within 3 % of 2 (its 95 %
    band over some 35,000 terms is +-1 %; the 3 % covers the measured 1.96-2.01);
  - straight-leg NEES (4 dof): the per-step 200-run mean is never optimistic beyond the top
    of its 95 % band [3.62, 4.40] by more than 5 % on average, and pessimistic by at most a
    factor 2 (mean >= 2.0). The band itself is **not** reached at 1 m (measured 2.2-2.4,
    the heading is pessimistic: docs/tracking.md, "Model sets");
  - turn NEES: mean at most twice the band's top (8.8); measured 3.7-6.5;
  - the position components ``e^2 / P`` within [0.6, 1.2];
  - the turn-rate estimate reaches half the true rate within 20 s (measured 7-20 s);
  - at most 2 % of the runs lose their target.
* **The start** with ``init_inflation = 1.5``: 3,000 starts (1, 2, 3 m cycled, speeds
  0.5-5 m/s): NEES mean in [3.0, 4.5] and at most 2 % above the 99 % point at each level.

About 6 s in all.
"""

from __future__ import annotations

from marine_cas_env.tracking.imm import IMMParams
from tests.imm_monte_carlo import NEES_BAND_200, MonteCarloResult, turn_case_runs
from tests.test_imm_consistency import CHI2_4_99, NOISES, _init_nees

run = turn_case_runs(IMMParams.cv_ct())


def test_nis_is_chi_square_2(run: MonteCarloResult) -> None:
    assert abs(run.nis - 2.0) <= 0.06, run.nis


def test_straight_legs_within_tolerance_of_the_band(run: MonteCarloResult) -> None:
    lo, hi = NEES_BAND_200
    mean = float(run.straight.mean())
    assert 2.0 <= mean <= 1.05 * hi, mean
    assert lo > 2.0  # the tolerance is wider than the band, stated above


def test_turns_are_not_badly_optimistic(run: MonteCarloResult) -> None:
    assert float(run.turn.mean()) <= 2.0 * NEES_BAND_200[1], run.turn.mean()


def test_position_components_near_one(run: MonteCarloResult) -> None:
    for c in run.components[:2]:
        assert 0.6 <= c <= 1.2, run.components


def test_turn_rate_follows_both_turns(run: MonteCarloResult) -> None:
    assert max(run.delays) <= 20, run.delays
    assert run.lost <= 0.02, run.lost


def test_inflated_start_meets_the_tail_target() -> None:
    nees, sigmas = _init_nees(inflation=IMMParams.cv_ct().init_inflation)
    for sigma in NOISES:
        sel = nees[sigmas == sigma]
        assert 3.0 <= sel.mean() <= 4.5, (sigma, sel.mean())
        assert (sel > CHI2_4_99).mean() <= 0.02, (sigma, (sel > CHI2_4_99).mean())
