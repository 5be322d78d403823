"""CommGraph.exchange delivers exactly the per-pair loop's messages, in its order."""

from __future__ import annotations

import numpy as np

from marine_cas_env.core.comms import Broadcast, CommGraph, CommsParams


def _reference_outgoing(adjacency, draws, loss, messages):
    """The per-pair delivery loop: senders ascending, then receivers ascending."""
    out = []
    for j, msg in enumerate(messages):
        if msg is None:
            continue
        for i in np.flatnonzero(adjacency[:, j]):
            if draws[i, j] >= loss:
                out.append((int(i), msg))
    return out


def test_exchange_matches_the_pair_loop() -> None:
    rng = np.random.default_rng(0)
    for trial in range(60):
        n = int(rng.integers(1, 7))
        topology = ("all_to_all", "ring", "line")[trial % 3]
        params = CommsParams(topology=topology, loss_probability=float(rng.uniform(0, 0.9)), delay_steps=trial % 2)
        graph = CommGraph(params, n)
        mirror = CommGraph(params, n)
        for step in range(4):
            messages = [
                None if rng.random() < 0.2 else Broadcast(j, float(step), float(j), 1.0, (0.0, float(j)), 0.0, 1.0)
                for j in range(n)
            ]
            seed = int(rng.integers(0, 2**31))
            graph.exchange(messages, np.random.default_rng(seed))
            draws = np.random.default_rng(seed).random((n, n))
            mirror._in_flight.append(_reference_outgoing(mirror.adjacency, draws, params.loss_probability, messages))
            while len(mirror._in_flight) > params.delay_steps:
                for receiver, msg in mirror._in_flight.popleft():
                    mirror.inbox[receiver][msg.sender] = msg
            assert [list(box.items()) for box in graph.inbox] == [list(box.items()) for box in mirror.inbox]
            assert list(graph._in_flight) == list(mirror._in_flight)
