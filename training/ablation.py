"""The ablation of the ``cas`` additions: ``cas`` with each addition off, on the same episodes.

Every addition of ``cas`` beyond the paper is a boolean switch of
:class:`~baselines.cas_params.CASParams` (``docs/cas_additions.md``); ``cas_without:SWITCH``
is ``cas`` with that one off and ``cas_paper`` has all of them off. This module evaluates
``cas``, ``cas_paper`` and ``cas_without:SWITCH`` for every switch on the first ``episodes``
episodes of a suite, and renders the comparison as a Markdown table that RESULTS.md includes
(``python -m training.results`` reads ``ABLATION_DIR/ablation.json``; it never runs it)::

    python -m training.ablation [--suite random-200] [--episodes 24] [--workers 2]
                                [--out runs/ablation] [--switches S ...]
                                [--reference-runs runs/results/random-200]

Each run goes to ``OUT/POLICY`` and resumes like any evaluation. With ``--reference-runs``,
``cas`` and ``cas_paper`` are not run again when that directory holds their full-suite runs
(as ``python -m training.results`` leaves them): their first ``episodes`` records (by episode
index, the same episodes and seeds) are summarised instead. ``ablation.json`` lists the runs
and the command; the table reads only their records.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

DEFAULT_SUITE = "random-200"
DEFAULT_EPISODES = 24
DEFAULT_OUT = "runs/ablation"
ABLATION_FILE = "ablation.json"


def ablation_switches() -> list[str]:
    """The switchable additions of ``cas`` (the boolean keys of ``PAPER_SWITCHES_OFF``), sorted."""
    from baselines.cas_params import PAPER_SWITCHES_OFF

    return sorted(k for k, v in PAPER_SWITCHES_OFF.items() if isinstance(v, bool))


def ablation_specs(switches: Sequence[str] | None = None) -> list[str]:
    """``cas``, ``cas_paper`` and ``cas_without:S`` for each switch (all of them by default).

    Raises:
        ValueError: an unknown switch (the message lists the valid ones).
    """
    allowed = ablation_switches()
    chosen = list(allowed if switches is None else switches)
    bad = [s for s in chosen if s not in allowed]
    if bad:
        raise ValueError(f"unknown switch(es) {bad}; expected some of {', '.join(allowed)}")
    return ["cas", "cas_paper", *(f"cas_without:{s}" for s in chosen)]


def _first_records(run_dir: Path, suite: str, policy: str, episodes: int) -> list[dict[str, Any]] | None:
    """The records of episodes ``0 .. episodes - 1`` of a full run of ``policy`` on ``suite``
    in ``run_dir``, in suite order; None unless the run has every one of them."""
    from training.episode_files import read_episodes

    path = run_dir / "episodes.jsonl"
    if not path.is_file():
        return None
    by_index = {
        int(r["episode_index"]): r
        for r in read_episodes(path)
        if r.get("suite") == suite and r.get("policy") == policy and "episode_index" in r
    }
    if any(i not in by_index for i in range(episodes)):
        return None
    return [by_index[i] for i in range(episodes)]


def run_ablation(
    suite: str = DEFAULT_SUITE,
    episodes: int = DEFAULT_EPISODES,
    out_dir: str | Path = DEFAULT_OUT,
    workers: int = 2,
    switches: Sequence[str] | None = None,
    reference_runs: str | Path | None = None,
    progress: bool = True,
) -> dict[str, dict[str, Any]]:
    """Evaluate every ablation spec (resumably) and write ``OUT/ablation.json``; returns
    ``{spec: summary}`` in table order.

    Raises:
        ValueError: unknown suite or switch, or ``episodes`` outside the suite.
    """
    from marine_cas_env.atomic_io import write_text_atomic
    from marine_cas_env.scenarios.suites import get_suite
    from training.aggregate import summarize
    from training.episode_files import run_dir_name
    from training.evaluate import evaluate

    n = len(get_suite(suite))
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= n:
        raise ValueError(f"episodes must be an integer in [1, {n}] for suite {suite!r}, got {episodes!r}")
    specs = ablation_specs(switches)
    out = Path(out_dir)
    runs: dict[str, dict[str, Any]] = {}
    summaries: dict[str, dict[str, Any]] = {}
    for spec in specs:
        records = None
        if reference_runs is not None and not spec.startswith("cas_without:"):
            ref = Path(reference_runs) / run_dir_name(spec)
            records = _first_records(ref, suite, spec, episodes)
        if records is not None:
            summaries[spec] = summarize(records, suite, spec)
            runs[spec] = {"run_dir": str(ref), "first_episodes_of_full_run": True}
            continue
        result = evaluate(suite, spec, out / run_dir_name(spec), workers=workers, episodes=episodes, progress=progress)
        summaries[spec] = result.summary
        runs[spec] = {"run_dir": str(result.out_dir), "first_episodes_of_full_run": False}
    command = ["python", "-m", "training.ablation", "--suite", suite, "--episodes", str(episodes)]
    command += ["--out", str(out_dir), "--workers", str(workers)]
    if switches is not None:
        command += ["--switches", *switches]
    if reference_runs is not None:
        command += ["--reference-runs", str(reference_runs)]
    manifest = {
        "suite": suite,
        "episodes": episodes,
        "specs": specs,
        "runs": runs,
        "command": " ".join(shlex.quote(c) for c in command),
        "summaries": summaries,
    }
    write_text_atomic(out / ABLATION_FILE, json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return summaries


def _pct(x: Any) -> str:
    return "n/a" if x is None else f"{100.0 * float(x):.1f} %"


def _num(x: Any, fmt: str = "{:.1f}") -> str:
    return "n/a" if x is None else fmt.format(float(x))


def ablation_table(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """The Markdown table: one row per spec, the collision and completion differences to ``cas``.

    Columns: collision episodes (count and rate), contacts by what was hit (each craft of a
    teammate pair counts), completion, COLREG-compliant give-way, the mean speed ratio, the
    re-plans and last-resort maneuvers (escapes and teammate stops) per episode. No decision
    times: the runs are made at different times and loads, so they would not compare.
    """
    base = summaries.get("cas")
    lines = [
        "| policy | episodes | collision episodes | vs `cas` | vessel / static / teammate contacts | completion | "
        "vs `cas` | COLREG-compliant give-way | speed ratio | re-plans / ep | escapes and teammate stops / ep |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for spec, s in summaries.items():
        ce = int(s.get("collision_episodes", 0))
        if base is None or spec == "cas":
            d_ce = d_co = "-"
        else:
            d_ce = f"{ce - int(base.get('collision_episodes', 0)):+d}"
            d_co = f"{100.0 * (float(s['completion_rate']) - float(base['completion_rate'])):+.1f} pt"
        lines.append(
            f"| `{spec}` | {s['episodes']} | {ce} ({_pct(s.get('collision_rate'))}) | {d_ce} | "
            f"{s.get('collisions_vessel', 0)} / {s.get('collisions_static', 0)} / {s.get('collisions_teammate', 0)} | "
            f"{_pct(s.get('completion_rate'))} | {d_co} | {_pct(s.get('colreg_compliance_rate'))} | "
            f"{_num(s.get('mean_speed_ratio'), '{:.2f}')} | {_num(s.get('mean_replans'))} | "
            f"{_num(s.get('mean_emergencies'))} |"
        )
    return "\n".join(lines)


def ablation_section(ablation_dir: str | Path) -> str | None:
    """The RESULTS.md section of the ablation recorded in ``ablation_dir`` (None if there is none)."""
    path = Path(ablation_dir) / ABLATION_FILE
    if not path.is_file():
        return None
    manifest = json.loads(path.read_text())
    summaries = manifest["summaries"]
    suite, n = manifest["suite"], manifest["episodes"]
    return "\n".join(
        [
            f"## Ablation of the `cas` additions (`{suite}`, first {n} episodes)",
            "",
            "`cas_without:SWITCH` is `cas` with one addition of `docs/cas_additions.md` off; `cas_paper` has "
            "all of them off. The same episodes and seeds for every row; with this few episodes only large "
            "differences mean anything (a 95 % interval on 1 of 24 is 0.7-20 %, on 4 of 24 7-36 %). "
            "Regenerate the runs with:",
            "",
            "```",
            manifest["command"],
            "```",
            "",
            ablation_table(summaries),
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.ablation``."""
    parser = argparse.ArgumentParser(prog="python -m training.ablation", description=__doc__.split("\n")[0])
    parser.add_argument("--suite", default=DEFAULT_SUITE)
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="the first K episodes")
    parser.add_argument("--out", default=DEFAULT_OUT, help="directory of the runs and ablation.json")
    parser.add_argument("--workers", type=int, default=2, help="worker processes per evaluation")
    parser.add_argument("--switches", nargs="+", default=None, help="switches to ablate (default: all)")
    parser.add_argument(
        "--reference-runs", default=None, help="full-suite runs of cas and cas_paper to take the first episodes from"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        summaries = run_ablation(
            args.suite,
            args.episodes,
            args.out,
            args.workers,
            args.switches,
            args.reference_runs,
            progress=not args.quiet,
        )
    except ValueError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(ablation_table(summaries))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
