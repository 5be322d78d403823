"""``marine-cas train --config training/configs/NAME.yaml [--out DIR] [--resume]``.

Wired into ``marine-cas`` by :func:`add_train_arguments` (it adds the ``train`` sub-command
to the CLI's sub-parsers); :func:`cmd_train` runs it. Without ``--out`` the run goes to
``runs/NAME`` (``NAME`` the config file's stem).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_train_arguments(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``train`` sub-command to ``subparsers`` (from ``parser.add_subparsers()``)."""
    parser = subparsers.add_parser(
        "train",
        help="train a PPO policy shared by all craft (stable-baselines3) from a YAML config",
        description=(
            "Train a PPO policy with parameter sharing on random scenarios. Writes checkpoints, "
            "monitor logs, TensorBoard logs, final/ (load with --policy ppo:DIR/final) and training_curve.png."
        ),
    )
    parser.add_argument("--config", required=True, help="training config (training/configs/NAME.yaml)")
    parser.add_argument("--out", default=None, help="run directory (default runs/NAME)")
    parser.add_argument(
        "--resume", action="store_true", help="continue from the newest checkpoint in the run directory"
    )
    parser.set_defaults(func=cmd_train)
    return parser


def cmd_train(args: argparse.Namespace) -> int:
    """Run ``marine-cas train``; prints the training summary as JSON. Returns the exit code."""
    config = Path(args.config)
    if not config.is_file():
        raise ValueError(f"no training config at {config}")
    try:
        from training.train import train
    except ImportError as exc:
        raise ValueError(
            f"training needs stable-baselines3 and torch ({exc}); install with: pip install 'marine-cas-env[train]'"
        ) from exc
    out = Path(args.out) if args.out else Path("runs") / config.stem
    summary = train(config, out, resume=bool(args.resume))
    print(json.dumps(summary, indent=2, sort_keys=True))
    print(f"wrote {out / 'final'} (evaluate with --policy ppo:{out / 'final'})")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m training.train_cli --config ...`` (same options as ``marine-cas train``)."""
    parser = argparse.ArgumentParser(prog="marine-cas")
    sub = parser.add_subparsers(dest="command", required=True)
    add_train_arguments(sub)
    args = parser.parse_args(["train", *(argv if argv is not None else sys.argv[1:])])
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
