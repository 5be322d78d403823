"""The IMM tracker: interacting multiple model estimation of every radar contact (docs/design.md §4.1).

Per-contact track management (tentative tracks,
least-squares start, fusion, deletion) around the batched filter of
:mod:`marine_cas_env.tracking.imm_filter`, whose models and parameters are in
:mod:`marine_cas_env.tracking.imm_models`. Those names are re-exported here.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import TrackEstimate
from marine_cas_env.tracking.imm_ct import make_imm
from marine_cas_env.tracking.imm_filter import LOG_MU_FLOOR, BatchedIMM
from marine_cas_env.tracking.imm_models import IMMParams, arc_positions, finite_positive, fold_negative_speed
from marine_cas_env.tracking.initiation import least_squares_init
from marine_cas_env.tracking.management import (
    check_update_inputs,
    collect_tentative,
    make_estimates,
    parse_fixes,
    stale_rows,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "LOG_MU_FLOOR",
    "BatchedIMM",
    "BoolArray",
    "FloatArray",
    "IMMParams",
    "IMMTracker",
    "IMMTrackerBase",
    "arc_positions",
    "fold_negative_speed",
    "least_squares_init",
]


class IMMTrackerBase(abc.ABC):
    """Track management shared by the IMM trackers (numpy and filterpy backends).

    Per contact id (perfect association): a *tentative* track collects fixes until it has
    ``params.init_fixes`` of them (a gap longer than ``max_unseen`` restarts the collection),
    then a confirmed track starts from :func:`~marine_cas_env.tracking.initiation.least_squares_init` with uniform mode
    probabilities. Each :meth:`update` advances all confirmed tracks to ``time`` (predict-only
    for those without a fix), fuses the fixes, then deletes tracks whose last *accepted* fix is
    older than ``max_unseen`` (a gated fix does not count as seen) or whose estimated position
    lies beyond ``sensor_range`` of ``own_position``. A deleted contact that is still reported
    starts a new tentative track, so a lost track recovers.

    Fixes are fused at the ``time`` of the call (the radar's contacts carry the same time).
    The filter's measurement noise is ``measurement_sigma`` (it replaces
    ``params.measurement_sigma``).

    Args:
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`).
    """

    def __init__(
        self, sensor_range: float, measurement_sigma: float, params: IMMParams | None = None
    ) -> None:
        self.sensor_range = finite_positive("sensor_range", sensor_range)
        sigma = finite_positive("measurement_sigma", measurement_sigma)
        self.params = replace(params if params is not None else IMMParams(), measurement_sigma=sigma)
        self.omega_grid = self.params.omegas()
        self._time: float | None = None
        self._ids: list[int] = []
        self._last_seen: list[float] = []
        self._radius: list[float] = []
        self._tentative: dict[int, list[tuple[float, FloatArray, float]]] = {}
        self._cache: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None

    # -------------------------------------------------------------- backend hooks
    @abc.abstractmethod
    def _backend_reset(self) -> None:
        """Drop all confirmed tracks."""

    @abc.abstractmethod
    def _backend_step(self, dt: float, z: FloatArray, has_fix: BoolArray) -> BoolArray:
        """Advance all tracks by ``dt`` and fuse ``z`` (T, 2) where ``has_fix``; return accepted (T,)."""

    @abc.abstractmethod
    def _backend_add(self, x0: FloatArray, P0: FloatArray) -> None:
        """Append one track from ``x0`` (4,) and ``P0`` (4, 4)."""

    @abc.abstractmethod
    def _backend_remove(self, remove: BoolArray) -> None:
        """Delete the tracks where ``remove`` (T,) is true."""

    @abc.abstractmethod
    def _backend_estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Combined ``x`` (T, 4), ``P`` (T, 4, 4), mode probabilities (T, M), ``omega_hat`` (T,)."""

    # -------------------------------------------------------------- Tracker protocol
    def reset(self, rng: np.random.Generator) -> None:
        """Clear all tracks (``rng`` is unused: the filter draws no random numbers)."""
        del rng
        self._time = None
        self._ids, self._last_seen, self._radius = [], [], []
        self._tentative = {}
        self._backend_reset()
        self._cache = None

    def update(
        self, time: float, contacts: Sequence[RadarContact], own_position: NDArray[np.float64]
    ) -> None:
        """Advance all tracks to ``time``, fuse ``contacts``, start and delete tracks.

        Raises:
            ValueError: on a repeated or decreasing ``time``, a non-finite fix or own position,
                or two contacts with the same id.
        """
        t, own = check_update_inputs(time, self._time, own_position)
        fixes = parse_fixes(t, contacts)
        if self._ids and self._time is not None:
            self._fuse(t, t - self._time, fixes)
        self._time = t
        self._delete_stale(t, own)
        self._collect_tentative(t, fixes, own)

    def tracks(self) -> list[TrackEstimate]:
        """Current estimates of the confirmed tracks, ordered by track id."""
        if not self._ids:
            return []
        return make_estimates(
            range(len(self._ids)),
            self._ids,
            float(self._time),  # type: ignore[arg-type]
            self._radius,
            self._last_seen,
            self._estimates(),
            self.omega_grid,
        )

    # -------------------------------------------------------------- internals
    def _estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`_backend_estimates`, cached until the next change of the tracks.

        One update needs them twice (range check of :meth:`_delete_stale`, then
        :meth:`tracks`); every backend call that changes a track clears the cache.
        """
        cache = getattr(self, "_cache", None)
        if cache is None:
            cache = self._cache = self._backend_estimates()
        return cache

    def _fuse(self, t: float, dt: float, fixes: dict[int, RadarContact]) -> None:
        """Advance the confirmed tracks and fuse their fixes; refresh last_seen where accepted."""
        n = len(self._ids)
        z = np.zeros((n, 2))
        has_fix = np.zeros(n, dtype=bool)
        for k, tid in enumerate(self._ids):
            c = fixes.get(tid)
            if c is not None:
                z[k] = c.position
                has_fix[k] = True
                self._radius[k] = float(c.radius)
        self._cache = None
        accepted = self._backend_step(dt, z, has_fix)
        for k in np.flatnonzero(accepted):
            self._last_seen[k] = t

    def _delete_stale(self, t: float, own: FloatArray) -> None:
        """Delete tracks unseen for longer than ``max_unseen`` or beyond ``sensor_range``."""
        if not self._ids:
            return
        x = self._estimates()[0]
        remove = stale_rows(t, self._last_seen, x, own, self.params.max_unseen, self.sensor_range)
        if not remove.any():
            return
        self._cache = None
        self._backend_remove(remove)
        keep = np.flatnonzero(~remove)
        self._ids = [self._ids[k] for k in keep]
        self._last_seen = [self._last_seen[k] for k in keep]
        self._radius = [self._radius[k] for k in keep]

    def _collect_tentative(self, t: float, fixes: dict[int, RadarContact], own: FloatArray) -> None:
        """Collect fixes of unconfirmed contacts; confirm after ``init_fixes``; drop stale ones."""
        new = collect_tentative(
            self._tentative,
            fixes,
            set(self._ids),
            t,
            own,
            self.params.measurement_sigma,
            self.params.init_fixes,
            self.params.max_unseen,
            self.sensor_range,
            self.params.init_inflation,
        )
        for track in new:
            self._cache = None
            self._backend_add(track.x0, track.P0)
            self._ids.append(track.contact_id)
            self._last_seen.append(t)
            self._radius.append(track.radius)


class IMMTracker(IMMTrackerBase):
    """Multi-target IMM tracker on the batched numpy core (:class:`BatchedIMM`).

    All confirmed tracks of the tracker live in one :class:`BatchedIMM`; adding or deleting a
    track reallocates its arrays. See :class:`IMMTrackerBase` for track management.

    Args:
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`).
        circular_mixing: mix headings as angles (default); ``False`` is the textbook algorithm,
            for cross-checks only.
    """

    def __init__(
        self,
        sensor_range: float,
        measurement_sigma: float,
        params: IMMParams | None = None,
        *,
        circular_mixing: bool = True,
    ) -> None:
        super().__init__(sensor_range, measurement_sigma, params)
        self._circular = circular_mixing
        self.imm = make_imm(self.params, circular=circular_mixing)

    def _backend_reset(self) -> None:
        self.imm = make_imm(self.params, circular=self._circular)

    def _backend_step(self, dt: float, z: FloatArray, has_fix: BoolArray) -> BoolArray:
        return self.imm.step(dt, z, has_fix)

    def _backend_add(self, x0: FloatArray, P0: FloatArray) -> None:
        self.imm.add_tracks(x0[None, :], P0[None, :, :])

    def _backend_remove(self, remove: BoolArray) -> None:
        self.imm.remove_tracks(remove)

    def _backend_estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return self.imm.estimates()
