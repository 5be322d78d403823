"""CPU seconds of one ``cas`` episode and of its parts (the A/B of BENCHMARKS.md, session 8).

Usage::

    python benchmarks/profile_cas_parts.py [--scenario paper_fig1] [--seed 0] [--policy cas]

Wraps the parts of a decision with ``time.process_time`` accumulators and prints one line: the
whole episode (env and decisions), the decisions (``CASPolicy.act``), the maneuver builds and,
inside them, the field solves, their leak checks, the streamlines and the rejoin scan; the track
predictions, the polygon predictions and the actual-motion check. Parts nest, so they do not add
up. Run it alternately on two checkouts (``PYTHONPATH=...``) and compare the minima: the process
time of one part still moves with the load beside it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402


def _wrap(owner: Any, name: str, label: str, totals: dict[str, list[float]]) -> None:
    """Replace ``owner.name`` by a wrapper that adds its CPU time to ``totals[label]``."""
    inner: Callable[..., Any] = getattr(owner, name)

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return inner(*args, **kwargs)
        finally:
            entry = totals.setdefault(label, [0.0, 0.0])
            entry[0] += time.process_time() - t0
            entry[1] += 1

    setattr(owner, name, timed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="paper_fig1")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--policy", default="cas")
    args = parser.parse_args()

    import baselines.cas as cas
    import marine_cas_env
    import marine_cas_env.cas.harmonic_field as harmonic_field
    import marine_cas_env.cas.local_planner as local_planner
    from baselines import make_policy

    totals: dict[str, list[float]] = {}
    for owner, name, label in (
        (cas.CASPolicy, "act", "decisions"),
        (cas.CASController, "_build", "maneuver builds"),
        (local_planner, "HarmonicField", "field solves"),
        (harmonic_field.HarmonicField, "_leaking_panels", "leak checks"),
        (local_planner, "streamline", "streamlines"),
        (cas.CASController, "_local_points", "rejoin scan"),
        (cas, "predict_conflicts", "track predictions"),
        (cas, "predict_static_conflicts", "polygon predictions"),
        (cas.CASController, "_motion_conflicts", "actual-motion check"),
    ):
        _wrap(owner, name, label, totals)
    env = marine_cas_env.parallel_env(args.scenario)
    policy = make_policy(args.policy, env)
    obs, infos = env.reset(seed=args.seed)
    policy.reset(args.seed)
    start = time.process_time()
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    totals["episode"] = [time.process_time() - start, 1.0]
    print(" | ".join(f"{k}: {v[0] * 1e3:.0f} ms ({v[1]:.0f})" for k, v in totals.items()))


if __name__ == "__main__":
    main()
