"""Loading and acting with a learned policy: the safe format against SB3's ``model.zip``, same run.

Usage::

    python benchmarks/bench_checkpoint.py [--checkpoint training/checkpoints/ppo_small] [--repeats 5]

Measures, for the same checkpoint folder:

* load time: :func:`training.ppo_policy.load_safe_model` (JSON + ``torch.load(weights_only=True)``)
  against ``PPO.load(model.zip)`` plus the JSON normaliser (the trusted SB3 path), median of
  ``--repeats`` loads each, alternated, after one warm-up load of each (imports excluded);
* decision time: one craft's :class:`training.ppo_policy.PPOController` ``act`` call on the
  observations of a ``paper_fig1`` rollout, with the safe actor and with the SB3 model,
  alternated in blocks of 200 calls (median per call);
* the largest action difference between the two (0 means bit-identical).

Prints a Markdown table; the machines are shared, so read the ratios.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--checkpoint", default=str(REPO / "training/checkpoints/ppo_small"))
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    import torch
    from stable_baselines3 import PPO

    import marine_cas_env
    from training.ppo_policy import PPOController, load_normalizer, load_safe_model

    torch.set_num_threads(1)
    folder = Path(args.checkpoint)

    def load_safe() -> tuple:
        return load_safe_model(folder)

    def load_sb3() -> tuple:
        return PPO.load(str(folder / "model.zip"), device="cpu"), load_normalizer(folder / "model.zip")

    load_safe(), load_sb3()  # warm-up: imports and file cache
    t_safe: list[float] = []
    t_sb3: list[float] = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        safe_model, normalizer = load_safe()
        t_safe.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sb3_model, _ = load_sb3()
        t_sb3.append(time.perf_counter() - t0)

    env = marine_cas_env.parallel_env("paper_fig1", max_steps=400)
    observations, infos = env.reset(seed=0)
    rollout = []
    ctrl = PPOController(safe_model, normalizer)
    while env.agents:
        rollout += [observations[a] for a in env.agents]
        observations, _, _, _, infos = env.step({a: ctrl.act(observations[a], infos[a]) for a in env.agents})
    env.close()

    controllers = {"safe": PPOController(safe_model, normalizer), "sb3": PPOController(sb3_model, normalizer)}
    per_call: dict[str, list[float]] = {k: [] for k in controllers}
    worst = 0.0
    for start in range(0, len(rollout), 200):
        block = rollout[start : start + 200]
        for name, c in controllers.items():
            for x in block:
                t0 = time.perf_counter()
                c.act(x, {})
                per_call[name].append(time.perf_counter() - t0)
        for x in block:
            diff = controllers["safe"].act(x, {}) - controllers["sb3"].act(x, {})
            worst = max(worst, float(np.abs(diff).max()))

    load_ms = {"safe": 1e3 * statistics.median(t_safe), "sb3": 1e3 * statistics.median(t_sb3)}
    act_ms = {k: 1e3 * statistics.median(v) for k, v in per_call.items()}
    print(f"Checkpoint `{folder.name}`, {len(rollout)} decisions of a `paper_fig1` rollout, {args.repeats} loads:\n")
    print("| path | load ms (median) | ratio to SB3 | decision ms (median) | ratio to SB3 |")
    print("|---|---:|---:|---:|---:|")
    for name, label in (("safe", "safe format (`MlpActor`)"), ("sb3", "SB3 `PPO.load` + `predict`")):
        print(
            f"| {label} | {load_ms[name]:.1f} | {load_ms[name] / load_ms['sb3']:.2f}x | "
            f"{act_ms[name]:.3f} | {act_ms[name] / act_ms['sb3']:.2f}x |"
        )
    print(f"\nLargest action difference: {worst:g}")


if __name__ == "__main__":
    main()
