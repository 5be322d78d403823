"""The info format: every ``infos[agent]`` is a flat dict of plain numbers and fixed-shape arrays.

Contract (``docs/infos.md`` gives the full table): every value of ``infos[agent]`` is a Python
``float``, ``int`` or ``bool``, or a ``numpy`` array whose shape is fixed for the env (the same at
``reset`` and at every ``step``, and the same for every agent). No dataclass, no path object,
no ragged list. This is what PettingZoo's seed tests (``data_equivalence``), TorchRL's
``PettingZooWrapper`` (one tensor spec per key), Tianshou's ``Batch`` and RLlib expect.

Variable-size sets are padded to a capacity fixed by the scenario and carry a ``valid`` column:

* ``radar_contacts``: ``(D, len(CONTACT_COLUMNS))``, D the scenario's dynamic obstacles (a scan
  returns at most one fix per obstacle);
* ``tracks``: ``(D, len(TRACK_COLUMNS))``, one row per track of the env's tracker;
* ``broadcasts``: ``(N, len(BROADCAST_COLUMNS))``, row ``j`` the latest message received from
  craft ``j`` (``valid`` 0 for the craft itself and for craft not heard from);
* ``static_vertices``: ``(P, V, 2)``, polygon ``k`` in rows ``[:static_vertex_counts[k]]`` once
  it has been seen (``static_seen[k]``), zeros before: unseen polygons are not revealed.

The mission is a group of ``mission_*`` keys: the nominal path's waypoints and fillet radii, the
craft's formation offsets, the mission speed and the craft's own parameters.
:func:`mission_from_info` rebuilds the :class:`~marine_cas_env.env.mission.MissionInfo` (with its
path objects) from them, bit-identical to the env's own paths. The ``*_from_info`` readers turn
the padded arrays back into the library's objects for policies.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.comms import Broadcast
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.vessel import DYNAMICS_MODELS, VesselParams
from marine_cas_env.env.mission import MissionInfo
from marine_cas_env.guidance.path import WaypointPath, formation_path
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]

CONTACT_COLUMNS: tuple[str, ...] = ("valid", "contact_id", "time", "x", "y", "sigma", "radius")
"""Columns of ``info["radar_contacts"]``: this step's raw fixes (world frame, m, s)."""

TRACK_COLUMNS: tuple[str, ...] = (
    "valid",
    "track_id",
    "time",
    "x",
    "y",
    "vx",
    "vy",
    "radius",
    "turn_rate",
    "last_seen",
    "cov_xx",
    "cov_xy",
    "cov_yy",
)
"""Columns of ``info["tracks"]``: the env tracker's estimates (world frame; m, m/s, rad/s, m^2)."""

BROADCAST_COLUMNS: tuple[str, ...] = (
    "valid",
    "sender",
    "time",
    "gamma",
    "gamma_dot",
    "x",
    "y",
    "heading",
    "speed",
)
"""Columns of ``info["broadcasts"]``: the latest message received from each teammate."""

VESSEL_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(VesselParams))
"""Entries of ``info["mission_vessel"]``: the fields of :class:`VesselParams` in order (the last,
``dynamics``, as its index in ``DYNAMICS_MODELS``)."""

COLLISION_KINDS: tuple[str, ...] = ("none", "vessel", "static", "teammate")
"""Codes of ``info["collision_kind"]``: what the craft touched this step (0 = nothing)."""

_C = {name: k for k, name in enumerate(CONTACT_COLUMNS)}
_T = {name: k for k, name in enumerate(TRACK_COLUMNS)}
_B = {name: k for k, name in enumerate(BROADCAST_COLUMNS)}


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------- writers (env side)
def contacts_array(contacts: Sequence[RadarContact], capacity: int) -> FloatArray:
    """Radar fixes as a ``(capacity, len(CONTACT_COLUMNS))`` array (rows past the fixes are zeros)."""
    if len(contacts) > capacity:
        raise RuntimeError(f"{len(contacts)} radar contacts exceed the info capacity {capacity}")
    out = np.zeros((capacity, len(CONTACT_COLUMNS)))
    for k, c in enumerate(contacts):
        out[k] = (1.0, c.contact_id, c.time, c.position[0], c.position[1], c.sigma, c.radius)
    return out


def tracks_array(tracks: Sequence[TrackEstimate], capacity: int) -> FloatArray:
    """Track estimates as a ``(capacity, len(TRACK_COLUMNS))`` array (rows past the tracks are zeros)."""
    if len(tracks) > capacity:
        raise RuntimeError(f"{len(tracks)} tracks exceed the info capacity {capacity}")
    out = np.zeros((capacity, len(TRACK_COLUMNS)))
    for k, t in enumerate(tracks):
        cov = t.position_cov
        out[k] = (
            1.0,
            t.track_id,
            t.time,
            t.position[0],
            t.position[1],
            t.velocity[0],
            t.velocity[1],
            t.radius,
            t.turn_rate,
            t.last_seen,
            cov[0, 0],
            cov[0, 1],
            cov[1, 1],
        )
    return out


def broadcasts_array(inbox: Mapping[int, Broadcast], n_craft: int) -> FloatArray:
    """A craft's inbox as an ``(n_craft, len(BROADCAST_COLUMNS))`` array indexed by sender."""
    out = np.zeros((n_craft, len(BROADCAST_COLUMNS)))
    for j, m in inbox.items():
        out[j] = (1.0, m.sender, m.time, m.gamma, m.gamma_dot, m.position[0], m.position[1], m.heading, m.speed)
    return out


def padded_polygons(polygons: Sequence[FloatArray]) -> tuple[FloatArray, NDArray[np.int64]]:
    """Polygons as a ``(P, V, 2)`` zero-padded vertex array and their ``(P,)`` vertex counts."""
    counts = np.array([len(p) for p in polygons], dtype=np.int64)
    width = int(counts.max()) if len(counts) else 0
    out = np.zeros((len(polygons), width, 2))
    for k, p in enumerate(polygons):
        out[k, : len(p)] = p
    return out, counts


def vessel_vector(vessel: VesselParams) -> FloatArray:
    """The craft's parameters as the ``(len(VESSEL_COLUMNS),)`` vector of ``info["mission_vessel"]``."""
    values = [float(getattr(vessel, name)) for name in VESSEL_COLUMNS[:-1]]
    return np.array([*values, float(DYNAMICS_MODELS.index(vessel.dynamics))])


def mission_entries(
    *,
    index: int,
    waypoints: FloatArray,
    fillet_radii: FloatArray,
    along_offset: float,
    lateral_offset: float,
    mission_speed: float,
    vessel: VesselParams,
    goal_tolerance: float,
    decision_period: float,
    sensor_range: float,
    sensor_sigma: float,
    path_length: float,
) -> dict[str, Any]:
    """The constant ``mission_*`` entries of one craft's info (read-only arrays)."""
    return {
        "mission_index": int(index),
        "mission_waypoints": _readonly(np.array(waypoints, dtype=float)),
        "mission_fillet_radii": _readonly(np.array(fillet_radii, dtype=float)),
        "mission_along_offset": float(along_offset),
        "mission_lateral_offset": float(lateral_offset),
        "mission_speed": float(mission_speed),
        "mission_vessel": _readonly(vessel_vector(vessel)),
        "mission_goal_tolerance": float(goal_tolerance),
        "mission_decision_period": float(decision_period),
        "mission_sensor_range": float(sensor_range),
        "mission_sensor_sigma": float(sensor_sigma),
        "mission_path_length": float(path_length),
    }


# ---------------------------------------------------------------------- readers (policy side)
def _valid_rows(a: Any, columns: Sequence[str]) -> FloatArray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != len(columns):
        raise ValueError(f"expected an array of shape (n, {len(columns)}) with columns {columns}, got {arr.shape}")
    return arr[arr[:, 0] > 0.5]


def contacts_from_info(info: Mapping[str, Any]) -> list[RadarContact]:
    """``info["radar_contacts"]`` as :class:`RadarContact` objects (the trackers' input)."""
    return [
        RadarContact(
            contact_id=int(r[_C["contact_id"]]),
            time=float(r[_C["time"]]),
            position=r[_C["x"] : _C["y"] + 1].copy(),
            sigma=float(r[_C["sigma"]]),
            radius=float(r[_C["radius"]]),
        )
        for r in _valid_rows(info["radar_contacts"], CONTACT_COLUMNS)
    ]


def tracks_from_info(info: Mapping[str, Any]) -> list[TrackEstimate]:
    """``info["tracks"]`` as :class:`TrackEstimate` objects."""
    out = []
    for r in _valid_rows(info["tracks"], TRACK_COLUMNS):
        cxy = float(r[_T["cov_xy"]])
        out.append(
            TrackEstimate(
                track_id=int(r[_T["track_id"]]),
                time=float(r[_T["time"]]),
                position=r[_T["x"] : _T["y"] + 1].copy(),
                velocity=r[_T["vx"] : _T["vy"] + 1].copy(),
                position_cov=np.array([[r[_T["cov_xx"]], cxy], [cxy, r[_T["cov_yy"]]]]),
                radius=float(r[_T["radius"]]),
                turn_rate=float(r[_T["turn_rate"]]),
                last_seen=float(r[_T["last_seen"]]),
            )
        )
    return out


def broadcasts_from_info(info: Mapping[str, Any]) -> dict[str, Broadcast]:
    """``info["broadcasts"]`` as ``{teammate id: Broadcast}``, in sender order."""
    out = {}
    for r in _valid_rows(info["broadcasts"], BROADCAST_COLUMNS):
        sender = int(r[_B["sender"]])
        out[f"asc_{sender}"] = Broadcast(
            sender=sender,
            time=float(r[_B["time"]]),
            gamma=float(r[_B["gamma"]]),
            gamma_dot=float(r[_B["gamma_dot"]]),
            position=(float(r[_B["x"]]), float(r[_B["y"]])),
            heading=float(r[_B["heading"]]),
            speed=float(r[_B["speed"]]),
        )
    return out


def static_polygons_from_info(info: Mapping[str, Any]) -> dict[int, FloatArray]:
    """The static polygons seen so far, ``{polygon id: (V_k, 2) vertices}``."""
    seen = np.asarray(info["static_seen"], dtype=bool)
    verts = np.asarray(info["static_vertices"], dtype=float)
    counts = np.asarray(info["static_vertex_counts"], dtype=np.int64)
    return {int(k): verts[k, : counts[k]] for k in np.flatnonzero(seen)}


def vessel_from_info(info: Mapping[str, Any]) -> VesselParams:
    """The craft's own :class:`VesselParams` from ``info["mission_vessel"]``."""
    v = np.asarray(info["mission_vessel"], dtype=float)
    if v.shape != (len(VESSEL_COLUMNS),):
        raise ValueError(f"mission_vessel must have shape ({len(VESSEL_COLUMNS)},), got {v.shape}")
    values = {name: float(x) for name, x in zip(VESSEL_COLUMNS[:-1], v[:-1], strict=True)}
    return VesselParams(**values, dynamics=DYNAMICS_MODELS[int(v[-1])])


def mission_from_info(info: Mapping[str, Any]) -> MissionInfo:
    """Rebuild the craft's :class:`~marine_cas_env.env.mission.MissionInfo` from its ``mission_*`` keys.

    The paths are built exactly as the env builds them (a
    :class:`~marine_cas_env.guidance.path.WaypointPath` through the nominal waypoints, shifted by
    the formation offsets), so they are bit-identical to the env's.
    """
    missing = [k for k in ("mission_index", "mission_waypoints", "mission_vessel") if k not in info]
    if missing:
        raise KeyError(f"the info has no {missing}: pass an info dict returned by the env's reset() or step()")
    nominal = WaypointPath(np.asarray(info["mission_waypoints"], dtype=float), np.asarray(info["mission_fillet_radii"]))
    m = float(info["mission_along_offset"])
    d = float(info["mission_lateral_offset"])
    path = formation_path(nominal, m, d) if (m or d) else nominal
    index = int(info["mission_index"])
    n = int(np.asarray(info["broadcasts"]).shape[0])
    return MissionInfo(
        agent=f"asc_{index}",
        index=index,
        path=path,
        nominal_path=nominal,
        along_offset=m,
        lateral_offset=d,
        mission_speed=float(info["mission_speed"]),
        vessel=vessel_from_info(info),
        goal_tolerance=float(info["mission_goal_tolerance"]),
        decision_period=float(info["mission_decision_period"]),
        teammates=tuple(f"asc_{j}" for j in range(n) if j != index),
        sensor_range=float(info["mission_sensor_range"]),
        sensor_sigma=float(info["mission_sensor_sigma"]),
    )


def check_plain(info: Mapping[str, Any]) -> None:
    """Raise ``TypeError`` unless every value is a number, a bool or a numeric numpy array."""
    for key, value in info.items():
        if isinstance(value, bool | int | float | np.bool_ | np.integer | np.floating):
            if isinstance(value, float) and math.isnan(value):
                raise TypeError(f"info[{key!r}] is NaN")
            continue
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            continue
        raise TypeError(f"info[{key!r}] is a {type(value).__name__}; infos hold numbers and numeric arrays only")


_DECODERS = {
    "mission": mission_from_info,
    "radar_contacts": contacts_from_info,
    "tracks": tracks_from_info,
    "broadcasts": broadcasts_from_info,
    "static_obstacles": static_polygons_from_info,
}


class InfoView(Mapping[str, Any]):
    """A read-only view of one agent's info with the padded arrays decoded into objects.

    ``view["mission"]`` is the :class:`MissionInfo`, ``view["radar_contacts"]`` a list of
    :class:`RadarContact`, ``view["tracks"]`` a list of :class:`TrackEstimate`,
    ``view["broadcasts"]`` ``{teammate id: Broadcast}``, ``view["static_obstacles"]``
    ``{polygon id: vertices}``; every other key is the info's own value. Decoding happens on
    first access and is cached, so a controller pays only for what it reads. A hand-made info
    that already holds objects under those keys (a test's, say) is passed through as it is.
    """

    def __init__(self, info: Mapping[str, Any]) -> None:
        self._info = info
        self._decoded: dict[str, Any] = {}

    def __getitem__(self, key: str) -> Any:
        if key in _DECODERS and not (key in self._info and not isinstance(self._info[key], np.ndarray)):
            if key not in self._decoded:
                self._decoded[key] = _DECODERS[key](self._info)
            return self._decoded[key]
        return self._info[key]

    def __iter__(self):  # type: ignore[no-untyped-def]
        yield from self._info
        yield from (k for k in _DECODERS if k not in self._info)

    def __len__(self) -> int:
        return len(self._info) + sum(1 for k in _DECODERS if k not in self._info)

    @property
    def raw(self) -> Mapping[str, Any]:
        """The env's info dict itself (plain values)."""
        return self._info


def info_view(info: Mapping[str, Any]) -> Mapping[str, Any]:
    """``info`` decoded for a policy (an :class:`InfoView`; an InfoView is returned as is)."""
    return info if isinstance(info, InfoView) else InfoView(info)
