"""What the CAS controller reports: its state, diagnostics for episode records, counters and the
overlay it draws. :class:`ReportingMixin` holds these methods of
:class:`~baselines.cas.CASController`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.cas_params import (
    TEAMMATE_TRACK_OFFSET,
)
from marine_cas_env.rendering.overlay import Overlay

FloatArray = NDArray[np.float64]


class ReportingMixin:
    """The reporting methods of :class:`~baselines.cas.CASController`."""

    def report(self) -> dict[str, Any]:
        """State for ``infos[agent]["cas"]``: supervisor state, last transition, maneuver."""
        tr = self.last_transition
        return {
            "state": self.supervisor.state.value,
            "last_transition": None if tr is None else tr.as_dict(),
            "n_replans": self.supervisor.n_replans,
            "n_speed_corrections": self.supervisor.n_speed_corrections,
            "emergency": self.in_emergency,
            "teammate_stop": self._team_stop,
            "n_emergency": self.n_emergency,
            "conflicts": [p.track_id for p in self.last_predictions if p.collision],
            "yielding_to_teammate": None
            if self._yield_to is None
            else self._yield_to - TEAMMATE_TRACK_OFFSET,
        }

    def diagnostics(self) -> dict[str, Any]:
        """What the controller knew at its last decision, for a collision record.

        Keys: ``state`` (supervisor state), ``maneuver`` (``"speed"``, ``"replan"``,
        ``"emergency"`` or None), ``teammate_stop`` (the teammate guard stopped the craft,
        :mod:`baselines.cas_team_guard`), ``last_transition`` (its plain-data form, or None),
        ``yielding_to_teammate`` (index or None), and ``conflicts``: the predictions with a
        collision against the plan then executed, each ``{"track_id", "kind"`` (``"vessel"``,
        ``"static"`` or ``"teammate"``), ``"id"`` (radar contact id, polygon id or teammate
        index), ``"t_collision_s"``, ``"t_i_s"``, ``"t_f_s"``, ``"delta_t_ob_s"``,
        ``"min_distance_m"``, ``"eps_m"}`` (absolute times, s).
        """
        m = self.maneuver
        conflicts = []
        for p in self.last_predictions + self._last_team_predictions:
            if not p.collision:
                continue
            if p.track_id >= TEAMMATE_TRACK_OFFSET:
                kind, ident = "teammate", p.track_id - TEAMMATE_TRACK_OFFSET
            elif p.track_id < 0:
                kind, ident = "static", -p.track_id - 1
            else:
                kind, ident = "vessel", p.track_id
            conflicts.append(
                {
                    "track_id": int(p.track_id),
                    "kind": kind,
                    "id": int(ident),
                    "t_collision_s": p.t_collision,
                    "t_i_s": p.t_i,
                    "t_f_s": p.t_f,
                    "delta_t_ob_s": p.delta_t_ob,
                    "min_distance_m": float(p.min_distance),
                    "eps_m": float(p.eps),
                }
            )
        tr = self.last_transition
        return {
            "state": self.supervisor.state.value,
            "maneuver": "emergency" if self.in_emergency else (None if m is None else m.kind),
            "teammate_stop": self._team_stop,
            "last_transition": None if tr is None else tr.as_dict(),
            "yielding_to_teammate": None
            if self._yield_to is None
            else self._yield_to - TEAMMATE_TRACK_OFFSET,
            "conflicts": conflicts,
        }

    def summary(self) -> dict[str, Any]:
        """Episode counters: time per state, maneuver counts, decision cost."""
        out = self.supervisor.summary()
        out.pop("transitions", None)
        out["n_emergency"] = self.n_emergency
        out["emergency_time_s"] = self.emergency_time
        times = np.array(self.decision_times) * 1e3
        out["decision_ms_median"] = float(np.median(times)) if times.size else 0.0
        out["decision_ms_p95"] = float(np.percentile(times, 95)) if times.size else 0.0
        return out

    def overlay(self) -> Overlay:
        """Drawings for the renderer: predictions, virtual obstacles, re-planned path, state."""
        ov = Overlay(label=self.supervisor.state.value.upper().replace("_", " "))
        for p in self.last_predictions:
            if p.track_id < 0:
                continue
            ov.polylines.append((np.asarray(p.obstacle_positions), "predicted"))
            if p.collision:
                ov.polylines.append((np.asarray(p.own_positions), "plan"))
        m = self.maneuver
        if m is not None:
            for poly in m.virtual_obstacles:
                ov.polygons.append((poly, "virtual_obstacle"))
            if m.local_path is not None:
                ov.polylines.append((m.local_path.points, "replanned"))
            if m.goal is not None:
                ov.points.append((m.goal.reshape(1, 2), "goal"))
        return ov
