"""Encounters between craft and non-team vessels: DCPA / TCPA and COLREG compliance (docs/design.md §6).

Ground truth, step by step, for every (craft i, dynamic obstacle j) pair; it measures what
happened, whatever policy drove the craft, so every policy is scored the same way.

**Relative motion** (docs/design.md §6): ``p_r = p_t - p_o``, ``v_r = v_t - v_o`` (m, m/s, project frame),
``TCPA = -(p_r . v_r) / |v_r|^2`` (s), ``DCPA = |p_r + v_r TCPA|`` (m, centre to centre).

**Lifetime of an encounter.** It opens at the first step at which the range ``|p_r|`` is at
most :attr:`EncounterParams.range_m` (by default the craft's radar range: the first moment the
craft could know of the target, so before any maneuver against it) while closing (``p_r . v_r < 0``); the DCPA and TCPA at
that moment (``dcpa_open_m``, ``tcpa_open_s``) are what would happen if neither changed its
velocity, and the COLREG class (:func:`marine_cas_env.cas.right_of_way.classify_encounter`,
own heading, target course, both speeds) is fixed then. While it is open, the achieved closest
approach is tracked with sub-step resolution by assuming the relative position linear between
two steps: ``min_{s in [0,1]} |p_r,k + s (p_r,k+1 - p_r,k)|``. The achieved DCPA (``dcpa_m``) is
that minimum over the encounter, its time is ``t_cpa_s`` and ``clearance_m = dcpa_m - R_vh -
R_ob`` (<= 0 is contact). It closes once the range exceeds ``range_m`` (times
:attr:`EncounterParams.close_factor`) again, when the craft leaves the simulation, or at the end
of the episode. A pair can have several encounters (a target that turns back).

**Risk.** An encounter is a risk encounter when either the onset DCPA or the achieved DCPA is
at most :attr:`EncounterParams.risk_dcpa_m` (a close-quarters situation was predicted or
happened). The DCPA percentiles of the harness and the COLREG compliance are taken over risk
encounters only, so passers-by on a distant parallel track do not dilute them.

**COLREG compliance of give-way maneuvers** (scored for risk encounters in which own craft has
a give-way role by COLREG: head-on, crossing give-way, overtaking):

* *no port alteration* (rules 14, 15, 17 read together: the give-way craft turns to starboard):
  at the closest approach the craft is not displaced to port of its nominal path: its signed
  cross-track error ``e`` (positive to port) exceeds the onset value by at most
  :attr:`EncounterParams.port_tolerance_m`. Measured against the path, not the heading, so
  following an L-shaped path's port turn is not a maneuver, and at the closest approach, so a
  detour around an island long before it is not counted against the encounter;
* head-on (rule 14): the target passes on own port side (its relative bearing at the closest
  approach is negative: port to port);
* crossing give-way (rule 15): own craft does not cross ahead of the target: if own craft
  crosses the target's course line (the sign of ``u_t x (p_o - p_t)`` changes, ``u_t`` the
  target's course), it does so astern (``(p_o - p_t) . u_t < 0``);
* overtaking (rule 13): either side is allowed, so only keeping clear is scored;
* every give-way class (rules 8 and 13, keep clear): no contact, ``clearance_m >`` 0.

An encounter cut short before its closest approach (the episode ended, the craft left) is
scored only if it ended in contact (non-compliant); otherwise its compliance is None.

Maneuvers are not attributed to targets: in a scene with several obstacles, a craft displaced
to port at the closest approach for an island or another vessel counts as a port alteration.

Stand-on and overtaken situations are not scored: the team gives way to every non-team vessel
(docs/design.md §4.6), so the stand-on duty to keep course and speed does not apply to it. Encounters
between teammates are not recorded here (their separation is in the episode metrics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.cas.right_of_way import Encounter, RightOfWayParams, classify_encounter
from marine_cas_env.core.geometry import cpa, relative_bearing, wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

GIVE_WAY_CLASSES: tuple[str, ...] = (
    Encounter.HEAD_ON.value,
    Encounter.CROSSING_GIVE_WAY.value,
    Encounter.OVERTAKING.value,
)
"""Encounter classes in which own craft gives way by COLREG (compliance is scored)."""

CPA_PASSED_MARGIN_M = 0.5
"""Opening of the range past the achieved DCPA after which the closest approach counts as passed (m)."""


@dataclass(frozen=True)
class EncounterParams:
    """Thresholds of the encounter bookkeeping.

    Attributes:
        range_m: range at which a closing pair becomes an encounter (m); None (default) takes
            the radar range of the scenario (300 m by default: 100 s at the 3 m/s closing speed
            of two craft at cruise).
        close_factor: the encounter closes when the range exceeds ``close_factor * range_m``
            (hysteresis, > 1).
        risk_dcpa_m: onset or achieved DCPA at or below which the encounter is a risk
            encounter (m, centre to centre).
        port_tolerance_m: largest move to port of the cross-track error at the closest
            approach, from its onset value, that is not a port alteration (m).
        right_of_way: sectors of the encounter classification.
    """

    range_m: float | None = None
    close_factor: float = 1.1
    risk_dcpa_m: float = 25.0
    port_tolerance_m: float = 2.0
    right_of_way: RightOfWayParams = field(default_factory=RightOfWayParams)

    def __post_init__(self) -> None:
        for name in ("range_m", "risk_dcpa_m", "port_tolerance_m"):
            value = getattr(self, name)
            if name == "range_m" and value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"EncounterParams.{name} must be a number > 0 (m), got {value!r}")
        if not (math.isfinite(self.close_factor) and self.close_factor >= 1.0):
            raise ValueError(f"EncounterParams.close_factor must be >= 1, got {self.close_factor!r}")
        if self.range_m is not None and self.risk_dcpa_m > self.range_m:
            raise ValueError(
                f"EncounterParams.risk_dcpa_m ({self.risk_dcpa_m}) must not exceed range_m ({self.range_m})"
            )


def segment_min_distance(p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Closest approach to the origin of the segments ``p0 -> p1`` (``(..., 2)``).

    Returns ``(distance, s)`` with ``s in [0, 1]`` the fraction of the step at which it occurs.
    """
    d = p1 - p0
    dd = np.einsum("...i,...i->...", d, d)
    s = np.where(dd > 1e-18, -np.einsum("...i,...i->...", p0, d) / np.where(dd > 1e-18, dd, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.linalg.norm(p0 + d * s[..., None], axis=-1), s


@dataclass
class _Open:
    """Running state of one open encounter."""

    agent: int
    obstacle: int
    encounter_class: str
    t_open: float
    range_open: float
    dcpa_open: float
    tcpa_open: float
    cross_track_open: float
    dcpa: float
    t_cpa: float
    port_at_cpa: float = 0.0
    bearing_at_cpa: float = 0.0
    crossed_ahead: bool = False
    range_now: float = math.inf


class EncounterLog:
    """Encounters of one episode, fed by the env after every step (see the module docstring).

    Args:
        agents: agent names, in craft order.
        craft_radii: (N,) collision radii R_vh (m).
        obstacle_radii: (D,) collision radii R_ob of the dynamic obstacles (m).
        params: thresholds.
        sensor_range: the radar range (m), the encounter range when ``params.range_m`` is None.
    """

    def __init__(
        self,
        agents: tuple[str, ...],
        craft_radii: FloatArray,
        obstacle_radii: FloatArray,
        params: EncounterParams | None = None,
        sensor_range: float | None = None,
    ) -> None:
        self.agents = agents
        self.params = params or EncounterParams()
        range_m = self.params.range_m if self.params.range_m is not None else sensor_range
        if range_m is None or not (math.isfinite(range_m) and range_m >= self.params.risk_dcpa_m):
            raise ValueError(
                f"EncounterLog needs an encounter range >= risk_dcpa_m ({self.params.risk_dcpa_m} m): "
                f"EncounterParams.range_m or sensor_range, got {range_m!r}"
            )
        self.range_m = float(range_m)
        self._r_craft = np.asarray(craft_radii, dtype=float).reshape(len(agents))
        self._r_obs = np.asarray(obstacle_radii, dtype=float).reshape(-1)
        n, d = len(agents), self._r_obs.size
        self._open: dict[tuple[int, int], _Open] = {}
        self._closed: list[dict[str, Any]] = []
        self._prev_rel: FloatArray | None = None
        self._prev_lateral = np.zeros((n, d))
        self._last_time: float | None = None
        self._shape = (n, d)

    def record(
        self,
        time: float,
        positions: FloatArray,
        headings: FloatArray,
        velocities: FloatArray,
        obstacle_states: FloatArray,
        cross_track: FloatArray,
        active: BoolArray,
    ) -> None:
        """Fold in the state at ``time`` (s): craft ``positions`` (N, 2) m, ``headings`` (N,)
        rad, ``velocities`` (N, 2) m/s, ``obstacle_states`` (D, 5) [x, y, theta, v, omega],
        signed ``cross_track`` (N,) m (positive to port) and ``active`` (N,) craft."""
        n, d = self._shape
        if d == 0:
            return
        obs = np.asarray(obstacle_states, dtype=float)
        pos = np.asarray(positions, dtype=float)
        vel = np.asarray(velocities, dtype=float)
        ux, uy = np.cos(obs[:, 2]), np.sin(obs[:, 2])  # (D,) target course unit vectors
        # Relative position and velocity, target minus own, (N, D) per component.
        px = obs[None, :, 0] - pos[:, 0:1]
        py = obs[None, :, 1] - pos[:, 1:2]
        vx = (ux * obs[:, 3])[None, :] - vel[:, 0:1]
        vy = (uy * obs[:, 3])[None, :] - vel[:, 1:2]
        rng = np.hypot(px, py)
        closing = px * vx + py * vy < 0.0
        # Own position relative to the target, in the target's course frame.
        along = -(px * ux + py * uy)
        lateral = -(ux * py - uy * px)
        p_rel = np.stack([px, py], axis=-1)
        if self._prev_rel is None or self._last_time is None:
            seg_d, seg_s, step = rng, np.ones_like(rng), 0.0
            crossed = np.zeros((n, d), dtype=bool)
        else:
            seg_d, seg_s = segment_min_distance(self._prev_rel, p_rel)
            step = float(time) - self._last_time
            crossed = np.sign(lateral) != np.sign(self._prev_lateral)
        if self._open:
            # Maritime relative bearing of each target (clockwise from the bow, rad).
            bearing = wrap_angle(np.asarray(headings, dtype=float)[:, None] - np.arctan2(py, px))
            rng_l, seg_d_l, seg_s_l = rng.tolist(), seg_d.tolist(), seg_s.tolist()
            bearing_l, crossed_l, along_l = bearing.tolist(), crossed.tolist(), along.tolist()
            e_l = np.asarray(cross_track, dtype=float).tolist()
            close_at = self.params.close_factor * self.range_m
            for key, enc in list(self._open.items()):
                i, j = key
                if not active[i]:
                    self._close(key)
                    continue
                enc.range_now = rng_l[i][j]
                if seg_d_l[i][j] < enc.dcpa:
                    enc.dcpa = seg_d_l[i][j]
                    enc.t_cpa = float(time) - (1.0 - seg_s_l[i][j]) * step
                    enc.port_at_cpa = e_l[i] - enc.cross_track_open
                    enc.bearing_at_cpa = bearing_l[i][j]
                if crossed_l[i][j] and along_l[i][j] > 0.0:
                    enc.crossed_ahead = True  # crossed the target's course line ahead of it
                if enc.range_now > close_at:
                    self._close(key)
        # Open new ones.
        starting = (rng <= self.range_m) & closing & active[:, None]
        for i, j in zip(*np.nonzero(starting), strict=True):
            key = (int(i), int(j))
            if key in self._open:
                continue
            tcpa, dcpa = cpa(p_rel[i, j], np.array([vx[i, j], vy[i, j]]))
            cls = classify_encounter(
                positions[i],
                float(headings[i]),
                obs[j, :2],
                float(obs[j, 2]),
                self.params.right_of_way,
                own_speed=float(np.hypot(*velocities[i])),
                target_speed=float(obs[j, 3]),
            )
            self._open[key] = _Open(
                agent=key[0],
                obstacle=key[1],
                encounter_class=cls.value,
                t_open=float(time),
                range_open=float(rng[i, j]),
                range_now=float(rng[i, j]),
                dcpa_open=float(dcpa),
                tcpa_open=float(tcpa),
                cross_track_open=float(cross_track[i]),
                dcpa=float(rng[i, j]),
                t_cpa=float(time),
                bearing_at_cpa=float(relative_bearing(positions[i], headings[i], obs[j, :2])),
            )
        self._prev_rel = p_rel
        self._prev_lateral = lateral
        self._last_time = float(time)

    def _close(self, key: tuple[int, int]) -> None:
        enc = self._open.pop(key)
        i, j = key
        clearance = enc.dcpa - float(self._r_craft[i]) - float(self._r_obs[j])
        risk = min(enc.dcpa_open, enc.dcpa) <= self.params.risk_dcpa_m
        give_way = enc.encounter_class in GIVE_WAY_CLASSES
        port_alteration = enc.port_at_cpa > self.params.port_tolerance_m
        # The closest approach is behind us once the range has opened again.
        cpa_passed = enc.range_now > enc.dcpa + CPA_PASSED_MARGIN_M
        compliant: bool | None = None
        if risk and give_way and not cpa_passed:
            compliant = False if clearance <= 0.0 else None  # cut short: only a contact is scored
        elif risk and give_way:
            compliant = clearance > 0.0
            if enc.encounter_class == Encounter.HEAD_ON.value:
                compliant = compliant and not port_alteration and enc.bearing_at_cpa < 0.0
            elif enc.encounter_class == Encounter.CROSSING_GIVE_WAY.value:
                compliant = compliant and not port_alteration and not enc.crossed_ahead
        self._closed.append(
            {
                "agent": self.agents[i],
                "obstacle": int(j),
                "class": enc.encounter_class,
                "t_open_s": enc.t_open,
                "range_open_m": enc.range_open,
                "dcpa_open_m": enc.dcpa_open,
                "tcpa_open_s": enc.tcpa_open,
                "dcpa_m": enc.dcpa,
                "t_cpa_s": enc.t_cpa,
                "clearance_m": clearance,
                "risk": bool(risk),
                "give_way": bool(give_way),
                "port_offset_at_cpa_m": enc.port_at_cpa,
                "passed_port_side": bool(enc.bearing_at_cpa < 0.0),
                "crossed_ahead": bool(enc.crossed_ahead),
                "cpa_passed": bool(cpa_passed),
                "colreg_compliant": compliant,
            }
        )

    def finish(self) -> None:
        """Close every open encounter (end of the episode)."""
        for key in sorted(self._open):
            self._close(key)

    def encounters(self) -> list[dict[str, Any]]:
        """Closed encounters so far, in closing order (call :meth:`finish` first for all)."""
        return [dict(e) for e in self._closed]

    def summary(self) -> dict[str, Any]:
        """Per-episode encounter metrics (all encounters, open ones included as if closed now).

        Keys: ``encounters`` (list of the per-encounter dicts), ``n_encounters``,
        ``n_risk_encounters``, ``min_dcpa_m`` (smallest achieved DCPA, None without
        encounters), ``colreg_give_way_encounters`` (scored risk encounters),
        ``colreg_compliant_encounters``.
        """
        saved_open = dict(self._open)
        saved_closed = list(self._closed)
        self.finish()
        records = self.encounters()
        self._open, self._closed = saved_open, saved_closed
        scored = [e for e in records if e["colreg_compliant"] is not None]
        return {
            "encounters": records,
            "n_encounters": len(records),
            "n_risk_encounters": sum(1 for e in records if e["risk"]),
            "min_dcpa_m": min((e["dcpa_m"] for e in records), default=None),
            "colreg_give_way_encounters": len(scored),
            "colreg_compliant_encounters": sum(1 for e in scored if e["colreg_compliant"]),
        }
