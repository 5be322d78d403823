"""The safe checkpoint format of a learned policy: JSON plus a tensors-only weights file.

A safe checkpoint directory holds (``docs/checkpoints.md`` describes them for users):

* ``policy.json`` (:data:`POLICY_JSON`): the format name and version, the architecture of the
  deterministic actor (observation and action sizes, hidden layer sizes, activation, output
  squashing and clipping), the names of the other files and the SHA-256 of the weights file.
* ``policy_weights.pt`` (:data:`WEIGHTS_FILE`): a ``dict[str, torch.Tensor]`` written with
  ``torch.save`` and read with ``torch.load(..., weights_only=True)``, whose restricted
  unpickler rebuilds tensors and plain containers only and refuses any other global, so
  loading cannot run code from the file. Keys mirror SB3's ``ActorCriticPolicy`` names:
  ``policy_net.{2i}.weight`` / ``policy_net.{2i}.bias`` (hidden layer ``i``), ``action_net.weight``,
  ``action_net.bias`` and ``log_std`` (kept for users who sample; the deterministic actor does
  not use it).
* ``normalizer.json`` (:data:`~training.ppo_policy.NORMALIZER_JSON`, optional): observation mean,
  variance, clip and epsilon.

The actor (:class:`MlpActor`) is SB3's ``MlpPolicy`` deterministic action path with a flat
``Box`` observation (``FlattenExtractor`` is then the identity)::

    h_0 = x                                    x: normalised observation, float32, shape (n_obs,)
    h_i = act(W_i h_{i-1} + b_i),  i = 1..L    mlp_extractor.policy_net
    mu  = W_a h_L + b_a                        action_net: the mean of the Gaussian = its mode
    a   = clip(mu, low, high)                  what SB3's predict(deterministic=True) returns

with the same torch operations in the same order and batch size 1 as SB3's ``predict``, so the
actions are the same floats. This module never imports stable-baselines3 except in
:func:`actor_spec_from_sb3` / :func:`write_safe_checkpoint`, which convert a model already in
memory.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORMAT_NAME = "marine_cas_env.mlp_actor"
"""The ``format`` field of ``policy.json``."""

FORMAT_VERSION = 1
"""The ``version`` field of ``policy.json`` this code reads and writes."""

POLICY_JSON = "policy.json"
WEIGHTS_FILE = "policy_weights.pt"

ACTIVATIONS: tuple[str, ...] = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu", "sigmoid")
"""Activation names of ``policy.json`` (torch's ``nn.Tanh``, ``nn.ReLU``, ... with default arguments)."""

_ACTIVATION_CLASSES: dict[str, str] = {
    "Tanh": "tanh",
    "ReLU": "relu",
    "ELU": "elu",
    "LeakyReLU": "leaky_relu",
    "GELU": "gelu",
    "SiLU": "silu",
    "Sigmoid": "sigmoid",
}


class CheckpointFormatError(ValueError):
    """A safe checkpoint whose files are malformed, inconsistent or of another format."""


@dataclass(frozen=True)
class ActorSpec:
    """The architecture of a deterministic MLP actor (the ``architecture`` of ``policy.json``).

    Attributes:
        obs_dim: length of the (flat) observation vector.
        action_dim: length of the action vector.
        hidden_sizes: widths of the hidden layers of ``policy_net`` (may be empty).
        activation: one of :data:`ACTIVATIONS`, applied after every hidden layer.
        squash_output: whether the mean goes through ``tanh`` before rescaling; only ``False``
            (SB3 PPO without gSDE) is supported.
        action_low, action_high: the action space bounds the mean is clipped to (float32).
    """

    obs_dim: int
    action_dim: int
    hidden_sizes: tuple[int, ...]
    activation: str
    squash_output: bool
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("obs_dim", "action_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise CheckpointFormatError(f"architecture.{name} must be an integer >= 1, got {value!r}")
        if any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in self.hidden_sizes):
            raise CheckpointFormatError(
                f"architecture.hidden_sizes must be integers >= 1, got {list(self.hidden_sizes)!r}"
            )
        if self.activation not in ACTIVATIONS:
            raise CheckpointFormatError(
                f"architecture.activation {self.activation!r} is not supported; valid: {', '.join(ACTIVATIONS)}"
            )
        if self.squash_output is not False:
            raise CheckpointFormatError(
                "architecture.squash_output must be false (only unsquashed Gaussian actors are supported)"
            )
        for name in ("action_low", "action_high"):
            bounds = getattr(self, name)
            if len(bounds) != self.action_dim or not all(
                isinstance(b, (int, float)) and math.isfinite(b) for b in bounds
            ):
                raise CheckpointFormatError(
                    f"architecture.{name} must be {self.action_dim} finite numbers, got {list(bounds)!r}"
                )
        if any(lo > hi for lo, hi in zip(self.action_low, self.action_high, strict=True)):
            raise CheckpointFormatError(
                f"architecture.action_low {list(self.action_low)} exceeds action_high {list(self.action_high)}"
            )

    def to_json(self) -> dict[str, Any]:
        """The ``architecture`` object of ``policy.json``."""
        return {
            "kind": "mlp_gaussian_actor",
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "hidden_sizes": list(self.hidden_sizes),
            "activation": self.activation,
            "squash_output": self.squash_output,
            "action_low": list(self.action_low),
            "action_high": list(self.action_high),
        }

    @classmethod
    def from_json(cls, raw: Any) -> ActorSpec:
        """Parse and check the ``architecture`` object of ``policy.json``."""
        if not isinstance(raw, Mapping):
            raise CheckpointFormatError(f"architecture must be a JSON object, got {type(raw).__name__}")
        if raw.get("kind") != "mlp_gaussian_actor":
            raise CheckpointFormatError(
                f"architecture.kind must be 'mlp_gaussian_actor', got {raw.get('kind')!r}"
            )
        known = {"kind", "obs_dim", "action_dim", "hidden_sizes", "activation", "squash_output", "action_low", "action_high"}
        missing = sorted(known - set(raw))
        unknown = sorted(set(raw) - known)
        if missing or unknown:
            raise CheckpointFormatError(
                f"architecture: missing fields {missing}, unknown fields {unknown}; expected {sorted(known)}"
            )
        for name in ("hidden_sizes", "action_low", "action_high"):
            if not isinstance(raw[name], list):
                raise CheckpointFormatError(f"architecture.{name} must be a list, got {raw[name]!r}")
        return cls(
            obs_dim=raw["obs_dim"],
            action_dim=raw["action_dim"],
            hidden_sizes=tuple(raw["hidden_sizes"]),
            activation=raw["activation"],
            squash_output=raw["squash_output"],
            action_low=tuple(raw["action_low"]),
            action_high=tuple(raw["action_high"]),
        )

    def tensor_shapes(self) -> dict[str, tuple[int, ...]]:
        """The expected ``{key: shape}`` of ``policy_weights.pt``."""
        shapes: dict[str, tuple[int, ...]] = {}
        width = self.obs_dim
        for i, h in enumerate(self.hidden_sizes):
            shapes[f"policy_net.{2 * i}.weight"] = (h, width)
            shapes[f"policy_net.{2 * i}.bias"] = (h,)
            width = h
        shapes["action_net.weight"] = (self.action_dim, width)
        shapes["action_net.bias"] = (self.action_dim,)
        shapes["log_std"] = (self.action_dim,)
        return shapes


def activation_class(name: str) -> Any:
    """The torch module class of an activation name of :data:`ACTIVATIONS`.

    Raises:
        ValueError: an unknown name (the message lists the valid ones).
    """
    from torch import nn

    classes = {
        "tanh": nn.Tanh,
        "relu": nn.ReLU,
        "elu": nn.ELU,
        "leaky_relu": nn.LeakyReLU,
        "gelu": nn.GELU,
        "silu": nn.SiLU,
        "sigmoid": nn.Sigmoid,
    }
    if name not in classes:
        raise ValueError(f"unknown activation {name!r}; expected one of {list(ACTIVATIONS)}")
    return classes[name]


def _activation(name: str) -> Any:
    return activation_class(name)()


def sb3_ppo_kwargs(ppo: Mapping[str, Any]) -> dict[str, Any]:
    """A config's ``ppo`` section as SB3 ``PPO(...)`` keywords.

    ``policy_kwargs.activation_fn`` may be given in YAML as an activation name of
    :data:`ACTIVATIONS` (``relu``, ``tanh``, ...); it becomes the torch class SB3 expects.
    ``padding_in_loss: false`` becomes ``rollout_buffer_class=ActiveRolloutBuffer``
    (``training/active_buffer.py``); true, SB3's own buffer. The key must be present: pass
    :attr:`TrainConfig.ppo <training.train_config.TrainConfig>`, which has the defaults merged
    (``PPO_DEFAULTS``), so that there is one default only.

    Raises:
        KeyError: ``padding_in_loss`` is missing.
    """
    out = dict(ppo)
    out.pop("learning_rate_final", None)  # ours: the annealing of training/train.py, not an SB3 keyword
    if "padding_in_loss" not in out:
        raise KeyError("ppo.padding_in_loss is missing: pass TrainConfig.ppo, which merges PPO_DEFAULTS")
    if not out.pop("padding_in_loss"):  # ours: train on live craft's decisions only
        from training.active_buffer import ActiveRolloutBuffer

        out["rollout_buffer_class"] = ActiveRolloutBuffer
    kwargs = dict(out.get("policy_kwargs") or {})
    if isinstance(kwargs.get("activation_fn"), str):
        kwargs["activation_fn"] = activation_class(kwargs["activation_fn"])
    out["policy_kwargs"] = kwargs
    return out


def _make_actor_class() -> type:
    """Build :class:`MlpActor` lazily, so importing this module does not import torch."""
    import torch
    from torch import nn

    class MlpActor(nn.Module):
        """SB3 ``MlpPolicy``'s deterministic actor rebuilt from an :class:`ActorSpec` (no SB3 needed).

        ``forward(x)`` maps a float32 batch ``(B, obs_dim)`` to the mean actions ``(B, action_dim)``;
        :meth:`predict` is the per-observation call of SB3's ``predict(obs, deterministic=True)``.
        """

        def __init__(self, spec: ActorSpec) -> None:
            super().__init__()
            self.spec = spec
            layers: list[nn.Module] = []
            width = spec.obs_dim
            for h in spec.hidden_sizes:
                layers += [nn.Linear(width, h), _activation(spec.activation)]
                width = h
            self.policy_net = nn.Sequential(*layers)
            self.action_net = nn.Linear(width, spec.action_dim)
            self.log_std = nn.Parameter(torch.zeros(spec.action_dim), requires_grad=False)
            self._low = np.asarray(spec.action_low, dtype=np.float32)
            self._high = np.asarray(spec.action_high, dtype=np.float32)
            self.eval()
            for p in self.parameters():
                p.requires_grad_(False)

        @property
        def observation_shape(self) -> tuple[int, ...]:
            """Shape of one observation: ``(obs_dim,)``."""
            return (self.spec.obs_dim,)

        def forward(self, x: Any) -> Any:
            """Mean action ``action_net(policy_net(x))`` of a batch ``x`` of shape ``(B, obs_dim)``."""
            return self.action_net(self.policy_net(x))

        def predict(self, observation: Any, deterministic: bool = True) -> tuple[NDArray[np.float32], None]:
            """SB3-style ``(action, None)`` for one observation ``(obs_dim,)``: ``clip(mu, low, high)``.

            Raises:
                ValueError: ``deterministic=False`` (sampling is not part of inference here) or a
                    wrong observation shape.
            """
            if not deterministic:
                raise ValueError("MlpActor.predict supports deterministic=True only")
            obs = np.asarray(observation, dtype=np.float32)
            if obs.shape != (self.spec.obs_dim,):
                raise ValueError(f"observation must have shape ({self.spec.obs_dim},), got {obs.shape}")
            with torch.no_grad():
                mean = self.forward(torch.as_tensor(obs).reshape(1, -1))
            action = mean.numpy().reshape(self.spec.action_dim)
            return np.clip(action, self._low, self._high), None

    MlpActor.__module__ = __name__
    MlpActor.__qualname__ = "MlpActor"
    return MlpActor


_ACTOR_CLASS: type | None = None


def actor_class() -> type:
    """The ``torch.nn.Module`` subclass of the safe actor (built on first use)."""
    global _ACTOR_CLASS
    if _ACTOR_CLASS is None:
        _ACTOR_CLASS = _make_actor_class()
    return _ACTOR_CLASS


def __getattr__(name: str) -> Any:
    """``training.policy_format.MlpActor``: the actor class, built (and torch imported) on first access."""
    if name == "MlpActor":
        return actor_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def build_actor(spec: ActorSpec, tensors: Mapping[str, Any]) -> Any:
    """An :class:`MlpActor` for ``spec`` holding ``tensors`` (checked against :meth:`ActorSpec.tensor_shapes`)."""
    import torch

    expected = spec.tensor_shapes()
    if set(tensors) != set(expected):
        raise CheckpointFormatError(
            f"{WEIGHTS_FILE}: tensors {sorted(tensors)} do not match the architecture, which needs {sorted(expected)}"
        )
    for key, shape in expected.items():
        t = tensors[key]
        if not isinstance(t, torch.Tensor) or t.dtype != torch.float32 or tuple(t.shape) != shape:
            got = (getattr(t, "dtype", type(t).__name__), tuple(getattr(t, "shape", ())))
            raise CheckpointFormatError(f"{WEIGHTS_FILE}: {key} must be a float32 tensor of shape {shape}, got {got}")
        if not bool(torch.isfinite(t).all()):
            raise CheckpointFormatError(f"{WEIGHTS_FILE}: {key} holds non-finite values")
    actor = actor_class()(spec)
    actor.load_state_dict(dict(tensors), strict=True)
    return actor


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def has_safe_checkpoint(directory: Path) -> bool:
    """Whether ``directory`` holds a ``policy.json`` (the safe format)."""
    return (directory / POLICY_JSON).is_file()


def read_policy_json(directory: Path) -> dict[str, Any]:
    """The checked contents of ``directory/policy.json`` (format, version, file names)."""
    path = directory / POLICY_JSON
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointFormatError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(raw, dict):
        raise CheckpointFormatError(f"{path}: must hold a JSON object")
    if raw.get("format") != FORMAT_NAME:
        raise CheckpointFormatError(f"{path}: format must be {FORMAT_NAME!r}, got {raw.get('format')!r}")
    if raw.get("version") != FORMAT_VERSION:
        raise CheckpointFormatError(
            f"{path}: version {raw.get('version')!r} is not supported (this code reads version {FORMAT_VERSION})"
        )
    for key in ("weights", "weights_sha256"):
        if not isinstance(raw.get(key), str):
            raise CheckpointFormatError(f"{path}: {key!r} must be a string")
    for key in ("weights", "normalizer"):
        name = raw.get(key)
        if name is not None and (not isinstance(name, str) or Path(name).name != name or name in ("", ".", "..")):
            raise CheckpointFormatError(f"{path}: {key!r} must be a plain file name in the same folder, got {name!r}")
    return raw


def load_safe_actor(directory: str | os.PathLike[str]) -> tuple[Any, ActorSpec, str | None]:
    """Load the actor of a safe checkpoint; nothing but tensors is unpickled.

    Returns:
        ``(actor, spec, normalizer_file_name or None)``.

    Raises:
        FileNotFoundError: a file named by ``policy.json`` is missing.
        CheckpointFormatError: malformed JSON, a weights file whose hash, keys or shapes do not
            match, or a weights file holding anything but tensors (torch's weights-only
            unpickler refuses it).
    """
    import torch

    folder = Path(directory)
    meta = read_policy_json(folder)
    spec = ActorSpec.from_json(meta.get("architecture"))
    weights = folder / meta["weights"]
    if not weights.is_file():
        raise FileNotFoundError(f"{folder / POLICY_JSON} names weights {meta['weights']!r}, which is missing")
    digest = _sha256(weights)
    if digest != meta["weights_sha256"]:
        raise CheckpointFormatError(
            f"{weights}: SHA-256 {digest} does not match policy.json's weights_sha256 {meta['weights_sha256']}"
        )
    try:
        tensors = torch.load(str(weights), map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises UnpicklingError / RuntimeError for disallowed content
        raise CheckpointFormatError(
            f"{weights}: not a tensors-only file, refused by torch.load(weights_only=True): {err}"
        ) from None
    if not isinstance(tensors, dict) or not all(isinstance(k, str) for k in tensors):
        raise CheckpointFormatError(f"{weights}: must hold a dict of named tensors")
    normalizer = meta.get("normalizer")
    if normalizer is not None and not (folder / normalizer).is_file():
        raise FileNotFoundError(f"{folder / POLICY_JSON} names normalizer {normalizer!r}, which is missing")
    return build_actor(spec, tensors), spec, normalizer


# --------------------------------------------------------------------------- from SB3 (export)


def actor_spec_from_sb3(policy: Any) -> tuple[ActorSpec, dict[str, Any]]:
    """The :class:`ActorSpec` and tensors of an SB3 ``ActorCriticPolicy`` held in memory.

    Supported: a flat ``Box`` observation with the ``FlattenExtractor``, a ``Box`` action with a
    diagonal Gaussian (``use_sde=False``, no output squashing) and ``policy_net`` made of
    ``Linear`` layers each followed by one activation of :data:`ACTIVATIONS`.

    Raises:
        CheckpointFormatError: anything else, naming what differs.
    """
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from torch import nn

    obs_space, act_space = policy.observation_space, policy.action_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1:
        raise CheckpointFormatError(f"only flat Box observations are supported, got {obs_space}")
    if not isinstance(act_space, spaces.Box) or len(act_space.shape) != 1:
        raise CheckpointFormatError(f"only flat Box actions are supported, got {act_space}")
    extractors = [policy.features_extractor, getattr(policy, "pi_features_extractor", policy.features_extractor)]
    if not all(type(e) is FlattenExtractor for e in extractors):
        raise CheckpointFormatError(
            f"only SB3's FlattenExtractor is supported, got {type(policy.pi_features_extractor).__name__}"
        )
    if not isinstance(policy.action_dist, DiagGaussianDistribution) or getattr(policy, "squash_output", False):
        raise CheckpointFormatError(
            f"only an unsquashed diagonal Gaussian actor is supported, got {type(policy.action_dist).__name__}"
        )
    hidden: list[int] = []
    activation: str | None = None
    modules = list(policy.mlp_extractor.policy_net)
    if len(modules) % 2:
        raise CheckpointFormatError(f"policy_net must alternate Linear and activation layers, got {modules}")
    width = int(obs_space.shape[0])
    for lin, act in zip(modules[::2], modules[1::2], strict=True):
        name = _ACTIVATION_CLASSES.get(type(act).__name__)
        if type(lin) is not nn.Linear or lin.in_features != width or name is None:
            raise CheckpointFormatError(f"policy_net must alternate Linear and activation layers, got {modules}")
        if type(act) is nn.LeakyReLU and act.negative_slope != 0.01:
            raise CheckpointFormatError(f"LeakyReLU with negative_slope {act.negative_slope} is not supported")
        if activation not in (None, name):
            raise CheckpointFormatError(f"policy_net mixes activations {activation} and {name}")
        activation = name
        hidden.append(int(lin.out_features))
        width = int(lin.out_features)
    if type(policy.action_net) is not nn.Linear or policy.action_net.in_features != width:
        raise CheckpointFormatError(f"action_net must be a Linear layer from {width} features")
    spec = ActorSpec(
        obs_dim=int(obs_space.shape[0]),
        action_dim=int(act_space.shape[0]),
        hidden_sizes=tuple(hidden),
        activation=activation or "tanh",
        squash_output=False,
        action_low=tuple(float(x) for x in np.asarray(act_space.low, dtype=np.float32)),
        action_high=tuple(float(x) for x in np.asarray(act_space.high, dtype=np.float32)),
    )
    tensors: dict[str, Any] = {
        f"policy_net.{k}": v.detach().cpu().clone().contiguous()
        for k, v in policy.mlp_extractor.policy_net.state_dict().items()
    }
    tensors.update(
        {f"action_net.{k}": v.detach().cpu().clone().contiguous() for k, v in policy.action_net.state_dict().items()}
    )
    tensors["log_std"] = policy.log_std.detach().cpu().clone().contiguous()
    return spec, tensors


def write_safe_checkpoint(
    policy: Any,
    directory: str | os.PathLike[str],
    normalizer_file: str | None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``policy.json`` and ``policy_weights.pt`` of an SB3 policy into ``directory``.

    Args:
        policy: an SB3 ``ActorCriticPolicy`` (``model.policy``).
        directory: the checkpoint folder (exists).
        normalizer_file: name of the normaliser JSON in the same folder, or None if the policy
            reads raw observations.
        extra: more JSON fields recorded under ``"provenance"`` (e.g. the SB3 version).

    Returns:
        The path of ``policy.json``. Both files are written through temporary files and
        ``os.replace``, weights first, so a reader never sees a JSON naming missing weights.
    """
    spec, tensors = actor_spec_from_sb3(policy)
    return write_actor_tensors(spec, tensors, directory, normalizer_file, extra)


def write_actor_tensors(
    spec: ActorSpec,
    tensors: Mapping[str, Any],
    directory: str | os.PathLike[str],
    normalizer_file: str | None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``policy.json`` and ``policy_weights.pt`` for an actor given as spec and tensors.

    The tensors are checked as a reader checks them (:func:`build_actor`) before anything is
    written; the rest is :func:`write_safe_checkpoint`'s.
    """
    import torch

    build_actor(spec, tensors)  # the same checks a reader makes
    tensors = dict(tensors)
    folder = Path(directory)
    weights = folder / WEIGHTS_FILE
    tmp = folder / f".{WEIGHTS_FILE}.tmp"
    torch.save(tensors, str(tmp))
    os.replace(tmp, weights)
    payload = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "architecture": spec.to_json(),
        "weights": WEIGHTS_FILE,
        "weights_sha256": _sha256(weights),
        "normalizer": normalizer_file,
        "provenance": dict(extra or {}),
    }
    out = folder / POLICY_JSON
    tmp_json = folder / f".{POLICY_JSON}.tmp"
    tmp_json.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    os.replace(tmp_json, out)
    return out


def max_action_difference(actor: Any, sb3_model: Any, observations: Sequence[NDArray[np.float32]]) -> float:
    """Largest ``|actor.predict(x) - sb3_model.predict(x, deterministic=True)|`` over ``observations``."""
    worst = 0.0
    for x in observations:
        a, _ = actor.predict(x, deterministic=True)
        b, _ = sb3_model.predict(x, deterministic=True)
        worst = max(worst, float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)))))
    return worst
