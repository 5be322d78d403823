"""The ``marine-cas evaluate`` and ``marine-cas compare`` subcommands.

``marine_cas_env.cli.build_parser`` registers both with ``add_evaluate_arguments(sub)``::

    marine-cas evaluate --suite S --policy P --out DIR [--workers N] [--backend local|ray]
                        [--episodes K] [--ray-address ADDR] [--worst-plots K] [--quiet]
                        [--trust-checkpoint]
    marine-cas compare DIR... [--png FILE] [--out FILE.md]

Unknown suite or policy names raise ``ValueError`` with a one-line message listing the valid
ones (the CLI prints it and exits with code 2).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def configure_evaluate_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``evaluate`` to ``parser`` (also used by ``python -m training.evaluate``)."""
    parser.add_argument("--suite", required=True, help="suite name (marine-cas list shows them), a scenario file, or a folder of scenario files")
    parser.add_argument("--policy", required=True, help="policy name, or PREFIX:ARG (e.g. ppo:PATH)")
    parser.add_argument("--out", required=True, help="output directory (an existing run is resumed)")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="parallel episodes: worker processes, or Ray tasks in flight (default 1)",
    )
    parser.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks"
    )
    parser.add_argument(
        "--episodes", type=int, default=None, help="run only the first K episodes of the suite"
    )
    parser.add_argument(
        "--ray-address", default=None, help="Ray cluster address (default: start Ray locally)"
    )
    parser.add_argument(
        "--worst-plots", type=int, default=3, help="plot the trajectories of the K worst episodes (default 3)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="allow ppo:PATH to load an SB3 model.zip, which runs code from the file; workers inherit it "
        "(docs/checkpoints.md)",
    )
    parser.set_defaults(func=cmd_evaluate)
    return parser


def configure_compare_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``compare`` to ``parser``."""
    parser.add_argument("dirs", nargs="+", help="evaluation output directories")
    parser.add_argument("--png", default=None, help="also write bar plots of the main metrics to this PNG")
    parser.add_argument("--out", default=None, help="also write the table to this Markdown file")
    parser.set_defaults(func=cmd_compare)
    return parser


def add_evaluate_arguments(subparsers: Any) -> None:
    """Register the ``evaluate`` and ``compare`` subcommands on ``subparsers`` (from ``add_subparsers``)."""
    configure_evaluate_parser(
        subparsers.add_parser(
            "evaluate", help="run a policy on every episode of a suite (resumable; local processes or Ray)"
        )
    )
    configure_compare_parser(
        subparsers.add_parser("compare", help="side-by-side table and plots of evaluations")
    )


def _validate_names(suite: str, policy: str) -> None:
    from pathlib import Path

    from marine_cas_env.scenarios.suites import get_suite, list_suites
    from training.evaluate import check_policy_spec

    if suite not in list_suites() and not Path(suite).exists():
        raise ValueError(
            f"unknown suite {suite!r}; valid: {', '.join(list_suites())}, a scenario file or a folder of them"
        )
    get_suite(suite)  # a file suite: checks the file or folder
    check_policy_spec(policy)


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run ``evaluate`` from parsed arguments; print the summary table and the written files."""
    from training.evaluate import evaluate
    from training.summary_table import markdown_table

    _validate_names(args.suite, args.policy)
    result = evaluate(
        args.suite,
        args.policy,
        Path(args.out),
        workers=args.workers,
        backend=args.backend,
        episodes=args.episodes,
        ray_address=args.ray_address,
        progress=not args.quiet,
        worst_plots=args.worst_plots,
        trust_checkpoint=args.trust_checkpoint,
    )
    print(markdown_table([(str(result.out_dir), result.summary)]))
    print(
        f"{result.ran} episode(s) run, {result.resumed} resumed, in {result.wall_time_s:.1f} s; "
        f"wrote {result.episodes_path} and {result.summary_path}"
    )
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Print the comparison table of ``args.dirs``; write ``--png`` plots and ``--out`` Markdown."""
    from marine_cas_env.atomic_io import write_text_atomic
    from training.compare import compare

    table = compare(args.dirs, out_png=args.png)
    print(table)
    if args.out:
        write_text_atomic(Path(args.out), table + "\n")
        print(f"wrote {args.out}")
    if args.png:
        print(f"wrote {args.png}")
    return 0


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.evaluate``: the options of ``marine-cas evaluate``."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m training.evaluate", description="Evaluate a policy on a suite of seeded scenarios (the options of marine-cas evaluate).")
    configure_evaluate_parser(parser)
    args = parser.parse_args(argv)
    try:
        return cmd_evaluate(args)
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        from marine_cas_env.atomic_io import os_error_text

        print(f"{parser.prog}: error: {os_error_text(exc)}", file=sys.stderr)
        return 1
