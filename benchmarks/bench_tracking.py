"""Benchmark: one IMM predict-update cycle, numpy :class:`BatchedIMM` against filterpy 2.0.

All run in the same process on the same data: :meth:`BatchedIMM.step` (mixing, prediction,
gating, update, mode probabilities, speed folding); filterpy's bare ``IMMEstimator`` over the
EKF subclass of :mod:`marine_cas_env.tracking.imm_filterpy` (``predict`` then ``update``, the
targets' comparison); and :class:`FilterpyIMM` (the same estimator wrapped with the numpy
core's gating, missed-detection rule and speed folding, i.e. equal functionality). Cases:
1 track x 5 models, and 64 tracks x 5 models (filterpy: 64 estimators in a loop; numpy: one
batched call), reported per track. Each figure is the median over ``--repeats`` interleaved
timeit repeats (``--number`` numpy cycles each; fewer filterpy cycles for 64 tracks).

Usage::

    python benchmarks/bench_tracking.py [--repeats 7] [--number 200] [--models 5]
"""

from __future__ import annotations

import argparse
import statistics
import timeit

import numpy as np

from marine_cas_env.tracking.imm import BatchedIMM, IMMParams
from marine_cas_env.tracking.imm_filterpy import FilterpyIMM


def _scenario(
    n_tracks: int, n_cycles: int, rng: np.random.Generator, sigma: float = 2.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Initial states, a common covariance and fixes (n_cycles, n_tracks, 2) of constant-turn targets."""
    x0 = np.column_stack(
        [
            rng.uniform(-100.0, 100.0, n_tracks),
            rng.uniform(-100.0, 100.0, n_tracks),
            rng.uniform(-2.5, 2.5, n_tracks),
            rng.uniform(1.0, 3.0, n_tracks),
        ]
    )
    omega = rng.uniform(-0.05, 0.05, n_tracks)
    t = np.arange(1, n_cycles + 1, dtype=float)[:, None]
    th = x0[:, 2] + omega * t
    half = 0.5 * omega * t
    chord = x0[:, 3] * t * np.sinc(half / np.pi)
    pos = np.stack(
        [x0[:, 0] + chord * np.cos(x0[:, 2] + half), x0[:, 1] + chord * np.sin(x0[:, 2] + half)], -1
    )
    del th
    p0 = np.broadcast_to(np.diag([4.0, 4.0, 0.1, 0.2]), (n_tracks, 4, 4)).copy()
    return x0, p0, pos + rng.normal(0.0, sigma, pos.shape)


def bench_case(
    n_tracks: int, n_models: int, repeats: int, number: int, seed: int = 0
) -> tuple[float, float, float]:
    """Median seconds per track and cycle: (numpy, bare filterpy, filterpy with the same engineering).

    All process the same fixes of constant-turn targets, one fix per cycle; the repeats of
    the three are interleaved so that drifts of the machine's speed hit them alike.
    """
    rng = np.random.default_rng(seed)
    params = IMMParams(n_models=n_models, measurement_sigma=2.0)
    number_fp = max(5, number // max(1, n_tracks // 4))
    n_cycles = 2 + repeats * (number + 2 * number_fp)
    x0, p0, fixes = _scenario(n_tracks, n_cycles, rng)
    batched = BatchedIMM(params)
    batched.add_tracks(x0, p0)
    bare = [FilterpyIMM(params, x0[k], p0[k]) for k in range(n_tracks)]
    full = [FilterpyIMM(params, x0[k], p0[k]) for k in range(n_tracks)]
    imms = [r.imm for r in bare]
    filters = [r.imm.filters for r in bare]
    np_fixes = iter(fixes)
    bare_fixes = iter(fixes[:, :, :, None])  # filterpy wants column vectors
    full_fixes = iter(fixes)

    def numpy_cycle() -> None:
        batched.step(1.0, next(np_fixes))

    def bare_cycle() -> None:
        for imm, fs, zk in zip(imms, filters, next(bare_fixes), strict=True):
            for f in fs:
                f.dt = 1.0
            imm.predict()
            imm.update(zk)

    def full_cycle() -> None:
        for ref, zk in zip(full, next(full_fixes), strict=True):
            ref.step(1.0, zk)

    numpy_cycle()
    bare_cycle()
    full_cycle()
    t_np, t_bare, t_full = [], [], []
    for _ in range(repeats):
        t_np.append(timeit.timeit(numpy_cycle, number=number) / number)
        t_bare.append(timeit.timeit(bare_cycle, number=number_fp) / number_fp)
        t_full.append(timeit.timeit(full_cycle, number=number_fp) / number_fp)
    return tuple(statistics.median(t) / n_tracks for t in (t_np, t_bare, t_full))  # type: ignore[return-value]


def main(argv: list[str] | None = None) -> None:
    """Run the cases and print a markdown table of per-track cycle times and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timeit repeats (median taken)")
    parser.add_argument("--number", type=int, default=200, help="numpy cycles per repeat")
    parser.add_argument("--models", type=int, default=5, help="models per track (odd)")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.number < 1:
        parser.error("--repeats and --number must be >= 1")
    print(
        f"IMM predict-update cycle, {args.models} models, median of {args.repeats} repeats (us per track)\n"
    )
    print(
        "| tracks | numpy BatchedIMM | filterpy IMMEstimator | speed-up | target "
        "| filterpy + gating/fold (FilterpyIMM) | speed-up |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n_tracks, target in ((1, 10.0), (64, 100.0)):
        t_np, t_bare, t_full = bench_case(n_tracks, args.models, args.repeats, args.number)
        ok = "met" if t_bare / t_np >= target else "missed"
        print(
            f"| {n_tracks} | {t_np * 1e6:.1f} | {t_bare * 1e6:.1f} | {t_bare / t_np:.1f}x "
            f"| >= {target:.0f}x ({ok}) | {t_full * 1e6:.1f} | {t_full / t_np:.1f}x |"
        )


if __name__ == "__main__":
    main()
