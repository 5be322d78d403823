"""Episode metrics (docs/design.md §6), accumulated step by step by the env.

Keys of :meth:`EpisodeMetrics.summary` (all JSON-serialisable):

* ``collisions`` (int): collision events (a craft going from no contact to contact counts once).
* ``collided_agents`` (list[str]): craft that collided at least once.
* ``contacts`` (list[dict]): one entry per collision event (a craft going into contact with
  something): ``time_s`` (end of the step in which contact began), ``agent``, ``kind``
  (``"vessel"``: a non-team dynamic obstacle, ``"static"``: a polygon, ``"teammate"``: another
  craft), ``id`` (obstacle index = its radar contact id, polygon index = its key in
  ``info["static_obstacles"]``, or the teammate's agent name) and ``clearance_m`` (<= 0). A
  craft touching two kinds in one step gives one entry per kind. The evaluation harness adds
  the policy's own ``diagnostics`` to each entry (``training/evaluate.py``).
* ``collisions_by_kind`` (dict[str, int]): the ``contacts`` counted by kind (every kind present).
* ``mission_completed`` (bool): every remaining craft reached the end of its path.
* ``min_separation_m`` (float): smallest surface-to-surface clearance between any craft and
  any obstacle, polygon or other craft over the episode (m; <= 0 means contact).
* ``min_separation_obstacle_m``, ``min_separation_static_m``, ``min_separation_teammate_m``.
* ``steps`` (int), ``time_s`` (float), ``completion_time_s`` (float or None).
* ``mean_cross_track_m``, ``max_cross_track_m``: |e| over craft and steps.
* ``mean_formation_error_m``, ``max_formation_error_m``: spread max_i gamma_i - min_i gamma_i.
* ``final_formation_error_m``: that spread at the last step.
* ``path_length_m`` (per agent), ``extra_path_length_ratio``: sailed length / gamma progress - 1,
  averaged over craft.
* ``mean_formation_position_error_m``, ``max_formation_position_error_m``: distance of each craft
  to its formation slot ``|p_i - P_i(gamma_bar)|``, ``gamma_bar`` the mean path parameter of the
  active craft (the formation paths share gamma, so ``P_i(gamma_bar)`` is where craft i would be
  if the team were in formation at the team's mean progress); mean over craft and steps, max.
* Schedule fairness (the mission is to sail in formation at the mission speed v_L; the random
  scenarios time their encounters for that schedule, so a policy far from it meets other, often
  fewer, encounters): ``mean_speed_ratio`` (each craft's distance sailed over its time in the
  episode, over v_L, averaged over craft), ``nominal_time_s`` (time to complete on schedule:
  remaining nominal path length at the start, less the goal tolerance, over v_L),
  ``completion_time_ratio`` (completion time over the nominal time; None if not completed) and
  ``time_ratio`` (episode time over the nominal time, completed or not).
* Encounters with non-team vessels (:mod:`marine_cas_env.encounters`): ``encounters`` (one dict
  per encounter: class, onset and achieved DCPA/TCPA, clearance, COLREG compliance),
  ``n_encounters``, ``n_risk_encounters``, ``min_dcpa_m``, ``colreg_give_way_encounters``,
  ``colreg_compliant_encounters``. Present when the env gave :meth:`EpisodeMetrics.start` its
  world; otherwise empty (no encounters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.encounters import EncounterLog, EncounterParams

if TYPE_CHECKING:
    from marine_cas_env.core.world import World
    from marine_cas_env.guidance.path import Path

FloatArray = NDArray[np.float64]

CONTACT_KINDS: tuple[str, ...] = ("vessel", "static", "teammate")
"""What a craft can hit: a non-team dynamic obstacle, a static polygon, another craft."""


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass
class EpisodeMetrics:
    """Running episode statistics of one env."""

    agents: tuple[str, ...]
    dt: float
    collisions: int = 0
    collided: set[str] = field(default_factory=set)
    steps: int = 0
    mission_completed: bool = False
    completion_time: float | None = None
    min_obstacle: float = math.inf
    min_static: float = math.inf
    min_teammate: float = math.inf
    cross_track_sum: float = 0.0
    cross_track_count: int = 0
    cross_track_max: float = 0.0
    formation_sum: float = 0.0
    formation_max: float = 0.0
    formation_last: float = 0.0
    path_length: FloatArray = field(default_factory=lambda: np.zeros(0))
    gamma_start: FloatArray = field(default_factory=lambda: np.zeros(0))
    gamma_last: FloatArray = field(default_factory=lambda: np.zeros(0))
    slot_error_sum: float = 0.0
    slot_error_count: int = 0
    slot_error_max: float = 0.0
    encounter_params: EncounterParams = field(default_factory=EncounterParams)
    contacts: list[dict[str, Any]] = field(default_factory=list)
    _in_contact: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    _in_contact_kind: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 3), dtype=bool))
    _world: World | None = None
    _paths: tuple[Path, ...] = ()
    _encounters: EncounterLog | None = None
    mission_speed: float | None = None
    nominal_time: float | None = None
    active_steps: FloatArray = field(default_factory=lambda: np.zeros(0))

    def start(
        self,
        gammas: FloatArray,
        world: World | None = None,
        paths: tuple[Path, ...] | list[Path] = (),
        mission_speed: float | None = None,
        nominal_time: float | None = None,
    ) -> None:
        """Begin an episode at the initial path parameters.

        Args:
            gammas: (N,) initial path parameters.
            world: the simulation world; with it the encounters with non-team vessels are
                recorded from ground truth after every step.
            paths: each craft's formation path (sharing gamma); with them the distance to the
                formation slot is recorded.
            mission_speed: v_L (m/s), for ``mean_speed_ratio``.
            nominal_time: time to complete on schedule (s), for the time ratios.
        """
        n = len(self.agents)
        self.mission_speed = mission_speed
        self.nominal_time = nominal_time
        self.active_steps = np.zeros(n)
        self.path_length = np.zeros(n)
        self.gamma_start = np.asarray(gammas, dtype=float).copy()
        self.gamma_last = self.gamma_start.copy()
        self._in_contact = np.zeros(n, dtype=bool)
        self._in_contact_kind = np.zeros((n, len(CONTACT_KINDS)), dtype=bool)
        self.contacts = []
        self._world = world
        self._paths = tuple(paths)
        if self._paths and len(self._paths) != n:
            raise ValueError(f"EpisodeMetrics.start: got {len(self._paths)} paths for {n} craft")
        self._encounters = None
        if world is not None:
            self._encounters = EncounterLog(
                self.agents,
                world.radii,
                world.fleet.radii,
                self.encounter_params,
                sensor_range=world.radar.params.max_range,
            )

    def record_step(
        self,
        collided: NDArray[np.bool_],
        clearance_obstacle: FloatArray,
        clearance_static: FloatArray,
        clearance_vessel: FloatArray,
        distance: FloatArray,
        gammas: FloatArray,
        cross_track: FloatArray,
        active: NDArray[np.bool_],
        kinds: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]] | None = None,
        hit_ids: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]] | None = None,
        time: float | None = None,
    ) -> None:
        """Fold one step in (arrays are (N,); inactive craft are ignored).

        ``kinds`` (the step's contact flags with vessels, polygons and teammates, in the order of
        :data:`CONTACT_KINDS`), ``hit_ids`` (the nearest object of each kind, -1 if none) and
        ``time`` (s, end of the step) name what each new contact was with (``contacts``);
        without ``kinds`` the contacts list stays empty and only the counts are kept.
        """
        self.steps += 1
        new = collided & ~self._in_contact & active
        self.collisions += int(new.sum())
        self.collided.update(a for a, c in zip(self.agents, collided & active, strict=True) if c)
        self._in_contact = collided.copy()
        if kinds is not None:
            self._record_contacts(
                new, kinds, hit_ids, time, (clearance_obstacle, clearance_static, clearance_vessel)
            )
        self.min_obstacle = min(self.min_obstacle, float(np.min(clearance_obstacle, initial=math.inf)))
        self.min_static = min(self.min_static, float(np.min(clearance_static, initial=math.inf)))
        self.min_teammate = min(self.min_teammate, float(np.min(clearance_vessel, initial=math.inf)))
        self.path_length += distance
        self.active_steps += active
        if active.any():
            e = np.abs(cross_track[active])
            self.cross_track_sum += float(e.sum())
            self.cross_track_count += int(e.size)
            self.cross_track_max = max(self.cross_track_max, float(e.max()))
            g = gammas[active]
            spread = float(g.max() - g.min())
            self.formation_sum += spread
            self.formation_max = max(self.formation_max, spread)
            self.formation_last = spread
            if self._paths and self._world is not None:
                self._record_slot_error(float(g.mean()), active)
        self.gamma_last = np.where(active, gammas, self.gamma_last)
        world = self._world
        if self._encounters is not None and world is not None:
            self._encounters.record(
                world.time,
                world.eta[:, :2],
                world.eta[:, 2],
                world.velocities(),
                world.obstacle_states(),
                cross_track,
                active,
            )

    def _record_contacts(
        self,
        new: NDArray[np.bool_],
        kinds: tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]],
        hit_ids: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]] | None,
        time: float | None,
        clearances: tuple[FloatArray, FloatArray, FloatArray],
    ) -> None:
        """Append one ``contacts`` entry per craft starting a contact, per kind it touches."""
        flags = np.stack([np.asarray(k, dtype=bool) for k in kinds], axis=1)  # (N, 3)
        started = flags & ~self._in_contact_kind
        self._in_contact_kind = flags.copy()
        if time is None:
            time = self.steps * self.dt
        for i in np.flatnonzero(new):
            for k, kind in enumerate(CONTACT_KINDS):
                if not started[i, k]:
                    continue
                raw = -1 if hit_ids is None else int(hit_ids[k][i])
                ident: int | str | None = None if raw < 0 else raw
                if kind == "teammate" and ident is not None:
                    ident = self.agents[raw]
                self.contacts.append(
                    {
                        "time_s": float(time),
                        "agent": self.agents[i],
                        "kind": kind,
                        "id": ident,
                        "clearance_m": float(clearances[k][i]),
                    }
                )

    def _record_slot_error(self, gamma_bar: float, active: NDArray[np.bool_]) -> None:
        """Fold in ``|p_i - P_i(gamma_bar)|`` of the active craft (m)."""
        assert self._world is not None
        for i in np.flatnonzero(active):
            slot = np.asarray(self._paths[i].point(gamma_bar), dtype=float).reshape(2)
            err = float(np.hypot(*(self._world.eta[i, :2] - slot)))
            self.slot_error_sum += err
            self.slot_error_count += 1
            self.slot_error_max = max(self.slot_error_max, err)

    def complete(self, time: float) -> None:
        """Mark the mission as completed at ``time`` (s)."""
        if not self.mission_completed:
            self.mission_completed = True
            self.completion_time = time

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (see the module docstring for the keys)."""
        encounters: dict[str, Any] = (
            self._encounters.summary()
            if self._encounters is not None
            else {
                "encounters": [],
                "n_encounters": 0,
                "n_risk_encounters": 0,
                "min_dcpa_m": None,
                "colreg_give_way_encounters": 0,
                "colreg_compliant_encounters": 0,
            }
        )
        progress = np.maximum(self.gamma_last - self.gamma_start, 1e-9)
        extra = self.path_length / progress - 1.0
        min_all = min(self.min_obstacle, self.min_static, self.min_teammate)
        speed_ratio = None
        if self.mission_speed and self.active_steps.size and self.active_steps.max() > 0:
            sailed = self.active_steps > 0
            speeds = self.path_length[sailed] / (self.active_steps[sailed] * self.dt)
            speed_ratio = float(np.mean(speeds) / self.mission_speed)
        nominal = self.nominal_time if self.nominal_time and self.nominal_time > 0 else None
        return {
            "collisions": int(self.collisions),
            "collided_agents": sorted(self.collided),
            "contacts": [dict(c) for c in self.contacts],
            "collisions_by_kind": {
                kind: sum(1 for c in self.contacts if c["kind"] == kind) for kind in CONTACT_KINDS
            },
            "mission_completed": bool(self.mission_completed),
            "min_separation_m": _finite_or_none(min_all),
            "min_separation_obstacle_m": _finite_or_none(self.min_obstacle),
            "min_separation_static_m": _finite_or_none(self.min_static),
            "min_separation_teammate_m": _finite_or_none(self.min_teammate),
            "steps": int(self.steps),
            "time_s": float(self.steps * self.dt),
            "completion_time_s": self.completion_time,
            "mean_cross_track_m": self.cross_track_sum / max(self.cross_track_count, 1),
            "max_cross_track_m": float(self.cross_track_max),
            "mean_formation_error_m": self.formation_sum / max(self.steps, 1),
            "max_formation_error_m": float(self.formation_max),
            "final_formation_error_m": float(self.formation_last),
            "path_length_m": {a: float(v) for a, v in zip(self.agents, self.path_length, strict=True)},
            "extra_path_length_ratio": float(np.mean(extra)) if extra.size else 0.0,
            "mean_formation_position_error_m": (
                self.slot_error_sum / self.slot_error_count if self.slot_error_count else None
            ),
            "max_formation_position_error_m": float(self.slot_error_max) if self.slot_error_count else None,
            "mean_speed_ratio": speed_ratio,
            "nominal_time_s": nominal,
            "completion_time_ratio": (
                self.completion_time / nominal if nominal and self.completion_time is not None else None
            ),
            "time_ratio": self.steps * self.dt / nominal if nominal else None,
            **encounters,
        }
