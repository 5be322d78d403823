"""Env speed: steps per second of ``paper_fig1`` (random actions) against PettingZoo's ``mpe2``
``simple_spread`` (v4 in mpe2 1.2, v3 before; 3 agents, parallel API, random actions), measured in the same run.

Usage::

    python benchmarks/bench_env.py [--steps 3000] [--repeats 3] [--tracker imm]

Prints a Markdown table with steps/s (median of the repeats) and the ratio to simple_spread.
Both envs run in this process on one core; the machines are shared, so read the ratio.
"""

from __future__ import annotations

import os

# One core: single-threaded BLAS, set before numpy loads (the package does the same when it is
# imported first; here numpy is imported first).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import pkgutil  # noqa: E402
import re  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402


def _time_parallel_env(make: Callable[[], object], steps: int, seed: int = 0) -> float:
    env = make()
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    # Pre-draw actions so the timing is the env's, not the sampler's.
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    draws = [
        {
            a: rng.uniform(sp.low, sp.high).astype(sp.dtype)
            if hasattr(sp, "low")
            else int(rng.integers(sp.n))
            for a, sp in spaces.items()
        }
        for _ in range(256)
    ]
    n = 0
    t0 = time.perf_counter()
    while n < steps:
        if not env.agents:
            env.reset()
        acts = draws[n % 256]
        env.step({a: acts[a] for a in env.agents})
        n += 1
    return steps / (time.perf_counter() - t0)


def simple_spread_module() -> tuple[str, Any]:
    """The newest ``simple_spread_vN`` module of mpe2 (v4 in mpe2 1.2, v3 before); fails loudly.

    Raises:
        SystemExit: mpe2 is missing or has no ``simple_spread_v*`` module: a benchmark without its
            reference is not a result.
    """
    try:
        import mpe2
    except ImportError:
        raise SystemExit(
            "mpe2 is not installed: the reference is missing, so there is no result (pip install mpe2)"
        ) from None
    names = sorted(
        (m.name for m in pkgutil.iter_modules(mpe2.__path__) if re.fullmatch(r"simple_spread_v\d+", m.name)),
        key=lambda n: int(n.rsplit("_v", 1)[1]),
    )
    if not names:
        raise SystemExit(f"mpe2 {getattr(mpe2, '__version__', '?')} has no simple_spread_v* module: no reference")
    name = names[-1]
    return name.rsplit("_", 1)[1], importlib.import_module(f"mpe2.{name}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tracker", default="imm", help="tracker of the marine env (imm, kf, truth, ...)")
    args = parser.parse_args()

    import marine_cas_env

    cases: dict[str, Callable[[], object]] = {
        f"marine_cas paper_fig1 (tracker={args.tracker})": lambda: marine_cas_env.parallel_env(
            "paper_fig1", tracker=args.tracker, collision_ends="none"
        ),
        "marine_cas paper_fig1 (tracker=kf)": lambda: marine_cas_env.parallel_env(
            "paper_fig1", tracker="kf", collision_ends="none"
        ),
        "marine_cas paper_fig1 (tracker=truth)": lambda: marine_cas_env.parallel_env(
            "paper_fig1", tracker="truth", collision_ends="none"
        ),
        "marine_cas paper_fig1 (otter dynamics)": lambda: marine_cas_env.parallel_env(
            "paper_fig1", tracker=args.tracker, collision_ends="none", dynamics="otter"
        ),
    }
    version, spread = simple_spread_module()
    reference = f"mpe2 simple_spread_{version} (N=3)"
    cases = {reference: lambda: spread.parallel_env(N=3, max_cycles=25), **cases}
    results: dict[str, float] = {}
    for _ in range(args.repeats):  # interleave the cases so drift hits all of them alike
        for name, make in cases.items():
            results.setdefault(name, [])  # type: ignore[arg-type]
            results[name].append(_time_parallel_env(make, args.steps))  # type: ignore[union-attr]
    print(f"| env | steps/s (median of {args.repeats} x {args.steps} steps) | ratio to simple_spread |")
    print("|---|---|---|")
    ref = statistics.median(results[reference])  # type: ignore[arg-type]
    for name, values in results.items():
        med = statistics.median(values)  # type: ignore[arg-type]
        ratio = f"{med / ref:.2f}"
        print(f"| {name} | {med:,.0f} | {ratio} |")


if __name__ == "__main__":
    main()
