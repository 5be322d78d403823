"""The policy interface every baseline (scripted or learned) implements.

A :class:`Policy` acts for all live agents of a parallel env:
``actions = policy.act(observations, infos)``. Internally it holds one decision-maker per agent
(:class:`AgentController`) that reads only that agent's observation and info, so every
policy is decentralised by construction and acts through the env's action space.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.env.info import info_view

Action = NDArray[np.float32]


def mission_follower(mission: Any, params: Any = None) -> Any:
    """The cooperative path follower of a craft's mission (``info["mission"]``, a MissionInfo).

    Every baseline steers with it: along the craft's formation path at the coordinated speed,
    within the craft's own limits.
    """
    from marine_cas_env.guidance.follower import CooperativePathFollower

    vessel = mission.vessel
    return CooperativePathFollower(
        mission.path, mission.mission_speed, vessel.max_speed, vessel.max_yaw_rate, params
    )


class AgentController(Protocol):
    """Decision-maker of one agent."""

    def reset(self, seed: int | None) -> None:
        """Start an episode."""

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Normalised action in Box(-1, 1, (2,)) from this agent's own observation and info."""


class Policy:
    """A team policy made of independent per-agent controllers.

    Args:
        make_controller: builds the controller of an agent from its first info, seen through
            :func:`~marine_cas_env.env.info.info_view` (``info["mission"]`` is then the
            :class:`~marine_cas_env.env.mission.MissionInfo`: its own plan and vessel parameters;
            ``info["tracks"]``, ``info["broadcasts"]``, ... are decoded objects).
        name: label used in results.
        env: the env acted on; when given, :meth:`act` answers only for its live agents
            (``env.agents``), so the last observations of agents that just terminated are
            ignored, as the PettingZoo parallel API requires.
    """

    def __init__(
        self, make_controller: Callable[[str, Mapping[str, Any]], AgentController], name: str, env: Any = None
    ) -> None:
        self._make_controller = make_controller
        self.name = name
        self._env = env
        self._controllers: dict[str, AgentController] = {}
        self._seed: int | None = None

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: controllers are rebuilt from the next infos."""
        self._controllers = {}
        self._seed = seed

    def controller(self, agent: str) -> AgentController | None:
        """The controller of ``agent`` (None before it first acted)."""
        return self._controllers.get(agent)

    def act(
        self, observations: Mapping[str, NDArray[np.float32]], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, Action]:
        """Actions for every live agent present in ``observations``."""
        actions: dict[str, Action] = {}
        live = None if self._env is None else set(self._env.agents)
        for agent, obs in sorted(observations.items()):
            if live is not None and agent not in live:
                continue
            info = info_view(infos[agent])
            ctrl = self._controllers.get(agent)
            if ctrl is None:
                ctrl = self._make_controller(agent, info)
                index = int(agent.rsplit("_", 1)[-1]) if agent.rsplit("_", 1)[-1].isdigit() else 0
                ctrl.reset(None if self._seed is None else self._seed * 1009 + index)
                self._controllers[agent] = ctrl
            actions[agent] = ctrl.act(obs, info)
        return actions

    def diagnostics(self, agent: str) -> dict[str, Any] | None:
        """What ``agent``'s controller last knew, for a collision record (None if it has no
        ``diagnostics()`` method or has not acted yet). The evaluation harness attaches it to
        each contact of the episode record (``training/evaluate.py``)."""
        ctrl = self._controllers.get(agent)
        method = getattr(ctrl, "diagnostics", None)
        return method() if callable(method) else None

    def overlays(self) -> dict[str, object]:
        """Drawings of every controller that has an ``overlay()`` method."""
        return {a: c.overlay() for a, c in self._controllers.items() if hasattr(c, "overlay")}
