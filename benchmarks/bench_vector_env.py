"""Vector env throughput: agent-steps/s at several batch sizes B against the lone PettingZoo env
and mpe2's ``simple_spread`` (v4 in mpe2 1.2, v3 before; missing = a loud failure), measured in
the same run, with the IMM and with the ``kf`` / ``truth`` trackers; plus peak memory.

Usage::

    python benchmarks/bench_vector_env.py [--batches 1,16,64,256,1024] [--seconds 3]
        [--trackers imm,kf,truth] [--main-ref /path/to/a/checkout/of/main] [--leak-steps 2000]

Every measurement steps ``paper_fig1`` with pre-drawn random actions in [-1, 1] for at least
``--seconds`` (and at least 2 steps) after a reset that is not timed, and counts agent-steps as
live craft actions. ``--main-ref`` also times the lone env of another checkout (a subprocess with
that checkout first on ``PYTHONPATH``), so "the lone env is not slower than main" is a same-run
ratio. Peak memory: the process's peak resident set (``ru_maxrss``) after each B, largest B
last. The leak check steps B=16 for ``--leak-steps`` vector steps twice and reports the resident
set growth of the second half. One process, one core (single-threaded BLAS); the machines are
shared, so read the ratios.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_env import simple_spread_module  # noqa: E402

SCENARIO = "paper_fig1"


def rss_mib() -> float:
    """Peak resident set of this process so far (MiB; Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mib() -> float:
    """Current resident set (MiB) from /proc (falls back to the peak)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return rss_mib()


def lone_rate(make, seconds: float, seed: int = 0) -> float:
    """Agent-steps/s of a PettingZoo parallel env with random actions."""
    env = make()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    draws = [
        {
            a: rng.uniform(sp.low, sp.high).astype(sp.dtype) if hasattr(sp, "low") else int(rng.integers(sp.n))
            for a, sp in spaces.items()
        }
        for _ in range(64)
    ]
    n = agent_steps = 0
    t0 = time.perf_counter()
    while n < 2 or time.perf_counter() - t0 < seconds:
        if not env.agents:
            env.reset()
        acts = draws[n % 64]
        agent_steps += len(env.agents)
        env.step({a: acts[a] for a in env.agents})
        n += 1
    return agent_steps / (time.perf_counter() - t0)


def vector_rate(batch: int, tracker: str, seconds: float, seed: int = 0) -> float:
    """Agent-steps/s of the vector env at batch size ``batch``."""
    import marine_cas_env

    venv = marine_cas_env.vector_env(SCENARIO, num_envs=batch, tracker=tracker, collision_ends="none")
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    draws = [rng.uniform(-1, 1, (batch, venv.num_agents, 2)).astype(np.float32) for _ in range(8)]
    n = agent_steps = 0
    t0 = time.perf_counter()
    while n < 2 or time.perf_counter() - t0 < seconds:
        agent_steps += int(venv.agent_mask.sum())
        venv.step(draws[n % 8])
        n += 1
    rate = agent_steps / (time.perf_counter() - t0)
    venv.close()
    return rate


def main_ref_rate(path: str, tracker: str, seconds: float) -> float:
    """The lone env's agent-steps/s in a checkout at ``path`` (a subprocess)."""
    code = (
        "import sys, json; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "import marine_cas_env; assert marine_cas_env.__file__.startswith(sys.argv[1]), marine_cas_env.__file__;"
        "from bench_vector_env import lone_rate;"
        "print(json.dumps(lone_rate(lambda: marine_cas_env.parallel_env(sys.argv[3], tracker=sys.argv[4],"
        " collision_ends='none'), float(sys.argv[5]))))"
    )
    env = {**os.environ, "PYTHONPATH": path}
    out = subprocess.run(
        [sys.executable, "-c", code, path, str(Path(__file__).resolve().parent), SCENARIO, tracker, str(seconds)],
        check=True, capture_output=True, text=True, env=env, cwd=path,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def leak_check(steps: int) -> tuple[float, float]:
    """Resident-set growth (MiB) over the first and the second ``steps`` vector steps at B=16."""
    import marine_cas_env

    venv = marine_cas_env.vector_env(SCENARIO, num_envs=16, tracker="imm", max_steps=100)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    act = rng.uniform(-1, 1, (16, venv.num_agents, 2))
    marks = [current_rss_mib()]
    for _ in range(2):
        for _ in range(steps):
            venv.step(act)
        marks.append(current_rss_mib())
    venv.close()
    return marks[1] - marks[0], marks[2] - marks[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--batches", default="1,16,64,256,1024")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--trackers", default="imm,kf,truth")
    parser.add_argument("--main-ref", default=None, help="a checkout of main to time its lone env")
    parser.add_argument("--leak-steps", type=int, default=0)
    args = parser.parse_args()
    import marine_cas_env

    batches = [int(b) for b in args.batches.split(",")]
    trackers = args.trackers.split(",")
    version, spread = simple_spread_module()
    spread_rate = lone_rate(lambda: spread.parallel_env(N=3, max_cycles=25), args.seconds)
    lone = {
        t: lone_rate(lambda t=t: marine_cas_env.parallel_env(SCENARIO, tracker=t, collision_ends="none"), args.seconds)
        for t in trackers
    }
    main_lone = {t: main_ref_rate(args.main_ref, t, args.seconds) for t in trackers} if args.main_ref else {}
    rows: list[tuple[str, int, float, float]] = []
    for b in sorted(batches):
        for t in trackers:
            rows.append((t, b, vector_rate(b, t, args.seconds), rss_mib()))
    print(f"Scenario `{SCENARIO}` (3 craft), random actions, {args.seconds:g} s per measurement, one process.\n")
    print(f"| env | tracker | B | agent-steps/s | x lone env (same tracker) | x simple_spread_{version} | peak RSS MiB |")
    print("|---|---|---:|---:|---:|---:|---:|")
    print(f"| mpe2 simple_spread_{version} (N=3) | - | 1 | {spread_rate:,.0f} | - | 1.00 | - |")
    for t in trackers:
        print(f"| lone parallel_env (this branch) | {t} | 1 | {lone[t]:,.0f} | 1.00 | {lone[t] / spread_rate:.2f} | - |")
        if t in main_lone:
            print(
                f"| lone parallel_env (main, {args.main_ref}) | {t} | 1 | {main_lone[t]:,.0f} | "
                f"{main_lone[t] / lone[t]:.2f} | {main_lone[t] / spread_rate:.2f} | - |"
            )
    for t, b, rate, rss in rows:
        print(f"| vector_env | {t} | {b} | {rate:,.0f} | {rate / lone[t]:.2f} | {rate / spread_rate:.2f} | {rss:,.0f} |")
    if args.leak_steps:
        first, second = leak_check(args.leak_steps)
        print(
            f"\nLeak check (B=16, imm, max_steps=100, {args.leak_steps} vector steps per half): "
            f"resident set +{first:.1f} MiB over the first half, +{second:.1f} MiB over the second."
        )


if __name__ == "__main__":
    main()
