"""A PPO rollout buffer that trains only on the decisions of live craft (``ppo.padding_in_loss: false``).

The agent-flattening VecEnv (``training/vec_env.py``) gives every env ``max_agents`` slots. A
slot without a live craft (a team smaller than ``max_agents``, or a craft that has ended while
its team sails on) is padding: zero observation, reward 0. With team sizes drawn from 1 to 6 in
6 slots, about 40 % of a rollout is padding. SB3's ``RolloutBuffer`` trains on every slot, so
those transitions take part in the PPO loss: they cost as much compute as real ones, they move
the actor and critic at an observation no craft ever sees, and they enter the per-minibatch
advantage normalisation ``(A - mean A) / std A``.

This buffer keeps a flag per transition, ``active[t, k]``: did the craft of slot ``k`` take the
action of step ``t``? (the slot's ``info["acted"]``, set by the training callback through
:meth:`ActiveRolloutBuffer.mark` before SB3 adds the step). The minibatches are drawn from the
active transitions only; the rest of PPO (GAE, clipping, losses) is SB3's. The advantages of
real transitions do not depend on the padding ones: a padded stretch is a pseudo-episode of its
own, ended by ``done`` on both sides (``docs/vector_env.md`` §4), so GAE never crosses into it.
This is the "active mask" of multi-agent PPO implementations with padded agents (Yu et al.,
"The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS 2022).

With every flag True (nothing marked) the minibatches are SB3's, bit for bit: the same
permutation of the same indices.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples


class ActiveRolloutBuffer(RolloutBuffer):  # type: ignore[misc]
    """SB3's ``RolloutBuffer`` whose minibatches hold only transitions flagged active."""

    active: np.ndarray

    def reset(self) -> None:
        """Empty the buffer; every flag starts True (unmarked transitions are trained on)."""
        super().reset()
        self.active = np.ones((self.buffer_size, self.n_envs), dtype=bool)
        self._active_flat: np.ndarray | None = None

    def mark(self, infos: Sequence[dict[str, Any]]) -> None:
        """Flag the transition about to be added (``self.pos``) from the step's infos (``acted``).

        Raises:
            ValueError: ``infos`` does not have one entry per env slot.
        """
        if len(infos) != self.n_envs:
            raise ValueError(f"mark needs one info per env slot ({self.n_envs}), got {len(infos)}")
        if self.pos < self.buffer_size:
            self.active[self.pos] = [bool(info.get("acted", True)) for info in infos]

    @property
    def active_fraction(self) -> float:
        """The share of the buffer's transitions that are trained on."""
        return float(self.active.mean())

    def get(self, batch_size: int | None = None) -> Generator[RolloutBufferSamples, None, None]:
        """Minibatches of ``batch_size`` active transitions, in a random order (SB3's RNG)."""
        assert self.full, ""
        if self._active_flat is None:
            self._active_flat = self.active.T.reshape(-1)  # the order of swap_and_flatten
        valid = np.flatnonzero(self._active_flat)
        if valid.size == 0:  # a rollout of padding only: train on it as SB3 would rather than on nothing
            valid = np.arange(self._active_flat.size)
        # SB3's own minibatch RNG (the global one, seeded by PPO's set_random_seed): the same draws as its buffer
        indices = valid[np.random.permutation(valid.size)]  # noqa: NPY002
        if not self.generator_ready:
            for tensor in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
                self.__dict__[tensor] = self.swap_and_flatten(self.__dict__[tensor])
            self.generator_ready = True
        if batch_size is None:
            batch_size = indices.size
        for start in range(0, indices.size, batch_size):
            yield self._get_samples(indices[start : start + batch_size])
