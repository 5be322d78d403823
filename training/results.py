"""``RESULTS.md``: every registered baseline and shipped learned policy evaluated on every named suite.

Regenerate it with one command (from the repository root)::

    python -m training.results [--suites paper imazu ...] [--policies P ...] [--workers 2]
                               [--episodes K] [--runs-dir runs/results] [--out RESULTS.md]

Each (suite, policy) pair is evaluated with :func:`training.evaluate.evaluate` into
``RUNS_DIR/SUITE/POLICY`` (resumable: an interrupted regeneration continues where it stopped;
delete ``RUNS_DIR`` to recompute from scratch), then ``RESULTS.md`` gets one comparison table
per suite (:func:`training.summary_table.markdown_table`), a breakdown by team size and number of
targets where the suite varies them, and the command that regenerates it. Bar plots per suite
are written to ``RUNS_DIR/SUITE/compare.png``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from training.ablation import ablation_section
from training.episode_files import run_dir_name

__all__ = ["run_dir_name", "write_results_md", "main"]

DEFAULT_SUITES: tuple[str, ...] = ("paper", "imazu", "imazu-5seeds", "random-200", "dense-traffic")
DEFAULT_RUNS_DIR = "runs/results"
DEFAULT_OUT = "RESULTS.md"
DEFAULT_WORKERS = 2
DEFAULT_ABLATION_DIR = "runs/ablation"


def regenerate_command(
    suites: Sequence[str],
    policies: Sequence[str] | None,
    runs_dir: str,
    workers: int,
    episodes: int | None,
    out_path: str,
    ablation_dir: str = DEFAULT_ABLATION_DIR,
) -> str:
    """The ``python -m training.results ...`` command line that reproduces these arguments."""
    parts = ["python", "-m", "training.results"]
    if tuple(suites) != DEFAULT_SUITES:
        parts += ["--suites", *suites]
    if policies is not None:
        parts += ["--policies", *policies]
    if workers != DEFAULT_WORKERS:
        parts += ["--workers", str(workers)]
    if episodes is not None:
        parts += ["--episodes", str(episodes)]
    if str(runs_dir) != DEFAULT_RUNS_DIR:
        parts += ["--runs-dir", str(runs_dir)]
    if str(out_path) != DEFAULT_OUT:
        parts += ["--out", str(out_path)]
    if str(ablation_dir) != DEFAULT_ABLATION_DIR:
        parts += ["--ablation-dir", str(ablation_dir)]
    return " ".join(shlex.quote(p) for p in parts)


def _pct(x: Any) -> str:
    return "n/a" if x is None else f"{100.0 * float(x):.1f} %"


def _group_table(policies: Sequence[str], summaries: Sequence[Mapping[str, Any]]) -> str:
    """Collision rate / mission completion per group (team size, suite stratum) and policy, in summary order."""
    groups: list[str] = []
    for s in summaries:
        for g in s.get("groups", {}):
            if g not in groups:
                groups.append(g)
    if not groups:
        return ""

    lines = [
        "| group (episodes) | " + " | ".join(f"`{p}` collision / completion" for p in policies) + " |",
        "|---|" + "---:|" * len(policies),
    ]
    for g in groups:
        aggs = [s.get("groups", {}).get(g) for s in summaries]
        n = next((a["episodes"] for a in aggs if a), 0)
        label = g.replace("n_agents=", "team size ").replace("subgroup=", "")
        cells = [
            "n/a" if a is None else f"{_pct(a['collision_rate'])} / {_pct(a['completion_rate'])}"
            for a in aggs
        ]
        lines.append(f"| {label} ({n}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


RESULTS_NOTES = "results_notes.md"
"""Hand-written reading of the tables (``training/results_notes.md``), appended to RESULTS.md."""

def shipped_learned_policies() -> list[str]:
    """``ppo:NAME`` specs of the learned policies shipped as package data."""
    from training.ppo_policy import shipped_checkpoints

    return [f"ppo:{name}" for name in shipped_checkpoints()]


def write_results_md(
    out_path: str | os.PathLike[str] = DEFAULT_OUT,
    suites: Sequence[str] = DEFAULT_SUITES,
    policies: Sequence[str] | None = None,
    runs_dir: str | os.PathLike[str] = DEFAULT_RUNS_DIR,
    workers: int = DEFAULT_WORKERS,
    episodes: int | None = None,
    progress: bool = True,
    ablation_dir: str | os.PathLike[str] = DEFAULT_ABLATION_DIR,
) -> Path:
    """Evaluate every policy on every suite (resumably) and write ``RESULTS.md``.

    Args:
        out_path: the Markdown file to write (atomically).
        suites: suite names.
        policies: policy specs; None = every registered policy (:func:`baselines.list_policies`)
            plus the shipped learned policies (``ppo:ppo_small``).
        runs_dir: where the evaluation directories go (``RUNS_DIR/SUITE/POLICY``).
        workers: local worker processes per evaluation.
        episodes: only the first ``episodes`` of each suite (all of a shorter suite; a quick run,
            the file says so).
        progress: progress bars.
        ablation_dir: where ``python -m training.ablation`` left its runs; when it holds an
            ``ablation.json``, its table becomes a section (read only, never run here).

    Returns:
        ``out_path``.

    Raises:
        ValueError: unknown suite or policy.
    """
    import marine_cas_env
    from baselines import list_policies
    from marine_cas_env.atomic_io import write_text_atomic
    from marine_cas_env.scenarios.suites import get_suite
    from training.compare import markdown_table, plot_bars
    from training.evaluate import check_policy_spec, evaluate

    chosen = list(policies) if policies is not None else list_policies() + shipped_learned_policies()
    if not chosen:
        raise ValueError("no policy to evaluate")
    for s in suites:
        get_suite(s)
    for p in chosen:
        check_policy_spec(p)
    runs = Path(runs_dir)
    command = regenerate_command(
        suites, None if policies is None else chosen, str(runs_dir), workers, episodes, str(out_path), str(ablation_dir)
    )
    lines = [
        "# Results",
        "",
        f"Policies {', '.join(f'`{p}`' for p in chosen)} on the suites {', '.join(f'`{s}`' for s in suites)} "
        f"(marine_cas_env {marine_cas_env.__version__}"
        + (f"; only the first {episodes} episode(s) of each suite" if episodes is not None else "")
        + ").",
        "",
        "Regenerate this file (from the repository root) with:",
        "",
        "```",
        command,
        "```",
        "",
        f"The runs are kept in `{runs}/SUITE/POLICY` (`episodes.jsonl`, `summary.json`, trajectories of the "
        f"worst episodes); the command resumes them, so delete `{runs}` to recompute from scratch. "
        "Compare any runs with `marine-cas compare DIR...`.",
        "",
        "Collision rate: fraction of episodes with at least one collision (95 % Wilson interval). "
        "Collisions with vessels are split by the craft's COLREG role in that encounter: it was to give way "
        "(head-on, crossing give-way, overtaking) or the vessel was (crossing stand-on, overtaken; the "
        "scenarios' vessels never give way, so the team keeps clear of them too). "
        "Mission completion: every remaining craft reached the end of its path. Min separation: smallest "
        "surface-to-surface clearance to any obstacle, polygon or teammate over the episode (<= 0 is contact). "
        "Schedule fairness: the mission is cooperative path following at the mission speed, and the random "
        "scenarios place their encounters where the team is on that schedule, so a policy that sails early or "
        "late meets other (usually fewer) encounters; the speed ratio (mean speed over mission speed), the time "
        "to complete over the nominal time (remaining path length over mission speed) and the risk encounters "
        "met per episode are shown beside every collision rate so that this is visible. "
        "Extra path length: sailed length over path progress, minus 1. Formation error: spread of the path "
        "parameters gamma_i; distance to formation slot: |p_i - P_i(mean gamma)|. "
        "Encounters (`marine_cas_env/encounters.py`): a craft and a non-team vessel closing within radar "
        "range; a risk encounter has an onset or achieved DCPA (closest centre-to-centre distance) of at "
        "most 25 m; the DCPA rows pool the risk encounters of all episodes whose closest approach was reached (or that ended in contact). COLREG-compliant give-way: "
        "the share of risk encounters in which the craft had to give way (head-on, crossing give-way, "
        "overtaking) and kept clear, without being displaced to port of its path at the closest approach, "
        "passing port to port in head-on and astern of the stand-on vessel in crossings. Re-plans, speed "
        "corrections and time avoiding come from the `cas` supervisor (n/a for the others). "
        "Decision time: one `policy.act` call for the whole team, on the machine that ran it. "
        "Episodes end at the first collision, so times and errors of colliding policies cover shorter episodes; "
        "bold marks the best value of the ranked rows (collision, completion, separation, DCPA, COLREG, "
        "decision time).",
    ]
    for suite in suites:
        entries: list[tuple[str, dict[str, Any]]] = []
        for policy in chosen:
            result = evaluate(
                suite,
                policy,
                runs / suite / run_dir_name(policy),
                workers=workers,
                episodes=None if episodes is None else min(episodes, len(get_suite(suite))),
                progress=progress,
                worst_plots=3,
            )
            entries.append((str(result.out_dir), result.summary))
        plot_bars(entries, runs / suite / "compare.png")
        n = entries[0][1]["episodes"]
        lines += ["", f"## `{suite}` ({n} episodes)", "", get_suite(suite).description + ".", ""]
        lines.append(markdown_table(entries))
        groups = _group_table(chosen, [s for _, s in entries])
        if groups:
            lines += ["", groups]
        lines += ["", f"Bar plots: `{runs / suite / 'compare.png'}`."]
    section = ablation_section(ablation_dir)
    if section is not None:
        lines += ["", section]
    notes = Path(__file__).resolve().parent / RESULTS_NOTES
    if notes.is_file():
        lines += ["", notes.read_text().rstrip()]
    return write_text_atomic(Path(out_path), "\n".join(lines) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.results``."""
    parser = argparse.ArgumentParser(prog="python -m training.results", description=__doc__.split("\n")[0])
    parser.add_argument("--suites", nargs="+", default=list(DEFAULT_SUITES), help="suite names")
    parser.add_argument(
        "--policies", nargs="+", default=None, help="policy specs (default: every registered one)"
    )
    parser.add_argument(
        "--workers", type=int, default=DEFAULT_WORKERS, help="worker processes per evaluation"
    )
    parser.add_argument("--episodes", type=int, default=None, help="only the first K episodes of each suite")
    parser.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, help="directory of the evaluation runs")
    parser.add_argument("--out", default=DEFAULT_OUT, help="the Markdown file to write")
    parser.add_argument(
        "--ablation-dir",
        default=DEFAULT_ABLATION_DIR,
        help="runs of python -m training.ablation to include (read only)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        path = write_results_md(
            args.out,
            suites=args.suites,
            policies=args.policies,
            runs_dir=args.runs_dir,
            workers=args.workers,
            episodes=args.episodes,
            progress=not args.quiet,
            ablation_dir=args.ablation_dir,
        )
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
