"""DAgger: start the shared PPO actor by imitating a scripted expert (``imitation`` in a config).

A training config may begin with an imitation stage before PPO (``docs/training.md`` §3)::

    imitation:
      expert: sbmpc                 # a scripted policy of baselines/registry.py
      iterations: 8                 # DAgger rounds
      agent_steps_per_iteration: 40000
      beta: [1.0, 0.5, 0.3, 0.2, 0.1, 0.0, 0.0, 0.0]   # share of expert-executed actions per round
      epochs: 4                     # passes over the aggregated data set per round
      batch_size: 512
      learning_rate: 1.0e-3
      log_std: -1.5                 # the Gaussian's log std handed to PPO

**The algorithm** (Ross, Gordon & Bagnell 2011, "A reduction of imitation learning and structured
prediction to no-regret online learning"). Round i rolls out the mixture policy

    pi_i = beta_i * pi_expert + (1 - beta_i) * pi_student,i

on scenarios drawn from the config's sampler (curriculum progress i / iterations): each live
craft, at each step, executes the expert's action with probability beta_i and the student's
otherwise (one draw per craft and step from the round's seeded generator). Every visited
observation o is labelled with the expert's action a* = pi_expert(o, info), which the expert
computes at every step whichever action is executed, so its internal state (plans, tracks)
follows the actual trajectory. The data set D aggregates the pairs of every round, and the
student is trained on all of D by minimising the mean squared error of its deterministic action

    L(theta) = mean_{(o, a*) in D} || mu_theta(n(o)) - a* ||^2

where mu_theta is the mean of SB3's Gaussian actor (``mlp_extractor.policy_net`` then
``action_net``: what ``predict(deterministic=True)`` returns before clipping) and n is the
observation normaliser: n(o) = clip((o - m) / sqrt(v + eps), -c, c) with the mean m and
variance v of round 0's observations (the expert's own state distribution), frozen afterwards.
Features that do not vary in round 0 get v = 1 (not the 1e-8 floor of a running normaliser,
which would turn a later small change into a clipped +-c input).

Only the student of the last round is kept, as an ordinary SB3 PPO model with a fresh critic
(``imitation/final``: ``model.zip``, ``normalizer.json`` and the safe format), from which the
PPO stage starts (``training/warm_start.py``; the critic is learnt there).

**Files and resuming.** Round i writes ``imitation/round_NNN/`` atomically (a temporary folder,
renamed): ``samples.npz`` (float32 observations and expert actions, read back with
``allow_pickle=False``), ``student.pt`` (the actor tensors after the round, read back with
``torch.load(weights_only=True)``), ``normalizer.json`` and ``round.json`` (its statistics). A
rerun skips every complete round and continues with the next, so an interrupted stage loses at
most one round. The round's random streams come from ``SeedSequence([seed, round])`` only, so a
resumed stage draws what an uninterrupted one would have drawn.

**Determinism.** Scenario seeds, the mixture draws and the minibatch order come from seeded
numpy generators; the torch arithmetic runs on the CPU with ``torch_threads`` threads.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROUND_PREFIX = "round_"
SAMPLES_FILE = "samples.npz"
STUDENT_FILE = "student.pt"
ROUND_JSON = "round.json"
IMITATION_DIR = "imitation"

MAX_SAMPLES = 5_000_000
"""Upper bound on the aggregated data set (pairs), checked before any round allocates it."""


@dataclass(frozen=True)
class ImitationConfig:
    """The ``imitation`` section of a training config (see the module docstring).

    Attributes:
        expert: name of the scripted expert (``baselines.registry.list_policies()``).
        iterations: DAgger rounds (>= 1).
        agent_steps_per_iteration: craft decisions collected per round (>= 1).
        beta: probability of executing the expert's action, one per round (each in [0, 1]);
            a shorter list is extended with its last value.
        epochs: passes over the aggregated data set per round.
        batch_size: minibatch size of the supervised updates.
        learning_rate: Adam step size.
        log_std: log standard deviation of the Gaussian handed to PPO.
    """

    expert: str
    iterations: int = 8
    agent_steps_per_iteration: int = 40_000
    beta: tuple[float, ...] = (1.0, 0.5, 0.3, 0.2, 0.1, 0.0)
    epochs: int = 4
    batch_size: int = 512
    learning_rate: float = 1.0e-3
    log_std: float = -1.5

    def __post_init__(self) -> None:
        from baselines.registry import list_policies

        if self.expert not in list_policies():
            raise ValueError(
                f"imitation.expert {self.expert!r} is not a scripted policy; expected one of {list_policies()}"
            )
        for name in ("iterations", "agent_steps_per_iteration", "epochs", "batch_size"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"imitation.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        if not self.beta or any(not (0.0 <= b <= 1.0) for b in self.beta):
            raise ValueError(
                f"imitation.beta must be a non-empty list of numbers in [0, 1], got {list(self.beta)!r}"
            )
        if not self.learning_rate > 0:
            raise ValueError(f"imitation.learning_rate must be > 0, got {self.learning_rate!r}")
        if not -5.0 <= self.log_std <= 1.0:
            raise ValueError(f"imitation.log_std must lie in [-5, 1], got {self.log_std!r}")
        if self.iterations * self.agent_steps_per_iteration > MAX_SAMPLES:
            raise ValueError(
                f"imitation would aggregate {self.iterations * self.agent_steps_per_iteration:,} pairs; "
                f"at most {MAX_SAMPLES:,} are allowed (lower iterations or agent_steps_per_iteration)"
            )

    @classmethod
    def from_raw(cls, raw: Any) -> ImitationConfig:
        """Parse the YAML mapping, naming unknown or missing keys."""
        if not isinstance(raw, Mapping):
            raise ValueError(f"imitation must be a mapping, got {raw!r}")
        known = {
            "expert",
            "iterations",
            "agent_steps_per_iteration",
            "beta",
            "epochs",
            "batch_size",
            "learning_rate",
            "log_std",
        }
        bad = sorted(set(raw) - known)
        if bad or "expert" not in raw:
            raise ValueError(
                f"imitation {dict(raw)!r}: needs 'expert', may have {sorted(known - {'expert'})}; unknown {bad}"
            )
        beta = raw.get("beta", cls.beta)
        if isinstance(beta, (int, float)):
            beta = (beta,)
        try:
            return cls(
                expert=str(raw["expert"]),
                iterations=int(raw.get("iterations", cls.iterations)),
                agent_steps_per_iteration=int(
                    raw.get("agent_steps_per_iteration", cls.agent_steps_per_iteration)
                ),
                beta=tuple(float(b) for b in beta),
                epochs=int(raw.get("epochs", cls.epochs)),
                batch_size=int(raw.get("batch_size", cls.batch_size)),
                learning_rate=float(raw.get("learning_rate", cls.learning_rate)),
                log_std=float(raw.get("log_std", cls.log_std)),
            )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"imitation: {exc}") from None

    def beta_at(self, iteration: int) -> float:
        """beta of round ``iteration`` (the list's last value past its end)."""
        return float(self.beta[min(iteration, len(self.beta) - 1)])


# ---------------------------------------------------------------------------------- rollouts


def _student_actions(model: Any, normalizer: Any, observations: NDArray[np.float32]) -> NDArray[np.float32]:
    """Deterministic student actions for a stack of raw observations, clipped to [-1, 1]."""
    import torch

    x = torch.as_tensor(normalizer(observations))
    with torch.no_grad():
        mean = model.policy.get_distribution(x).distribution.mean
    return np.clip(mean.numpy().astype(np.float32), -1.0, 1.0)


def collect_round(
    cfg: Any,
    imitation: ImitationConfig,
    iteration: int,
    model: Any | None,
    normalizer: Any | None,
    progress_bar: Any = None,
) -> tuple[NDArray[np.float32], NDArray[np.float32], dict[str, Any]]:
    """Roll out round ``iteration``'s mixture policy; returns observations, expert actions, stats.

    Args:
        cfg: the :class:`training.train.TrainConfig` (sampler, env config, seed).
        imitation: the stage's parameters.
        iteration: the round (its beta, its curriculum progress and its random streams).
        model, normalizer: the current student (None in a round with beta = 1, which never
            executes it).
        progress_bar: a tqdm bar updated with the collected craft decisions.
    """
    from baselines.registry import make_policy
    from marine_cas_env import parallel_env

    beta = imitation.beta_at(iteration)
    if beta < 1.0 and (model is None or normalizer is None):
        raise ValueError(f"round {iteration} has beta {beta} < 1 but no student to execute")
    rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), 0x1D, int(iteration)]))
    progress = iteration / max(imitation.iterations - 1, 1)
    target = imitation.agent_steps_per_iteration
    obs_rows: list[NDArray[np.float32]] = []
    act_rows: list[NDArray[np.float32]] = []
    episodes = collided = completed = executed_expert = 0
    while sum(len(o) for o in obs_rows) < target:
        scenario, seed = cfg.sampler.sample(rng, progress)
        env = parallel_env(scenario, **cfg.sampler.env_config)
        expert = make_policy(imitation.expert, env)
        observations, infos = env.reset(seed=seed)
        expert.reset(seed)
        while env.agents:
            labels = expert.act(observations, infos)
            agents = sorted(labels)
            obs = np.stack([observations[a] for a in agents]).astype(np.float32)
            expert_actions = np.clip(np.stack([labels[a] for a in agents]).astype(np.float32), -1.0, 1.0)
            use_expert = rng.random(len(agents)) < beta
            if use_expert.all():
                executed = expert_actions
            else:
                executed = np.where(
                    use_expert[:, None], expert_actions, _student_actions(model, normalizer, obs)
                )
            executed_expert += int(use_expert.sum())
            obs_rows.append(obs)
            act_rows.append(expert_actions)
            if progress_bar is not None:
                progress_bar.update(len(agents))
            observations, _, _, _, infos = env.step({a: executed[k] for k, a in enumerate(agents)})
        summary = env.metrics.summary()
        env.close()
        episodes += 1
        collided += int(summary["collisions"] > 0)
        completed += int(bool(summary["mission_completed"]))
    observations_out = np.concatenate(obs_rows)
    stats = {
        "round": iteration,
        "beta": beta,
        "progress": progress,
        "samples": int(len(observations_out)),
        "episodes": episodes,
        "collision_episodes": collided,
        "completed_episodes": completed,
        "expert_share_executed": executed_expert / max(len(observations_out), 1),
    }
    return observations_out, np.concatenate(act_rows), stats


# ---------------------------------------------------------------------------------- learning


def fit_normalizer(observations: NDArray[np.float32], clip: float, epsilon: float = 1.0e-8) -> Any:
    """The frozen normaliser of the stage: round 0's mean and variance (v = 1 where constant)."""
    from training.ppo_policy import ObservationNormalizer

    x = np.asarray(observations, dtype=np.float64)
    mean = x.mean(axis=0)
    var = x.var(axis=0)
    var = np.where(var > 1.0e-6, var, 1.0)
    return ObservationNormalizer(mean=mean, var=var, clip=float(clip), epsilon=float(epsilon))


def actor_parameters(model: Any) -> list[Any]:
    """The parameters of the deterministic action path (policy_net and action_net)."""
    policy = model.policy
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def actor_state(model: Any) -> dict[str, Any]:
    """The actor's tensors by name (what ``student.pt`` holds)."""
    policy = model.policy
    state = {
        f"policy_net.{k}": v.detach().clone() for k, v in policy.mlp_extractor.policy_net.state_dict().items()
    }
    state.update({f"action_net.{k}": v.detach().clone() for k, v in policy.action_net.state_dict().items()})
    return state


def load_actor_state(model: Any, state: Mapping[str, Any]) -> None:
    """Put tensors written by :func:`actor_state` into ``model``'s actor (shapes must match)."""
    policy = model.policy
    net = {k.removeprefix("policy_net."): v for k, v in state.items() if k.startswith("policy_net.")}
    head = {k.removeprefix("action_net."): v for k, v in state.items() if k.startswith("action_net.")}
    policy.mlp_extractor.policy_net.load_state_dict(net, strict=True)
    policy.action_net.load_state_dict(head, strict=True)


def fit_student(
    model: Any,
    normalizer: Any,
    observations: NDArray[np.float32],
    actions: NDArray[np.float32],
    imitation: ImitationConfig,
    rng: np.random.Generator,
) -> dict[str, float]:
    """``epochs`` passes of minibatch Adam on the squared action error over the data set.

    Returns the mean loss of the first and of the last epoch.
    """
    import torch

    params = actor_parameters(model)
    optimiser = torch.optim.Adam(params, lr=imitation.learning_rate)
    x_all = torch.as_tensor(normalizer(observations))
    y_all = torch.as_tensor(np.asarray(actions, dtype=np.float32))
    policy = model.policy
    n = len(x_all)
    losses: list[float] = []
    for _ in range(imitation.epochs):
        order = torch.as_tensor(rng.permutation(n))
        total = 0.0
        for start in range(0, n, imitation.batch_size):
            idx = order[start : start + imitation.batch_size]
            latent = policy.mlp_extractor.forward_actor(x_all[idx])
            loss = torch.mean((policy.action_net(latent) - y_all[idx]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / n)
    return {"loss_first_epoch": losses[0], "loss_last_epoch": losses[-1]}


# ---------------------------------------------------------------------------------- the stage


def round_dirs(folder: Path) -> list[Path]:
    """The complete rounds under ``folder``, in order."""
    if not folder.is_dir():
        return []
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_dir() and p.name.startswith(ROUND_PREFIX) and (p / ROUND_JSON).is_file()
    )


def _write_round(
    folder: Path,
    index: int,
    obs: NDArray[np.float32],
    act: NDArray[np.float32],
    model: Any,
    normalizer: Any,
    stats: Mapping[str, Any],
) -> Path:
    import torch

    target = folder / f"{ROUND_PREFIX}{index:03d}"
    tmp = Path(tempfile.mkdtemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        np.savez(tmp / SAMPLES_FILE, observations=obs, actions=act)
        torch.save(actor_state(model), str(tmp / STUDENT_FILE))
        from training.ppo_policy import NORMALIZER_JSON

        normalizer.to_json(tmp / NORMALIZER_JSON)
        (tmp / ROUND_JSON).write_text(json.dumps(dict(stats), indent=2, sort_keys=True) + "\n")
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target


def _read_samples(round_dir: Path) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    with np.load(round_dir / SAMPLES_FILE, allow_pickle=False) as data:
        obs = np.asarray(data["observations"], dtype=np.float32)
        act = np.asarray(data["actions"], dtype=np.float32)
    if obs.ndim != 2 or act.shape != (len(obs), 2):
        raise ValueError(f"{round_dir / SAMPLES_FILE}: malformed samples (shapes {obs.shape}, {act.shape})")
    return obs, act


def make_model(cfg: Any, venv: Any) -> Any:
    """A fresh SB3 PPO model with the config's architecture on ``venv`` (its spaces)."""
    from stable_baselines3 import PPO

    from training.policy_format import sb3_ppo_kwargs

    return PPO("MlpPolicy", venv, seed=cfg.seed, device="cpu", verbose=0, **sb3_ppo_kwargs(cfg.ppo))


def run_imitation(
    cfg: Any,
    out_dir: Path,
    progress: bool,
    evaluate: Callable[[Any, Any, Any], Mapping[str, Any]],
    save: Callable[..., Path],
) -> Path:
    """Run (or resume) the DAgger stage of ``cfg`` into ``out_dir / 'imitation'``.

    Args:
        cfg: the :class:`training.train.TrainConfig` with its ``imitation`` section.
        out_dir: the run directory.
        progress: show a progress bar and one line per round.
        evaluate: the held-out evaluation (``training.train.evaluate_held_out``), run after
            each round when the config has held-out seeds.
        save: the checkpoint writer (``training.train.save_checkpoint``).

    Returns ``imitation/final``: the last round's student as a checkpoint folder that
    ``init_from`` and ``ppo:DIR`` load.
    """
    import torch
    from tqdm import tqdm

    from training.ppo_policy import NORMALIZER_JSON, ObservationNormalizer
    from training.vec_env import MultiAgentVecEnv

    imitation: ImitationConfig = cfg.imitation
    folder = Path(out_dir) / IMITATION_DIR
    folder.mkdir(parents=True, exist_ok=True)
    final = folder / "final"
    torch.set_num_threads(cfg.torch_threads)
    venv = MultiAgentVecEnv(cfg.sampler, n_envs=1, max_agents=cfg.max_agents, seed=cfg.seed)
    try:
        model = make_model(cfg, venv)
        done = round_dirs(folder)
        if len(done) > imitation.iterations:
            raise ValueError(
                f"{folder} holds {len(done)} rounds but the config asks for {imitation.iterations}"
            )
        observations: list[NDArray[np.float32]] = []
        actions: list[NDArray[np.float32]] = []
        normalizer = None
        for round_dir in done:
            obs, act = _read_samples(round_dir)
            observations.append(obs)
            actions.append(act)
        if done:
            normalizer = ObservationNormalizer.from_json(done[-1] / NORMALIZER_JSON)
            load_actor_state(model, torch.load(str(done[-1] / STUDENT_FILE), weights_only=True))
        if len(done) == imitation.iterations and final.is_dir():
            return final
        total = imitation.iterations * imitation.agent_steps_per_iteration
        bar = tqdm(
            total=total,
            initial=sum(len(o) for o in observations),
            desc=f"imitate {imitation.expert}",
            unit="agent-step",
            unit_scale=True,
            disable=not progress,
            dynamic_ncols=True,
        )
        log = folder / "rounds.jsonl"
        try:
            for iteration in range(len(done), imitation.iterations):
                t0 = time.time()
                student = None if iteration == 0 else model
                obs, act, stats = collect_round(cfg, imitation, iteration, student, normalizer, bar)
                if normalizer is None:
                    normalizer = fit_normalizer(obs, clip=float(cfg.normalize.get("clip_obs", 10.0)))
                observations.append(obs)
                actions.append(act)
                rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), 0x1E, iteration]))
                stats.update(
                    fit_student(
                        model,
                        normalizer,
                        np.concatenate(observations),
                        np.concatenate(actions),
                        imitation,
                        rng,
                    )
                )
                stats["dataset"] = int(sum(len(o) for o in observations))
                if cfg.eval_seeds:
                    held_out = evaluate(model, normalizer, cfg)
                    stats["held_out"] = {k: v for k, v in held_out.items() if k != "episodes"}
                stats["wall_s"] = time.time() - t0
                _write_round(folder, iteration, obs, act, model, normalizer, stats)
                with open(log, "a") as fh:
                    fh.write(json.dumps(stats, sort_keys=True) + "\n")
                if progress:
                    held = stats.get("held_out", {})
                    tqdm.write(
                        f"round {iteration} (beta {stats['beta']:.2f}): {stats['samples']:,} pairs, "
                        f"{stats['collision_episodes']}/{stats['episodes']} episodes with a collision, "
                        f"loss {stats['loss_first_epoch']:.4f} -> {stats['loss_last_epoch']:.4f}"
                        + (
                            f"; held-out collisions {held['collision_rate']:.0%}, completed {held['completion_rate']:.0%}"
                            if held
                            else ""
                        )
                    )
        finally:
            bar.close()
        with torch.no_grad():
            model.policy.log_std.fill_(imitation.log_std)
        save(
            final,
            model,
            None,
            {
                "name": f"{cfg.name}_imitation",
                "expert": imitation.expert,
                "rounds": imitation.iterations,
                "agent_steps": 0,
            },
            normalizer=normalizer,
        )
        return final
    finally:
        venv.close()


def imitation_rounds(folder: Path) -> Sequence[dict[str, Any]]:
    """The statistics of every complete round under ``folder`` (``round.json``), in order."""
    return [json.loads((d / ROUND_JSON).read_text()) for d in round_dirs(folder)]
