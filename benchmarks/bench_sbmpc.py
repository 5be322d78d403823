"""SB-MPC cost: decision time per craft per step, amortised over its re-decisions.

Usage::

    python benchmarks/bench_sbmpc.py [--scenarios paper_fig1 imazu_13] [--repeats 3]

Runs whole seeded episodes with ``sbmpc`` driving every craft, interleaved with the
``path_following`` reference (and ``velocity_obstacle``, the other reference avoider) on the
same scenario and seed, and reports per policy: the **mean** decision time per craft per step
(one ``policy.act`` call divided by the number of craft; the mean is the amortised figure,
since the SB-MPC evaluates its behaviours only every few seconds and holds the choice in
between), its 95th percentile, the share of steps with a re-decision (sbmpc), and the ratio
of the mean to ``path_following``'s in the same repeat. ``imazu_N`` names Imazu case N.
"""

from __future__ import annotations

import os

# One core: single-threaded BLAS, set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

POLICIES = ("path_following", "sbmpc", "velocity_obstacle")


def _scenario(name: str) -> Any:
    if name.startswith("imazu_"):
        from marine_cas_env.scenarios.imazu import imazu_scenario

        return imazu_scenario(int(name.split("_", 1)[1]))
    return name


def run(scenario: str, policy_name: str, seed: int = 0) -> dict[str, float]:
    """One episode: mean and p95 decision time per craft per step (ms), re-decision share."""
    import marine_cas_env
    from baselines import make_policy

    env = marine_cas_env.parallel_env(_scenario(scenario))
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    per_craft = []
    craft_steps = 0
    while env.agents:
        t0 = time.perf_counter()
        actions = policy.act(obs, infos)
        per_craft.append((time.perf_counter() - t0) / max(len(actions), 1))
        craft_steps += len(actions)
        obs, _, _, _, infos = env.step(actions)
    decisions = 0
    for agent in env.possible_agents:
        ctrl = policy.controller(agent)
        decisions += getattr(ctrl, "n_decisions", 0)
    d = np.array(per_craft) * 1e3
    m = env.metrics.summary()
    return {
        "mean_ms": float(d.mean()),
        "p95_ms": float(np.percentile(d, 95)),
        "redecide_share": decisions / max(craft_steps, 1),
        "collisions": float(m["collisions"]),
        "steps": float(m["steps"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["paper_fig1", "imazu_13"])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print("| scenario | policy | decision ms/craft/step (mean, amortised) | p95 | ratio to path_following | re-decisions per craft-step | collisions | steps |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario in args.scenarios:
        rows: dict[str, list[dict[str, float]]] = {p: [] for p in POLICIES}
        ratios: dict[str, list[float]] = {p: [] for p in POLICIES}
        for _ in range(args.repeats):
            results = {p: run(scenario, p) for p in POLICIES}  # interleaved, same load
            for p in POLICIES:
                rows[p].append(results[p])
                ratios[p].append(results[p]["mean_ms"] / results["path_following"]["mean_ms"])
        for p in POLICIES:
            med = {k: statistics.median(r[k] for r in rows[p]) for k in rows[p][0]}
            share = f"{med['redecide_share']:.2f}" if p == "sbmpc" else "n/a"
            print(
                f"| {scenario} | {p} | {med['mean_ms']:.3f} | {med['p95_ms']:.3f} | "
                f"{statistics.median(ratios[p]):.1f}x | {share} | {med['collisions']:.0f} | {med['steps']:.0f} |"
            )


if __name__ == "__main__":
    main()
