"""Evaluation harness: run every episode of a named suite with a policy, resumably, locally or on Ray.

``evaluate(suite, policy, out_dir)`` runs the episodes of ``suite``
(:mod:`marine_cas_env.scenarios.suites`) and writes into ``out_dir``:

* ``run.json``: the arguments (suite, policy, episodes, backend, workers, package version).
  A directory whose ``run.json`` names another suite or policy is refused.
* ``episodes.jsonl``: one JSON object per finished episode (see :func:`run_suite_episode` for
  the fields), appended as each episode finishes. Each line is written whole and fsync'ed, so a
  run killed at any moment (even SIGKILL) leaves complete lines plus at most one partial last
  line; rerun with the same arguments, the partial line is dropped (the file is rewritten
  cleanly through a temporary file and ``os.replace``), the finished episodes are skipped and
  the others run. The final set of lines (compared by ``episode_id``) is the same as that of an
  uninterrupted run, since every episode is deterministic from ``(suite, episode_id, policy)``.
* ``summary.json``, ``summary.csv``, ``summary.md``: aggregates over the selected episodes
  (:func:`summarize`), written atomically at the end. Episodes of an earlier, longer run of the
  same directory stay in ``episodes.jsonl`` but are not summarised.
* ``worst/*.png`` (when ``worst_plots > 0``): trajectories of the worst episodes, re-run in the
  parent process (they are deterministic, so the re-run is the recorded episode).

Backends: ``"local"`` runs in this process (``workers=1``) or in a spawn-context
:class:`~concurrent.futures.ProcessPoolExecutor` (``workers > 1``, one task per episode id);
``"ray"`` runs one ``@ray.remote`` task per episode (``ray.init()`` locally, or
``ray_address=`` for a cluster, whose workers need this package installed), at most
``workers`` in flight. In every backend the parent process alone writes the files, and the
per-episode results are bit-identical across backends (only the timing fields differ, see
:data:`TIMING_FIELDS`).

Policies are given as specs resolved by :func:`resolve_policy`: a registered name
(``baselines.list_policies()``) or ``PREFIX:ARGUMENT`` for a prefix registered with
:func:`register_policy_prefix` (``ppo:PATH`` for learned checkpoints).

Command line (same options as ``marine-cas evaluate``)::

    python -m training.evaluate --suite paper --policy path_following --out runs/paper_pf [--workers 2]
"""

from __future__ import annotations

import importlib
import json
import math
import multiprocessing
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from marine_cas_env.atomic_io import write_json_atomic, write_text_atomic
from training.aggregate import MANEUVER_FIELDS, aggregate, summarize, summary_csv, wilson_interval
from training.episode_files import EpisodeWriter, finite_or_none, jsonable, read_episodes
from training.run_lock import locked_out_dir

__all__ = [
    "BACKENDS",
    "EPISODES_FILE",
    "MANEUVER_FIELDS",
    "POLICY_PREFIXES",
    "RUN_FILE",
    "SUMMARY_CSV",
    "SUMMARY_JSON",
    "SUMMARY_MD",
    "TIMING_FIELDS",
    "EpisodeWriter",
    "EvaluationError",
    "EvaluationResult",
    "aggregate",
    "check_policy_spec",
    "deterministic_part",
    "evaluate",
    "read_episodes",
    "register_policy_prefix",
    "resolve_policy",
    "run_suite_episode",
    "summarize",
    "wilson_interval",
]
"""The harness's names; records (training/episode_files.py) and summaries (training/aggregate.py) are re-exported."""

Record = dict[str, Any]
"""One line of ``episodes.jsonl``."""

Backend = Literal["local", "ray"]

BACKENDS: tuple[str, ...] = ("local", "ray")
"""Valid values of ``backend``."""

EPISODES_FILE = "episodes.jsonl"
RUN_FILE = "run.json"
SUMMARY_JSON = "summary.json"
SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
WORST_DIR = "worst"

TIMING_FIELDS: tuple[str, ...] = ("wall_time_s", "decision_time_ms_mean", "decision_time_ms_max")
"""Fields of an episode record measured with a clock: they differ between runs and backends."""

POLICY_PREFIXES: dict[str, str] = {
    "ppo": "training.ppo_policy:load_ppo_policy",
    "cas_without": "baselines.cas:cas_without",
}
"""``PREFIX -> "module:function"``: resolvers of ``PREFIX:ARGUMENT`` policy specs.

``ppo:PATH``: a learned checkpoint (:func:`training.ppo_policy.load_ppo_policy`): the safe format,
or a stable-baselines3 ``model.zip`` only with ``trust_checkpoint`` (``docs/checkpoints.md``).
``cas_without:SWITCH[,SWITCH...]``: ``cas`` with the named additions beyond the paper off
(:func:`baselines.cas.cas_without`, ``docs/cas_additions.md``), for ablations.

The function is called as ``function(argument, env) -> Policy``. Resolvers are import strings,
not callables, so that worker processes (spawned or Ray) can resolve the same spec: the parent
sends its table with every episode task, so registering in the parent process is enough.
"""


class EvaluationError(ValueError):
    """A user error of an evaluation (mismatched output directory, missing Ray, bad arguments)."""


# --------------------------------------------------------------------------- policies


def register_policy_prefix(prefix: str, target: str) -> None:
    """Register ``target`` (``"package.module:function"``) as the resolver of ``prefix:...`` specs.

    Args:
        prefix: the part before the first ``:`` of a policy spec (letters, digits, ``_``).
        target: import string of ``function(argument: str, env) -> Policy``.

    Raises:
        ValueError: malformed prefix or target.
    """
    if not prefix or not prefix.replace("_", "").isalnum():
        raise ValueError(f"policy prefix must be letters, digits and '_', got {prefix!r}")
    module, sep, attr = target.partition(":")
    if not (module and sep and attr):
        raise ValueError(f"policy prefix target must look like 'package.module:function', got {target!r}")
    POLICY_PREFIXES[prefix] = target


def _load_resolver(target: str) -> Callable[[str, Any], Any]:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def check_policy_spec(spec: str) -> None:
    """Check that ``spec`` names a registered policy or a registered prefix (no env needed).

    Raises:
        ValueError: one line listing the valid policy names and prefixes.
    """
    from baselines import list_policies

    if not isinstance(spec, str) or not spec:
        raise ValueError(f"policy must be a non-empty string, got {spec!r}")
    prefix, sep, _ = spec.partition(":")
    if sep:
        if prefix not in POLICY_PREFIXES:
            prefixes = ", ".join(f"{p}:..." for p in sorted(POLICY_PREFIXES)) or "none registered"
            raise ValueError(
                f"unknown policy prefix {prefix!r} in {spec!r}; valid prefixes: {prefixes}; "
                f"valid policies: {', '.join(list_policies())}"
            )
    elif spec not in list_policies():
        prefixes = "".join(f", {p}:..." for p in sorted(POLICY_PREFIXES))
        raise ValueError(f"unknown policy {spec!r}; valid: {', '.join(list_policies())}{prefixes}")


def resolve_policy(spec: str, env: Any) -> Any:
    """Build the policy named by ``spec`` for ``env``.

    Args:
        spec: a registered policy name (:func:`baselines.make_policy`), or ``PREFIX:ARGUMENT``
            with ``PREFIX`` registered in :data:`POLICY_PREFIXES` (e.g. ``ppo:runs/ppo/model.zip``).
        env: the env the policy acts in.

    Returns:
        A :class:`baselines.Policy` (``reset(seed)``, ``act(observations, infos)``).

    Raises:
        ValueError: unknown name or prefix (the message lists the valid ones).
    """
    from baselines import make_policy

    check_policy_spec(spec)
    prefix, sep, argument = spec.partition(":")
    if sep:
        return _load_resolver(POLICY_PREFIXES[prefix])(argument, env)
    return make_policy(spec, env)


# --------------------------------------------------------------------------- one episode


def suite_subgroup(suite: str, index: int, scenario: Any) -> str | None:
    """The stratum of episode ``index`` of ``suite`` that summaries break down by (None: none).

    ``random-200``: its traffic-density bin (:func:`~marine_cas_env.scenarios.suites.random_200_params`);
    ``imazu`` and ``imazu-5seeds``: the number of target ships; other suites: None.
    """
    if suite == "random-200":
        from marine_cas_env.scenarios.suites import random_200_params

        lo, hi = random_200_params(index).traffic_density
        return f"traffic {lo:g}-{hi:g} vessels/km"
    if suite in ("imazu", "imazu-5seeds"):
        n = len(scenario.dynamic_obstacles)
        return f"{n} target ship{'s' if n != 1 else ''}"
    return None




def policy_maneuver_stats(policy: Any) -> dict[str, Any]:
    """Team totals of a policy's supervisor counters (docs/design.md §6: time per state, maneuver counts).

    A policy exposing ``summary() -> {agent: {"time_in_state": {state: s}, "n_replans": int,
    "n_speed_corrections": int, ...}}`` (the ``cas`` policy) gives ``time_in_state_s`` (seconds
    summed over the craft, per supervisor state), ``n_replans``, ``n_speed_corrections`` and
    ``n_emergency`` (last-resort escapes, ``docs/cas_additions.md``; summed over the craft); any other policy gives None for each (:data:`MANEUVER_FIELDS`).
    Clock readings in the policy's summary are left out, so records stay deterministic.
    """
    empty: dict[str, Any] = dict.fromkeys(MANEUVER_FIELDS)
    summary = getattr(policy, "summary", None)
    if not callable(summary):
        return empty
    per_agent = summary()
    if not isinstance(per_agent, Mapping) or not per_agent:
        return empty
    time_in: dict[str, float] = {}
    replans = corrections = emergencies = 0
    for stats in per_agent.values():
        if not isinstance(stats, Mapping) or "time_in_state" not in stats:
            return empty
        for state, seconds in stats["time_in_state"].items():
            time_in[str(state)] = time_in.get(str(state), 0.0) + float(seconds)
        replans += int(stats.get("n_replans", 0))
        corrections += int(stats.get("n_speed_corrections", 0))
        emergencies += int(stats.get("n_emergency", 0))
    return {
        "time_in_state_s": time_in,
        "n_replans": replans,
        "n_speed_corrections": corrections,
        "n_emergency": emergencies,
    }


def policy_diagnostics(policy: Any, agent: str) -> dict[str, Any] | None:
    """The policy's ``diagnostics(agent)`` dict (what the craft's controller last knew: for
    ``cas`` its supervisor state and the conflicts it predicted), or None for a policy without
    the hook. Called by :func:`run_suite_episode` right after the step in which a contact began,
    so it describes the decision that led into the contact."""
    method = getattr(policy, "diagnostics", None)
    if not callable(method):
        return None
    out = method(agent)
    return None if out is None else dict(out)


def run_suite_episode(
    suite: str,
    policy: str,
    episode_id: str,
    prefixes: Mapping[str, str] | None = None,
    trust_checkpoint: bool = False,
) -> Record:
    """Run one episode of ``suite`` and return its ``episodes.jsonl`` record.

    ``prefixes`` (the caller's :data:`POLICY_PREFIXES`) are registered first, so a worker process
    resolves ``PREFIX:ARGUMENT`` specs the way the parent does. ``trust_checkpoint`` (the
    caller's opt-in, passed on to spawned and Ray workers) allows the policy to be loaded from a
    pickled checkpoint (:mod:`training.trust`, ``docs/checkpoints.md``).

    The episode is fully determined by ``(suite, episode_id, policy)``: the scenario and env
    seed come from the suite, the policy is reset with the env seed.

    Record fields: ``suite``, ``policy``, ``episode_id``, ``episode_index`` (position in the
    suite), ``scenario`` (name), ``env_seed``, ``version`` (package), ``n_agents``,
    ``n_dynamic_obstacles``, ``n_static_obstacles``, ``subgroup`` (:func:`suite_subgroup`), every key of
    :meth:`marine_cas_env.metrics.EpisodeMetrics.summary` (encounters with DCPA/TCPA and COLREG
    compliance included; each ``contacts`` entry with the policy's ``diagnostics``, see
    :func:`policy_diagnostics`), the maneuver counters of :func:`policy_maneuver_stats`, and the timing fields
    (:data:`TIMING_FIELDS`): ``wall_time_s`` (whole episode, env construction included),
    ``decision_time_ms_mean`` / ``decision_time_ms_max`` (time of one ``policy.act`` call for
    the whole team, per env step).
    """
    import marine_cas_env
    from marine_cas_env.scenarios.suites import get_suite
    from training.trust import trusting

    t0 = time.perf_counter()
    for prefix, target in (prefixes or {}).items():
        register_policy_prefix(prefix, target)
    the_suite = get_suite(suite)
    scenario, env_seed = the_suite.episode_by_id(episode_id)
    env = marine_cas_env.parallel_env(scenario)
    try:
        observations, infos = env.reset(seed=env_seed)
        with trusting(trust_checkpoint):
            agent_policy = resolve_policy(policy, env)
        agent_policy.reset(env_seed)
        decision_times: list[float] = []
        diagnostics: list[Any] = []
        while env.agents:
            t_act = time.perf_counter()
            actions = agent_policy.act(observations, infos)
            decision_times.append(time.perf_counter() - t_act)
            observations, _, _, _, infos = env.step(actions)
            contacts = env.metrics.contacts
            while len(diagnostics) < len(contacts):
                diagnostics.append(policy_diagnostics(agent_policy, contacts[len(diagnostics)]["agent"]))
        metrics = env.metrics.summary()
        for contact, diag in zip(metrics["contacts"], diagnostics, strict=True):
            contact["diagnostics"] = diag
        maneuvers = policy_maneuver_stats(agent_policy)
    finally:
        env.close()
    record: Record = {
        "suite": suite,
        "policy": policy,
        "episode_id": episode_id,
        "episode_index": the_suite.episode_ids.index(episode_id),
        "scenario": scenario.name,
        "env_seed": int(env_seed),
        "version": marine_cas_env.__version__,
        "n_agents": len(scenario.vessels),
        "n_dynamic_obstacles": len(scenario.dynamic_obstacles),
        "n_static_obstacles": len(scenario.static_obstacles),
        "subgroup": suite_subgroup(suite, the_suite.episode_ids.index(episode_id), scenario),
    }
    record.update(metrics)
    record.update(maneuvers)
    ms = [1000.0 * t for t in decision_times]
    record["decision_time_ms_mean"] = finite_or_none(statistics.fmean(ms)) if ms else None
    record["decision_time_ms_max"] = max(ms) if ms else None
    record["wall_time_s"] = time.perf_counter() - t0
    return jsonable(record)


def deterministic_part(record: Mapping[str, Any]) -> Record:
    """``record`` without its timing fields: what must be identical between runs and backends."""
    return {k: v for k, v in record.items() if k not in TIMING_FIELDS}


# --------------------------------------------------------------------------- the run


@dataclass(frozen=True)
class EvaluationResult:
    """Outcome of :func:`evaluate`.

    Attributes:
        out_dir: the output directory.
        suite: suite name.
        policy: policy spec.
        records: one record per selected episode, in suite order.
        summary: the content of ``summary.json``.
        resumed: episodes found already done in ``episodes.jsonl`` and skipped.
        ran: episodes run by this call.
        wall_time_s: duration of this call (s).
    """

    out_dir: Path
    suite: str
    policy: str
    records: list[Record]
    summary: dict[str, Any]
    resumed: int
    ran: int
    wall_time_s: float

    @property
    def episodes_path(self) -> Path:
        """``out_dir/episodes.jsonl``."""
        return self.out_dir / EPISODES_FILE

    @property
    def summary_path(self) -> Path:
        """``out_dir/summary.json``."""
        return self.out_dir / SUMMARY_JSON


def _check_run_dir(out_dir: Path, suite: str, policy: str) -> None:
    run_path = out_dir / RUN_FILE
    if not run_path.exists():
        return
    try:
        previous = json.loads(run_path.read_text())
    except ValueError as exc:
        raise EvaluationError(f"{run_path} is not valid JSON ({exc}); use another --out directory") from None
    mismatch = [
        f"{key} {previous.get(key)!r} (asked {value!r})"
        for key, value in (("suite", suite), ("policy", policy))
        if previous.get(key) != value
    ]
    if mismatch:
        raise EvaluationError(
            f"{out_dir} holds a run of another evaluation: {', '.join(mismatch)}; "
            "use another --out directory or the same suite and policy to resume"
        )


def _iter_local(
    suite: str, policy: str, todo: Sequence[str], workers: int, trust: bool = False
) -> Iterator[Record]:
    if workers <= 1:
        for episode_id in todo:
            yield run_suite_episode(suite, policy, episode_id, dict(POLICY_PREFIXES), trust)
        return
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context)
    try:
        pending: set[Future[Record]] = {
            pool.submit(run_suite_episode, suite, policy, e, dict(POLICY_PREFIXES), trust) for e in todo
        }
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _ray_session(ray_address: str | None, workers: int) -> Iterator[Any]:
    try:
        import ray
    except ImportError:
        raise EvaluationError("backend 'ray' needs Ray: pip install ray") from None
    started = False
    if not ray.is_initialized():
        if ray_address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=ray_address, log_to_driver=False)
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def _iter_ray(
    suite: str, policy: str, todo: Sequence[str], workers: int, ray_address: str | None, trust: bool = False
) -> Iterator[Record]:
    with _ray_session(ray_address, workers) as ray:
        task = ray.remote(num_cpus=1, max_retries=0)(run_suite_episode)
        queue = list(todo)
        in_flight: list[Any] = []
        try:
            while queue or in_flight:
                while queue and len(in_flight) < max(workers, 1):
                    in_flight.append(task.remote(suite, policy, queue.pop(0), dict(POLICY_PREFIXES), trust))
                ready, in_flight = ray.wait(in_flight, num_returns=1)
                for ref in ready:
                    yield ray.get(ref)
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)


def _plot_worst(
    out_dir: Path, suite: str, policy: str, records: Sequence[Mapping[str, Any]], count: int
) -> None:
    """Re-run the ``count`` worst episodes and plot their trajectories to ``out_dir/worst/NN_ID.png``.

    Worst: collided episodes first, then by smallest min separation. Earlier plots are replaced.
    """
    import marine_cas_env
    from marine_cas_env.rendering.plots import plot_trajectories
    from marine_cas_env.scenarios.suites import get_suite

    def badness(r: Mapping[str, Any]) -> tuple[int, float]:
        sep = r.get("min_separation_m")
        return (-int(r.get("collisions", 0) > 0), math.inf if sep is None else float(sep))

    worst = sorted(records, key=badness)[:count]
    the_suite = get_suite(suite)
    (out_dir / WORST_DIR).mkdir(parents=True, exist_ok=True)
    for stale in (out_dir / WORST_DIR).glob("[0-9][0-9]_*.png"):
        stale.unlink()
    for rank, record in enumerate(worst, 1):
        scenario, env_seed = the_suite.episode_by_id(record["episode_id"])
        env = marine_cas_env.parallel_env(scenario)
        observations, infos = env.reset(seed=env_seed)
        agent_policy = resolve_policy(policy, env)
        agent_policy.reset(env_seed)
        while env.agents:
            observations, _, _, _, infos = env.step(agent_policy.act(observations, infos))
        name = record["episode_id"].replace("/", "_")
        title = f"{policy} on {record['episode_id']} (worst {rank} of {len(records)})"
        final = out_dir / WORST_DIR / f"{rank:02d}_{name}.png"
        tmp = final.with_name(f".{final.name}.tmp.png")
        plot_trajectories(env, tmp, title=title)
        os.replace(tmp, final)
        env.close()


@locked_out_dir
def evaluate(
    suite: str,
    policy: str,
    out_dir: str | os.PathLike[str],
    workers: int = 1,
    backend: Backend = "local",
    episodes: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    worst_plots: int = 0,
    trust_checkpoint: bool = False,
) -> EvaluationResult:
    """Run (or resume) the evaluation of ``policy`` on ``suite``; see the module docstring.

    Args:
        suite: a suite name (:func:`marine_cas_env.scenarios.suites.list_suites`).
        policy: a policy spec (:func:`resolve_policy`).
        out_dir: output directory (created; an existing one is resumed).
        workers: parallel episodes: processes (local backend) or Ray tasks in flight, and the
            CPUs of a Ray instance started here.
        backend: ``"local"`` or ``"ray"``.
        episodes: run only the first ``episodes`` episodes of the suite (None = all).
        ray_address: address of a running Ray cluster (``"auto"``, ``"ray://host:10001"``); None
            starts Ray locally unless it is already initialised in this process.
        progress: show a tqdm progress bar.
        worst_plots: also write the trajectories of this many worst episodes to ``out_dir/worst``.
        trust_checkpoint: allow a ``ppo:PATH`` policy to be loaded from a pickled SB3
            ``model.zip`` (``docs/checkpoints.md``); also on when ``MARINE_CAS_TRUST_CHECKPOINT=1``.
            Every worker (spawned process or Ray task) gets the same setting.

    Returns:
        The records of the selected episodes (resumed and new) and their summary.

    Raises:
        ValueError: unknown suite or policy (the message lists the valid ones), bad ``workers``,
            ``backend`` or ``episodes``, or an ``out_dir`` holding another suite or policy.
    """
    from tqdm import tqdm

    import marine_cas_env
    from marine_cas_env.scenarios.suites import get_suite
    from training.trust import trust_requested, trusting

    t0 = time.perf_counter()
    trust = bool(trust_checkpoint) or trust_requested(None)
    the_suite = get_suite(suite)
    check_policy_spec(policy)
    if backend not in BACKENDS:
        raise EvaluationError(f"unknown backend {backend!r}; expected one of {list(BACKENDS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise EvaluationError(f"workers must be an integer >= 1, got {workers!r}")
    if episodes is not None and (
        isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= len(the_suite)
    ):
        raise EvaluationError(
            f"episodes must be an integer in 1..{len(the_suite)} for suite {suite!r}, got {episodes!r}"
        )
    if isinstance(worst_plots, bool) or not isinstance(worst_plots, int) or worst_plots < 0:
        raise EvaluationError(f"worst_plots must be an integer >= 0, got {worst_plots!r}")
    selected = list(the_suite.episode_ids[: episodes if episodes is not None else len(the_suite)])

    out = Path(out_dir)
    _check_run_dir(out, suite, policy)
    episodes_path = out / EPISODES_FILE
    existing = read_episodes(episodes_path, repair=True)
    foreign = [r for r in existing if r.get("suite") != suite or r.get("policy") != policy]
    if foreign:
        r = foreign[0]
        raise EvaluationError(
            f"{episodes_path} holds episodes of suite {r.get('suite')!r} with policy {r.get('policy')!r}; "
            "use another --out directory"
        )
    by_id: dict[str, Record] = {r["episode_id"]: r for r in existing}
    todo = [e for e in selected if e not in by_id]
    resumed = len(selected) - len(todo)
    if todo:
        # Fail fast on a policy that cannot be built (e.g. a missing checkpoint) before any worker starts.
        probe_scenario, probe_seed = the_suite.episode_by_id(todo[0])
        probe_env = marine_cas_env.parallel_env(probe_scenario)
        try:
            probe_env.reset(seed=probe_seed)
            with trusting(trust):
                resolve_policy(policy, probe_env)
        except (FileNotFoundError, ImportError) as exc:
            raise EvaluationError(f"policy {policy!r} cannot be built: {exc}") from exc
        finally:
            probe_env.close()

    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        out / RUN_FILE,
        {
            "suite": suite,
            "policy": policy,
            "episodes": episodes,
            "workers": workers,
            "backend": backend,
            "ray_address": ray_address,
            "version": marine_cas_env.__version__,
            "python": sys.version.split()[0],
        },
    )

    bar = tqdm(
        total=len(selected), initial=resumed, desc=f"{policy} on {suite}", unit="ep", disable=not progress
    )
    collided = sum(1 for e in selected if e in by_id and int(by_id[e].get("collisions", 0)) > 0)
    try:
        with EpisodeWriter(episodes_path) as writer:
            if todo:
                stream = (
                    _iter_ray(suite, policy, todo, workers, ray_address, trust)
                    if backend == "ray"
                    else _iter_local(suite, policy, todo, workers, trust)
                )
                for record in stream:
                    writer.write(record)
                    by_id[record["episode_id"]] = record
                    collided += int(record.get("collisions", 0)) > 0
                    bar.update(1)
                    bar.set_postfix(collided=collided, refresh=False)
    finally:
        bar.close()

    records = [by_id[e] for e in selected]
    summary = summarize(records, suite, policy)
    write_json_atomic(out / SUMMARY_JSON, summary)
    write_text_atomic(out / SUMMARY_CSV, summary_csv(summary))
    from training.summary_table import markdown_table

    write_text_atomic(out / SUMMARY_MD, markdown_table([(str(out), summary)]) + "\n")
    if worst_plots:
        _plot_worst(out, suite, policy, records, worst_plots)
    return EvaluationResult(
        out_dir=out,
        suite=suite,
        policy=policy,
        records=records,
        summary=summary,
        resumed=resumed,
        ran=len(todo),
        wall_time_s=time.perf_counter() - t0,
    )


if __name__ == "__main__":
    # ``python -m training.evaluate`` runs the evaluate command; the command-line layer lives in
    # training/cli_commands.py, and this script entry (not the module) reaches up to it.
    from training.cli_commands import evaluate_main

    raise SystemExit(evaluate_main())
