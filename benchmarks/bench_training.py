"""Training throughput (agent-steps per second, learning included) with one and two env processes,
and the learned policy's decision cost against the ``cas`` policy's, measured in the same run.

Usage::

    python benchmarks/bench_training.py [--agent-steps 40000] [--config training/configs/ppo_small.yaml]
        [--main-ref /path/to/a/checkout/of/main] [--processes 1,2]

Each configuration trains the config's PPO (network, batch sizes, envs, curriculum) from scratch
for ``--agent-steps`` craft decisions into a fresh temporary directory, with the periodic
evaluation and checkpoints of the config switched off so only rollout and learning are timed
(``train_summary.json``'s ``agent_steps_per_s``). The decision cost is
:func:`training.ppo_policy.decision_cost` of the shipped checkpoint against ``cas`` on
``paper_fig1``. ``--main-ref`` also trains with the code of another checkout (the old path: a
subprocess with that checkout first on ``PYTHONPATH``), so new path against old is a same-run
ratio. Prints Markdown tables; the machines are shared, so read the ratios.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def train_rate(config: Path, agent_steps: int, processes: int, work: Path) -> float:
    """Agent-steps per second of one short training run with ``processes`` env processes."""
    from training.train import train

    raw = yaml.safe_load(config.read_text())
    raw["budget_agent_steps"] = agent_steps
    raw["n_processes"] = processes
    raw["checkpoint"] = {"every_agent_steps": 10 * agent_steps, "keep": 1}
    raw.pop("evaluation", None)
    cfg_path = work / f"bench_{processes}.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    summary = train(cfg_path, work / f"run_{processes}")
    return float(summary["agent_steps_per_s"])


def main_ref_rate(path: str, config: Path, agent_steps: int, processes: int, work: Path) -> float:
    """``train_rate`` with the code of the checkout at ``path`` (a subprocess)."""
    code = (
        "import sys, json; sys.path.insert(0, sys.argv[1]); sys.path.insert(0, sys.argv[2]);"
        "import training.train as t; assert t.__file__.startswith(sys.argv[1]), t.__file__;"
        "from pathlib import Path; from bench_training import train_rate;"
        "print(json.dumps(train_rate(Path(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), Path(sys.argv[6]))))"
    )
    work.mkdir(parents=True, exist_ok=True)
    out = subprocess.run(
        [sys.executable, "-c", code, path, str(Path(__file__).resolve().parent), str(config),
         str(agent_steps), str(processes), str(work)],
        check=True, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": path}, cwd=path,
    )
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agent-steps", type=int, default=40_000)
    parser.add_argument("--config", default=str(REPO / "training/configs/ppo_small.yaml"))
    parser.add_argument("--checkpoint", default=str(REPO / "training/checkpoints/ppo_small"))
    parser.add_argument("--main-ref", default=None, help="a checkout of main: also time its (old) path")
    parser.add_argument("--processes", default="1,2", help="env process counts to time")
    args = parser.parse_args()
    from training.ppo_policy import decision_cost

    procs = [int(p) for p in args.processes.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        rates = {p: train_rate(Path(args.config), args.agent_steps, p, Path(tmp)) for p in procs}
        old = (
            {p: main_ref_rate(args.main_ref, Path(args.config), args.agent_steps, p, Path(tmp) / "old") for p in procs}
            if args.main_ref
            else {}
        )
    print(f"Training `{Path(args.config).name}`, {args.agent_steps} agent-steps per run:\n")
    print("| path | env processes | agent-steps/s | ratio to this branch, 1st row |")
    print("|---|---:|---:|---:|")
    first = rates[procs[0]]
    for p, r in rates.items():
        print(f"| this branch (vector env) | {p} | {r:,.0f} | {r / first:.2f}x |")
    for p, r in old.items():
        print(f"| {args.main_ref} (old path) | {p} | {r:,.0f} | {r / first:.2f}x |")
    costs = decision_cost(args.checkpoint, "paper_fig1", compare=("cas",))
    print("\nDecision cost on `paper_fig1` (one craft's decision, same run):\n")
    print("| policy | mean ms | median ms | team step ms (mean) |")
    print("|---|---:|---:|---:|")
    for name, c in costs.items():
        label = name.replace(f"{REPO}{os.sep}", "")
        print(
            f"| {label} | {c['per_agent_ms_mean']:.3f} | {c['per_agent_ms_median']:.3f} | "
            f"{c['per_step_ms_mean']:.3f} |"
        )


if __name__ == "__main__":
    main()
