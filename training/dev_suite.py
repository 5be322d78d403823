"""A held-out development set for choosing between training runs, written as scenario files.

``python -m training.dev_suite OUT [--start 2900100] [--count 48]`` writes ``OUT/dev_<seed>.yaml``
for generator seeds ``start .. start + count - 1``, drawn like ``random-200`` (team size
``1 + k % 6``, traffic-density bin ``(k // 6) % 4``, :func:`random_200_params`) but on seeds far
from the evaluation block and from every training ``seed_range``, so decisions taken on it do
not tune to any suite. Evaluate on it with ``marine-cas evaluate --suite OUT --policy ...``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from marine_cas_env.scenarios.io import save_scenario
from marine_cas_env.scenarios.random_gen import random_scenario
from marine_cas_env.scenarios.suites import check_training_seeds, random_200_params

DEV_START = 2_900_100
"""First generator seed of the default development set (above the periodic-evaluation seeds)."""


def write_dev_suite(out: str | Path, start: int = DEV_START, count: int = 48) -> list[Path]:
    """Write ``count`` scenario files (seeds ``start + k``) into ``out``; returns their paths.

    Raises:
        ValueError: ``count < 1`` or seeds that meet the evaluation block.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    seeds = range(start, start + count)
    check_training_seeds(seeds)
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    return [
        save_scenario(random_scenario(seed, random_200_params(k), name=f"dev_{seed}"), root / f"dev_{seed}.yaml")
        for k, seed in enumerate(seeds)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m training.dev_suite", description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--start", type=int, default=DEV_START)
    parser.add_argument("--count", type=int, default=48)
    args = parser.parse_args(argv)
    paths = write_dev_suite(args.out, args.start, args.count)
    print(f"wrote {len(paths)} scenario files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
