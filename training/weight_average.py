"""An exponential moving average of the actor's weights over a PPO run (``weight_average:``).

Late in a PPO run the actor still moves a lot from one update to the next: on the same 96
development episodes, four checkpoints of one run 250,000 agent-steps apart collided in 13.5 to
27.1 % of them (``docs/training.md`` §4.2). Choosing one checkpoint then picks the luckiest. An
average of the weights over the last updates (Polyak averaging) is a policy that does not
depend on where in that wandering the run stopped. It does not change training at all: PPO
keeps updating its own weights, and the average is only read and written.

After every PPO update, at the start of the next rollout, with ``s`` the run's agent-steps::

    d      = 0.5 ** ((s - s_prev) / h)          h: half_life_agent_steps
    w_bar <- d * w_bar + (1 - d) * w             every actor tensor (policy_net, action_net, log_std)

so a weight learnt ``h`` agent-steps ago counts half as much as one learnt now, whatever the
number of envs or the rollout length. ``w_bar`` starts at the weights the PPO stage starts
from. The tensors stay float32, as the safe format stores them, so a resumed run carries on
with exactly the average it saved (``ema/`` in every checkpoint, read back with
``torch.load(weights_only=True)``).

Every checkpoint folder of a run with ``weight_average:`` gets an ``ema/`` subfolder that is a
complete safe checkpoint (``policy.json``, ``policy_weights.pt``, the same ``normalizer.json`` and
``features.json``) plus ``weight_average.json``; ``ppo:RUN/checkpoints/step_N/ema`` evaluates it.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

EMA_DIR = "ema"
"""The subfolder of a checkpoint that holds the averaged actor."""

EMA_JSON = "weight_average.json"
"""The averaged actor's record: half-life, agent-steps of its last update, number of updates."""


@dataclass(frozen=True)
class WeightAverageConfig:
    """The ``weight_average:`` section of a training config.

    Attributes:
        half_life_agent_steps: agent-steps after which an update's weights count half (> 0).
    """

    half_life_agent_steps: int

    @classmethod
    def from_raw(cls, raw: Any) -> WeightAverageConfig:
        """Parse ``{half_life_agent_steps: N}``.

        Raises:
            ValueError: not a mapping, an unknown or missing key, or a half-life that is not an
                integer >= 1.
        """
        if not isinstance(raw, Mapping):
            raise ValueError(f"weight_average must be a mapping like {{half_life_agent_steps: 250000}}, got {raw!r}")
        bad = sorted(set(raw) - {"half_life_agent_steps"})
        if bad or "half_life_agent_steps" not in raw:
            raise ValueError(
                f"weight_average needs exactly 'half_life_agent_steps'; unknown key(s) {bad}"
            )
        h = raw["half_life_agent_steps"]
        if isinstance(h, bool) or not isinstance(h, int) or h < 1:
            raise ValueError(f"weight_average.half_life_agent_steps must be an integer >= 1, got {h!r}")
        return cls(half_life_agent_steps=h)

    def to_json(self) -> dict[str, Any]:
        """The section as written in the config."""
        return {"half_life_agent_steps": self.half_life_agent_steps}


def _live_actor_tensors(policy: Any) -> dict[str, Any]:
    """The actor's parameters of an SB3 ``ActorCriticPolicy``, under the safe format's names.

    The tensors share storage with the policy's parameters (``state_dict`` without copies).
    """
    tensors = {f"policy_net.{k}": v for k, v in policy.mlp_extractor.policy_net.state_dict().items()}
    tensors.update({f"action_net.{k}": v for k, v in policy.action_net.state_dict().items()})
    tensors["log_std"] = policy.log_std.detach()
    return tensors


def _read_average(folder: Path) -> tuple[Any, dict[str, Any]]:
    """The averaged actor saved in ``folder`` (an ``ema/``, read without unpickling) and copies of
    its tensors under the safe format's names. Loading builds layers, which draws from torch's
    global generator; it runs inside ``fork_rng`` so that a training run's draws do not see it."""
    import torch

    from training.policy_format import load_safe_actor

    with torch.random.fork_rng(devices=[]):
        actor, _, _ = load_safe_actor(folder)
    return actor, {k: v.detach().clone() for k, v in actor.state_dict().items()}


def _same_layout(tensors: dict[str, Any], reference: dict[str, Any]) -> bool:
    """Whether two actors' tensors have the same names and shapes."""
    return set(tensors) == set(reference) and all(tensors[k].shape == reference[k].shape for k in reference)


class ActorWeightAverage:
    """The running average ``w_bar`` of one policy's actor (see the module docstring)."""

    def __init__(self, config: WeightAverageConfig, policy: Any, agent_steps: int) -> None:
        """Start the average at ``policy``'s current actor weights, at ``agent_steps``."""
        self.config = config
        self.tensors = {k: v.detach().clone() for k, v in _live_actor_tensors(policy).items()}
        self.last_agent_steps = int(agent_steps)
        self.updates = 0

    def update(self, policy: Any, agent_steps: int) -> float:
        """Fold the policy's current actor into the average; returns the weight ``d`` kept.

        Nothing happens (and 1.0 is returned) when no agent-step passed since the last update.
        """
        import torch

        gap = int(agent_steps) - self.last_agent_steps
        if gap <= 0:
            return 1.0
        keep = 0.5 ** (gap / self.config.half_life_agent_steps)
        with torch.no_grad():
            for name, live in _live_actor_tensors(policy).items():
                self.tensors[name].mul_(keep).add_(live.detach(), alpha=1.0 - keep)
        self.last_agent_steps = int(agent_steps)
        self.updates += 1
        return keep

    def record(self) -> dict[str, Any]:
        """What ``weight_average.json`` holds."""
        return {
            **self.config.to_json(),
            "last_update_agent_steps": self.last_agent_steps,
            "updates": self.updates,
        }

    def write(self, policy: Any, checkpoint: Path, normalizer_file: str | None) -> Path:
        """Write the averaged actor as ``checkpoint/ema/``, a complete safe checkpoint.

        ``policy`` gives the architecture; ``normalizer_file``, ``features.json`` and ``action_prior.json`` are copied
        from ``checkpoint``, which must already hold them (the caller writes the checkpoint's own
        files first, into a folder that is renamed into place afterwards).
        """
        import torch

        from training.policy_format import actor_spec_from_sb3, write_actor_tensors
        from training.ppo_policy import POLICY_SIDE_FILES

        spec, _ = actor_spec_from_sb3(policy)
        folder = checkpoint / EMA_DIR
        folder.mkdir(exist_ok=True)
        for name in (normalizer_file, *POLICY_SIDE_FILES):
            if name is not None and (checkpoint / name).is_file():
                shutil.copyfile(checkpoint / name, folder / name)
        # Building the actor to check it initialises layers from torch's global generator; the
        # run's own draws must not see that, or training would differ from a run without it.
        with torch.random.fork_rng(devices=[]):
            write_actor_tensors(
                spec,
                {k: v.detach().cpu().clone().contiguous() for k, v in self.tensors.items()},
                folder,
                normalizer_file,
                extra={"source": "exponential moving average of the actor's weights", **self.record()},
            )
        tmp = folder / f".{EMA_JSON}.tmp"
        tmp.write_text(json.dumps(self.record(), indent=2, sort_keys=True) + "\n")
        os.replace(tmp, folder / EMA_JSON)
        return folder

    @classmethod
    def resume(cls, config: WeightAverageConfig, policy: Any, checkpoint: Path, agent_steps: int) -> ActorWeightAverage:
        """The average saved in ``checkpoint/ema/`` (loaded without unpickling), or a fresh one.

        A checkpoint without ``ema/`` (a run that had no ``weight_average:`` until now) starts
        the average at the policy's current weights. A saved half-life that differs from
        ``config`` is refused: the average would silently mix two definitions.

        Raises:
            ValueError: a different half-life, or tensors that do not fit the policy's actor.
        """
        average = cls(config, policy, agent_steps)
        folder = checkpoint / EMA_DIR
        if not (folder / EMA_JSON).is_file():
            return average
        saved = json.loads((folder / EMA_JSON).read_text())
        if saved.get("half_life_agent_steps") != config.half_life_agent_steps:
            raise ValueError(
                f"{folder / EMA_JSON}: half-life {saved.get('half_life_agent_steps')!r} agent-steps, but the "
                f"config says {config.half_life_agent_steps}; resume with the run's own config"
            )
        _, tensors = _read_average(folder)
        if not _same_layout(tensors, average.tensors):
            raise ValueError(f"{folder}: the averaged actor does not fit the run's policy")
        average.tensors = tensors
        average.last_agent_steps = int(saved["last_update_agent_steps"])
        average.updates = int(saved["updates"])
        return average


def write_averaged_sb3_model(checkpoint: str | os.PathLike[str], out_zip: str | os.PathLike[str]) -> Path:
    """An SB3 ``model.zip`` whose actor is the weight average of ``checkpoint`` (for plain SB3 users).

    ``checkpoint`` is a run's checkpoint folder holding ``model.zip`` (the run's own PPO model)
    and ``ema/``. The run's model is loaded with SB3 (which unpickles it: call this only on runs
    you made), its actor tensors (``policy_net``, ``action_net``, ``log_std``) are replaced by
    the average read from ``ema/`` without unpickling, and the model is saved to ``out_zip``.
    The critic stays the run's own: acting never reads it. The saved model, loaded back, must
    act as the averaged safe actor (deterministic actions on five fixed normalised inputs)
    before the file is kept.

    Raises:
        FileNotFoundError: no ``model.zip`` or no ``ema/`` in ``checkpoint``.
        ValueError: the average does not fit the model, or the saved model does not act as the
            averaged actor (largest difference above 1e-5).
    """
    import numpy as np
    import torch
    from stable_baselines3 import PPO

    from training.policy_format import max_action_difference

    folder = Path(checkpoint)
    source = folder / "model.zip"
    ema = folder / EMA_DIR
    if not source.is_file() or not (ema / EMA_JSON).is_file():
        raise FileNotFoundError(
            f"{folder} needs model.zip and {EMA_DIR}/{EMA_JSON} to export its weight average"
        )
    actor, averaged = _read_average(ema)
    with torch.random.fork_rng(devices=[]):
        model = PPO.load(str(source), device="cpu")
    live = _live_actor_tensors(model.policy)
    if not _same_layout(averaged, live):
        raise ValueError(f"{ema}: the averaged actor does not fit {source}")
    with torch.no_grad():
        for name, tensor in live.items():
            tensor.copy_(averaged[name])
    target = Path(out_zip)
    tmp = target.with_name(f".{target.stem}.tmp.zip")
    model.save(str(tmp))
    dim = int(model.observation_space.shape[0])
    probes = [np.zeros(dim, dtype=np.float32)] + [
        np.full(dim, value, dtype=np.float32) for value in (-1.0, -0.3, 0.3, 1.0)
    ]
    with torch.random.fork_rng(devices=[]):
        check = PPO.load(str(tmp), device="cpu")
    worst = max_action_difference(actor, check, probes)
    if worst > 1e-5:
        tmp.unlink()
        raise ValueError(f"the exported model acts up to {worst:.3g} away from the averaged actor of {ema}")
    os.replace(tmp, target)
    return target
