"""Train one PPO policy shared by every craft: ``train(config_path, out_dir)``.

The config (its YAML sections, defaults and checks) is :class:`training.train_config.TrainConfig`.

Outputs in ``out_dir``: ``config.yaml`` (the config used), ``monitor/part_NNN.monitor.csv``
(one file per run segment: every craft episode's return ``r``, length ``l``, time ``t``,
``is_success``, ``collision`` and the running ``agent_steps``), ``tb/`` (TensorBoard),
``checkpoints/step_NNNNNNNNNN/`` (``model.zip`` and ``vecnormalize.pkl`` for resuming, the safe
format ``policy.json`` + ``policy_weights.pt`` + ``normalizer.json`` for inference
(``docs/checkpoints.md``), ``state.json``; each
written into a temporary directory and renamed, so a checkpoint directory is always complete;
the ``keep`` newest are kept), ``eval.jsonl`` (one line per periodic evaluation),
``final/`` (the last model, loadable with ``ppo:OUT/final``), ``training_curve.png`` and
``train_summary.json`` (agent-steps, wall time, throughput).

``train(..., resume=True)`` continues from the newest checkpoint: the model, optimiser and
normalisation statistics, the agent-step counter and TensorBoard run; scenario streams restart
on a new seed stream so the resumed segment does not replay the first one's scenarios.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.vec_env import unwrap_vec_wrapper

from training.active_buffer import ActiveRolloutBuffer
from training.policy_format import sb3_ppo_kwargs
from training.train_config import PPO_DEFAULTS, TrainConfig
from training.vec_env import (
    ActionPriorVecEnv,
    AgentVecMonitor,
    FeatureVecEnv,
    MaskedVecNormalize,
    MultiAgentVecEnv,
    unwrap_multi_agent,
)
from training.warm_start import WarmStart, apply_warm_start
from training.weight_average import ActorWeightAverage, WeightAverageConfig

__all__ = ["PPO_DEFAULTS", "TrainConfig", "train", "save_checkpoint", "checkpoint_dirs", "latest_checkpoint", "export_run"]

CHECKPOINT_PREFIX = "step_"
STATE_FILE = "state.json"

# ---------------------------------------------------------------------------------- checkpoints


def checkpoint_dirs(out_dir: Path) -> list[Path]:
    """Complete checkpoint directories of a run, oldest first."""
    root = out_dir / "checkpoints"
    if not root.is_dir():
        return []
    dirs = [p for p in root.iterdir() if p.is_dir() and p.name.startswith(CHECKPOINT_PREFIX)]
    dirs = [p for p in dirs if (p / STATE_FILE).is_file() and (p / "model.zip").is_file()]
    return sorted(dirs, key=lambda p: int(p.name[len(CHECKPOINT_PREFIX) :]))


def latest_checkpoint(out_dir: Path) -> Path | None:
    """The newest complete checkpoint of a run (None if there is none)."""
    dirs = checkpoint_dirs(out_dir)
    return dirs[-1] if dirs else None


def _write_json(path: Path, payload: Any) -> None:
    with open(path, "w") as fh:
        json.dump(payload, fh, indent=2, sort_keys=True)
        fh.write("\n")


def _write_safe_format(model: Any, folder: Path, normalizer_file: str | None) -> None:
    import stable_baselines3
    import torch

    from training.policy_format import write_safe_checkpoint

    write_safe_checkpoint(
        model.policy,
        folder,
        normalizer_file,
        extra={
            "source": "model.zip",
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
    )


def save_checkpoint(
    target: Path,
    model: Any,
    venv: Any,
    state: Mapping[str, Any],
    normalizer: Any = None,
    weight_average: ActorWeightAverage | None = None,
) -> Path:
    """Write ``model.zip``, ``vecnormalize.pkl``, the safe format and ``state.json`` into ``target`` atomically.

    The observation normaliser comes from ``venv`` (a :class:`MaskedVecNormalize`) or, when
    ``venv`` is None, from ``normalizer`` (an :class:`~training.ppo_policy.ObservationNormalizer`,
    e.g. the frozen one of the imitation stage; no ``vecnormalize.pkl`` is then written).

    The safe format (``policy.json``, ``policy_weights.pt``, ``normalizer.json``;
    ``docs/checkpoints.md``) is what ``ppo:DIR`` loads without unpickling; ``model.zip`` and
    ``vecnormalize.pkl`` are for resuming the run (our own files) and for plain SB3 users.
    With ``weight_average``, the averaged actor goes to ``target/ema/`` as a safe checkpoint of
    its own (``training/weight_average.py``).

    Everything goes to a temporary sibling directory first, which is then renamed to
    ``target`` (replacing an older one), so ``target`` is either absent, the previous version
    or complete.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        model.save(str(tmp / "model.zip"))
        normalizer_file = None
        if isinstance(venv, MaskedVecNormalize):
            venv.save(str(tmp / "vecnormalize.pkl"))  # for resuming this run (trusted: our own file)
            from training.ppo_policy import NORMALIZER_JSON, ObservationNormalizer

            normalizer = ObservationNormalizer.from_vecnormalize(venv)
            if normalizer is not None:
                normalizer.to_json(tmp / NORMALIZER_JSON)  # what inference loads: no unpickling
                normalizer_file = NORMALIZER_JSON
        elif normalizer is not None:
            from training.ppo_policy import NORMALIZER_JSON

            normalizer.to_json(tmp / NORMALIZER_JSON)
            normalizer_file = NORMALIZER_JSON
        _write_safe_format(model, tmp, normalizer_file)
        feature_env = None if venv is None else unwrap_vec_wrapper(venv, FeatureVecEnv)
        if feature_env is not None:
            feature_env.features.write(tmp)
        prior_env = None if venv is None else unwrap_vec_wrapper(venv, ActionPriorVecEnv)
        if prior_env is not None:
            prior_env.prior.write(tmp)
        if weight_average is not None:
            weight_average.write(model.policy, tmp, normalizer_file)
        _write_json(tmp / STATE_FILE, dict(state))
        if target.exists():
            old = target.with_name(f".{target.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


# ---------------------------------------------------------------------------------- callbacks


def _callback_base() -> type:
    from stable_baselines3.common.callbacks import BaseCallback

    return BaseCallback


def agent_step_logger(folder: Path, agent_steps: Any) -> Any:
    """An SB3 logger (TensorBoard + CSV) whose x-axis is agent-steps, not padded env slots.

    SB3 dumps its records at ``model.num_timesteps``, which counts every slot of the
    agent-flattened vec env, padding included. ``agent_steps()`` gives the true count: the
    number of craft decisions taken so far.
    """
    from stable_baselines3.common.logger import Logger, make_output_format

    class AgentStepLogger(Logger):  # type: ignore[misc, valid-type]
        def dump(self, step: int = 0) -> None:
            super().dump(int(agent_steps()))

    folder.mkdir(parents=True, exist_ok=True)
    return AgentStepLogger(str(folder), [make_output_format(f, str(folder)) for f in ("tensorboard", "csv")])


def freeze_actor(model: Any, frozen: bool) -> None:
    """Hold (or release) the actor's weights and ``log_std`` during PPO updates.

    ``critic_warmup_agent_steps``: a run that starts from a trained actor (``init_from`` or the
    imitation stage) but a fresh critic first learns the critic alone. Until the critic has
    learnt the actor's values, its advantages are noise, and PPO steps on them would undo what
    the actor knows. Frozen parameters get no gradient, so Adam leaves them unchanged; the
    rollouts still sample from the (fixed) Gaussian, and the value loss trains the critic. The
    training callback also holds the observation statistics meanwhile
    (``MaskedVecNormalize.freeze_obs_stats``), so the held actor sees the inputs it learnt on.
    """
    policy = model.policy
    for param in [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]:
        param.requires_grad_(not frozen)


def annealed_learning_rate(ppo: Mapping[str, Any], progress: float) -> float | None:
    """``lr_0 + (lr_1 - lr_0) * progress`` with ``lr_0 = ppo["learning_rate"]`` and
    ``lr_1 = ppo["learning_rate_final"]``; None when no final rate is set (SB3's own constant).

    ``progress`` is the fraction of the budget's agent-steps done, so a resumed run continues
    the same schedule (SB3's ``progress_remaining`` counts its own timesteps, which here run to
    an open-ended ``total_timesteps``). The rate is set at each rollout start.
    """
    final = ppo.get("learning_rate_final")
    if final is None:
        return None
    start = float(ppo["learning_rate"])
    return start + (float(final) - start) * min(max(progress, 0.0), 1.0)


def make_training_callback(
    cfg: TrainConfig,
    out_dir: Path,
    segment: int,
    start_wall: float,
    start_agent_steps: int,
    progress: bool = True,
    weight_average: ActorWeightAverage | None = None,
) -> Any:
    """The callback that drives budget, curriculum, checkpoints and held-out evaluation.

    With ``progress``, a progress bar over agent-steps and one line per held-out evaluation.
    With ``weight_average``, the average is updated at each rollout start (that is, after each
    PPO update) before any checkpoint of that step is written.
    """
    BaseCallback = _callback_base()
    from tqdm import tqdm

    class TrainingCallback(BaseCallback):  # type: ignore[misc, valid-type]
        """Stops at the budget, advances the curriculum, checkpoints and evaluates periodically."""

        def __init__(self) -> None:
            super().__init__(verbose=0)
            self.bar: Any = None
            self.active_buffer: ActiveRolloutBuffer | None = None  # set at the start of training
            self.next_checkpoint = (start_agent_steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
            self.next_eval = (
                (start_agent_steps // cfg.eval_every + 1) * cfg.eval_every if cfg.eval_every else math.inf
            )

        @property
        def agent_steps(self) -> int:
            return unwrap_multi_agent(self.training_env).agent_steps

        def _on_rollout_start(self) -> None:
            venv = unwrap_multi_agent(self.training_env)
            if weight_average is not None:
                keep = weight_average.update(self.model.policy, venv.agent_steps)
                self.logger.record("train/weight_average_keep", keep)
            warming_up = venv.agent_steps < cfg.critic_warmup_agent_steps
            freeze_actor(self.model, warming_up)
            normalizer = self.model.get_vec_normalize_env()
            if isinstance(normalizer, MaskedVecNormalize):
                normalizer.freeze_obs_stats = warming_up
            progress = min(1.0, venv.agent_steps / cfg.budget_agent_steps)
            venv.set_progress(progress)
            rate = annealed_learning_rate(cfg.ppo, progress)
            if rate is not None:
                from stable_baselines3.common.utils import ConstantSchedule

                self.model.lr_schedule = ConstantSchedule(rate)
                self.logger.record("train/annealed_learning_rate", rate)
            self.logger.record("train/curriculum_progress", progress)
            self.logger.record("train/agent_steps", venv.agent_steps)
            if venv.agent_steps >= self.next_checkpoint:
                self.save(out_dir / "checkpoints" / f"{CHECKPOINT_PREFIX}{venv.agent_steps:010d}")
                self.next_checkpoint = (venv.agent_steps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
                for old in checkpoint_dirs(out_dir)[: -cfg.checkpoint_keep]:
                    shutil.rmtree(old, ignore_errors=True)
            if venv.agent_steps >= self.next_eval:
                self.evaluate()
                self.next_eval = (venv.agent_steps // cfg.eval_every + 1) * cfg.eval_every

        def _on_rollout_end(self) -> None:
            if self.active_buffer is not None:
                self.logger.record("train/active_fraction", self.active_buffer.active_fraction)

        def _on_training_start(self) -> None:
            buffer = self.model.rollout_buffer
            self.active_buffer = buffer if isinstance(buffer, ActiveRolloutBuffer) else None
            self.bar = tqdm(
                total=cfg.budget_agent_steps,
                initial=min(start_agent_steps, cfg.budget_agent_steps),
                desc=f"train {cfg.name}",
                unit="agent-step",
                unit_scale=True,
                disable=not progress,
                dynamic_ncols=True,
            )

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

        def _on_step(self) -> bool:
            if self.active_buffer is not None:
                self.active_buffer.mark(self.locals["infos"])  # before SB3 adds this step's transition
            steps = self.agent_steps
            if self.bar is not None:
                self.bar.update(max(0, min(steps, cfg.budget_agent_steps) - self.bar.n))
            return steps < cfg.budget_agent_steps

        def state(self) -> dict[str, Any]:
            return {
                "agent_steps": self.agent_steps,
                "num_timesteps": int(self.model.num_timesteps),
                "segment": segment,
                "wall_time_s": time.time() - start_wall,
                "budget_agent_steps": cfg.budget_agent_steps,
                "name": cfg.name,
            }

        def save(self, target: Path) -> None:
            save_checkpoint(
                target, self.model, self.model.get_vec_normalize_env(), self.state(), weight_average=weight_average
            )

        def evaluate(self) -> None:
            from training.ppo_policy import ObservationNormalizer

            vn = self.model.get_vec_normalize_env()
            normalizer = ObservationNormalizer.from_vecnormalize(vn) if vn is not None else None
            result = evaluate_held_out(self.model, normalizer, cfg)
            result["agent_steps"] = self.agent_steps
            for key in ("collision_rate", "completion_rate", "mean_formation_error_m", "mean_time_s"):
                self.logger.record(f"eval/{key}", result[key])
            with open(out_dir / "eval.jsonl", "a") as fh:
                fh.write(json.dumps(result, sort_keys=True) + "\n")
            if progress:
                tqdm.write(
                    f"eval at {self.agent_steps:,} agent-steps: collisions {result['collision_rate']:.1%}, "
                    f"completed {result['completion_rate']:.1%}, formation error "
                    f"{result['mean_formation_error_m']:.1f} m, mean time {result['mean_time_s']:.0f} s"
                )

    return TrainingCallback()


def evaluate_held_out(model: Any, normalizer: Any, cfg: TrainConfig) -> dict[str, Any]:
    """Run the current policy on the held-out seeds (hardest curriculum stage, default env).

    Returns:
        ``collision_rate`` (episodes with a collision), ``completion_rate``,
        ``mean_formation_error_m``, ``mean_time_s`` and per-episode ``episodes``.
    """
    from marine_cas_env import parallel_env
    from marine_cas_env.scenarios.random_gen import random_scenario
    from training.ppo_policy import policy_from_model

    params = cfg.sampler.params_at(1.0)
    episodes = []
    for seed in cfg.eval_seeds:
        env = parallel_env(random_scenario(seed, params, name=f"heldout_{seed}"), **cfg.eval_env)
        policy = policy_from_model(
            model, normalizer, "ppo:training", env, features=cfg.features, action_prior=cfg.action_prior
        )
        observations, infos = env.reset(seed=seed)
        policy.reset(seed)
        while env.agents:
            observations, _, _, _, infos = env.step(policy.act(observations, infos))
        summary = env.metrics.summary()
        env.close()
        episodes.append(
            {
                "seed": seed,
                "collisions": summary["collisions"],
                "mission_completed": summary["mission_completed"],
                "mean_formation_error_m": summary["mean_formation_error_m"],
                "time_s": summary["time_s"],
            }
        )
    n = max(len(episodes), 1)
    return {
        "collision_rate": sum(e["collisions"] > 0 for e in episodes) / n,
        "completion_rate": sum(bool(e["mission_completed"]) for e in episodes) / n,
        "mean_formation_error_m": float(np.mean([e["mean_formation_error_m"] for e in episodes]))
        if episodes
        else 0.0,
        "mean_time_s": float(np.mean([e["time_s"] for e in episodes])) if episodes else 0.0,
        "episodes": episodes,
    }


# ---------------------------------------------------------------------------------- training


def _make_venv(
    cfg: TrainConfig, out_dir: Path, segment: int, agent_steps: int, normalize_from: Path | None
) -> Any:
    base = MultiAgentVecEnv(
        cfg.sampler,
        n_envs=cfg.n_envs,
        max_agents=cfg.max_agents,
        seed=cfg.seed,
        n_processes=cfg.n_processes,
        stream=segment,
        agent_steps=agent_steps,
    )
    monitor_dir = out_dir / "monitor"
    monitor_dir.mkdir(parents=True, exist_ok=True)
    venv = AgentVecMonitor(base, filename=str(monitor_dir / f"part_{segment:03d}"))
    if cfg.action_prior is not None:
        venv = ActionPriorVecEnv(venv, cfg.action_prior)
    if cfg.features:
        venv = FeatureVecEnv(venv, cfg.features, cfg.sampler.observation_layout())
    norm = cfg.normalize
    if normalize_from is not None and normalize_from.is_file():
        venv = MaskedVecNormalize.load(str(normalize_from), venv)
        venv.training = True
    elif norm.get("obs", True) or norm.get("reward", True):
        venv = MaskedVecNormalize(
            venv,
            norm_obs=bool(norm.get("obs", True)),
            norm_reward=bool(norm.get("reward", True)),
            clip_obs=float(norm.get("clip_obs", 10.0)),
            clip_reward=float(norm.get("clip_reward", 10.0)),
            gamma=float(cfg.ppo["gamma"]),
        )
    return venv


def train(
    config_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    resume: bool = False,
    progress: bool = True,
    seed: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) a PPO run; returns the ``train_summary.json`` content.

    Args:
        config_path: the YAML config.
        out_dir: run directory (created).
        resume: continue from the newest checkpoint in ``out_dir`` (a fresh start if none).
        progress: show a progress bar over agent-steps and a line per held-out evaluation.
        seed: replaces the config's ``seed`` (several runs of one config); ``out_dir/config.yaml``
            records the seed used.

    Raises:
        ValueError: a bad config, seeds that meet the evaluation block, an ``out_dir``
            that already holds checkpoints while ``resume`` is False, or a resume whose seed
            differs from the run's.
    """
    import torch
    from stable_baselines3 import PPO

    cfg = TrainConfig.from_yaml(config_path)
    if seed is not None:
        cfg = TrainConfig.from_dict({**cfg.raw, "seed": seed})
    out = Path(out_dir)
    latest = latest_checkpoint(out)
    if latest is not None and not resume:
        raise ValueError(
            f"{out} already holds checkpoints (newest {latest.name}); pass --resume or another --out"
        )
    if latest is not None and (out / "config.yaml").is_file():
        started = (yaml.safe_load((out / "config.yaml").read_text()) or {}).get("seed", 0)
        if started != cfg.seed:
            raise ValueError(f"{out} was started with seed {started}, not {cfg.seed}; resume with --seed {started}")
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "config.yaml", "w") as fh:
        yaml.safe_dump(cfg.raw, fh, sort_keys=False)
    torch.set_num_threads(cfg.torch_threads)

    state: dict[str, Any] = {"agent_steps": 0, "segment": -1, "wall_time_s": 0.0}
    if latest is not None:
        state = json.loads((latest / STATE_FILE).read_text())
    segment = int(state["segment"]) + 1
    start_agent_steps = int(state["agent_steps"])
    init_from = cfg.init_from
    if cfg.imitation is not None and latest is None:
        from training.imitation import run_imitation

        started = run_imitation(cfg, out, progress, evaluate=evaluate_held_out, save=save_checkpoint)
        if cfg.budget_agent_steps == 0:
            return _finish_without_ppo(cfg, out, started)
        init_from = WarmStart(checkpoint=str(started))
    if start_agent_steps >= cfg.budget_agent_steps:
        summary = (
            json.loads((out / "train_summary.json").read_text())
            if (out / "train_summary.json").is_file()
            else {}
        )
        return {**summary, "resumed_from": str(latest), "note": "budget already reached"}

    venv = _make_venv(cfg, out, segment, start_agent_steps, latest / "vecnormalize.pkl" if latest else None)
    warm_record: dict[str, Any] | None = None
    logger: Any = None
    try:
        if latest is not None:
            model = PPO.load(
                str(latest / "model.zip"), env=venv, device="cpu", tensorboard_log=str(out / "tb")
            )
            model.set_random_seed(cfg.seed + segment)
        else:
            model = PPO(
                "MlpPolicy",
                venv,
                seed=cfg.seed,
                device="cpu",
                verbose=0,
                tensorboard_log=str(out / "tb"),
                **sb3_ppo_kwargs(cfg.ppo),
            )
            if init_from is not None:
                warm_record = apply_warm_start(init_from, model, venv)
        if start_agent_steps < cfg.critic_warmup_agent_steps:
            freeze_actor(model, True)  # from the first reset on (the callback keeps it up to date)
            if isinstance(venv, MaskedVecNormalize):
                venv.freeze_obs_stats = True
        average = _weight_average(cfg.weight_average, model, latest, start_agent_steps)
        logger = agent_step_logger(out / "tb" / f"{cfg.name}_{segment}", lambda: unwrap_multi_agent(venv).agent_steps)
        model.set_logger(logger)
        t0 = time.time()
        callback = make_training_callback(
            cfg,
            out,
            segment,
            t0 - float(state.get("wall_time_s", 0.0)),
            start_agent_steps,
            progress=progress,
            weight_average=average,
        )
        model.learn(
            total_timesteps=10**12,
            callback=callback,
            tb_log_name=cfg.name,
            reset_num_timesteps=latest is None,
            progress_bar=False,
        )
        learn_s = time.time() - t0
        agent_steps = unwrap_multi_agent(venv).agent_steps
        final_state = {**callback.state(), "agent_steps": agent_steps}
        save_checkpoint(
            out / "checkpoints" / f"{CHECKPOINT_PREFIX}{agent_steps:010d}",
            model,
            venv,
            final_state,
            weight_average=average,
        )
        for old in checkpoint_dirs(out)[: -cfg.checkpoint_keep]:
            shutil.rmtree(old, ignore_errors=True)
        save_checkpoint(out / "final", model, venv, final_state, weight_average=average)
    finally:
        if logger is not None:
            logger.close()  # its TensorBoard and CSV files
        venv.close()
    if cfg.eval_every and cfg.eval_seeds:
        from training.ppo_policy import load_model

        final_model, normalizer = load_model(out / "final")
        result = evaluate_held_out(final_model, normalizer, cfg)
        result["agent_steps"] = agent_steps
        result["final"] = True
        with open(out / "eval.jsonl", "a") as fh:
            fh.write(json.dumps(result, sort_keys=True) + "\n")
    done = agent_steps - start_agent_steps
    summary = {
        "name": cfg.name,
        "agent_steps": agent_steps,
        "init_from": warm_record,
        "segment": segment,
        "segment_agent_steps": done,
        "segment_learn_wall_s": learn_s,
        "agent_steps_per_s": done / learn_s if learn_s > 0 else None,
        "n_envs": cfg.n_envs,
        "n_processes": cfg.n_processes,
        "total_wall_time_s": final_state["wall_time_s"],
        "resumed_from": str(latest) if latest is not None else None,
    }
    _write_json(out / "train_summary.json", summary)
    try:
        plot_training_curve(out, out / "training_curve.png", title=cfg.name)
    except (ValueError, OSError) as exc:  # a run too short to plot still trains
        summary["plot_error"] = str(exc)
    return summary


def _weight_average(
    config: WeightAverageConfig | None, model: Any, latest: Path | None, start_agent_steps: int
) -> ActorWeightAverage | None:
    """The run's actor average: resumed from ``latest/ema/`` if there is one, else started now."""
    if config is None:
        return None
    if latest is None:
        return ActorWeightAverage(config, model.policy, start_agent_steps)
    return ActorWeightAverage.resume(config, model.policy, latest, start_agent_steps)


def _finish_without_ppo(cfg: TrainConfig, out: Path, started: Path) -> dict[str, Any]:
    """``budget_agent_steps: 0``: the imitation stage's student is the run's ``final``."""
    final = out / "final"
    tmp = out / ".final.copy.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(started, tmp)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    if cfg.eval_seeds:
        from training.ppo_policy import load_model

        final_model, normalizer = load_model(final)
        result = evaluate_held_out(final_model, normalizer, cfg)
        result.update(agent_steps=0, final=True)
        with open(out / "eval.jsonl", "a") as fh:
            fh.write(json.dumps(result, sort_keys=True) + "\n")
    summary = {
        "name": cfg.name,
        "agent_steps": 0,
        "imitation": str(started),
        "note": "imitation only (budget_agent_steps: 0)",
    }
    _write_json(out / "train_summary.json", summary)
    return summary


# ---------------------------------------------------------------------------------- curves


def read_monitor(out_dir: Path) -> dict[str, np.ndarray]:
    """All craft episodes of a run's monitor files: ``agent_steps``, ``r``, ``l``, ``is_success``, ``collision``."""
    import csv

    cols: dict[str, list[float]] = {k: [] for k in ("agent_steps", "r", "l", "is_success", "collision")}
    for path in sorted((out_dir / "monitor").glob("part_*.monitor.csv")):
        with open(path) as fh:
            next(fh)  # the JSON header line
            for row in csv.DictReader(fh):
                for k in cols:
                    v = row.get(k, "")
                    cols[k].append(float(v == "True") if v in ("True", "False") else float(v or "nan"))
    arrays = {k: np.array(v) for k, v in cols.items()}
    order = np.argsort(arrays["agent_steps"], kind="stable")
    return {k: v[order] for k, v in arrays.items()}


def _rolling(x: np.ndarray, window: int) -> np.ndarray:
    out = np.empty_like(x)
    c = np.cumsum(np.insert(x, 0, 0.0))
    for i in range(len(x)):
        lo = max(0, i + 1 - window)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def plot_training_curve(out_dir: Path, path: Path, window: int = 100, title: str | None = None) -> Path:
    """Plot episode return, success and collision rates against agent-steps (and held-out evals).

    Raises:
        ValueError: no finished episode in the monitor files.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_monitor(out_dir)
    if data["r"].size == 0:
        raise ValueError(f"no finished episodes in {out_dir / 'monitor'}")
    x = data["agent_steps"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    axes[0].plot(x, data["r"], ".", ms=2, alpha=0.25, color="tab:blue")
    axes[0].plot(
        x,
        _rolling(data["r"], window),
        color="tab:blue",
        label=f"craft episode return ({window}-episode mean)",
    )
    axes[0].set_ylabel("return")
    axes[0].legend(loc="lower right", fontsize=8)
    axes[0].grid(alpha=0.3)
    axes[1].plot(
        x, _rolling(data["is_success"], window), color="tab:green", label="mission completed (training)"
    )
    axes[1].plot(x, _rolling(data["collision"], window), color="tab:red", label="collision (training)")
    evals = out_dir / "eval.jsonl"
    if evals.is_file():
        rows = [json.loads(line) for line in evals.read_text().splitlines() if line.strip()]
        if rows:
            ex = [r["agent_steps"] for r in rows]
            axes[1].plot(
                ex,
                [r["completion_rate"] for r in rows],
                "o--",
                color="tab:green",
                label="completed (held-out)",
            )
            axes[1].plot(
                ex, [r["collision_rate"] for r in rows], "o--", color="tab:red", label="collision (held-out)"
            )
    axes[1].set_ylabel(f"rate ({window}-episode mean)")
    axes[1].set_xlabel("agent-steps")
    axes[1].set_ylim(-0.02, 1.02)
    axes[1].legend(loc="upper left", fontsize=8)
    axes[1].grid(alpha=0.3)
    fig.suptitle(f"PPO training: {title or out_dir.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


SHIPPED_FILES = ("model.zip", "normalizer.json", "policy.json", "policy_weights.pt", "state.json")


def export_run(
    run_dir: str | os.PathLike[str],
    target: str | os.PathLike[str],
    episodes: Sequence[tuple[str, str]],
    source: str = "final",
) -> Path:
    """Copy a finished run's final policy into ``target`` with what documents it.

    ``target`` receives ``model.zip``, the safe format (``policy.json``, ``policy_weights.pt``,
    ``normalizer.json``, ``features.json`` if the policy reads observation features), ``state.json`` (from
    ``run_dir/final``), ``config.yaml``, ``train_summary.json``, ``eval.jsonl``, the monitor
    log (``monitor.csv``, all segments), ``imitation_rounds.jsonl`` (the imitation stage's
    rounds, if the run had one), ``training_curve.png`` and ``metrics.json``: the
    policy's metrics on ``episodes`` (``(suite, episode_id)`` pairs), which
    ``tests/test_training.py`` replays. ``source`` names the run's folder to ship: ``final``,
    or a checkpoint such as ``checkpoints/step_0004750954`` (a policy chosen on a development
    set; its ``state.json`` records the agent-steps at which the run wrote it), or the weight
    average of either (``final/ema``): then ``model.zip`` is the run's model with the averaged
    actor (:func:`~training.weight_average.write_averaged_sb3_model`) and ``state.json`` gains
    the average's record under ``weight_average``.
    """
    from marine_cas_env.atomic_io import write_text_atomic
    from training.ppo_policy import POLICY_SIDE_FILES, write_checkpoint_metrics
    from training.weight_average import EMA_DIR, EMA_JSON, write_averaged_sb3_model

    run = Path(run_dir)
    out = Path(target)
    out.mkdir(parents=True, exist_ok=True)
    chosen = run / source
    if not (chosen / "policy.json").is_file():
        raise FileNotFoundError(f"{chosen} holds no checkpoint (no policy.json)")
    # A weight average has no model.zip or state.json of its own: model.zip is the run's model
    # carrying the averaged actor, state.json the checkpoint's own with the average's record added.
    averaged = chosen.name == EMA_DIR and (chosen / EMA_JSON).is_file()
    for name in SHIPPED_FILES:
        if not (averaged and name in ("model.zip", "state.json")):
            shutil.copy2(chosen / name, out / name)
    if averaged:
        write_averaged_sb3_model(chosen.parent, out / "model.zip")
        state = json.loads((chosen.parent / "state.json").read_text())
        state["weight_average"] = json.loads((chosen / EMA_JSON).read_text())
        write_text_atomic(out / "state.json", json.dumps(state, indent=2, sort_keys=True) + "\n")
    for name in POLICY_SIDE_FILES:  # the observation features and action prior it uses
        if (chosen / name).is_file():
            shutil.copy2(chosen / name, out / name)
    for name in ("config.yaml", "train_summary.json", "eval.jsonl"):
        if (run / name).is_file():
            shutil.copy2(run / name, out / name)
    if (run / "imitation" / "rounds.jsonl").is_file():  # the DAgger rounds' statistics
        shutil.copy2(run / "imitation" / "rounds.jsonl", out / "imitation_rounds.jsonl")
    parts = sorted((run / "monitor").glob("part_*.monitor.csv"))
    with open(out / "monitor.csv", "w") as fh:
        for k, part in enumerate(parts):
            lines = part.read_text().splitlines(keepends=True)
            fh.writelines(lines if k == 0 else lines[2:])
    cfg_name = yaml.safe_load((run / "config.yaml").read_text()).get("name", run.name)
    plot_training_curve(run, out / "training_curve.png", title=str(cfg_name))
    write_checkpoint_metrics(out, episodes)
    return out
