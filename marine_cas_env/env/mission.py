"""What an agent legitimately knows about its own mission (exposed in ``infos["mission"]``)."""

from __future__ import annotations

from dataclasses import dataclass

from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.guidance.path import Path


@dataclass(frozen=True)
class MissionInfo:
    """The constant part of an agent's information: its plan and its own craft.

    Attributes:
        agent: agent id (``asc_i``).
        index: craft index i.
        path: the craft's own formation path p_i(gamma).
        nominal_path: the team's nominal path p0(gamma).
        along_offset: formation along-track offset m_i (m).
        lateral_offset: formation lateral offset d_i (m, + port).
        mission_speed: team speed along the path v_L (m/s).
        vessel: own vessel parameters.
        goal_tolerance: finished when gamma >= path.length - goal_tolerance (m).
        decision_period: env step length (s).
        teammates: ids of the other craft.
        sensor_range: radar range (m).
        sensor_sigma: radar position noise std per axis (m).
    """

    agent: str
    index: int
    path: Path
    nominal_path: Path
    along_offset: float
    lateral_offset: float
    mission_speed: float
    vessel: VesselParams
    goal_tolerance: float
    decision_period: float
    teammates: tuple[str, ...]
    sensor_range: float
    sensor_sigma: float
