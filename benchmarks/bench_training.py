"""Training throughput (agent-steps per second, learning included) with one and two env processes,
and the learned policy's decision cost against the ``cas`` policy's, measured in the same run.

Usage::

    python benchmarks/bench_training.py [--agent-steps 40000] [--config training/configs/ppo_small.yaml]

Each configuration trains the config's PPO (network, batch sizes, envs, curriculum) from scratch
for ``--agent-steps`` craft decisions into a fresh temporary directory, with the periodic
evaluation and checkpoints of the config switched off so only rollout and learning are timed
(``train_summary.json``'s ``agent_steps_per_s``). The decision cost is
:func:`training.ppo_policy.decision_cost` of the shipped checkpoint against ``cas`` on
``paper_fig1``. Prints Markdown tables; the machines are shared, so read the ratios.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--agent-steps", type=int, default=40_000)
    parser.add_argument("--config", default=str(REPO / "training/configs/ppo_small.yaml"))
    parser.add_argument("--checkpoint", default=str(REPO / "training/checkpoints/ppo_small"))
    args = parser.parse_args()
    from training.ppo_policy import decision_cost

    with tempfile.TemporaryDirectory() as tmp:
        rates = {p: train_rate(Path(args.config), args.agent_steps, p, Path(tmp)) for p in (1, 2)}
    print(f"Training `{Path(args.config).name}`, {args.agent_steps} agent-steps per run:\n")
    print("| env processes | agent-steps/s | ratio to 1 process |")
    print("|---:|---:|---:|")
    for p, r in rates.items():
        print(f"| {p} | {r:,.0f} | {r / rates[1]:.2f}x |")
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
