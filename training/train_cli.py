"""``marine-cas train --config training/configs/NAME.yaml [--out DIR] [--resume] [--seed N]``.

Wired into ``marine-cas`` by :func:`add_train_arguments` (it adds the ``train`` sub-command
to the CLI's sub-parsers); :func:`cmd_train` runs it. Without ``--out`` the run goes to
``runs/NAME`` (``NAME`` the config file's stem).
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib import resources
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
    parser.add_argument("--quiet", action="store_true", help="no progress bar or evaluation lines")
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="replace the config's seed (torch and the scenario streams), for several runs of one config; "
        "the run's config.yaml records it",
    )
    parser.set_defaults(func=cmd_train)
    return parser


def shipped_configs() -> dict[str, Path]:
    """The training configs shipped as package data, ``{stem: path}`` (``--config smoke``)."""
    root = resources.files("training") / "configs"
    return {
        Path(e.name).stem: Path(str(e)) for e in sorted(root.iterdir(), key=lambda e: e.name) if e.name.endswith(".yaml")
    }


def resolve_config(name: str) -> Path:
    """A config file path, or a shipped config by stem (``smoke``) or by its repository path.

    Raises:
        ValueError: neither (the message lists the shipped configs).
    """
    path = Path(name)
    if path.is_file():
        return path
    shipped = shipped_configs()
    stem = path.stem if path.suffix in (".yaml", ".yml") else path.name
    if stem in shipped and (len(path.parts) == 1 or path.parts[-2:-1] == ("configs",)):
        return shipped[stem]
    raise ValueError(f"no training config at {name!r}; shipped configs: {', '.join(sorted(shipped))}")


def cmd_train(args: argparse.Namespace) -> int:
    """Run ``marine-cas train``; prints the training summary as JSON. Returns the exit code."""
    config = resolve_config(args.config)
    try:
        from training.train import train
    except ImportError as exc:
        raise ValueError(
            f"training needs stable-baselines3 and torch ({exc}); install the CPU build of torch first, "
            "then the extra: pip install torch --index-url https://download.pytorch.org/whl/cpu && "
            "pip install 'marine-cas-env[train]' (see README, 'About torch')"
        ) from exc
    out = Path(args.out) if args.out else Path("runs") / config.stem
    summary = train(config, out, resume=bool(args.resume), progress=not args.quiet, seed=args.seed)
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
