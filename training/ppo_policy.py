"""A trained PPO checkpoint as a team :class:`~baselines.base.Policy` (``ppo:PATH`` specs).

``load_ppo_policy(path, env)`` loads a learned actor and builds one controller per craft; each
controller normalises *its own* observation with the saved observation statistics and calls the
shared actor's ``predict(obs, deterministic=True)`` on it alone, so the learned policy is
decentralised exactly like the scripted ones.

``path`` is a checkpoint directory, a file in one (``policy.json`` or ``model.zip``), or the
name of a shipped checkpoint (:func:`shipped_checkpoints`). Two formats (``docs/checkpoints.md``):

* **safe** (``policy.json`` + ``policy_weights.pt`` + ``normalizer.json``,
  :mod:`training.policy_format`): loaded whenever ``policy.json`` is present, with JSON and
  ``torch.load(weights_only=True)`` only, into a small torch module; stable-baselines3 is not
  imported.
* **SB3** ``model.zip`` (+ ``vecnormalize.pkl``): SB3 unpickles parts of it, so it is loaded
  only with the explicit opt-in of :mod:`training.trust` (``trust_checkpoint=True``,
  ``--trust-checkpoint``, or ``MARINE_CAS_TRUST_CHECKPOINT=1``); otherwise
  :class:`UntrustedCheckpointError` says how to opt in or convert (:func:`export_safe`,
  ``python -m training.ppo_policy export-safe DIR``).

Observations are normalised as during training:
``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)``.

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
from training.action_prior import ACTION_PRIOR_JSON, ActionPrior
from training.obs_features import FEATURES_JSON, ObservationFeatures, ObservationPipeline
from training.policy_format import POLICY_JSON, WEIGHTS_FILE, has_safe_checkpoint
from training.trust import TRUST_ENV_VAR, trust_requested

MODEL_FILE = "model.zip"
NORMALIZER_FILE = "vecnormalize.pkl"

_CACHE: dict[tuple[Any, ...], tuple[Any, ObservationNormalizer | None]] = {}


POLICY_SIDE_FILES: tuple[str, ...] = (FEATURES_JSON, ACTION_PRIOR_JSON)
"""Optional files beside a checkpoint's weights that change what ``ppo:PATH`` does with them (the
observation features it appends, the action prior it corrects); they travel with the weights."""


class UntrustedCheckpointError(ValueError):
    """A checkpoint that can only be loaded by unpickling it, asked for without the opt-in."""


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

    def __init__(self, model: Any, normalizer: Any, action_prior: ActionPrior | None = None) -> None:
        """``normalizer``: a callable from the env's observation to the model's input (an
        :class:`ObservationNormalizer`, an :class:`~training.obs_features.ObservationPipeline`), or None.
        ``action_prior``: the model's action is a residual on it (:mod:`training.action_prior`)."""
        self.model = model
        self.normalizer = normalizer
        self.action_prior = action_prior

    def reset(self, seed: int | None) -> None:
        """Nothing to reset: the MLP policy is stateless and acts deterministically."""

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Deterministic action in [-1, 1]^2 from this craft's observation."""
        x = observation if self.normalizer is None else self.normalizer(observation)
        action, _ = self.model.predict(x, deterministic=True)
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(2), -1.0, 1.0)
        if self.action_prior is not None:
            return self.action_prior.apply(np.asarray(observation).reshape(1, -1), action)[0]
        return action


def shipped_checkpoints() -> dict[str, Path]:
    """The trained policies shipped as package data, ``{name: directory}`` (``ppo:NAME`` specs).

    Found through :mod:`importlib.resources`, so they work from an installed wheel as from the
    repository, whatever the current directory.
    """
    root = resources.files("training") / "checkpoints"
    out: dict[str, Path] = {}
    if root.is_dir():
        for entry in sorted(root.iterdir(), key=lambda e: e.name):
            if entry.is_dir() and ((entry / POLICY_JSON).is_file() or (entry / MODEL_FILE).is_file()):
                out[entry.name] = Path(str(entry))
    return out


def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """The checkpoint file named by ``path``.

    ``path`` may be a file (``policy.json`` or a model zip), a directory (its ``policy.json``
    if present, else its ``model.zip``), or a name of :func:`shipped_checkpoints` (``ppo_small``)
    that is not also an existing path. The checkpoint's folder is the returned path's parent.

    Raises:
        FileNotFoundError: no such checkpoint (the message lists the shipped names).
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
        p = p / POLICY_JSON if (p / POLICY_JSON).is_file() else p / MODEL_FILE
    if not p.is_file():
        names = ", ".join(sorted(shipped_checkpoints())) or "none"
        raise FileNotFoundError(
            f"no PPO checkpoint at {str(path)!r} (expected a directory with {POLICY_JSON} or {MODEL_FILE}, "
            f"one of those files, or a shipped policy name: {names})"
        )
    return p


NORMALIZER_JSON = "normalizer.json"
"""Observation statistics as JSON, next to the model: what inference reads."""


def load_normalizer(model_zip: Path, allow_pickle: bool = False) -> ObservationNormalizer | None:
    """The observation normaliser saved next to ``model_zip`` (None if there is none).

    Reads ``normalizer.json``. SB3's ``vecnormalize.pkl`` is a pickle, and unpickling runs
    arbitrary code from the file, so it is read only with ``allow_pickle=True`` (a trusted
    checkpoint; :func:`export_normalizer_json` converts it once).
    """
    js = model_zip.parent / NORMALIZER_JSON
    if js.is_file():
        return ObservationNormalizer.from_json(js)
    stats = model_zip.parent / NORMALIZER_FILE
    if not stats.is_file():
        return None
    if not allow_pickle:
        raise UntrustedCheckpointError(
            f"{model_zip.parent}: only a pickled {NORMALIZER_FILE} is present; refusing to unpickle it. "
            f"If you trust it, pass --trust-checkpoint (or set {TRUST_ENV_VAR}=1), or convert it once with "
            f"training.ppo_policy.export_normalizer_json('{model_zip.parent}')"
        )
    with open(stats, "rb") as fh:
        vec_normalize = pickle.load(fh)
    return ObservationNormalizer.from_vecnormalize(vec_normalize)


def export_normalizer_json(checkpoint_dir: str | os.PathLike[str]) -> Path | None:
    """Convert a trusted checkpoint's ``vecnormalize.pkl`` to ``normalizer.json`` (returns its path)."""
    folder = resolve_checkpoint(checkpoint_dir).parent
    norm = load_normalizer(folder / MODEL_FILE, allow_pickle=True)
    if norm is None:
        return None
    out = folder / NORMALIZER_JSON
    norm.to_json(out)
    return out


def _mtime(path: Path) -> float:
    return path.stat().st_mtime if path.is_file() else 0.0


def load_safe_model(folder: Path) -> tuple[Any, ObservationNormalizer | None]:
    """The actor and normaliser of the safe checkpoint in ``folder`` (no SB3, no unpickling).

    Raises:
        training.policy_format.CheckpointFormatError: malformed or inconsistent files.
        FileNotFoundError: a file named by ``policy.json`` is missing.
    """
    from training.policy_format import CheckpointFormatError, load_safe_actor

    actor, spec, normalizer_file = load_safe_actor(folder)
    normalizer = None
    if normalizer_file is not None:
        normalizer = ObservationNormalizer.from_json(folder / normalizer_file)
        if normalizer.mean.shape != (spec.obs_dim,):
            raise CheckpointFormatError(
                f"{folder / normalizer_file}: {normalizer.mean.shape[0]} statistics for {spec.obs_dim} observations"
            )
    return actor, normalizer


def load_model(
    path: str | os.PathLike[str], trust_checkpoint: bool | None = None
) -> tuple[Any, ObservationNormalizer | None]:
    """The actor and observation normaliser of a checkpoint (cached per file version).

    The safe format is loaded whenever the checkpoint's folder holds ``policy.json`` (even if
    ``path`` names its ``model.zip``): the result is an :class:`~training.policy_format.MlpActor`
    and stable-baselines3 is not imported. A folder with only ``model.zip`` is loaded with SB3's
    ``PPO.load`` (which unpickles) only if trusted.

    Args:
        path: see :func:`resolve_checkpoint`.
        trust_checkpoint: opt in to unpickling ``model.zip`` / ``vecnormalize.pkl``; None reads
            ``MARINE_CAS_TRUST_CHECKPOINT`` (:mod:`training.trust`).

    Raises:
        FileNotFoundError: no checkpoint at ``path``.
        UntrustedCheckpointError: only an SB3 zip is there and it is not trusted.
    """
    file = resolve_checkpoint(path)
    folder = file.parent
    if has_safe_checkpoint(folder):
        key: tuple[Any, ...] = (
            "safe",
            str(folder.resolve()),
            _mtime(folder / POLICY_JSON),
            _mtime(folder / WEIGHTS_FILE),
            _mtime(folder / NORMALIZER_JSON),
        )
        loader: Any = lambda: load_safe_model(folder)  # noqa: E731
    else:
        if not trust_requested(trust_checkpoint):
            raise UntrustedCheckpointError(
                f"{folder} holds only an SB3 {file.name}, which SB3 loads by unpickling parts of it: a crafted "
                f"file runs arbitrary code. Load it only if you trust where it came from: pass --trust-checkpoint "
                f"(marine-cas run / evaluate), trust_checkpoint=True, or set {TRUST_ENV_VAR}=1; or convert it once "
                f"to the safe format with: python -m training.ppo_policy export-safe {folder}"
            )
        key = ("sb3", str(file.resolve()), _mtime(file), _mtime(folder / NORMALIZER_FILE), _mtime(folder / NORMALIZER_JSON))

        def loader() -> tuple[Any, ObservationNormalizer | None]:
            from stable_baselines3 import PPO

            return PPO.load(str(file), device="cpu"), load_normalizer(file, allow_pickle=True)

    cached = _CACHE.get(key)
    if cached is None:
        cached = loader()
        _CACHE.clear()
        _CACHE[key] = cached
    return cached


def _observation_shape(model: Any) -> tuple[int, ...]:
    shape = getattr(model, "observation_shape", None)
    if shape is None:
        shape = model.observation_space.shape
    return tuple(shape)


def policy_from_model(
    model: Any,
    normalizer: ObservationNormalizer | None,
    name: str,
    env: Any,
    features: ObservationFeatures | None = None,
    action_prior: ActionPrior | None = None,
) -> Policy:
    """A team :class:`Policy` of :class:`PPOController` s sharing ``model`` (SB3 model or safe actor).

    ``features`` (from the checkpoint's ``features.json``) are appended to each craft's
    observation before it is normalised (:class:`~training.obs_features.ObservationPipeline`).
    ``action_prior`` (from ``action_prior.json``): the model's action is a residual on it.
    """
    features = features or ObservationFeatures()
    preprocess: Any = normalizer
    if env is not None and getattr(env, "possible_agents", None):
        expected = (env.observation_space(env.possible_agents[0]).shape[0] + features.size,)
        if _observation_shape(model) != tuple(expected):
            raise ValueError(
                f"PPO policy {name!r} expects observations of shape {_observation_shape(model)}, "
                f"but the env's are {expected} with the checkpoint's observation features "
                "(different n_obstacle_slots / n_teammate_slots / n_sectors, or features.json?)"
            )
        if features:
            preprocess = ObservationPipeline(features, env.observation_layout, normalizer)
    elif features:
        raise ValueError(f"PPO policy {name!r} reads observation features: it needs the env to know its layout")
    return Policy(lambda agent, info: PPOController(model, preprocess, action_prior), name=name, env=env)


def load_ppo_policy(path: str, env: Any, trust_checkpoint: bool | None = None) -> Policy:
    """The ``ppo:PATH`` policy: a trained checkpoint acting for every craft of ``env``.

    Args:
        path: a checkpoint directory, a file in one, or a shipped name (:func:`resolve_checkpoint`).
        env: the parallel env acted on.
        trust_checkpoint: allow unpickling an SB3 ``model.zip`` when no safe format is present;
            None reads ``MARINE_CAS_TRUST_CHECKPOINT`` (:mod:`training.trust`).

    Raises:
        FileNotFoundError: no checkpoint at ``path``.
        UntrustedCheckpointError: only an SB3 zip, not trusted.
        ValueError: the checkpoint's observation shape does not match the env's.
    """
    model, normalizer = load_model(path, trust_checkpoint)
    folder = resolve_checkpoint(path).parent
    features = ObservationFeatures.read(folder)
    return policy_from_model(
        model, normalizer, f"ppo:{path}", env, features=features, action_prior=ActionPrior.read(folder)
    )


def export_safe(
    checkpoint: str | os.PathLike[str], n_check: int = 2000, seed: int = 0
) -> Path:
    """Convert a **trusted** SB3 checkpoint to the safe format, in the same folder.

    Loads ``model.zip`` with SB3 (unpickling: calling this is the opt-in), turns a
    ``vecnormalize.pkl`` without ``normalizer.json`` into JSON, writes ``policy.json`` and
    ``policy_weights.pt``, then checks the safe actor against SB3's ``predict(deterministic=True)``
    on ``n_check`` observations drawn from ``numpy.random.default_rng(seed)`` (standard normal,
    times 3, clipped like normalised observations).

    Returns:
        The path of ``policy.json``.

    Raises:
        FileNotFoundError: no ``model.zip`` at ``checkpoint``.
        RuntimeError: the safe actor's actions differ from SB3's by 1e-6 or more (the written
            safe files are removed).
    """
    from stable_baselines3 import PPO

    from training.policy_format import load_safe_actor, max_action_difference, write_safe_checkpoint

    p = Path(checkpoint)
    if p.is_file():
        file = p if p.suffix == ".zip" else p.parent / MODEL_FILE
    elif p.is_dir():
        file = p / MODEL_FILE
    else:  # a shipped name
        file = resolve_checkpoint(p).parent / MODEL_FILE
    if not file.is_file():
        raise FileNotFoundError(f"no SB3 {MODEL_FILE} at {str(checkpoint)!r} to convert")
    folder = file.parent
    model = PPO.load(str(file), device="cpu")
    normalizer = load_normalizer(file, allow_pickle=True)
    if normalizer is not None and not (folder / NORMALIZER_JSON).is_file():
        normalizer.to_json(folder / NORMALIZER_JSON)
    import stable_baselines3
    import torch

    out = write_safe_checkpoint(
        model.policy,
        folder,
        NORMALIZER_JSON if normalizer is not None else None,
        extra={"source": file.name, "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__},
    )
    actor, spec, _ = load_safe_actor(folder)
    rng = np.random.default_rng(seed)
    clip = normalizer.clip if normalizer is not None else 10.0
    xs = np.clip(3.0 * rng.standard_normal((n_check, spec.obs_dim)), -clip, clip).astype(np.float32)
    diff = max_action_difference(actor, model, list(xs))
    if not diff < 1e-6:
        (folder / POLICY_JSON).unlink()
        (folder / WEIGHTS_FILE).unlink()
        raise RuntimeError(f"safe actor differs from SB3's predict by {diff:g} on {folder}; nothing written")
    return out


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


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m training.ppo_policy export-safe DIR...``: convert trusted SB3 checkpoints."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m training.ppo_policy", description="learned-policy checkpoints")
    sub = parser.add_subparsers(dest="command", required=True)
    exp = sub.add_parser(
        "export-safe",
        help="write policy.json + policy_weights.pt (+ normalizer.json) beside a TRUSTED SB3 model.zip",
    )
    exp.add_argument("checkpoints", nargs="+", help="checkpoint directories (or model.zip files) you trust")
    args = parser.parse_args(argv)
    for checkpoint in args.checkpoints:
        try:
            out = export_safe(checkpoint)
        except (FileNotFoundError, ValueError, RuntimeError) as err:
            print(f"{parser.prog}: error: {err}", file=sys.stderr)
            return 2
        print(f"wrote {out} and {out.parent / WEIGHTS_FILE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
