"""``naive_apf``: a naive (non-harmonic, Khatib-style) artificial potential field avoider.

A reference avoider for the benchmark (issue 4, item 3): the classic artificial potential
field of Khatib (1986), so the comparison shows what the paper's *harmonic* field (a potential
without local minima, docs/design.md §4.4) buys. One controller per craft reads only its own info, every
decision step:

1. **Attraction** towards a carrot on the craft's own formation path, ``L_c`` ahead of its
   projection: ``p_c = p_i(gamma_i + L_c)`` (continued along the final tangent past the path
   end, so a finished craft runs on as path following does) and
   ``F_att = k_att (p_c - p) / |p_c - p|`` (a conic well: unit pull, dimensionless).
2. **Repulsion** (Khatib's FIRAS function) from each obstacle within its influence distance
   ``rho_0``: with ``rho`` the clearance to the obstacle's inflated boundary (m, floored at
   ``rho_min``) and ``n`` the unit vector from the obstacle's nearest point to the craft,
   ``F_rep = eta (1 / rho - 1 / rho_0) (1 / rho^2) n`` for ``rho < rho_0`` (``eta`` in m^3, so the
   force is dimensionless like ``F_att``), the negative gradient of
   ``U_rep = eta / 2 (1 / rho - 1 / rho_0)^2``. Obstacles are:

   * tracked vessels (``info["tracks"]``): their current estimated positions, no prediction,
     ``rho = |p - c| - (R_vh + R_ob + margin)``;
   * static polygons (``info["static_obstacles"]``): the single nearest boundary point of each
     polygon, ``rho = d(p, polygon) - (R_vh + margin)``;
   * teammates (``info["broadcasts"]``, extrapolated from the broadcast time):
     ``rho = |p - p_j| - (R_vh + R_team + margin)``.

3. **Desired course** ``chi = atan2(F)`` of ``F = F_att + sum F_rep``, and **speed**
   ``u = u_c k_att / (k_att + k_slow |sum F_rep|) max(0, cos(chi - theta))`` (m/s), where ``u_c`` is
   the coordinated surge of cooperative path following (gamma coordination keeps running) and
   the cosine stops the craft from driving on while it turns towards a course behind it.
4. **Action** ``r_ref = sat(k wrap(chi - theta), r_max)``, ``u_ref = u``, encoded with
   :func:`~marine_cas_env.env.actions.encode_action`.

**Local minima (the point of the comparison).** ``U_att + U_rep`` has minima other than the
goal wherever attraction and repulsion cancel. An obstacle whose face is square to the path
with the carrot behind it repels along ``-F_att`` exactly (the nearest point of a flat face is
the foot of the perpendicular), so the craft slows to a standstill in front of it at the
clearance where ``|F_rep| = k_att`` and stays there: its projection on the path, hence the
carrot, stops advancing, and nothing in the field pushes it sideways. The same happens in
concave pockets of a polygon and between two obstacles (a bottleneck narrower than twice the
influence distance repels from both sides). The field also ignores obstacle motion, so a
vessel met head-on is only braked against, not steered around, and a craft can be pushed
into a second obstacle by the first. The harmonic field of the paper has no such minima.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.base import Action, Policy, mission_follower
from marine_cas_env.core.geometry import wrap_angle
from marine_cas_env.env.actions import encode_action
from marine_cas_env.env.info import info_view
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.follower import FollowerParams

FloatArray = NDArray[np.float64]

_EPS = 1e-9


@dataclass(frozen=True)
class APFParams:
    """Settings of the naive potential field.

    Attributes:
        carrot_lookahead: ``L_c``, distance of the carrot ahead of the craft's projection, in
            path-parameter units (m on the nominal path).
        attractive_gain: ``k_att``, magnitude of the (unit-direction) attraction.
        repulsive_gain: ``eta`` (m^3), gain of the FIRAS repulsion.
        static_influence: ``rho_0`` for static polygons (m of clearance).
        dynamic_influence: ``rho_0`` for tracked vessels (m).
        teammate_influence: ``rho_0`` for teammates (m).
        static_margin: added to ``R_vh`` for polygons (m).
        safety_margin: added to ``R_vh + R_ob`` for tracked vessels (m).
        teammate_margin: added to ``R_vh + R_team`` for teammates (m).
        teammate_radius: collision radius assumed for teammates (m); None = the own radius.
        min_clearance: ``rho_min`` (m), floor of the clearance in the repulsion (bounds the force).
        slow_gain: ``k_slow``, speed reduction per unit of total repulsion.
        yaw_gain: ``k`` (1/s), gain from the course error to the yaw-rate reference.
        follower: gains of the path follower that gives the projection and the coordinated surge.
    """

    carrot_lookahead: float = 20.0
    attractive_gain: float = 1.0
    repulsive_gain: float = 150.0
    static_influence: float = 25.0
    dynamic_influence: float = 40.0
    teammate_influence: float = 8.0
    static_margin: float = 2.5
    safety_margin: float = 3.0
    teammate_margin: float = 2.0
    teammate_radius: float | None = None
    min_clearance: float = 0.5
    slow_gain: float = 1.0
    yaw_gain: float = 0.8
    follower: FollowerParams = field(default_factory=FollowerParams)

    def __post_init__(self) -> None:
        positive = (
            "carrot_lookahead",
            "attractive_gain",
            "static_influence",
            "dynamic_influence",
            "teammate_influence",
            "min_clearance",
            "yaw_gain",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"APFParams.{name} must be a finite number > 0, got {value!r}")
        for name in ("repulsive_gain", "static_margin", "safety_margin", "teammate_margin", "slow_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"APFParams.{name} must be a finite number >= 0, got {value!r}")
        if self.teammate_radius is not None and not (self.teammate_radius > 0.0):
            raise ValueError(f"APFParams.teammate_radius must be > 0 or None, got {self.teammate_radius!r}")


def firas_repulsion(
    away: FloatArray, clearance: FloatArray, influence: FloatArray | float, gain: float, min_clearance: float
) -> FloatArray:
    """Khatib's repulsive forces ``eta (1/rho - 1/rho_0) (1/rho^2) n`` summed over obstacles.

    Args:
        away: (O, 2) vectors from each obstacle's nearest point to the craft (m); normalised here.
        clearance: (O,) clearances ``rho`` to the inflated boundaries (m), floored at ``min_clearance``.
        influence: ``rho_0`` (m), scalar or (O,); obstacles with ``rho >= rho_0`` exert nothing.
        gain: ``eta`` (m^3).
        min_clearance: ``rho_min`` (m).

    Returns:
        (2,) total repulsive force (dimensionless, same units as the attraction).
    """
    if away.shape[0] == 0:
        return np.zeros(2)
    rho = np.maximum(clearance, min_clearance)
    rho0 = np.broadcast_to(np.asarray(influence, dtype=float), rho.shape)
    mag = np.where(rho < rho0, gain * (1.0 / rho - 1.0 / rho0) / rho**2, 0.0)
    norm = np.maximum(np.hypot(away[:, 0], away[:, 1]), _EPS)
    return (mag[:, None] * away / norm[:, None]).sum(axis=0)


@dataclass(frozen=True)
class APFDecision:
    """What the field gave this step (kept for inspection and tests).

    Attributes:
        carrot: the carrot point ``p_c`` (m).
        attraction: ``F_att``.
        repulsion: ``sum F_rep``.
        course: the desired course ``chi`` (rad).
        speed: the surge reference ``u`` (m/s).
    """

    carrot: FloatArray
    attraction: FloatArray
    repulsion: FloatArray
    course: float
    speed: float


class NaiveAPFController:
    """One craft's naive potential-field avoider (see the module docstring for the method).

    Args:
        mission: the craft's mission (own path, vessel parameters, mission speed).
        params: field settings.
    """

    def __init__(self, mission: MissionInfo, params: APFParams | None = None) -> None:
        self.mission = mission
        self.params = params or APFParams()
        vessel = mission.vessel
        self.follower = mission_follower(mission, self.params.follower)
        self._team_radius = (
            vessel.radius if self.params.teammate_radius is None else self.params.teammate_radius
        )
        self._edges: dict[int, tuple[FloatArray, FloatArray]] = {}
        self.last_decision: APFDecision | None = None

    def reset(self, seed: int | None) -> None:
        """Start an episode: forget the projection hint and the cached polygon edges."""
        self.follower.reset()
        self._edges = {}
        self.last_decision = None

    def _carrot(self, gamma: float) -> FloatArray:
        """The carrot ``p_i(gamma + L_c)``; past the path end, on the final tangent (m)."""
        path = self.mission.path
        s = gamma + self.params.carrot_lookahead
        if s <= path.length:
            return np.asarray(path.point(s), dtype=float)
        end = np.asarray(path.point(path.length), dtype=float)
        return end + (s - path.length) * np.asarray(path.tangent(path.length), dtype=float)

    def _static_repulsion(self, pos: FloatArray, static_obstacles: Mapping[int, Any]) -> FloatArray:
        """Repulsion from the nearest boundary point of each polygon seen so far."""
        p = self.params
        away, clearance = [], []
        inflate = self.mission.vessel.radius + p.static_margin
        for key, vertices in static_obstacles.items():
            edges = self._edges.get(int(key))
            if edges is None:
                v = np.asarray(vertices, dtype=float)
                edges = (v, np.roll(v, -1, axis=0))
                self._edges[int(key)] = edges
            a, b = edges
            ab = b - a
            t = np.clip(
                np.einsum("ij,ij->i", pos - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), _EPS), 0.0, 1.0
            )
            foot = a + t[:, None] * ab
            d = np.hypot(pos[0] - foot[:, 0], pos[1] - foot[:, 1])
            k = int(np.argmin(d))
            away.append(pos - foot[k])
            clearance.append(d[k] - inflate)
        if not away:
            return np.zeros(2)
        return firas_repulsion(
            np.array(away), np.array(clearance), p.static_influence, p.repulsive_gain, p.min_clearance
        )

    def decide(self, info: Mapping[str, Any]) -> tuple[float, float]:
        """(surge reference m/s, yaw-rate reference rad/s) from this craft's info only."""
        p = self.params
        vessel = self.mission.vessel
        state = np.asarray(info["own_state"], dtype=float)
        pos = state[:2]
        heading = float(state[2])
        now = float(info.get("time", 0.0))
        broadcasts = info.get("broadcasts", {})
        cmd = self.follower.command(state, [b.gamma for b in broadcasts.values()])
        carrot = self._carrot(cmd.projection.s)
        to_carrot = carrot - pos
        dist = math.hypot(to_carrot[0], to_carrot[1])
        if dist > _EPS:
            f_att = p.attractive_gain * to_carrot / dist
        else:
            f_att = p.attractive_gain * np.array([math.cos(heading), math.sin(heading)])

        f_rep = self._static_repulsion(pos, info.get("static_obstacles", {}))
        tracks = info.get("tracks", ())
        if tracks:
            centres = np.array([t.position for t in tracks])
            radii = np.array([vessel.radius + t.radius + p.safety_margin for t in tracks])
            away = pos - centres
            clearance = np.hypot(away[:, 0], away[:, 1]) - radii
            f_rep = f_rep + firas_repulsion(
                away, clearance, p.dynamic_influence, p.repulsive_gain, p.min_clearance
            )
        if broadcasts:
            msgs = list(broadcasts.values())
            b_pos = np.array(
                [
                    np.asarray(b.position, dtype=float)
                    + b.speed * max(now - b.time, 0.0) * np.array([math.cos(b.heading), math.sin(b.heading)])
                    for b in msgs
                ]
            )
            away = pos - b_pos
            clearance = np.hypot(away[:, 0], away[:, 1]) - (
                vessel.radius + self._team_radius + p.teammate_margin
            )
            f_rep = f_rep + firas_repulsion(
                away, clearance, p.teammate_influence, p.repulsive_gain, p.min_clearance
            )

        total = f_att + f_rep
        if math.hypot(total[0], total[1]) > _EPS:
            course = math.atan2(total[1], total[0])
        else:
            course = heading  # exact balance: a local minimum, the craft holds its heading
        error = float(wrap_angle(course - heading))
        rep = math.hypot(f_rep[0], f_rep[1])
        speed = (
            cmd.surge
            * p.attractive_gain
            / (p.attractive_gain + p.slow_gain * rep)
            * max(0.0, math.cos(error))
        )
        r = min(max(p.yaw_gain * error, -vessel.max_yaw_rate), vessel.max_yaw_rate)
        self.last_decision = APFDecision(
            carrot=carrot, attraction=f_att, repulsion=f_rep, course=course, speed=speed
        )
        return speed, r

    def act(self, observation: NDArray[np.float32], info: Mapping[str, Any]) -> Action:
        """Normalised action: the field's course and speed as (surge, yaw-rate) references."""
        u_ref, r_ref = self.decide(info_view(info))
        return encode_action(self.mission.vessel, u_ref, r_ref)


def make_naive_apf(env: object, params: APFParams | None = None) -> Policy:
    """The ``naive_apf`` team policy: one :class:`NaiveAPFController` per craft."""
    return Policy(lambda agent, info: NaiveAPFController(info["mission"], params), name="naive_apf", env=env)
