"""CAS cost: decision time per craft per step, env step cost, real-time factor of a full episode.

Usage::

    python benchmarks/bench_cas.py [--scenario paper_fig1] [--repeats 3]

Runs a whole seeded episode with the ``cas`` policy driving every craft and reports, from the
same run: the CAS decision time per craft per step (median and 95th percentile, measured inside
each controller), the env step time, and the real-time factor (simulated seconds per wall
second on one core). ``path_following`` on the same scenario is the reference decision cost.
"""

from __future__ import annotations

import os

# One core: single-threaded BLAS, set before numpy loads (the package does the same when it is
# imported first; here numpy is imported first).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

_REPLAN_TIMES: list[float] = []


def _time_replans() -> None:
    """Time every re-plan (``CASController._build`` of a ``"replan"`` transition: the field
    solves, the streamline, its validation) into ``_REPLAN_TIMES``; installed once."""
    from baselines.cas import CASController

    if getattr(CASController._build, "_timed", False):
        return
    build = CASController._build

    def timed(self, transition, *args, **kwargs):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        try:
            return build(self, transition, *args, **kwargs)
        finally:
            if transition.action == "replan":
                _REPLAN_TIMES.append(time.perf_counter() - t0)

    timed._timed = True  # type: ignore[attr-defined]
    CASController._build = timed  # type: ignore[method-assign]


def run(scenario: str, policy_name: str, seed: int = 0) -> dict[str, float]:
    import marine_cas_env
    from baselines import make_policy

    _time_replans()
    _REPLAN_TIMES.clear()

    env = marine_cas_env.parallel_env(scenario)
    policy = make_policy(policy_name, env)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    decide = []
    step = []
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    while env.agents:
        t0 = time.perf_counter()
        actions = policy.act(obs, infos)
        t1 = time.perf_counter()
        obs, _, _, _, infos = env.step(actions)
        t2 = time.perf_counter()
        decide.append((t1 - t0) / max(len(actions), 1))
        step.append(t2 - t1)
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - cpu_start
    m = env.metrics.summary()
    d = np.array(decide) * 1e3
    return {
        "decision_ms_median": float(np.median(d)),
        "decision_ms_p95": float(np.percentile(d, 95)),
        "env_step_ms_median": float(np.median(step) * 1e3),
        "realtime_factor": float(m["time_s"] / wall),
        "realtime_factor_cpu": float(m["time_s"] / cpu),
        "collisions": float(m["collisions"]),
        "steps": float(m["steps"]),
        "replans": float(len(_REPLAN_TIMES)),
        "replan_ms_median": float(np.median(_REPLAN_TIMES) * 1e3) if _REPLAN_TIMES else 0.0,
        "replan_ms_max": float(np.max(_REPLAN_TIMES) * 1e3) if _REPLAN_TIMES else 0.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="paper_fig1")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rows: dict[str, list[dict[str, float]]] = {"cas": [], "cas_paper": [], "path_following": []}
    for _ in range(args.repeats):
        for name in rows:
            rows[name].append(run(args.scenario, name))
    print(
        f"| policy on {args.scenario} | decision ms/craft/step (median) | p95 | env step ms (median) | "
        f"real-time factor (wall) | (CPU time) | collisions | steps | re-plans | re-plan ms (median) | (max) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, rs in rows.items():
        med = {k: statistics.median(r[k] for r in rs) for k in rs[0]}
        print(
            f"| {name} | {med['decision_ms_median']:.3f} | {med['decision_ms_p95']:.3f} | "
            f"{med['env_step_ms_median']:.3f} | {med['realtime_factor']:.0f}x | "
            f"{med['realtime_factor_cpu']:.0f}x | {med['collisions']:.0f} | "
            f"{med['steps']:.0f} | {med['replans']:.0f} | {med['replan_ms_median']:.1f} | "
            f"{med['replan_ms_max']:.1f} |"
        )


if __name__ == "__main__":
    main()
