"""Evaluation throughput: episodes per minute of ``evaluate`` on a slice of ``random-200``, with one
and two local worker processes and with Ray, measured in the same run.

Usage::

    python benchmarks/bench_evaluate.py [--episodes 20] [--suite random-200] [--policy path_following]
                                        [--workers 2] [--no-ray]

Every configuration evaluates the same first ``--episodes`` episodes into a fresh temporary
directory. Ray is started once before its timing (``ray.init(num_cpus=WORKERS)``; the start-up
time is printed separately) and timed twice: the first run includes starting Ray's worker
processes (and their imports), the second reuses them. Prints a
Markdown table (wall time, episodes per minute, speed-up over one worker) and checks that the
per-episode results of every configuration are identical. The machines are shared: read the
ratios rather than the absolute figures.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import tempfile
import time
from pathlib import Path
from typing import Any


def _run(suite: str, policy: str, episodes: int, workers: int, backend: str) -> tuple[float, dict[str, Any]]:
    from training.evaluate import deterministic_part, evaluate

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = evaluate(
            suite,
            policy,
            Path(tmp) / "run",
            workers=workers,
            backend=backend,
            episodes=episodes,
            progress=False,
        )
        wall = time.perf_counter() - t0
    return wall, {r["episode_id"]: deterministic_part(r) for r in result.records}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--suite", default="random-200")
    parser.add_argument("--policy", default="path_following")
    parser.add_argument("--workers", type=int, default=2, help="workers of the parallel configurations")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray configuration")
    args = parser.parse_args()

    rows: list[tuple[str, float]] = []
    results: list[dict[str, Any]] = []
    for label, workers in (
        ("local, 1 worker (in-process)", 1),
        (f"local, {args.workers} worker processes", args.workers),
    ):
        wall, per_episode = _run(args.suite, args.policy, args.episodes, workers, "local")
        rows.append((label, wall))
        results.append(per_episode)
    ray_start = None
    if not args.no_ray and importlib.util.find_spec("ray") is not None:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=args.workers, include_dashboard=False, log_to_driver=False)
        ray_start = time.perf_counter() - t0
        try:
            # The first run also starts Ray's worker processes and their imports; the second reuses them.
            for label in (
                f"ray, {args.workers} tasks, first run",
                f"ray, {args.workers} tasks, warm workers",
            ):
                wall, per_episode = _run(args.suite, args.policy, args.episodes, args.workers, "ray")
                rows.append((label, wall))
                results.append(per_episode)
        finally:
            ray.shutdown()

    base = rows[0][1]
    print(
        f"`evaluate` on the first {args.episodes} episodes of `{args.suite}` with `{args.policy}` "
        f"({os.cpu_count()} CPUs):\n"
    )
    print("| configuration | wall time (s) | episodes / min | speed-up |")
    print("|---|---:|---:|---:|")
    for label, wall in rows:
        print(f"| {label} | {wall:.1f} | {60.0 * args.episodes / wall:.1f} | {base / wall:.2f}x |")
    if ray_start is not None:
        print(f"\nRay start-up (not included above): {ray_start:.1f} s")
    elif not args.no_ray:
        print("\nRay is not installed: no Ray row (pip install ray)")
    identical = all(r == results[0] for r in results[1:])
    print(f"\nper-episode results identical across configurations: {identical}")
    if not identical:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
