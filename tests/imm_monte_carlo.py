"""Monte Carlo consistency runs of the IMM on manoeuvring targets (docs/tracking.md, "Consistency").

Used by ``tests/test_imm_consistency.py``; run as a script it prints the trade-off table of
docs/tracking.md::

    python -m tests.imm_monte_carlo            # every parameter set, 1-3 m, rate bands
    python -m tests.imm_monte_carlo ct         # the CT sets only (grid: the grid's sets)
    python -m tests.imm_monte_carlo vs         # the variable-structure grid and its trade-offs
    python -m tests.imm_monte_carlo vs_fast    # its faster detector (vs_grid_fast) beside it

Design: ``n`` runs of one noise level ``sigma`` (m per axis, fixes at 1 Hz, Cartesian Gaussian
noise as the env's radar draws it): straight 60 s, a turn of 40 s at a rate ``w`` drawn per
run, straight 60 s, the opposite turn (``-w``) for 40 s, straight 40 s; speeds uniform in
[1, 3] m/s; the truth is model (1) exactly (piecewise-constant legs, as the env's obstacles
move). All runs are one :class:`BatchedIMM`. Per step, the 200-run mean NEES (4 dof) over
the straight legs from 20 s in and the turns from 10 s in; the NIS (2 dof) from 20 s on.

Diagnostics of *why* the NEES is what it is:

* ``components``: the mean over runs and steps of ``e_i^2 / P_ii`` per state component
  ``(x, y, theta, v)``; 1 for a consistent filter;
* ``cv_nees``: the NEES of the straight model's own ``(x_0, P_0)``, without the mixture;
* ``spread_share``: the share of the combined heading variance that comes from the
  spread-of-means term ``sum_j mu_j d_j d_j^T`` (the rest is ``sum_j mu_j P_j``);
* ``mu_straight``: the mean probability of the straight model on straight legs;
* ``errors``: the median absolute errors over the runs and straight-leg steps of the position
  (m, Euclidean), the heading (rad) and the speed (m/s);
* ``undetected_share`` (variable-structure sets): the share of the turn steps' NEES sum that
  comes from steps still in ``STRAIGHT`` (a turn the detector has not seen yet).

A run that loses its target (five gated fixes in a row: the tracker would delete it after
``max_unseen`` and start again) is counted in ``lost`` and left out of the averages.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.tracking.imm import IMMParams, arc_positions
from marine_cas_env.tracking.imm_ct import make_imm
from marine_cas_env.tracking.initiation import least_squares_init

LEGS = ((60, 0.0), (40, 1.0), (60, 0.0), (40, -1.0), (40, 0.0))
"""(duration s, turn-rate factor) legs; the factor multiplies the run's turn rate."""

#: 95 % band of the per-step 200-run mean NEES (4 dof): chi2(800) / 200.
NEES_BAND_200 = tuple(float(b) for b in chi2.ppf([0.025, 0.975], 4 * 200) / 200)

TURN_CASES = ((1.0, (0.02, 0.04)), (1.0, (0.06, 0.1)), (3.0, (0.02, 0.04)), (3.0, (0.06, 0.1)))
"""The CI consistency tests' cases: (noise sigma m, turn-rate band rad/s), slow and fast turns
at the lowest and highest noise."""
TURN_CASE_IDS = ("1m-slow", "1m-fast", "3m-slow", "3m-fast")


def turn_case_runs(params: IMMParams) -> Any:
    """A module-scoped pytest fixture ``run``: :func:`manoeuvre_monte_carlo` of ``params`` on
    each of :data:`TURN_CASES` (seed 11, the CI seed). Use as ``run = turn_case_runs(...)``."""
    import pytest

    @pytest.fixture(scope="module", params=TURN_CASES, ids=TURN_CASE_IDS)
    def run(request: Any) -> MonteCarloResult:
        sigma, rates = request.param
        return manoeuvre_monte_carlo(sigma, seed=11, params=params, rates=rates)

    return run


#: A stay probability so close to 1 that the models barely mix: isolates the cost of switching.
STICKY_STAY = 0.9999


def truth(
    n: int, rng: np.random.Generator, rates: tuple[float, float] = (0.02, 0.1)
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact model (1) truth at 1 s: positions (n, K, 2), headings (n, K), rates (n, K), speeds (n,).

    The run's turn rate is uniform in ``rates`` (rad/s) with a random sign.
    """
    w = rng.uniform(*rates, n) * rng.choice([-1.0, 1.0], n)
    state = np.column_stack(
        [rng.uniform(-100, 100, n), rng.uniform(-100, 100, n), rng.uniform(-math.pi, math.pi, n), rng.uniform(1.0, 3.0, n)]
    )
    factor = np.concatenate([np.full(d, f) for d, f in LEGS] + [[LEGS[-1][1]]])
    k_total = factor.size
    pos, head, omega = np.empty((n, k_total, 2)), np.empty((n, k_total)), np.empty((n, k_total))
    for k in range(k_total):
        wk = factor[k] * w
        pos[:, k], head[:, k], omega[:, k] = state[:, :2], wrap_angle(state[:, 2]), wk
        state[:, :2] = arc_positions(state, wk, np.array([1.0]))[:, 0]
        state[:, 2] += wk
    return pos, head, omega, state[:, 3].copy()


@dataclass
class MonteCarloResult:
    """Outcome of :func:`manoeuvre_monte_carlo` (see the module docstring)."""

    lost: float
    straight: np.ndarray
    turn: np.ndarray
    nis: float
    nis_band: tuple[float, float]
    delays: list[int]
    components: np.ndarray
    turn_components: np.ndarray
    cv_nees: float
    spread_share: float
    mu_straight: float
    detect_delays: list[float] | None = None
    """Variable-structure sets only: per turn, the median over the runs that were on a
    confirmed straight leg (``STRAIGHT``) when it began of the time (s) to the first alert."""
    errors: np.ndarray | None = None
    """Median absolute straight-leg errors: position (m), heading (rad), speed (m/s)."""
    undetected_share: float | None = None
    """Variable-structure sets only: the share of the turn steps' NEES sum from ``STRAIGHT`` steps."""


def manoeuvre_monte_carlo(
    sigma: float,
    n: int = 200,
    seed: int = 11,
    params: IMMParams | None = None,
    rates: tuple[float, float] = (0.02, 0.1),
) -> MonteCarloResult:
    """The manoeuvring-target case at noise ``sigma`` (m) with ``params`` (default: defaults)."""
    rng = np.random.default_rng(seed)
    pos, head, omega, speed = truth(n, rng, rates)
    fixes = pos + rng.normal(0.0, sigma, pos.shape)
    params = dataclasses.replace(params if params is not None else IMMParams(), measurement_sigma=sigma)
    k0 = params.init_fixes
    inits = [
        least_squares_init(np.arange(k0, dtype=float), fixes[r, :k0], sigma, params.init_inflation) for r in range(n)
    ]
    imm = make_imm(params)
    imm.add_tracks(np.array([x for x, _ in inits]), np.array([p for _, p in inits]))
    mid = int(np.flatnonzero(imm.omega == 0.0)[0])
    k_total = pos.shape[1]
    nees, nis, ratio, cv_nees, mu0, share = (np.full((n, k_total), np.nan) for _ in range(6))
    comp = np.full((n, k_total, 4), np.nan)
    abs_err = np.full((n, k_total, 3), np.nan)
    misses = np.zeros(n, dtype=int)
    lost = np.zeros(n, dtype=bool)
    vs_modes = np.full((n, k_total), -1) if hasattr(imm, "vs_mode") else None
    for k in range(k0, k_total):
        imm.predict(1.0)
        z_hat, s = imm.predicted_measurement()
        nu = fixes[:, k] - z_hat
        nis[:, k] = np.einsum("ta,tab,tb->t", nu, np.linalg.inv(s), nu)
        accepted = imm.update(fixes[:, k])
        misses = np.where(accepted, 0, misses + 1)
        lost |= misses >= 5
        xc, pc, mu, omega_hat = imm.estimates()
        if vs_modes is not None:
            vs_modes[:, k] = imm.vs_mode  # type: ignore[union-attr]
        true_state = np.column_stack([pos[:, k], head[:, k], speed])
        e = xc - true_state
        e[:, 2] = wrap_angle(e[:, 2])
        nees[:, k] = np.einsum("ta,tab,tb->t", e, np.linalg.inv(pc), e)
        comp[:, k] = e**2 / np.einsum("taa->ta", pc)
        abs_err[:, k] = np.column_stack([np.hypot(e[:, 0], e[:, 1]), np.abs(e[:, 2]), np.abs(e[:, 3])])
        e0 = imm.x[:, mid, :4] - true_state
        e0[:, 2] = wrap_angle(e0[:, 2])
        cv_nees[:, k] = np.einsum("ta,tab,tb->t", e0, np.linalg.inv(imm.P[:, mid, :4, :4]), e0)
        mu0[:, k] = mu[:, mid]
        share[:, k] = 1.0 - np.einsum("tm,tm->t", mu, imm.P[:, :, 2, 2]) / pc[:, 2, 2]
        ratio[:, k] = np.where(omega[:, k] != 0.0, omega_hat / np.where(omega[:, k] == 0.0, 1.0, omega[:, k]), np.nan)
    good = ~lost
    mean_nees = nees[good].mean(axis=0)
    starts = np.cumsum([0] + [d for d, _ in LEGS])
    on_straight = np.zeros(k_total, dtype=bool)
    on_turn = np.zeros(k_total, dtype=bool)
    delays = []
    detect: list[float] = []
    for a, b, (_, f) in zip(starts[:-1], starts[1:], LEGS, strict=True):
        if f == 0.0:
            on_straight[a + 20 : b] = True
        else:
            on_turn[a + 10 : b] = True
            half = np.flatnonzero(np.median(ratio[good, a:b], axis=0) >= 0.5)
            delays.append(int(half[0]) if half.size else 10**6)
            if vs_modes is not None:
                # VS modes: 0 = STRAIGHT (marine_cas_env.tracking.imm_vs)
                was_straight = good & (vs_modes[:, a - 1] == 0)
                off = vs_modes[was_straight, a:b] != 0
                first = np.where(off.any(axis=1), off.argmax(axis=1), b - a)  # s after the turn began
                detect.append(float(np.median(first)) if first.size else float("nan"))
    late_nis = nis[good, 20:]
    undetected = None
    if vs_modes is not None:
        turn_nees = nees[good][:, on_turn]
        undetected = float(turn_nees[vs_modes[good][:, on_turn] == 0].sum() / turn_nees.sum())
    return MonteCarloResult(
        lost=float(lost.mean()),
        straight=mean_nees[on_straight],
        turn=mean_nees[on_turn],
        nis=float(late_nis.mean()),
        nis_band=tuple(float(b) for b in chi2.ppf([0.025, 0.975], 2 * late_nis.size) / late_nis.size),
        delays=delays,
        components=comp[good][:, on_straight].mean(axis=(0, 1)),
        turn_components=comp[good][:, on_turn].mean(axis=(0, 1)),
        cv_nees=float(cv_nees[good][:, on_straight].mean()),
        spread_share=float(share[good][:, on_straight].mean()),
        mu_straight=float(mu0[good][:, on_straight].mean()),
        detect_delays=detect if vs_modes is not None else None,
        errors=np.median(abs_err[good][:, on_straight].reshape(-1, 3), axis=0),
        undetected_share=undetected,
    )


def _row(label: str, r: MonteCarloResult) -> str:
    lo, hi = NEES_BAND_200
    s, t = r.straight, r.turn
    inside = np.mean((s >= lo) & (s <= hi))
    comp = " / ".join(f"{c:.2f}" for c in r.components)
    return (
        f"| {label} | {s.mean():.2f} ({s.min():.2f}-{s.max():.2f}, {100 * inside:.0f} % in band) | {comp} | "
        f"{r.cv_nees:.2f} | {100 * r.spread_share:.0f} % | {t.mean():.2f} ({t.max():.2f}) | {r.nis:.2f} | "
        f"{r.delays[0]} / {r.delays[1]} s |"
        + ("" if r.detect_delays is None else f" {r.detect_delays[0]:g} / {r.detect_delays[1]:g} s |")
        + ("" if r.undetected_share is None else f" {100 * r.undetected_share:.0f} % |")
        + ("" if r.errors is None or r.detect_delays is None else " {:.2f} / {:.3f} / {:.3f} |".format(*r.errors))
    )


#: The three-model variant measured beside :meth:`IMMParams.cv_ct` (docs/tracking.md, "Model sets").
MANOEUVRE_SET = IMMParams.cv_ct(
    model_set="cv_ct_manoeuvre",
    markov=((0.985, 0.01, 0.005), (0.02, 0.97, 0.01), (0.1, 0.6, 0.3)),
    manoeuvre_noise_factor=5.0,
)


#: Trade-off points of the variable-structure grid beside :meth:`IMMParams.vs_grid`
#: (docs/tracking.md, "Variable structure").
VS_VARIANTS = {
    "vs_grid(vs_heading_floor=0.01)": IMMParams.vs_grid(vs_heading_floor=0.01),
    "vs_grid(vs_straight_q_heading=0.003)": IMMParams.vs_grid(vs_straight_q_heading=0.003),
}

#: The faster detector and its neighbours on the trade-off (docs/tracking.md, "A faster detector").
VS_FAST_VARIANTS = {
    "vs_grid_fast()": IMMParams.vs_grid_fast(),
    "vs_grid_fast(vs_heading_floor=0.02, vs_detector_stay_probability=0.85)": IMMParams.vs_grid_fast(
        vs_heading_floor=0.02, vs_detector_stay_probability=0.85
    ),
    "vs_grid(vs_alert_probability=0.15, vs_detector_stay_probability=0.9)": IMMParams.vs_grid(
        vs_alert_probability=0.15, vs_detector_stay_probability=0.9
    ),
}


def main(which: str = "all") -> None:
    """Print the trade-off tables of docs/tracking.md (seed 2026, not the tests' seeds).

    ``which``: ``"grid"`` (the turn-rate grid's two sets), ``"ct"`` (the CT sets), ``"vs"`` (the
    variable-structure grid), ``"vs_fast"`` (its faster detector, with ``vs_grid()`` beside it
    and the defaults' errors) or ``"all"``.
    """
    if which not in ("grid", "ct", "vs", "vs_fast", "all"):
        raise SystemExit(f"usage: python -m tests.imm_monte_carlo [grid|ct|vs|vs_fast|all], got {which!r}")
    vs_only = which in ("vs", "vs_fast")
    print(
        "| case | straight NEES mean (min-max, steps in band) | straight e^2/P (x / y / theta / v) | "
        "straight model alone | heading var from spread | turn NEES mean (max) | NIS | half rate (1st / 2nd turn) |"
        + (" first alert (1st / 2nd turn) | turn NEES from undetected steps | straight errors (m / rad / m/s) |" if vs_only else "")
    )
    print("|---|---|---|---:|---:|---|---:|---:|" + ("---:|---:|---|" if vs_only else ""))
    sets: list[tuple[str, IMMParams]] = []
    if which in ("grid", "all"):
        sets += [("defaults", IMMParams()), ("consistent()", IMMParams.consistent())]
    if which in ("ct", "all"):
        sets += [("cv_ct()", IMMParams.cv_ct()), ("cv_ct_manoeuvre", MANOEUVRE_SET)]
    if which in ("vs", "all"):
        sets += [("vs_grid()", IMMParams.vs_grid())] + list(VS_VARIANTS.items())
    if which == "vs_fast":
        sets += [("vs_grid()", IMMParams.vs_grid())] + list(VS_FAST_VARIANTS.items())
    elif which == "all":
        sets += list(VS_FAST_VARIANTS.items())
    for sigma in (1.0, 2.0, 3.0):
        for name, params in sets:
            print(_row(f"{sigma:g} m, {name}", manoeuvre_monte_carlo(sigma, seed=2026, params=params)), flush=True)
    for rates in ((0.02, 0.04), (0.04, 0.07), (0.07, 0.1)):
        for name, params in sets:
            r = manoeuvre_monte_carlo(2.0, seed=2026, params=params, rates=rates)
            print(_row(f"2 m, rate {rates[0]:g}-{rates[1]:g}, {name}", r), flush=True)
    if which == "vs_fast":
        for sigma in (1.0, 2.0, 3.0):
            r = manoeuvre_monte_carlo(sigma, seed=2026, params=IMMParams())
            errors = " / ".join(f"{e:.3f}" for e in r.errors)  # type: ignore[union-attr]
            print(f"defaults (turn_grid), {sigma:g} m: straight errors {errors}")
    if which in ("grid", "all"):
        # The cause, isolated: with (almost) no model switching the straight legs are consistent.
        sticky = IMMParams.consistent(stay_probability=STICKY_STAY)
        print(_row(f"2 m, consistent(stay_probability={STICKY_STAY:g})", manoeuvre_monte_carlo(2.0, seed=2026, params=sticky)))


if __name__ == "__main__":
    import sys

    main(sys.argv[1] if len(sys.argv) > 1 else "all")
