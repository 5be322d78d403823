"""A trained PPO checkpoint as a team :class:`~baselines.base.Policy` (``ppo:PATH`` specs).

``load_ppo_policy(path, env)`` loads a stable-baselines3 PPO model and builds one controller
per craft; each controller normalises *its own* observation with the saved observation
statistics and calls the shared model's ``predict(obs, deterministic=True)`` on it alone, so
the learned policy is decentralised exactly like the scripted ones.

``path`` is the model zip (``.../model.zip``) or a directory holding ``model.zip``. When a
``vecnormalize.pkl`` (saved by :mod:`training.train` from its
:class:`~training.vec_env.MaskedVecNormalize`) lies next to the zip, observations are
normalised as during training: ``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)``.

:func:`decision_cost` times one decision of the learned policy against scripted ones in the
same episode (for ``BENCHMARKS.md``).
"""

from __future__ import annotations

import json
import os
import pickle
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy

MODEL_FILE = "model.zip"
NORMALIZER_FILE = "vecnormalize.pkl"

_CACHE: dict[tuple[str, float, float], tuple[Any, ObservationNormalizer | None]] = {}


@dataclass(frozen=True)
class ObservationNormalizer:
    """The fixed observation normalisation of a trained policy.

    Attributes:
        mean, var: running mean and variance of the training observations.
        clip: normalised values are clipped to ``[-clip, clip]``.
        epsilon: added to the variance.
    """

    mean: NDArray[np.float64]
    var: NDArray[np.float64]
    clip: float
    epsilon: float

    @classmethod
    def from_vecnormalize(cls, vec_normalize: Any) -> ObservationNormalizer | None:
        """The observation part of a (Masked)VecNormalize; None if it does not normalise observations."""
        if not getattr(vec_normalize, "norm_obs", False):
            return None
        rms = vec_normalize.obs_rms
        return cls(
            mean=np.array(rms.mean, dtype=np.float64),
            var=np.array(rms.var, dtype=np.float64),
            clip=float(vec_normalize.clip_obs),
            epsilon=float(vec_normalize.epsilon),
        )

    def to_json(self, path: Path) -> None:
        """Write the statistics as JSON (the format inference loads: no unpickling)."""
        payload = {
            "mean": self.mean.tolist(),
            "var": self.var.tolist(),
            "clip": self.clip,
            "epsilon": self.epsilon,
        }
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(payload))
        os.replace(tmp, path)

    @classmethod
    def from_json(cls, path: Path) -> ObservationNormalizer:
        """Read statistics written by :meth:`to_json`, checking their shapes."""
        data = json.loads(path.read_text())
        mean = np.asarray(data["mean"], dtype=np.float64)
        var = np.asarray(data["var"], dtype=np.float64)
        if mean.ndim != 1 or var.shape != mean.shape or not np.all(np.isfinite(mean)) or np.any(var < 0):
            raise ValueError(
                f"{path}: malformed normaliser statistics (mean/var shapes {mean.shape}/{var.shape})"
            )
        return cls(mean=mean, var=var, clip=float(data["clip"]), epsilon=float(data["epsilon"]))

    def __call__(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """Normalised copy of ``obs``."""
        z = (np.asarray(obs, dtype=np.float64) - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip, self.clip).astype(np.float32)


class PPOController:
    """One craft's decision-maker: the shared model applied to this craft's observation only."""

    def __init__(self, model: Any, normalizer: ObservationNormalizer | None) -> None:
        self.model = model
        self.normalizer = normalizer

    def reset(self, seed: int | None) -> None:
        """Nothing to reset: the MLP policy is stateless and acts deterministically."""

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Deterministic action in [-1, 1]^2 from this craft's observation."""
        x = observation if self.normalizer is None else self.normalizer(observation)
        action, _ = self.model.predict(x, deterministic=True)
        return np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)


def shipped_checkpoints() -> dict[str, Path]:
    """The trained policies shipped as package data, ``{name: directory}`` (``ppo:NAME`` specs).

    Found through :mod:`importlib.resources`, so they work from an installed wheel as from the
    repository, whatever the current directory.
    """
    root = resources.files("training") / "checkpoints"
    out: dict[str, Path] = {}
    if root.is_dir():
        for entry in sorted(root.iterdir(), key=lambda e: e.name):
            if entry.is_dir() and (entry / MODEL_FILE).is_file():
                out[entry.name] = Path(str(entry))
    return out


def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """The model zip named by ``path``: a zip, a directory holding ``model.zip``, or a shipped name.

    A name of :func:`shipped_checkpoints` (``ppo_small``) that is not also an existing path
    resolves to the package's copy.

    Raises:
        FileNotFoundError: no such zip (the message lists the shipped names).
    """
    p = Path(path)
    if not p.exists():
        shipped = shipped_checkpoints()
        if str(path) in shipped:
            p = shipped[str(path)]
        elif p.name in shipped and p.parts[-3:-1] == ("training", "checkpoints"):
            # The repository-relative spelling "training/checkpoints/NAME", used outside the repository.
            p = shipped[p.name]
    if p.is_dir():
        p = p / MODEL_FILE
    if not p.is_file():
        names = ", ".join(sorted(shipped_checkpoints())) or "none"
        raise FileNotFoundError(
            f"no PPO checkpoint at {str(path)!r} (expected a .zip, a directory with {MODEL_FILE}, "
            f"or a shipped policy name: {names})"
        )
    return p


NORMALIZER_JSON = "normalizer.json"
"""Observation statistics as JSON, next to the model: what inference reads."""


def load_normalizer(model_zip: Path, allow_pickle: bool = False) -> ObservationNormalizer | None:
    """The observation normaliser saved next to ``model_zip`` (None if there is none).

    Reads ``normalizer.json``. SB3's ``vecnormalize.pkl`` is a pickle, and unpickling runs
    arbitrary code from the file, so it is read only with ``allow_pickle=True`` (for a run of
    your own; :func:`export_normalizer_json` converts it once).
    """
    js = model_zip.parent / NORMALIZER_JSON
    if js.is_file():
        return ObservationNormalizer.from_json(js)
    stats = model_zip.parent / NORMALIZER_FILE
    if not stats.is_file():
        return None
    if not allow_pickle:
        raise ValueError(
            f"{model_zip.parent}: only a pickled {NORMALIZER_FILE} is present; refusing to unpickle it. "
            f"Convert a checkpoint you trust with training.ppo_policy.export_normalizer_json('{model_zip.parent}')"
        )
    with open(stats, "rb") as fh:
        vec_normalize = pickle.load(fh)
    return ObservationNormalizer.from_vecnormalize(vec_normalize)


def export_normalizer_json(checkpoint_dir: str | os.PathLike[str]) -> Path | None:
    """Convert a trusted checkpoint's ``vecnormalize.pkl`` to ``normalizer.json`` (returns its path)."""
    model_zip = resolve_checkpoint(checkpoint_dir)
    norm = load_normalizer(model_zip, allow_pickle=True)
    if norm is None:
        return None
    out = model_zip.parent / NORMALIZER_JSON
    norm.to_json(out)
    return out


def load_model(path: str | os.PathLike[str]) -> tuple[Any, ObservationNormalizer | None]:
    """The PPO model and observation normaliser of a checkpoint (cached per file version)."""
    from stable_baselines3 import PPO

    model_zip = resolve_checkpoint(path)
    stats = model_zip.parent / NORMALIZER_FILE
    key = (
        str(model_zip.resolve()),
        model_zip.stat().st_mtime,
        stats.stat().st_mtime if stats.is_file() else 0.0,
    )
    cached = _CACHE.get(key)
    if cached is None:
        model = PPO.load(str(model_zip), device="cpu")
        cached = (model, load_normalizer(model_zip))
        _CACHE.clear()
        _CACHE[key] = cached
    return cached


def policy_from_model(model: Any, normalizer: ObservationNormalizer | None, name: str, env: Any) -> Policy:
    """A team :class:`Policy` of :class:`PPOController` s sharing ``model``."""
    if env is not None and getattr(env, "possible_agents", None):
        expected = env.observation_space(env.possible_agents[0]).shape
        if tuple(model.observation_space.shape) != tuple(expected):
            raise ValueError(
                f"PPO policy {name!r} expects observations of shape {model.observation_space.shape}, "
                f"but the env's are {expected} (different n_obstacle_slots / n_teammate_slots / n_sectors?)"
            )
    return Policy(lambda agent, info: PPOController(model, normalizer), name=name, env=env)


def load_ppo_policy(path: str, env: Any) -> Policy:
    """The ``ppo:PATH`` policy: a trained checkpoint acting for every craft of ``env``.

    Args:
        path: model zip, or a directory with ``model.zip`` (and ``vecnormalize.pkl``).
        env: the parallel env acted on.

    Raises:
        FileNotFoundError: no checkpoint at ``path``.
        ValueError: the checkpoint's observation shape does not match the env's.
    """
    model, normalizer = load_model(path)
    return policy_from_model(model, normalizer, f"ppo:{path}", env)


def decision_cost(
    path: str,
    scenario: Any = "paper_fig1",
    seed: int = 0,
    steps: int = 200,
    compare: Sequence[str] = ("cas",),
) -> dict[str, dict[str, float]]:
    """Time one decision of the learned policy and of ``compare`` policies on the same episode.

    Each policy runs the same scenario and seed for at most ``steps`` env steps; the time of
    every ``controller.act`` call (one craft, one decision) is measured.

    Returns:
        ``{policy name: {"per_agent_ms_mean", "per_agent_ms_median", "per_step_ms_mean",
        "decisions"}}`` with ``per_step_ms_mean`` the time of a whole team's ``policy.act``.
    """
    from baselines import make_policy
    from marine_cas_env import parallel_env

    results: dict[str, dict[str, float]] = {}
    for spec in (f"ppo:{path}", *compare):
        env = parallel_env(scenario)
        observations, infos = env.reset(seed=seed)
        policy = load_ppo_policy(path, env) if spec.startswith("ppo:") else make_policy(spec, env)
        policy.reset(seed)
        per_agent: list[float] = []
        per_step: list[float] = []
        n = 0
        if env.agents:  # the first step builds the controllers (not timed per craft)
            t_step = time.perf_counter()
            actions = policy.act(observations, infos)
            per_step.append(time.perf_counter() - t_step)
            observations, _, _, _, infos = env.step(actions)
            n += 1
        while env.agents and n < steps:
            t_step = time.perf_counter()
            actions = {}
            for agent in env.agents:
                ctrl = policy.controller(agent)
                assert ctrl is not None
                t0 = time.perf_counter()
                actions[agent] = ctrl.act(observations[agent], infos[agent])
                per_agent.append(time.perf_counter() - t0)
            per_step.append(time.perf_counter() - t_step)
            observations, _, _, _, infos = env.step(actions)
            n += 1
        env.close()
        results[spec] = {
            "per_agent_ms_mean": 1000.0 * statistics.fmean(per_agent) if per_agent else float("nan"),
            "per_agent_ms_median": 1000.0 * statistics.median(per_agent) if per_agent else float("nan"),
            "per_step_ms_mean": 1000.0 * statistics.fmean(per_step),
            "decisions": float(len(per_agent)),
        }
    return results


SHIPPED_CHECKPOINT = Path(str(resources.files("training") / "checkpoints" / "ppo_small"))
"""The trained policy shipped with the package (``ppo:ppo_small``)."""

METRICS_FILE = "metrics.json"


def run_checkpoint_episode(path: str | os.PathLike[str], suite: str, episode_id: str) -> dict[str, Any]:
    """Run one suite episode with a checkpoint, as the evaluation harness does.

    The scenario and env seed come from the suite, the env uses the default config, the
    policy is reset with the env seed.

    Returns:
        ``{"suite", "episode_id", "env_seed", "metrics"}`` with ``metrics`` the env's
        :meth:`~marine_cas_env.metrics.EpisodeMetrics.summary`.
    """
    from marine_cas_env import parallel_env
    from marine_cas_env.scenarios.suites import get_suite

    scenario, env_seed = get_suite(suite).episode_by_id(episode_id)
    env = parallel_env(scenario)
    try:
        observations, infos = env.reset(seed=env_seed)
        policy = load_ppo_policy(str(path), env)
        policy.reset(env_seed)
        while env.agents:
            observations, _, _, _, infos = env.step(policy.act(observations, infos))
        metrics = env.metrics.summary()
    finally:
        env.close()
    return {"suite": suite, "episode_id": episode_id, "env_seed": int(env_seed), "metrics": metrics}


def write_checkpoint_metrics(
    path: str | os.PathLike[str],
    episodes: Sequence[tuple[str, str]],
    out: str | os.PathLike[str] | None = None,
) -> Path:
    """Record the checkpoint's metrics on ``episodes`` (``(suite, episode_id)`` pairs) as JSON.

    Written next to the model (``metrics.json``) unless ``out`` is given; the test suite
    replays these episodes and compares.
    """
    model_zip = resolve_checkpoint(path)
    target = Path(out) if out is not None else model_zip.parent / METRICS_FILE
    import torch

    payload = {
        "checkpoint": model_zip.name,
        "torch": torch.__version__,
        "episodes": [run_checkpoint_episode(model_zip, s, e) for s, e in episodes],
    }
    tmp = target.with_name(f".{target.name}.tmp")
    with open(tmp, "w") as fh:
        json.dump(payload, fh, indent=2, sort_keys=True)
        fh.write("\n")
    os.replace(tmp, target)
    return target
