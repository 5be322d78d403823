"""Monte Carlo consistency of the variable-structure IMM, ``IMMParams.vs_grid()`` (docs/tracking.md,
"Variable structure").

Design (runs in ``tests/imm_monte_carlo.py``; seed 11 here, the parameters were tuned on seed
2027 and are reported with seed 2026):

* **Manoeuvring targets**, 200 runs per case: noise 1 and 3 m per axis; straight 60 s, a turn
  of 40 s, straight 60 s, the opposite turn, straight 40 s; the run's turn rate drawn from a
  slow band (0.02-0.04 rad/s) or a fast one (0.06-0.1 rad/s).
* **Tolerances**, against the chi-square bands:

  - straight-leg NEES (4 dof): the mean of the per-step 200-run means within the 95 % band
    [3.62, 4.40] widened by 5 % at the bottom, [3.44, 4.40] (measured 3.63-3.87). The grid
    IMM without the variable structure (``IMMParams.consistent()``) gives 2.4-3.0 here, so
    this fails if the straight model is mixed or its turning models stay in the estimate;
  - the heading's ``e^2 / P`` on the straight legs at least 0.7 (measured 0.76-0.83; 0.1-0.3
    for the grid IMM, whose heading variance is mostly the spread of its models), and the
    spread-of-means share of the heading variance at most 50 % (measured 14-39 %, grid 70 %);
  - NIS (2 dof): the mean within 7.5 % of 2 (measured 2.03-2.10: the overconfident start of
    undetected turns shows here too);
  - turn NEES: the mean at most 60 (measured 4.7 for fast turns at 1 m, 11.6 at 3 m, 17 and 43
    for slow turns at 1 and 3 m). This is the price of the variable structure, stated in
    docs/tracking.md: until the detector fires, a turn is tracked by the straight model with
    its small straight-leg covariance. The bound catches a detector that no longer fires;
  - the position components ``e^2 / P`` within [0.8, 1.2]; half the true turn rate within
    20 s (measured 6-14 s); at most 2 % of the runs lose their target.

About 14 s in all.
"""

from __future__ import annotations

from marine_cas_env.tracking.imm import IMMParams
from tests.imm_monte_carlo import NEES_BAND_200, MonteCarloResult, turn_case_runs

run = turn_case_runs(IMMParams.vs_grid())


def test_straight_legs_are_inside_the_band(run: MonteCarloResult) -> None:
    lo, hi = NEES_BAND_200
    mean = float(run.straight.mean())
    assert 0.95 * lo <= mean <= hi, mean


def test_straight_heading_is_not_the_mixture_spread(run: MonteCarloResult) -> None:
    assert run.components[2] >= 0.7, run.components
    assert run.spread_share <= 0.5, run.spread_share


def test_nis_is_chi_square_2(run: MonteCarloResult) -> None:
    assert abs(run.nis - 2.0) <= 0.15, run.nis


def test_turns_are_followed(run: MonteCarloResult) -> None:
    assert float(run.turn.mean()) <= 60.0, run.turn.mean()
    assert max(run.delays) <= 20, run.delays
    assert run.lost <= 0.02, run.lost


def test_position_components_near_one(run: MonteCarloResult) -> None:
    for c in run.components[:2]:
        assert 0.8 <= c <= 1.2, run.components
