"""The ``marine-cas`` command line.

``marine-cas run --scenario NAME --policy NAME --out DIR [--gif] [--seed S]`` runs one episode
and writes ``DIR/metrics.json``, ``DIR/trajectory.png`` and, with ``--gif``, ``DIR/episode.gif``.
``marine-cas list`` lists scenarios, policies and suites; ``marine-cas validate FILE...`` checks
scenario files; ``marine-cas export NAME FILE`` writes a built-in scenario to a file.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from marine_cas_env.atomic_io import os_error_text, write_json_atomic


class CLIError(Exception):
    """A user error reported as one line on stderr (exit code 2)."""


def run_episode(
    scenario: str,
    policy_name: str,
    seed: int | None,
    out: Path | None,
    gif: bool,
    quiet: bool = False,
    trust_checkpoint: bool = False,
    **config: Any,
) -> dict[str, Any]:
    """Run one episode of ``policy_name`` on ``scenario``; optionally write the outputs to ``out``.

    ``trust_checkpoint`` allows a ``ppo:PATH`` policy to be loaded from an SB3 ``model.zip``,
    which unpickles (``docs/checkpoints.md``); ``config`` goes to the env.
    """
    from tqdm import tqdm

    from marine_cas_env import list_scenarios, parallel_env
    from marine_cas_env.scenarios.registry import SCENARIO_FILE_SUFFIXES
    from training.evaluate import check_policy_spec, resolve_policy
    from training.trust import trusting

    if scenario not in list_scenarios() and not scenario.endswith(SCENARIO_FILE_SUFFIXES):
        raise CLIError(
            f"unknown scenario {scenario!r}; valid: {', '.join(list_scenarios())} or a .yaml/.json file"
        )
    try:
        check_policy_spec(policy_name)
    except ValueError as err:
        raise CLIError(str(err)) from None
    env = parallel_env(scenario, render_mode="rgb_array" if gif else None, **config)
    try:
        with trusting(trust_checkpoint):
            policy = resolve_policy(policy_name, env)
    except (FileNotFoundError, ImportError, ValueError) as err:
        raise CLIError(str(err)) from None
    observations, infos = env.reset(seed=seed)
    policy.reset(seed)
    frames = []
    collision_points: list[tuple[float, float]] = []
    with tqdm(total=env.max_steps, desc=f"{policy_name} on {scenario}", unit="step", disable=quiet) as bar:
        while env.agents:
            actions = policy.act(observations, infos)
            if gif:
                env.set_overlays(policy.overlays())
                frames.append(env.render())
            observations, _, _, _, infos = env.step(actions)
            collision_points += [tuple(i["own_state"][:2]) for i in infos.values() if i.get("collision")]
            bar.update(1)
    metrics = {"scenario": scenario, "policy": policy_name, "seed": seed, **env.metrics.summary()}
    if out is not None:
        from marine_cas_env.rendering.plots import plot_trajectories

        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "metrics.json", metrics, allow_nan=True)
        plot_trajectories(env, out / "trajectory.png", collision_points=collision_points)
        if gif:
            from marine_cas_env.rendering.video import write_video

            env.set_overlays(policy.overlays())
            frames.append(env.render())
            write_video(frames, out / "episode.gif", fps=10)
    env.close()
    return metrics


def _cmd_run(args: argparse.Namespace) -> int:
    metrics = run_episode(
        args.scenario,
        args.policy,
        args.seed,
        Path(args.out),
        args.gif,
        quiet=args.quiet,
        trust_checkpoint=args.trust_checkpoint,
    )
    keys = ("collisions", "mission_completed", "min_separation_m", "steps", "mean_formation_error_m")
    print(json.dumps({k: metrics[k] for k in keys}))
    print(
        f"wrote {Path(args.out) / 'metrics.json'} and {Path(args.out) / 'trajectory.png'}"
        + (f" and {Path(args.out) / 'episode.gif'}" if args.gif else "")
    )
    return 0


def _cmd_list(args: argparse.Namespace) -> int:
    from baselines import list_policies
    from marine_cas_env import get_scenario, list_scenarios

    print("scenarios:")
    for name in list_scenarios():
        print(f"  {name:26s} {get_scenario(name).description}")
    print("policies:")
    for name in list_policies():
        print(f"  {name}")
    from training.ppo_policy import shipped_checkpoints

    print("learned policies (shipped checkpoints; need the train extra):")
    for name, path in shipped_checkpoints().items():
        print(f"  ppo:{name:22s} {path}")
    from marine_cas_env.scenarios.suites import get_suite, list_suites

    print("suites:")
    for name in list_suites():
        suite = get_suite(name)
        print(f"  {name:26s} {len(suite.episode_ids):4d} episodes  {suite.description}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from marine_cas_env.scenarios.io import validate_file

    failed = 0
    for path in args.files:
        problems = validate_file(path)
        if problems:
            failed += 1
            for line in problems:
                print(line, file=sys.stderr)
        else:
            print(f"{path}: ok")
    return 1 if failed else 0


def _cmd_export(args: argparse.Namespace) -> int:
    from marine_cas_env import get_scenario
    from marine_cas_env.scenarios.io import save_scenario

    save_scenario(get_scenario(args.scenario), args.path)
    print(f"wrote {args.path}")
    return 0


def _cmd_figure(args: argparse.Namespace) -> int:
    from marine_cas_env.figures.registry import make_figure

    for path in make_figure(args.name, Path(args.out), seed=args.seed):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``marine-cas``."""
    parser = argparse.ArgumentParser(prog="marine-cas", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one episode and write metrics.json, trajectory.png [, episode.gif]")
    run.add_argument("--scenario", default="paper_fig1")
    run.add_argument("--policy", default="path_following")
    run.add_argument("--out", required=True, help="output directory")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--gif", action="store_true", help="also write an animated GIF of the episode")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="allow ppo:PATH to load an SB3 model.zip, which runs code from the file (docs/checkpoints.md)",
    )
    run.set_defaults(func=_cmd_run)
    lst = sub.add_parser("list", help="list scenarios, policies and suites")
    lst.set_defaults(func=_cmd_list)
    val = sub.add_parser("validate", help="check scenario files (.yaml/.json) against the schema")
    val.add_argument("files", nargs="+")
    val.set_defaults(func=_cmd_validate)
    exp = sub.add_parser("export", help="write a built-in scenario to a .yaml/.json file")
    exp.add_argument("scenario")
    exp.add_argument("path")
    exp.set_defaults(func=_cmd_export)
    fig = sub.add_parser("figure", help="reproduce one of the paper's figures (fig6, ...)")
    fig.add_argument("name")
    fig.add_argument("--out", required=True, help="output directory")
    fig.add_argument("--seed", type=int, default=0)
    fig.set_defaults(func=_cmd_figure)
    from training.cli_commands import add_evaluate_arguments
    from training.train_cli import add_train_arguments

    add_evaluate_arguments(sub)
    add_train_arguments(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``marine-cas`` console command."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (CLIError, ValueError) as exc:
        print(f"marine-cas: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of our output went away (``marine-cas list | head``): not an error of ours.
        # Point stdout at devnull so the interpreter's final flush does not raise again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        print(f"marine-cas: error: {os_error_text(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
