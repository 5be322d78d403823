"""Training throughput (agent-steps per second, learning included) with one and two env processes,
and the learned policy's decision cost against the ``cas`` policy's, measured in the same run.

Usage::

    python benchmarks/bench_training.py [--agent-steps 40000] [--config training/configs/ppo_small.yaml]
        [--main-ref /path/to/a/checkout/of/main] [--processes 1,2]
        [--padding-in-loss true,false] [--repeats 1]

Each configuration trains the config's PPO (network, batch sizes, envs, curriculum) from scratch
for ``--agent-steps`` craft decisions into a fresh temporary directory, with the periodic
evaluation and checkpoints of the config switched off so only rollout and learning are timed
(``train_summary.json``'s ``agent_steps_per_s``). The decision cost is
:func:`training.ppo_policy.decision_cost` of the shipped checkpoint against ``cas`` on
``paper_fig1``. ``--main-ref`` also trains with the code of another checkout (the old path: a
subprocess with that checkout first on ``PYTHONPATH``), so new path against old is a same-run
ratio. ``--padding-in-loss true,false`` times the config with the PPO loss over every slot
(SB3's buffer) and over the live craft's decisions only (``training/active_buffer.py``), in
alternating rounds (``--repeats``, median reported). Prints Markdown tables; the machines are
shared, so read the ratios.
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


def train_rate(
    config: Path, agent_steps: int, processes: int, work: Path, padding_in_loss: bool | None = None, tag: str = ""
) -> float:
    """Agent-steps per second of one short training run with ``processes`` env processes.

    ``padding_in_loss`` (when not None) replaces the config's ``ppo.padding_in_loss``.
    """
    from training.train import train

    raw = yaml.safe_load(config.read_text())
    raw["budget_agent_steps"] = agent_steps
    raw["n_processes"] = processes
    raw["checkpoint"] = {"every_agent_steps": 10 * agent_steps, "keep": 1}
    raw.pop("evaluation", None)
    if padding_in_loss is not None:
        raw.setdefault("ppo", {})["padding_in_loss"] = padding_in_loss
    cfg_path = work / f"bench_{processes}{tag}.yaml"
    cfg_path.write_text(yaml.safe_dump(raw))
    summary = train(cfg_path, work / f"run_{processes}{tag}")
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
    parser.add_argument(
        "--padding-in-loss",
        default=None,
        help="true,false: time the config with padding in the PPO loss and without (1 process each)",
    )
    parser.add_argument("--repeats", type=int, default=1, help="alternating rounds of --padding-in-loss")
    args = parser.parse_args()
    from training.ppo_policy import decision_cost

    if args.padding_in_loss is not None:
        padding_rates(Path(args.config), args.agent_steps, args.padding_in_loss, args.repeats)
        return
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


def padding_rates(config: Path, agent_steps: int, choices: str, repeats: int) -> None:
    """Print the training rate with and without padding in the loss, alternating rounds."""
    import statistics

    values = {"true": True, "false": False}
    wanted = [c.strip().lower() for c in choices.split(",")]
    bad = [c for c in wanted if c not in values]
    if bad:
        raise SystemExit(f"--padding-in-loss takes true and/or false, comma-separated; got {choices!r}")
    rates: dict[str, list[float]] = {c: [] for c in wanted}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            for c in wanted:
                rates[c].append(train_rate(config, agent_steps, 1, Path(tmp), values[c], tag=f"_{c}_{k}"))
    first = statistics.median(rates[wanted[0]])
    print(f"Training `{config.name}`, {agent_steps} agent-steps per run, 1 process, {repeats} round(s):\n")
    print("| padding_in_loss | agent-steps/s (median) | each round | ratio to the first row |")
    print("|---|---:|---|---:|")
    for c in wanted:
        med = statistics.median(rates[c])
        each = ", ".join(f"{r:,.0f}" for r in rates[c])
        print(f"| {c} | {med:,.0f} | {each} | {med / first:.2f}x |")


if __name__ == "__main__":
    main()
