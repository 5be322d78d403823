"""Where a vector step's time goes: CPU time per stage of ``MarineCASVectorEnv.step``.

Usage::

    python benchmarks/profile_vector_step.py [--scenario paper_fig1|random] [--batch 256]
        [--tracker imm] [--steps 30] [--warmup 5]

Wraps the stage functions the vector step calls (the per-env methods of the lone env and the
batched functions of the vector env) with ``time.process_time`` counters, steps the vector env
with random actions in [-1, 1] for ``--warmup`` untimed and ``--steps`` timed vector steps,
and prints each stage's CPU milliseconds per vector step and share of the step. Stages that a
checkout does not have are left out, so the same script profiles an older checkout
(``PYTHONPATH=/path/to/checkout``). Nested stages are indented (their time is inside the
stage above). ``random`` draws every episode from ``RandomScenarioSampler()``. One process,
single-threaded BLAS. The wrappers add about a microsecond per call.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import marine_cas_env  # noqa: E402


def _stages() -> list[tuple[Any, str, str]]:
    ve = importlib.import_module("marine_cas_env.vector.vector_env")
    pe = importlib.import_module("marine_cas_env.env.parallel_env")
    world = importlib.import_module("marine_cas_env.core.world")
    bank = importlib.import_module("marine_cas_env.tracking.bank")
    env_cls, vec_cls = pe.MarineCASParallelEnv, ve.MarineCASVectorEnv
    return [
        (env_cls, "_begin_step_rows", "actions (per env)"),
        (ve, "step_worlds", "world step (batched)"),
        (ve, "project_many", "path projection (batched)"),
        (env_cls, "_after_world_step", "path state, reward inputs (per env)"),
        (ve, "weighted_reward_terms", "rewards (batched)"),
        (env_cls, "_after_rewards", "episode ends (per env; + radar where per env)"),
        (world.World, "scan_radar", "  radar scan (per env)"),
        (ve, "scan_worlds", "radar scan (batched)"),
        (vec_cls, "_update_trackers", "trackers, tracks, comms"),
        (bank.IMMTrackerBank, "update", "  IMM bank update (batched)"),
        (env_cls, "_track_and_broadcast", "  track objects + comms (per env)"),
        (world.World, "exchange_broadcasts", "    comms (per env)"),
        (ve, "observation_rows", "observations (batched)"),
        (env_cls, "_end_step_rows", "step end, outcome arrays (per env)"),
        (vec_cls, "_start", "auto-resets (per env)"),
        (vec_cls, "_stack_infos", "infos stacking"),
        (vec_cls, "step", "TOTAL"),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_fig1")
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--tracker", default="imm")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=5)
    args = parser.parse_args()
    spent: dict[str, float] = {}
    order: list[str] = []
    for owner, name, label in _stages():
        f = getattr(owner, name, None)
        if f is None:
            continue
        order.append(label)

        def timed(*a: Any, _f: Any = f, _label: str = label, **k: Any) -> Any:
            t = time.process_time()
            try:
                return _f(*a, **k)
            finally:
                spent[_label] = spent.get(_label, 0.0) + time.process_time() - t

        setattr(owner, name, timed)
    if args.scenario == "random":
        from marine_cas_env.vector import RandomScenarioSampler

        source: Any = RandomScenarioSampler()
    else:
        source = args.scenario
    venv = marine_cas_env.vector_env(source, num_envs=args.batch, tracker=args.tracker)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = (args.batch, venv.num_agents, 2)
    agent_steps = 0
    for k in range(args.warmup + args.steps):
        if k == args.warmup:
            spent.clear()
            agent_steps = 0
        agent_steps += int(venv.agent_mask.sum())
        venv.step(rng.uniform(-1.0, 1.0, shape))
    total = spent.get("TOTAL", float("nan"))
    print(
        f"{args.scenario}, B={args.batch}, tracker {args.tracker}, steps {args.warmup + 1}-{args.warmup + args.steps}: "
        f"{1e3 * total / args.steps:.1f} CPU-ms per vector step, {agent_steps / total:,.0f} agent-steps per CPU-s"
    )
    print("| stage | CPU-ms per vector step | share |")
    print("|---|---:|---:|")
    for label in order:
        if label in spent:
            print(f"| {label} | {1e3 * spent[label] / args.steps:.2f} | {100 * spent[label] / total:.1f} % |")


if __name__ == "__main__":
    main()
