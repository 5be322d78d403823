"""Benchmark: the panel method's thread-count independent kernels against numpy / LAPACK.

Same process, same panel-like matrices (diagonal 1/2, off-diagonal N(0, 1) / 2 pi): the panel
solve with three right-hand sides and the field's matrix-vector product on 4,096 points, each
as ``numpy`` does it with the process's thread settings (the reference), as
:mod:`marine_cas_env.cas.dense` does it (BLAS / LAPACK switched to one thread for the call),
and with dense's numpy fallbacks (:func:`~marine_cas_env.cas.dense.eliminate`, row sums) used
where no BLAS thread control is found. Each figure is the median of ``--repeats`` runs, in
three interleaved blocks. Run it with and without ``OPENBLAS_NUM_THREADS=1``.

Usage::

    python benchmarks/bench_dense.py [--sizes 50 150 300] [--repeats 15]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

START_SETTING = os.environ.get("OPENBLAS_NUM_THREADS", "(unset)")

import numpy as np  # noqa: E402 - after reading the setting (the package sets a default)

from marine_cas_env.cas import dense  # noqa: E402


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 150, 300])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    threads = [lib.get_num_threads() for lib in dense._blas_controllers()]
    print(f"BLAS threads of this process: {threads} (OPENBLAS_NUM_THREADS at start: {START_SETTING}), "
          f"thread control: {dense.has_thread_control()}")
    print("| N | solve: numpy (ms) | dense (ms) | fallback (ms) | matvec 4096 x N: numpy (ms) | dense (ms) | fallback (ms) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        a = rng.normal(size=(n, n)) / (2 * np.pi)
        np.fill_diagonal(a, 0.5)
        b = rng.normal(size=(n, 3))
        p = rng.normal(size=(4096, n))
        x = rng.normal(size=n)
        fns = {
            "solve_np": lambda a=a, b=b: np.linalg.solve(a, b),
            "solve_dense": lambda a=a, b=b: dense.solve(a, b),
            "solve_fallback": lambda a=a, b=b: dense.eliminate(a, b),
            "mv_np": lambda p=p, x=x: p @ x,
            "mv_dense": lambda p=p, x=x: dense.matvec(p, x),
            "mv_fallback": lambda p=p, x=x: np.multiply(p, x[None, :]).sum(axis=1),
        }
        blocks: dict[str, list[float]] = {k: [] for k in fns}
        for _ in range(3):  # interleaved blocks: drifts of the machine hit all alike
            for k, fn in fns.items():
                blocks[k].append(_median_time(fn, args.repeats))
        ms = {k: 1e3 * statistics.median(v) for k, v in blocks.items()}
        print(
            f"| {n} | {ms['solve_np']:.3g} | {ms['solve_dense']:.3g} | {ms['solve_fallback']:.3g} "
            f"| {ms['mv_np']:.3g} | {ms['mv_dense']:.3g} | {ms['mv_fallback']:.3g} |"
        )


if __name__ == "__main__":
    main()
