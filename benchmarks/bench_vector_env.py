"""Vector env throughput: agent-steps/s at several batch sizes B against the lone PettingZoo env
and mpe2's ``simple_spread`` (v4 in mpe2 1.2, v3 before; missing = a loud failure), measured in
the same run, with the IMM and with the ``kf`` / ``truth`` trackers; plus peak memory.

Usage::

    python benchmarks/bench_vector_env.py [--batches 1,16,64,256,1024] [--seconds 3]
        [--trackers imm,kf,truth] [--repeats 3] [--main-ref /path/to/a/checkout/of/main]
        [--leak-steps 2000] [--sampled 64,256]

Every measurement steps ``paper_fig1`` with pre-drawn random actions in [-1, 1] for at least
``--seconds`` of this process's CPU time (``time.process_time``: the machines are shared, and
CPU time is far less disturbed by other processes than wall time; at least 2 steps) after a
reset that is not timed, and counts agent-steps as live craft actions. ``--repeats`` rounds
interleave every configuration of a batch size (and the references), and the table shows
medians. ``--main-ref`` also times the lone env of another checkout (a subprocess with that
checkout first on ``PYTHONPATH``, right after this branch's lone env in every round), so "the
lone env is not slower than main" is a same-run ratio. Peak memory: the process's peak resident set (``ru_maxrss``) after each B, largest B
last. The leak check steps B=16 for ``--leak-steps`` vector steps twice and reports the
resident-set change over each half. ``--sampled B,...`` instead times the vector env on random
scenarios (``RandomScenarioSampler()``, IMM) against ``--main-ref``'s vector env, alternating
rounds. One process, one core (single-threaded BLAS).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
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


def _draws(env, rng: np.random.Generator) -> list[dict]:
    spaces = {a: env.action_space(a) for a in env.possible_agents}
    return [
        {
            a: rng.uniform(sp.low, sp.high).astype(sp.dtype) if hasattr(sp, "low") else int(rng.integers(sp.n))
            for a, sp in spaces.items()
        }
        for _ in range(64)
    ]


def time_lone(env, draws: list[dict], seconds: float) -> float:
    """Agent-steps per CPU-second of a (reset) PettingZoo parallel env with random actions."""
    n = agent_steps = 0
    t0 = time.process_time()
    while n < 2 or time.process_time() - t0 < seconds:
        if not env.agents:
            env.reset()
        acts = draws[n % 64]
        agent_steps += len(env.agents)
        env.step({a: acts[a] for a in env.agents})
        n += 1
    return agent_steps / (time.process_time() - t0)


def lone_rate(make, seconds: float, repeats: int = 1, seed: int = 0) -> float:
    """Median agent-steps per CPU-second of a PettingZoo parallel env over ``repeats`` runs."""
    env = make()
    env.reset(seed=seed)
    draws = _draws(env, np.random.default_rng(seed))
    return statistics.median(time_lone(env, draws, seconds) for _ in range(repeats))


def time_vector(venv, draws: list, seconds: float) -> float:
    """Agent-steps per CPU-second of a (reset) vector env."""
    n = agent_steps = 0
    t0 = time.process_time()
    while n < 2 or time.process_time() - t0 < seconds:
        agent_steps += int(venv.agent_mask.sum())
        venv.step(draws[n % len(draws)])
        n += 1
    return agent_steps / (time.process_time() - t0)


def main_ref_rate(path: str, tracker: str, seconds: float, repeats: int) -> float:
    """The lone env's agent-steps per CPU-second in a checkout at ``path`` (a subprocess)."""
    code = (
        "import sys, json; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "import marine_cas_env; assert marine_cas_env.__file__.startswith(sys.argv[1]), marine_cas_env.__file__;"
        "from bench_vector_env import lone_rate;"
        "print(json.dumps(lone_rate(lambda: marine_cas_env.parallel_env(sys.argv[3], tracker=sys.argv[4],"
        " collision_ends='none'), float(sys.argv[5]), int(sys.argv[6]))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, path, str(Path(__file__).resolve().parent), SCENARIO, tracker,
         str(seconds), str(repeats)],
        check=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": path}, cwd=path,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def sampled_rate(batch: int, seconds: float) -> float:
    """Agent-steps per CPU-second of a vector env of random scenarios (``RandomScenarioSampler``, IMM)."""
    import marine_cas_env
    from marine_cas_env.vector.samplers import RandomScenarioSampler

    venv = marine_cas_env.vector_env(RandomScenarioSampler(), num_envs=batch, tracker="imm")
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    draws = [rng.uniform(-1, 1, (batch, venv.num_agents, 2)).astype(np.float32) for _ in range(4)]
    rate = time_vector(venv, draws, seconds)
    venv.close()
    return rate


def main_ref_sampled_rate(path: str, batch: int, seconds: float) -> float:
    """:func:`sampled_rate` in a checkout at ``path`` (a subprocess)."""
    code = (
        "import sys, json; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "import marine_cas_env; assert marine_cas_env.__file__.startswith(sys.argv[1]), marine_cas_env.__file__;"
        "from bench_vector_env import sampled_rate;"
        "print(json.dumps(sampled_rate(int(sys.argv[3]), float(sys.argv[4]))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, path, str(Path(__file__).resolve().parent), str(batch), str(seconds)],
        check=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": path}, cwd=path,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def leak_check(steps: int) -> tuple[float, float]:
    """Resident-set change (MiB) over the first and the second ``steps`` vector steps at B=16."""
    import marine_cas_env

    venv = marine_cas_env.vector_env(SCENARIO, num_envs=16, tracker="imm", max_steps=100)
    venv.reset(seed=0)
    act = np.random.default_rng(0).uniform(-1, 1, (16, venv.num_agents, 2))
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
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--main-ref", default=None, help="a checkout of main to time its lone env")
    parser.add_argument("--leak-steps", type=int, default=0)
    parser.add_argument(
        "--sampled",
        default="",
        help="batch sizes (e.g. 64,256) to also time on random scenarios, against --main-ref's vector env",
    )
    args = parser.parse_args()
    if args.sampled:
        sampled_table(args)
        return
    import marine_cas_env

    batches = sorted(int(b) for b in args.batches.split(","))
    trackers = args.trackers.split(",")
    reps = args.repeats
    version, spread = simple_spread_module()
    makers = {"spread": lambda: spread.parallel_env(N=3, max_cycles=25)}
    makers.update(
        {t: (lambda t=t: marine_cas_env.parallel_env(SCENARIO, tracker=t, collision_ends="none")) for t in trackers}
    )
    lone_envs = {}
    for name, make in makers.items():
        env = make()
        env.reset(seed=0)
        lone_envs[name] = (env, _draws(env, np.random.default_rng(0)))
    lone_runs: dict[str, list[float]] = {name: [] for name in makers}
    main_runs: dict[str, list[float]] = {t: [] for t in trackers}
    for _ in range(reps):  # interleaved (main's lone env too), so drift hits every case alike
        for name, (env, draws) in lone_envs.items():
            lone_runs[name].append(time_lone(env, draws, args.seconds))
            if args.main_ref and name in main_runs:
                main_runs[name].append(main_ref_rate(args.main_ref, name, args.seconds, 1))
    spread_rate = statistics.median(lone_runs.pop("spread"))
    lone = {t: statistics.median(v) for t, v in lone_runs.items()}
    main_lone = {t: statistics.median(v) for t, v in main_runs.items()} if args.main_ref else {}
    rows: list[tuple[str, int, float, float]] = []
    for b in batches:
        venvs = {}
        for t in trackers:
            venv = marine_cas_env.vector_env(SCENARIO, num_envs=b, tracker=t, collision_ends="none")
            venv.reset(seed=0)
            rng = np.random.default_rng(0)
            venvs[t] = (venv, [rng.uniform(-1, 1, (b, venv.num_agents, 2)).astype(np.float32) for _ in range(4)])
        runs: dict[str, list[float]] = {t: [] for t in trackers}
        for _ in range(reps):
            for t, (venv, draws) in venvs.items():
                runs[t].append(time_vector(venv, draws, args.seconds))
        peak = rss_mib()
        for t in trackers:
            rows.append((t, b, statistics.median(runs[t]), peak))
            venvs[t][0].close()
        del venvs
    print(
        f"Scenario `{SCENARIO}` (3 craft), random actions, median of {reps} x {args.seconds:g} CPU-s "
        "per configuration, one process.\n"
    )
    print(
        f"| env | tracker | B | agent-steps per CPU-s | x lone env (same tracker) | x simple_spread_{version} "
        f"| peak RSS MiB (all trackers' batches of this B alive) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|")
    print(f"| mpe2 simple_spread_{version} (N=3) | - | 1 | {spread_rate:,.0f} | - | 1.00 | - |")
    for t in trackers:
        print(f"| lone parallel_env (this branch) | {t} | 1 | {lone[t]:,.0f} | 1.00 | {lone[t] / spread_rate:.2f} | - |")
        if t in main_lone:
            print(
                f"| lone parallel_env (main checkout) | {t} | 1 | {main_lone[t]:,.0f} | "
                f"{main_lone[t] / lone[t]:.2f} | {main_lone[t] / spread_rate:.2f} | - |"
            )
    for t, b, rate, rss in rows:
        print(f"| vector_env | {t} | {b} | {rate:,.0f} | {rate / lone[t]:.2f} | {rate / spread_rate:.2f} | {rss:,.0f} |")
    if args.leak_steps:
        first, second = leak_check(args.leak_steps)
        print(
            f"\nLeak check (B=16, imm, max_steps=100, {args.leak_steps} vector steps = "
            f"{16 * args.leak_steps:,} env-steps per half): resident set {first:+.1f} MiB over the first "
            f"half, {second:+.1f} MiB over the second."
        )


def sampled_table(args: argparse.Namespace) -> None:
    """Random scenarios: this checkout's vector env against --main-ref's, alternating rounds."""
    if not args.main_ref:
        raise SystemExit("--sampled needs --main-ref (the reference the ratio is taken against)")
    print(
        f"Random scenarios (`RandomScenarioSampler()`, IMM), median of {args.repeats} alternating rounds of "
        f"{args.seconds:g} CPU-s.\n"
    )
    print("| B | this checkout, agent-steps per CPU-s | main-ref vector env | ratio |")
    print("|---:|---:|---:|---:|")
    for b in sorted(int(x) for x in args.sampled.split(",")):
        mine, ref = [], []
        for _ in range(args.repeats):
            mine.append(sampled_rate(b, args.seconds))
            ref.append(main_ref_sampled_rate(args.main_ref, b, args.seconds))
        m, r = statistics.median(mine), statistics.median(ref)
        print(f"| {b} | {m:,.0f} | {r:,.0f} | {m / r:.2f}x |")


if __name__ == "__main__":
    main()
