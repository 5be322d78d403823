"""Start a PPO run from the weights of an earlier checkpoint (``init_from`` in a training config).

A config may name a checkpoint to start from instead of random weights::

    init_from:
      checkpoint: ppo_small        # a shipped name (training/checkpoints/NAME) or a folder
      log_std: -1.0                # optional: reset the Gaussian's log std (more exploration)
      reset_action_rows: [0]       # optional: zero these rows of action_net (0 = surge, 1 = yaw)
      obs_count: 100000            # optional: weight of the loaded observation statistics

What is loaded, and how (nothing is unpickled; ``docs/checkpoints.md``):

* the policy's tensors (actor, critic, ``log_std``) from the ``policy.pth`` member of the
  checkpoint's SB3 ``model.zip``, read with ``torch.load(..., weights_only=True)``, whose
  restricted unpickler rebuilds tensors only. The zip's ``data`` member (SB3's cloudpickled
  objects) is never read. The architecture of the new run (``ppo.policy_kwargs``) must match:
  a mismatch raises with the names and shapes that differ.
* the observation normaliser from ``normalizer.json`` (mean and variance), given the running
  count ``obs_count`` (default 1e5 observations) so that new observations move it gradually.
  The reward normaliser starts fresh: the run's reward may differ from the checkpoint's.

``reset_action_rows`` zeroes the chosen output rows of the actor (weights and bias of
``action_net``), so those action means start at 0 for every state while the hidden layers keep
what they learnt. Use it when the checkpoint saturates an action: a mean far beyond the action
bound gives clipped, identical actions for every sample, hence no learning signal. (ppo_small's
surge mean lies beyond +1, full speed; 0 is half the speed limit, near the mission speed.)

The optimiser state is not loaded (Adam starts fresh with the run's learning rate). A resumed
run (``--resume``) ignores ``init_from``: it continues from its own newest checkpoint.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

POLICY_MEMBER = "policy.pth"
"""The member of an SB3 ``model.zip`` that holds the policy's ``state_dict`` (tensors only)."""


@dataclass(frozen=True)
class WarmStart:
    """The ``init_from`` section of a training config.

    Attributes:
        checkpoint: a shipped checkpoint name or a checkpoint folder (holding ``model.zip``).
        log_std: if set, every entry of the policy's ``log_std`` is reset to this value.
        reset_action_rows: rows of ``action_net`` (action components) set to zero.
        obs_count: running count given to the loaded observation statistics (> 0).
    """

    checkpoint: str
    log_std: float | None = None
    obs_count: float = 1.0e5
    reset_action_rows: tuple[int, ...] = ()

    @classmethod
    def from_raw(cls, raw: Any) -> WarmStart:
        """Parse the YAML value (a mapping, or just the checkpoint as a string).

        Raises:
            ValueError: unknown keys or bad values.
        """
        if isinstance(raw, str):
            raw = {"checkpoint": raw}
        if not isinstance(raw, Mapping):
            raise ValueError(f"init_from must be a checkpoint name/folder or a mapping, got {raw!r}")
        bad = sorted(set(raw) - {"checkpoint", "log_std", "obs_count", "reset_action_rows"})
        if bad or "checkpoint" not in raw:
            raise ValueError(
                f"init_from {dict(raw)!r}: needs 'checkpoint', may have 'log_std', 'obs_count', "
                f"'reset_action_rows'; unknown {bad}"
            )
        rows = raw.get("reset_action_rows") or []
        if not (
            isinstance(rows, (list, tuple))
            and all(isinstance(r, int) and not isinstance(r, bool) and r >= 0 for r in rows)
        ):
            raise ValueError(f"init_from.reset_action_rows must be a list of action indices >= 0, got {rows!r}")
        log_std = raw.get("log_std")
        if log_std is not None and not (isinstance(log_std, (int, float)) and -10.0 <= float(log_std) <= 2.0):
            raise ValueError(f"init_from.log_std must be a number in [-10, 2], got {log_std!r}")
        count = raw.get("obs_count", 1.0e5)
        if not (isinstance(count, (int, float)) and not isinstance(count, bool) and count > 0):
            raise ValueError(f"init_from.obs_count must be a number > 0, got {count!r}")
        return cls(
            checkpoint=str(raw["checkpoint"]),
            log_std=None if log_std is None else float(log_std),
            obs_count=float(count),
            reset_action_rows=tuple(sorted(set(rows))),
        )

    def folder(self) -> Path:
        """The checkpoint folder (a shipped name is resolved through the package data).

        Raises:
            FileNotFoundError: no such checkpoint, or one without ``model.zip``.
        """
        from training.ppo_policy import MODEL_FILE, shipped_checkpoints

        p = Path(self.checkpoint)
        if not p.exists():
            shipped = shipped_checkpoints()
            if self.checkpoint not in shipped:
                raise FileNotFoundError(
                    f"init_from.checkpoint {self.checkpoint!r}: no such folder and not a shipped "
                    f"checkpoint (shipped: {sorted(shipped)})"
                )
            p = shipped[self.checkpoint]
        if p.is_file():
            p = p.parent
        if not (p / MODEL_FILE).is_file():
            raise FileNotFoundError(f"init_from.checkpoint {str(p)!r} holds no {MODEL_FILE}")
        return p


def read_policy_tensors(model_zip: Path) -> dict[str, Any]:
    """The policy ``state_dict`` of an SB3 ``model.zip``, read with ``weights_only=True``.

    Raises:
        ValueError: the zip has no ``policy.pth`` member.
    """
    import torch

    with zipfile.ZipFile(model_zip) as z:
        if POLICY_MEMBER not in z.namelist():
            raise ValueError(f"{model_zip} has no {POLICY_MEMBER} member (not an SB3 model.zip?)")
        data = z.read(POLICY_MEMBER)
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)


def apply_warm_start(warm: WarmStart, model: Any, venv: Any) -> dict[str, Any]:
    """Load ``warm``'s weights into ``model.policy`` and its normaliser into ``venv``.

    Returns a record of what was loaded (written to the run's ``state.json`` / summary).

    Raises:
        ValueError: the checkpoint's tensors do not fit the run's architecture.
    """
    import torch

    from training.ppo_policy import MODEL_FILE, NORMALIZER_JSON, ObservationNormalizer
    from training.vec_env import MaskedVecNormalize

    folder = warm.folder()
    tensors = read_policy_tensors(folder / MODEL_FILE)
    own = model.policy.state_dict()
    missing = sorted(set(own) - set(tensors))
    extra = sorted(set(tensors) - set(own))
    shapes = sorted(
        f"{k}: checkpoint {tuple(tensors[k].shape)} vs run {tuple(own[k].shape)}"
        for k in set(own) & set(tensors)
        if tuple(tensors[k].shape) != tuple(own[k].shape)
    )
    if missing or extra or shapes:
        raise ValueError(
            f"init_from {str(folder)!r} does not fit this run's policy (ppo.policy_kwargs must match): "
            f"missing {missing}, unexpected {extra}, shapes {shapes}"
        )
    model.policy.load_state_dict(tensors, strict=True)
    n_actions = int(model.policy.action_net.weight.shape[0])
    if any(r >= n_actions for r in warm.reset_action_rows):
        raise ValueError(
            f"init_from.reset_action_rows {list(warm.reset_action_rows)}: the action has {n_actions} components"
        )
    with torch.no_grad():
        for r in warm.reset_action_rows:
            model.policy.action_net.weight[r].zero_()
            model.policy.action_net.bias[r].zero_()
    if warm.log_std is not None:
        with torch.no_grad():
            model.policy.log_std.fill_(warm.log_std)
    record: dict[str, Any] = {
        "checkpoint": str(folder),
        "log_std": warm.log_std,
        "reset_action_rows": list(warm.reset_action_rows),
        "normalizer": None,
    }
    norm_file = folder / NORMALIZER_JSON
    if isinstance(venv, MaskedVecNormalize) and venv.norm_obs and norm_file.is_file():
        normalizer = ObservationNormalizer.from_json(norm_file)
        if normalizer.mean.shape != venv.obs_rms.mean.shape:
            raise ValueError(
                f"init_from normaliser has {normalizer.mean.shape[0]} entries, the run's observation "
                f"{venv.obs_rms.mean.shape[0]}"
            )
        venv.obs_rms.mean = np.array(normalizer.mean, dtype=np.float64)
        venv.obs_rms.var = np.array(normalizer.var, dtype=np.float64)
        venv.obs_rms.count = warm.obs_count
        record["normalizer"] = {"file": str(norm_file), "obs_count": warm.obs_count}
    return record
