"""Communication between team members (docs/design.md §2, "Communication").

Each decision step every craft broadcasts its coordination state. A message from i to j is
sent only over an edge of the communication graph, is lost with probability ``loss_probability``
and arrives ``delay_steps`` decision steps later. A receiver keeps the latest message it got
from each neighbour; a craft never reads another craft's internals except through this channel.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Broadcast:
    """The coordination state a craft shares.

    Attributes:
        sender: index of the sending craft.
        time: time the message was sent (s).
        gamma: the sender's path parameter (m).
        gamma_dot: the sender's current rate of gamma (m/s).
        position: sender position [x, y] (m).
        heading: sender heading (rad).
        speed: sender surge speed (m/s).
    """

    sender: int
    time: float
    gamma: float
    gamma_dot: float
    position: tuple[float, float]
    heading: float
    speed: float


@dataclass(frozen=True)
class CommsParams:
    """Communication settings.

    Attributes:
        topology: ``"all_to_all"`` (default), ``"ring"`` or ``"line"`` (by craft index);
            ``adjacency`` overrides it.
        adjacency: optional explicit (N, N) 0/1 matrix, row i = neighbours i hears from.
        loss_probability: probability that one message on one edge is lost.
        delay_steps: delivery delay in decision steps (0 = same step).
    """

    topology: str = "all_to_all"
    adjacency: tuple[tuple[int, ...], ...] | None = None
    loss_probability: float = 0.0
    delay_steps: int = 0

    def __post_init__(self) -> None:
        if self.topology not in ("all_to_all", "ring", "line"):
            raise ValueError(
                f"CommsParams.topology must be 'all_to_all', 'ring' or 'line', got {self.topology!r}"
            )
        if not (0.0 <= self.loss_probability < 1.0) or not math.isfinite(self.loss_probability):
            raise ValueError(f"CommsParams.loss_probability must be in [0, 1), got {self.loss_probability!r}")
        if not (isinstance(self.delay_steps, int) and self.delay_steps >= 0):
            raise ValueError(f"CommsParams.delay_steps must be an integer >= 0, got {self.delay_steps!r}")

    def adjacency_matrix(self, n: int) -> NDArray[np.bool_]:
        """(n, n) boolean matrix, entry [i, j] true when i receives from j; no self loops."""
        if self.adjacency is not None:
            adj = np.asarray(self.adjacency, dtype=bool)
            if adj.shape != (n, n):
                raise ValueError(
                    f"CommsParams.adjacency must be {n}x{n} for {n} craft, got shape {adj.shape}"
                )
        elif self.topology == "all_to_all":
            adj = np.ones((n, n), dtype=bool)
        else:
            adj = np.zeros((n, n), dtype=bool)
            for i in range(n - 1):
                adj[i, i + 1] = adj[i + 1, i] = True
            if self.topology == "ring" and n > 2:
                adj[0, n - 1] = adj[n - 1, 0] = True
        adj = adj.copy()
        np.fill_diagonal(adj, False)
        return adj


class CommGraph:
    """Delivers broadcasts over the graph with loss and delay."""

    def __init__(self, params: CommsParams, n: int) -> None:
        self.params = params
        self.n = n
        self.adjacency = params.adjacency_matrix(n)
        self._in_flight: deque[list[tuple[int, Broadcast]]] = deque()
        self.inbox: list[dict[int, Broadcast]] = [{} for _ in range(n)]

    def reset(self) -> None:
        """Forget every message."""
        self._in_flight.clear()
        self.inbox = [{} for _ in range(self.n)]

    def exchange(self, messages: list[Broadcast | None], rng: np.random.Generator) -> None:
        """Send this step's messages (None for a craft that is gone) and deliver due ones.

        Exactly ``n * n`` uniform numbers are drawn per call (one per ordered pair) so the
        random stream does not depend on which links exist.
        """
        draws = rng.random((self.n, self.n))
        # The delivered (receiver i, sender j) pairs, sender-major and receivers ascending.
        senders, receivers = np.nonzero((self.adjacency & (draws >= self.params.loss_probability)).T)
        outgoing: list[tuple[int, Broadcast]] = [
            (i, messages[j])  # type: ignore[misc]
            for j, i in zip(senders.tolist(), receivers.tolist(), strict=True)
            if messages[j] is not None
        ]
        self._in_flight.append(outgoing)
        while len(self._in_flight) > self.params.delay_steps:
            for receiver, msg in self._in_flight.popleft():
                self.inbox[receiver][msg.sender] = msg

    def neighbours(self, i: int) -> ArrayLike:
        """Indices of the craft that ``i`` hears from."""
        return np.flatnonzero(self.adjacency[i])
