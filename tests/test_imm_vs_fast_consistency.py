"""Monte Carlo consistency of the variable-structure IMM with the faster detector,
``IMMParams.vs_grid_fast()`` (docs/tracking.md, "A faster detector").

The cases are those of ``tests/test_imm_vs_consistency.py`` (``tests/imm_monte_carlo.py``,
``TURN_CASES``: 200 runs at 1 and 3 m noise with slow 0.02-0.04 and fast 0.06-0.1 rad/s turns
both ways, seed 11; tuned on seed 2027, reported with seed 2026). Measured here, and what the
other sets give on the same runs:

* straight-leg NEES 3.32-3.86 (``vs_grid()`` 3.63-3.87; the grid IMM ``consistent()``
  2.27-3.17): the mean must lie in [3.2, 4.4]; the heading's ``e^2/P`` 0.57-0.74 (grid
  0.10-0.31) must be at least 0.5 and the spread-of-means share 37-42 % (grid 70-74 %) at most
  50 %, so a straight model that is mixed again, or turning models that stay in the
  estimate, fail;
* turn NEES 3.8-8.0 (``vs_grid()`` 4.7-43): at most 12; the share of the turn NEES from steps
  still in ``STRAIGHT`` 4-59 % (``vs_grid()`` 1-92 %): at most 70 %; the median time to the
  first alert 1-3 s (``vs_grid()`` 5-7 s): at most 4 s. A detector that lost its
  sensitivity (the floor, the alert probability or the detector's Markov matrix back at
  ``vs_grid()``'s values) fails these;
* NIS 1.99-2.04: within 5 % of 2; position components within [0.8, 1.2]; half the true turn
  rate within 20 s (measured 7-16 s); at most 2 % of the runs lost.

About 8 s in all.
"""

from __future__ import annotations

from marine_cas_env.tracking.imm import IMMParams
from tests.imm_monte_carlo import MonteCarloResult, turn_case_runs

run = turn_case_runs(IMMParams.vs_grid_fast())


def test_straight_legs_are_near_the_band_and_not_the_mixture(run: MonteCarloResult) -> None:
    mean = float(run.straight.mean())
    assert 3.2 <= mean <= 4.4, mean
    assert run.components[2] >= 0.5, run.components
    assert run.spread_share <= 0.5, run.spread_share


def test_turns_are_detected_early_and_stay_near_consistent(run: MonteCarloResult) -> None:
    assert float(run.turn.mean()) <= 12.0, run.turn.mean()
    assert run.undetected_share is not None and run.undetected_share <= 0.7, run.undetected_share
    assert run.detect_delays is not None and max(run.detect_delays) <= 4.0, run.detect_delays


def test_nis_and_positions(run: MonteCarloResult) -> None:
    assert abs(run.nis - 2.0) <= 0.1, run.nis
    for c in run.components[:2]:
        assert 0.8 <= c <= 1.2, run.components


def test_turn_rate_is_followed(run: MonteCarloResult) -> None:
    assert max(run.delays) <= 20, run.delays
    assert run.lost <= 0.02, run.lost
