"""``path_following``: cooperative path following in formation, no collision avoidance.

Each craft projects itself on its own formation path, corrects its speed with the gamma
coordination law from its teammates' broadcasts and steers with LOS
(:class:`~marine_cas_env.guidance.follower.CooperativePathFollower`). It ignores obstacles:
it is the lower bound every avoider must beat.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.info import info_view
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.follower import FollowerParams


class PathFollowingController:
    """One craft's cooperative path follower acting through the env's action space."""

    def __init__(self, mission: MissionInfo, params: FollowerParams | None = None) -> None:
        self.mission = mission
        self.follower = mission_follower(mission, params)

    def reset(self, seed: int | None) -> None:
        """Forget the projection hint."""
        self.follower.reset()

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Follow the formation path at the coordinated speed."""
        info = info_view(info)
        gammas = [b.gamma for b in info["broadcasts"].values()]
        cmd = self.follower.command(np.asarray(info["own_state"]), gammas)
        return encode_action(self.mission.vessel, cmd.surge, cmd.yaw_rate)


def make_path_following(env: object, params: FollowerParams | None = None) -> Policy:
    """The ``path_following`` team policy."""
    return Policy(
        lambda agent, info: PathFollowingController(info["mission"], params), name="path_following", env=env
    )
