"""Summaries of evaluation records: rates with Wilson intervals, means, percentiles, encounters,
collisions by kind, the CAS supervisor's counters, and breakdowns by team size and subgroup.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from training.episode_files import jsonable

Record = dict[str, Any]

MANEUVER_FIELDS: tuple[str, ...] = ("time_in_state_s", "n_replans", "n_speed_corrections", "n_emergency")
"""Record fields from the policy's own counters (None for policies without a supervisor)."""


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float] | None:
    """Wilson score interval of a proportion (95 % by default); None when ``n == 0``."""
    if n <= 0:
        return None
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return (lo, hi)


def _mean(xs: Sequence[float]) -> float | None:
    return statistics.fmean(xs) if xs else None


def _median(xs: Sequence[float]) -> float | None:
    return float(statistics.median(xs)) if xs else None


def _percentile(xs: Sequence[float], q: float) -> float | None:
    """Linear-interpolated percentile ``q`` in [0, 100]."""
    if not xs:
        return None
    s = sorted(xs)
    pos = (len(s) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(s) - 1)
    return float(s[lo] + (s[hi] - s[lo]) * (pos - lo))


def _values(records: Iterable[Mapping[str, Any]], key: str) -> list[float]:
    return [
        float(r[key])
        for r in records
        if isinstance(r.get(key), (int, float)) and not isinstance(r[key], bool)
    ]


def aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Aggregate metrics of a list of episode records.

    Keys: ``episodes``; ``collision_episodes``, ``collision_rate`` (fraction of episodes with at
    least one collision) and ``collision_rate_ci95`` (Wilson); ``collisions_total``;
    ``collisions_<kind>`` and ``collision_episodes_<kind>`` for each kind of
    :data:`~marine_cas_env.metrics.CONTACT_KINDS` (contacts, and episodes with one, by what was
    hit: ``vessel``, ``static``, ``teammate``); ``collisions_vessel_<role>`` for each role of
    :data:`VESSEL_CONTACT_ROLES` (the vessel contacts by the craft's COLREG role);
    ``completion_rate`` and ``completion_rate_ci95``; ``mean_completion_time_s`` /
    ``median_completion_time_s`` (over completed episodes); ``mean_time_s``;
    ``mean_min_separation_m``, ``min_separation_p5_m``, ``min_separation_median_m``,
    ``worst_min_separation_m``; ``mean_extra_path_length_ratio``; ``mean_formation_error_m``,
    ``mean_max_formation_error_m``; ``mean_cross_track_m``, ``mean_max_cross_track_m``;
    ``mean_formation_position_error_m``; ``mean_decision_time_ms``; ``total_wall_time_s``.
    Schedule fairness: ``mean_speed_ratio`` (mean speed over mission speed),
    ``mean_completion_time_ratio`` (completion time over the nominal time, completed episodes)
    and ``mean_risk_encounters`` (risk encounters met per episode).

    Encounters (pooled over the episodes' ``encounters`` lists): ``n_encounters``,
    ``n_risk_encounters``; ``dcpa_p5_m``, ``dcpa_median_m``, ``dcpa_p95_m`` and ``worst_dcpa_m``
    (achieved DCPA of the risk encounters whose closest approach was reached or that ended in
    contact, m); ``colreg_give_way_encounters``,
    ``colreg_compliance_rate`` with ``colreg_compliance_rate_ci95`` (Wilson), and
    ``colreg_compliance_<class>`` per give-way class. Maneuvers (policies with a supervisor):
    ``mean_replans``, ``mean_speed_corrections``, ``mean_emergencies`` per episode, ``time_fraction_<state>`` (share
    of craft-seconds in each supervisor state) and ``time_fraction_avoiding`` (not in MISSION). Means over no value are None.
    """
    n = len(records)
    collided = sum(1 for r in records if int(r.get("collisions", 0)) > 0)
    completed = [r for r in records if r.get("mission_completed")]
    min_sep = _values(records, "min_separation_m")
    return {
        "episodes": n,
        "collision_episodes": collided,
        "collision_rate": collided / n if n else None,
        "collision_rate_ci95": wilson_interval(collided, n),
        "collisions_total": sum(int(r.get("collisions", 0)) for r in records),
        **_collision_kinds(records),
        "completion_rate": len(completed) / n if n else None,
        "completion_rate_ci95": wilson_interval(len(completed), n),
        "mean_completion_time_s": _mean(_values(completed, "completion_time_s")),
        "median_completion_time_s": _median(_values(completed, "completion_time_s")),
        "mean_time_s": _mean(_values(records, "time_s")),
        "mean_min_separation_m": _mean(min_sep),
        "min_separation_p5_m": _percentile(min_sep, 5.0),
        "min_separation_median_m": _median(min_sep),
        "worst_min_separation_m": min(min_sep) if min_sep else None,
        "mean_extra_path_length_ratio": _mean(_values(records, "extra_path_length_ratio")),
        "mean_formation_error_m": _mean(_values(records, "mean_formation_error_m")),
        "mean_max_formation_error_m": _mean(_values(records, "max_formation_error_m")),
        "mean_cross_track_m": _mean(_values(records, "mean_cross_track_m")),
        "mean_max_cross_track_m": _mean(_values(records, "max_cross_track_m")),
        "mean_formation_position_error_m": _mean(_values(records, "mean_formation_position_error_m")),
        "mean_speed_ratio": _mean(_values(records, "mean_speed_ratio")),
        "mean_completion_time_ratio": _mean(_values(completed, "completion_time_ratio")),
        "mean_risk_encounters": _mean([float(r.get("n_risk_encounters", 0)) for r in records])
        if records
        else None,
        **_encounter_aggregate(records),
        **_maneuver_aggregate(records),
        "mean_decision_time_ms": _mean(_values(records, "decision_time_ms_mean")),
        "total_wall_time_s": sum(_values(records, "wall_time_s")),
    }


def _collision_kinds(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Collisions by what was hit (see :func:`aggregate`): contacts and episodes per kind, and
    the vessel contacts by the COLREG role of the craft in that encounter."""
    from marine_cas_env.metrics import CONTACT_KINDS

    out: dict[str, Any] = {}
    for kind in CONTACT_KINDS:
        hits = [sum(1 for c in (r.get("contacts") or []) if c.get("kind") == kind) for r in records]
        out[f"collisions_{kind}"] = sum(hits)
        out[f"collision_episodes_{kind}"] = sum(1 for h in hits if h > 0)
    roles = [_vessel_contact_role(r, c) for r in records for c in (r.get("contacts") or []) if c.get("kind") == "vessel"]
    for role in VESSEL_CONTACT_ROLES:
        out[f"collisions_vessel_{role}"] = roles.count(role)
    return out


VESSEL_CONTACT_ROLES: tuple[str, ...] = ("give_way", "stand_on", "unclassified")
"""Roles of a craft in a vessel contact (``collisions_vessel_<role>`` of :func:`aggregate`):
``give_way`` (its encounter with that vessel was head-on, crossing give-way or overtaking: the
craft had to keep clear by COLREG), ``stand_on`` (crossing stand-on or overtaken: the vessel
had to, but the scenarios' vessels are non-cooperative, sailing prescribed legs, and the team
gives way to every non-team vessel: docs/design.md §4.6) and ``unclassified`` (no encounter
record of that craft and vessel)."""


def _vessel_contact_role(record: Mapping[str, Any], contact: Mapping[str, Any]) -> str:
    """The role of the craft in one vessel contact: the class of the episode's encounter record
    with the same craft and obstacle (``contact["id"]`` is the obstacle index, as ``obstacle``
    of an encounter)."""
    from marine_cas_env.encounters import GIVE_WAY_CLASSES

    for enc in record.get("encounters") or []:
        if (
            isinstance(enc, Mapping)
            and enc.get("agent") == contact.get("agent")
            and contact.get("id") is not None
            and enc.get("obstacle") == contact.get("id")
            and enc.get("class")
        ):
            return "give_way" if enc["class"] in GIVE_WAY_CLASSES else "stand_on"
    return "unclassified"


def _encounter_aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """DCPA percentiles and COLREG compliance over the pooled encounters (see :func:`aggregate`)."""
    from marine_cas_env.encounters import GIVE_WAY_CLASSES

    pooled = [e for r in records for e in (r.get("encounters") or []) if isinstance(e, Mapping)]
    risk = [e for e in pooled if e.get("risk")]
    # An encounter cut short before its closest approach (the episode ended for another reason)
    # has no achieved DCPA yet, unless it ended in contact.
    resolved = [e for e in risk if e.get("cpa_passed") or float(e.get("clearance_m", math.inf)) <= 0.0]
    dcpa = [float(e["dcpa_m"]) for e in resolved]
    scored = [e for e in risk if e.get("colreg_compliant") is not None]
    compliant = sum(1 for e in scored if e["colreg_compliant"])
    out: dict[str, Any] = {
        "n_encounters": len(pooled),
        "n_risk_encounters": len(risk),
        "dcpa_p5_m": _percentile(dcpa, 5.0),
        "dcpa_median_m": _median(dcpa),
        "dcpa_p95_m": _percentile(dcpa, 95.0),
        "worst_dcpa_m": min(dcpa) if dcpa else None,
        "colreg_give_way_encounters": len(scored),
        "colreg_compliance_rate": compliant / len(scored) if scored else None,
        "colreg_compliance_rate_ci95": wilson_interval(compliant, len(scored)),
    }
    for cls in GIVE_WAY_CLASSES:
        of_class = [e for e in scored if e.get("class") == cls]
        out[f"colreg_compliance_{cls}"] = (
            sum(1 for e in of_class if e["colreg_compliant"]) / len(of_class) if of_class else None
        )
    return out


def _maneuver_aggregate(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Re-plans, speed corrections and time shares of the supervisor states (see :func:`aggregate`)."""
    from marine_cas_env.cas.supervisor import SupervisorState

    with_stats = [r for r in records if isinstance(r.get("time_in_state_s"), Mapping)]
    totals = {s.value: 0.0 for s in SupervisorState}
    for r in with_stats:
        for state, seconds in r["time_in_state_s"].items():
            totals[state] = totals.get(state, 0.0) + float(seconds)
    whole = sum(totals.values())
    out: dict[str, Any] = {
        "mean_replans": _mean(_values(with_stats, "n_replans")),
        "mean_speed_corrections": _mean(_values(with_stats, "n_speed_corrections")),
        "mean_emergencies": _mean(_values(with_stats, "n_emergency")),
    }
    for state, seconds in totals.items():
        out[f"time_fraction_{state}"] = seconds / whole if with_stats and whole > 0 else None
    mission = out.get(f"time_fraction_{SupervisorState.MISSION.value}")
    out["time_fraction_avoiding"] = None if mission is None else 1.0 - mission
    return out


GROUP_FIELDS: tuple[str, ...] = ("n_agents", "subgroup")
"""Record fields the summary is broken down by (team size, the suite's stratum)."""


def _group_order(value: Any) -> tuple[float, str]:
    """Numeric order of group values (``"traffic 1.5-3 vessels/km"`` by its first number)."""
    if isinstance(value, (int, float)):
        return (float(value), "")
    head = str(value).lstrip("abcdefghijklmnopqrstuvwxyz ").split("-")[0].split(" ")[0]
    try:
        return (float(head), str(value))
    except ValueError:
        return (math.inf, str(value))


def summarize(records: Sequence[Mapping[str, Any]], suite: str, policy: str) -> dict[str, Any]:
    """``summary.json``: :func:`aggregate` of all records, plus ``suite``, ``policy`` and ``groups``.

    ``groups`` maps ``"FIELD=VALUE"`` to the aggregate of the records with that value, for each
    field of :data:`GROUP_FIELDS` taking more than one value in the suite (e.g. team sizes and
    traffic-density bins of ``random-200``, number of targets of ``imazu``), in numeric order. The result is JSON-ready (intervals are lists).
    """
    summary: dict[str, Any] = {"suite": suite, "policy": policy, **aggregate(records)}
    groups: dict[str, Any] = {}
    for field in GROUP_FIELDS:
        values = sorted({r[field] for r in records if r.get(field) is not None}, key=_group_order)
        if len(values) > 1:
            for v in values:
                groups[f"{field}={v}"] = aggregate([r for r in records if r.get(field) == v])
    summary["groups"] = groups
    return jsonable(summary)


def summary_csv(summary: Mapping[str, Any]) -> str:
    rows: list[tuple[str, Mapping[str, Any]]] = [("all", summary)]
    rows += list(summary.get("groups", {}).items())
    keys = [k for k in summary if k not in ("suite", "policy", "groups")]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["suite", "policy", "group", *keys])
    for group, agg in rows:
        cells = []
        for k in keys:
            v = agg.get(k)
            cells.append(
                "" if v is None else (" ".join(f"{x:.6g}" for x in v) if isinstance(v, (list, tuple)) else v)
            )
        writer.writerow([summary["suite"], summary["policy"], group, *cells])
    return buf.getvalue()
