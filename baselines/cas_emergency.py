"""Last-resort escape of the ``cas`` policy (beyond the paper, ``docs/cas_additions.md``).

When the CAS predicts contact within a short horizon on the plan it executes and no clear
plan exists (the re-plan and the speed correction were tried, or there is no time for them),
the craft takes the best velocity-space escape over its own tracks for that step: the
velocity-obstacle choice of :class:`~baselines.velocity_obstacle.VelocityObstacleController`
(candidate velocities the craft can reach within its turn time, each flown as a turn at the
maximum yaw rate then a straight run; the one outside every vessel's, teammate's and inflated
polygon's velocity obstacle that is nearest to the mission velocity, with a small starboard
preference; the least-bad one by time to collision when none is free). The tracks are the CAS's
own IMM tracks, so the escape uses only what the craft itself knows.

The known polygons are a hard constraint of the escape (``static_hard_horizon``, the
``escape_static_hard`` switch of ``CASParams``; docs/cas_additions.md, "Last resort"): a
velocity whose manoeuvre (the turn, then the straight run) enters a polygon inflated by
``R_vh + 0.5 m`` plus the run-out of a stop from the current speed, ``u_0^2 / (2 a)``, within
that horizon is never chosen, not even as the least-bad one; the zero velocity always stays, so
with every other velocity blocked the craft stops rather than enter.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from baselines.velocity_obstacle import VelocityObstacleController, VOParams
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.tracking.base import TrackEstimate


class EmergencyEscape:
    """The escape maneuver of one craft.

    Args:
        mission: the craft's mission (vessel limits, path for the desired velocity).
        params: velocity-obstacle settings of the escape (default: plain, not reciprocal,
            velocity obstacles for teammates: a teammate that is not itself in an emergency
            keeps its course, so the escaping craft takes the whole avoidance; vessels over
            ``horizon``).
        horizon: velocity-obstacle horizon for vessels (s) when ``params`` is not given: the
            escape is about the imminent threat; a long horizon closes every velocity in
            traffic and leaves only the least-bad choice.
        static_hard_horizon: when ``params`` is not given, the horizon (s) of the polygons' hard
            constraint (:attr:`VOParams.static_hard_horizon`; 0: off).
        teammate_margin: when ``params`` is not given, the margin (m) added to the teammates'
            radii (:attr:`VOParams.teammate_margin`).
    """

    def __init__(
        self,
        mission: MissionInfo,
        params: VOParams | None = None,
        horizon: float = 24.0,
        static_hard_horizon: float = 0.0,
        teammate_margin: float = 2.0,
    ) -> None:
        if params is None:
            params = VOParams(
                reciprocal=False,
                dynamic_horizon=horizon,
                static_hard_horizon=static_hard_horizon,
                teammate_margin=teammate_margin,
            )
        self._vo = VelocityObstacleController(mission, params)

    def reset(self) -> None:
        """Forget the escape's commitments and filters."""
        self._vo.reset(None)

    def command(
        self,
        own_state: Any,
        time: float,
        tracks: Sequence[TrackEstimate],
        broadcasts: Mapping[str, Any],
        static_obstacles: Mapping[int, Any],
    ) -> tuple[float, float]:
        """(surge reference m/s, yaw-rate reference rad/s) of the escape at ``time`` (s).

        ``own_state`` is the craft's state ``[x, y, theta, u, v, r]``, ``tracks`` its own
        tracks, ``broadcasts`` its teammates' messages and ``static_obstacles`` the polygons it
        knows (id -> (V, 2) vertices).
        """
        view = {
            "own_state": own_state,
            "time": time,
            "tracks": list(tracks),
            "broadcasts": broadcasts,
            "static_obstacles": static_obstacles,
        }
        return self._vo.decide(view)
