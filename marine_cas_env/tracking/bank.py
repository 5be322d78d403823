"""The IMM trackers of every craft of an env as one filter bank (one :class:`BatchedIMM` step).

Each craft still has its own tracks, built only from its own radar contacts: track management
(tentative tracks, confirmation by :func:`~marine_cas_env.tracking.initiation.least_squares_init`,
deletion when stale or out of range) is per craft, exactly as in
:class:`~marine_cas_env.tracking.imm.IMMTracker` (the shared code is
:mod:`marine_cas_env.tracking.management`). Only the filter arithmetic is shared: the confirmed
tracks of all craft are rows of one :class:`~marine_cas_env.tracking.imm.BatchedIMM`, so one
env step costs one IMM cycle (mixing, model-matched EKF predictions and updates, mode
probabilities, combination) over ``T = sum_i T_i`` tracks instead of ``N`` cycles over ``T_i``
each. The per-call overhead of numpy dominates at a few tracks per craft, so this is close to
``N`` times cheaper.

The filter equations act on each track independently, so the results are those of ``N``
separate trackers up to floating-point rounding (``tests/test_tracker_bank.py`` checks them to
1e-12): heading wraps and the chi-square gate select rows of the whole bank, which may change
the last bit of another craft's track.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import TrackEstimate
from marine_cas_env.tracking.imm_ct import make_imm
from marine_cas_env.tracking.imm_models import IMMParams, finite_positive
from marine_cas_env.tracking.management import (
    TentativeHistory,
    check_update_inputs,
    collect_tentative,
    make_estimates,
    parse_fixes,
    stale_rows,
)

FloatArray = NDArray[np.float64]


class IMMTrackerBank:
    """``n_craft`` multi-target IMM trackers sharing one batched filter bank.

    Equivalent to ``n_craft`` objects ``IMMTracker(sensor_range, measurement_sigma, params)``
    where craft ``i`` is updated at a call of :meth:`update` iff ``active[i]`` (an inactive
    craft's tracks are neither advanced nor deleted, as for a tracker that is not called).

    Args:
        n_craft: number of craft (>= 0; :meth:`add_craft` adds more).
        sensor_range: radar range (m), > 0.
        measurement_sigma: fix standard deviation per axis assumed by the filter (m), > 0.
        params: filter parameters (default :class:`IMMParams`); ``measurement_sigma`` replaces
            ``params.measurement_sigma``.
        circular_mixing: mix headings as angles (default), as :class:`IMMTracker`.
    """

    def __init__(
        self,
        n_craft: int,
        sensor_range: float,
        measurement_sigma: float,
        params: IMMParams | None = None,
        *,
        circular_mixing: bool = True,
    ) -> None:
        if isinstance(n_craft, bool) or not isinstance(n_craft, (int, np.integer)) or n_craft < 0:
            raise ValueError(f"n_craft must be an integer >= 0, got {n_craft!r}")
        self.n_craft = int(n_craft)
        self.sensor_range = finite_positive("sensor_range", sensor_range)
        sigma = finite_positive("measurement_sigma", measurement_sigma)
        self.params = replace(params if params is not None else IMMParams(), measurement_sigma=sigma)
        self.omega_grid = self.params.omegas()
        self._circular = bool(circular_mixing)
        self.reset()

    def reset(self) -> None:
        """Clear all tracks of all craft."""
        n = self.n_craft
        self.imm = make_imm(self.params, circular=self._circular)
        self._time: list[float | None] = [None] * n
        # Per craft (radar range m, filter sigma m): the bank's own unless a slice set its env's.
        self._radar: list[tuple[float, float] | None] = [None] * n
        self._sliced = False  # whether any craft has a radar of its own (slice())
        self._tentative: list[dict[int, TentativeHistory]] = [{} for _ in range(n)]
        # One entry per row of the bank (confirmed track).
        self._owner: list[int] = []
        self._ids: list[int] = []
        self._last_seen: list[float] = []
        self._radius: list[float] = []
        self._cache: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._x_cache: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._rows_index: dict[int, list[int]] | None = None
        self._owner_arr: NDArray[np.intp] | None = None
        self._prefetched: dict[int, _Request] = {}

    def add_craft(self) -> int:
        """One more craft, with no tracks yet; returns its index."""
        self.n_craft += 1
        self._time.append(None)
        self._radar.append(None)
        self._tentative.append({})
        return self.n_craft - 1

    def reset_craft(self, craft: int) -> None:
        """Clear the tracks of one craft (the others keep theirs)."""
        self.reset_crafts([craft])

    def reset_crafts(self, crafts: Sequence[int]) -> None:
        """Clear the tracks of several craft at once (the others keep theirs, in their order)."""
        if len(crafts) == 0:
            return
        for craft in crafts:
            self._time[craft] = None
            self._tentative[craft] = {}
            self._prefetched.pop(craft, None)
        if self._owner:
            clear = np.zeros(self.n_craft, dtype=bool)
            clear[np.asarray(crafts, dtype=np.intp)] = True
            remove = clear[np.asarray(self._owner, dtype=np.intp)]
            if remove.any():
                self._remove_rows(remove)

    def slice(
        self, offset: int, n: int, sensor_range: float | None = None, measurement_sigma: float | None = None
    ) -> BankSlice:
        """Craft ``offset .. offset + n - 1`` as the bank of one env (their tracks cleared first).

        ``sensor_range`` (m) and ``measurement_sigma`` (m): that env's radar, when it differs
        from the bank's (envs of random scenarios share one bank; each track then carries its
        craft's fix variance).
        """
        if not (0 <= offset and offset + n <= self.n_craft):
            raise ValueError(f"slice [{offset}, {offset + n}) is outside the bank's {self.n_craft} craft")
        radar = None
        if sensor_range is not None or measurement_sigma is not None:
            radar = (
                self.sensor_range if sensor_range is None else finite_positive("sensor_range", sensor_range),
                self.params.measurement_sigma
                if measurement_sigma is None
                else finite_positive("measurement_sigma", measurement_sigma),
            )
        self.reset_crafts(range(offset, offset + n))
        for craft in range(offset, offset + n):
            self._radar[craft] = radar
        self._sliced = self._sliced or radar is not None
        return BankSlice(self, offset, n)

    def _radar_of(self, craft: int) -> tuple[float, float]:
        """(radar range m, filter sigma m) of a craft."""
        radar = self._radar[craft]
        return (self.sensor_range, self.params.measurement_sigma) if radar is None else radar

    def view(self, craft: int) -> BankTracker:
        """Craft ``craft``'s tracker (the :class:`~marine_cas_env.tracking.base.Tracker` protocol)."""
        return BankTracker(self, craft)

    def prefetch(self, requests: dict[int, tuple[float, Sequence[RadarContact], FloatArray]]) -> None:
        """Run the coming updates of several craft as one batched cycle.

        ``requests`` maps craft to the ``(time, contacts, own_position)`` its own tracker is
        about to be given (one time for all). The update is done now; each craft's next
        :meth:`BankTracker.update` with exactly these inputs (same time and position, the same
        contacts object) then only takes the result. Nothing is done (and nothing raised) when
        the times differ or an input is invalid: the craft's own updates then do the work.
        """
        times = {float(t) for t, _, _ in requests.values()}
        if len(times) != 1:
            return
        n = self.n_craft
        contacts: list[Sequence[RadarContact]] = [()] * n
        positions: list[object] = [None] * n
        active = [False] * n
        for i, (_, c, pos) in requests.items():
            contacts[i], positions[i], active[i] = c, pos, True
        try:
            self.update(times.pop(), contacts, positions, active)
        except ValueError:
            return
        self._prefetched = {
            i: _Request(float(t), c, float(pos[0]), float(pos[1])) for i, (t, c, pos) in requests.items()
        }

    def update_craft(
        self, craft: int, time: float, contacts: Sequence[RadarContact], own_position: ArrayLike
    ) -> None:
        """The update of one craft's tracker (taken from :meth:`prefetch` when it was done there)."""
        done = self._prefetched.pop(craft, None)
        if done is not None and done.matches(time, contacts, own_position):
            return
        n = self.n_craft
        all_contacts: list[Sequence[RadarContact]] = [()] * n
        positions: list[object] = [None] * n
        all_contacts[craft], positions[craft] = contacts, own_position
        self.update(time, all_contacts, positions, [i == craft for i in range(n)])

    @property
    def n_tracks(self) -> int:
        """Number of confirmed tracks of all craft."""
        return len(self._ids)

    # ------------------------------------------------------------------ update
    def update(
        self,
        time: float | Sequence[float],
        contacts: Sequence[Sequence[RadarContact]],
        own_positions: ArrayLike,
        active: Sequence[bool] | NDArray[np.bool_] | None = None,
    ) -> None:
        """Advance the tracks of the active craft to ``time`` and fuse each craft's contacts.

        Args:
            time: the scan time (s), after each active craft's previous update: one for all
                craft, or one per craft (the craft of several envs in one bank, each env on its
                own clock).
            contacts: per craft, the contacts of its own radar (``n_craft`` sequences).
            own_positions: per craft ``[x, y]`` (m), shape (n_craft, 2).
            active: which craft update (default all).

        Raises:
            ValueError: as :meth:`IMMTracker.update`, for any active craft; or inputs of the
                wrong length.
        """
        n = self.n_craft
        if len(contacts) != n or len(own_positions) != n:
            raise ValueError(f"need contacts and own_positions for each of the {n} craft")
        live = np.ones(n, dtype=bool) if active is None else np.array([bool(a) for a in active], dtype=bool)
        if len(live) != n:
            raise ValueError(f"active must have {n} entries, got {len(live)}")
        per_craft = isinstance(time, (list, tuple, np.ndarray))
        if per_craft and len(time) != n:  # type: ignore[arg-type]
            raise ValueError(f"time must be one number or one per craft ({n}), got {len(time)} values")  # type: ignore[arg-type]
        owns: dict[int, FloatArray] = {}
        times: dict[int, float] = {}
        fixes: dict[int, dict[int, RadarContact]] = {}
        for i in np.flatnonzero(live).tolist():
            t_i = time[i] if per_craft else time  # type: ignore[index]
            times[i], owns[i] = check_update_inputs(t_i, self._time[i], own_positions[i])
            fixes[i] = parse_fixes(times[i], contacts[i])
        if self._ids:
            self._fuse(times, live, fixes)
        for i in owns:
            self._time[i] = times[i]
        self._delete_stale(times, live, owns)
        self._collect_tentative(times, owns, fixes)

    def tracks(self, craft: int) -> list[TrackEstimate]:
        """Current estimates of craft ``craft``'s confirmed tracks, ordered by track id."""
        rows = self._owner_rows().get(craft)
        if not rows:
            return []
        return make_estimates(
            rows,
            self._ids,
            float(self._time[craft]),  # type: ignore[arg-type]
            self._radius,
            self._last_seen,
            self._estimates(),
            self.omega_grid,
        )

    def track_slots(self, crafts: Sequence[int]) -> tuple[NDArray[np.intp], FloatArray, FloatArray, FloatArray]:
        """The numbers of :meth:`tracks` of several craft as arrays, without the estimate objects.

        Returns ``counts`` (C,), the number of tracks of each craft of ``crafts``, and for their
        tracks (craft by craft in the order of ``crafts``, each craft's ordered by track id as in
        :meth:`tracks`) the positions (T, 2) (m), velocities ``v (cos theta, sin theta)`` (T, 2)
        (m/s) and radii (T,) (m): bit for bit the ``position``, ``velocity`` and ``radius`` of the
        :class:`TrackEstimate` objects :meth:`tracks` would build.
        """
        c = len(crafts)
        if not self._ids or c == 0:
            return np.zeros(c, dtype=np.intp), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
        rank = np.full(self.n_craft, -1, dtype=np.intp)
        rank[np.asarray(crafts, dtype=np.intp)] = np.arange(c)
        row_rank = rank[np.asarray(self._owner, dtype=np.intp)]
        rows = np.flatnonzero(row_rank >= 0)
        # Craft by craft, each by track id; lexsort is stable, so equal ids keep bank order as
        # in make_estimates' stable sort.
        order = rows[np.lexsort((np.asarray(self._ids)[rows], row_rank[rows]))]
        counts = np.bincount(row_rank[rows], minlength=c).astype(np.intp)
        x = self._combined_x()
        positions = x[order, :2]
        # The velocity as make_estimates computes it (Python floats, math.cos/sin), per track.
        velocities = np.array(
            [(v * math.cos(th), v * math.sin(th)) for th, v in x[order, 2:4].tolist()], dtype=float
        ).reshape(len(order), 2)
        radii = np.asarray(self._radius, dtype=float)[order]
        return counts, positions, velocities, radii

    # ------------------------------------------------------------------ internals
    def _estimates(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Combined estimates of every row (cached until the bank changes)."""
        if self._cache is None:
            if self._x_cache is None:
                self._cache = self.imm.estimates()
            else:  # the combination is at hand (_combined_x): only omega_hat is left
                x, p, mu = self._x_cache
                self._cache = (x, p, mu, self.imm.omega_hat)
        return self._cache

    def _combined_x(self) -> FloatArray:
        """The combined state ``x`` (T, 4) of every row: :meth:`_estimates`' first output, without
        its ``omega_hat`` (a product per craft group) when the estimates are not cached yet."""
        if self._cache is not None:
            return self._cache[0]
        if self._x_cache is None:
            mu = self.imm.mode_probabilities
            x, p = self.imm.combined(mu)
            self._x_cache = (x, p, mu)
        return self._x_cache[0]

    def _fuse(
        self, times: dict[int, float], live: NDArray[np.bool_], fixes: dict[int, dict[int, RadarContact]]
    ) -> None:
        """One IMM cycle for the rows of the active craft; ``dt`` is per row (its craft's)."""
        rows = np.flatnonzero(live[self._owner_array()]).tolist()
        if not rows:
            return
        z = np.zeros((len(rows), 2))
        has_fix = np.zeros(len(rows), dtype=bool)
        dts = []
        all_fixed = True
        for j, k in enumerate(rows):
            owner = self._owner[k]
            c = fixes[owner].get(self._ids[k])
            if c is not None:
                z[j] = c.position
                has_fix[j] = True
                self._radius[k] = float(c.radius)
            else:
                all_fixed = False
            dts.append(times[owner] - self._time[owner])  # type: ignore[operator]
        dt: float | FloatArray = dts[0] if all(d == dts[0] for d in dts) else np.array(dts)
        self._cache = self._x_cache = None
        fixed = None if all_fixed else has_fix  # None: every row has a fix (the same update, fewer checks)
        if len(rows) == len(self._ids):
            accepted = self.imm.step(dt, z, fixed)
        else:
            accepted = self._step_rows(np.array(rows), dt, z, fixed)
        for j in accepted.nonzero()[0]:
            self._last_seen[rows[j]] = times[self._owner[rows[j]]]

    def _step_rows(
        self, rows: NDArray[np.intp], dt: float | FloatArray, z: FloatArray, has_fix: NDArray[np.bool_] | None
    ) -> NDArray[np.bool_]:
        """:meth:`BatchedIMM.step` of some rows only (the others keep their state)."""
        sub = make_imm(self.params, circular=self._circular)
        sub.load_rows(self.imm, rows)  # x, P, log_mu, groups, variances and any per-row state
        accepted = sub.step(dt, z, has_fix)
        self.imm.store_rows(rows, sub)
        return accepted

    def _delete_stale(self, times: dict[int, float], live: NDArray[np.bool_], owns: dict[int, FloatArray]) -> None:
        """Delete the active craft's tracks that are unseen for too long or out of range."""
        if not self._ids:
            return
        rows = np.flatnonzero(live[self._owner_array()]).tolist()  # the rows of the craft in owns
        if not rows:
            return
        x = self._combined_x()
        # stale_rows of each craft, for all its rows at once (element-wise: the same numbers).
        own = np.array([owns[self._owner[k]] for k in rows])
        clocks = {times[i] for i in owns}
        t: float | FloatArray = (
            clocks.pop() if len(clocks) == 1 else np.array([times[self._owner[k]] for k in rows])
        )  # each row's craft clock (one number when all craft share it)
        ranges: float | FloatArray = self.sensor_range
        if self._sliced:
            ranges = np.array([self._radar_of(self._owner[k])[0] for k in rows])
        stale = stale_rows(
            t, [self._last_seen[k] for k in rows], x[rows], own.T, self.params.max_unseen, ranges
        )
        if stale.any():
            remove = np.zeros(len(self._ids), dtype=bool)
            remove[rows] = stale
            self._remove_rows(remove)

    def _remove_rows(self, remove: NDArray[np.bool_]) -> None:
        """Delete the rows where ``remove`` is true."""
        self._cache = self._x_cache = None
        self._rows_index = None
        self._owner_arr = None
        self.imm.remove_tracks(remove)
        keep = np.flatnonzero(~remove)
        self._owner = [self._owner[k] for k in keep]
        self._ids = [self._ids[k] for k in keep]
        self._last_seen = [self._last_seen[k] for k in keep]
        self._radius = [self._radius[k] for k in keep]

    def _collect_tentative(
        self, times: dict[int, float], owns: dict[int, FloatArray], fixes: dict[int, dict[int, RadarContact]]
    ) -> None:
        """Per active craft: tentative tracks, and the confirmed ones appended to the bank."""
        x0s, p0s, owners, variances = [], [], [], []
        rows_of = self._owner_rows()
        ids = self._ids
        for i, own in owns.items():
            fix = fixes[i]
            confirmed = {ids[k] for k in rows_of.get(i, ())}
            if not self._tentative[i] and confirmed.issuperset(fix):
                continue  # no tentative track and every fix is a confirmed track's: nothing to do
            t = times[i]
            sensor_range, sigma = self._radar_of(i)
            new = collect_tentative(
                self._tentative[i],
                fix,
                confirmed,
                t,
                own,
                sigma,
                self.params.init_fixes,
                self.params.max_unseen,
                sensor_range,
                self.params.init_inflation,
            )
            for track in new:
                x0s.append(track.x0)
                p0s.append(track.P0)
                owners.append(i)
                variances.append(sigma**2 if self._radar[i] is not None else None)
                self._owner.append(i)
                self._ids.append(track.contact_id)
                self._last_seen.append(t)
                self._radius.append(track.radius)
        if x0s:
            self._cache = self._x_cache = None
            self._rows_index = None
            self._owner_arr = None
            per_track = any(v is not None for v in variances) or self.imm.measurement_variances is not None
            self.imm.add_tracks(
                np.array(x0s),
                np.array(p0s),
                group=np.array(owners),
                measurement_variance=(
                    np.array([self.imm._r if v is None else v for v in variances]) if per_track else None
                ),
            )

    def _owner_array(self) -> NDArray[np.intp]:
        """The owning craft of every row as an array (rebuilt after rows are added or removed)."""
        if self._owner_arr is None or self._owner_arr.shape[0] != len(self._owner):
            self._owner_arr = np.asarray(self._owner, dtype=np.intp)
        return self._owner_arr

    def _owner_rows(self) -> dict[int, list[int]]:
        """Bank rows of each craft, in bank order (rebuilt after rows are added or removed)."""
        if self._rows_index is None:
            index: dict[int, list[int]] = {}
            for k, o in enumerate(self._owner):
                index.setdefault(o, []).append(k)
            self._rows_index = index
        return self._rows_index


@dataclass(frozen=True)
class _Request:
    """The inputs of a prefetched update of one craft."""

    time: float
    contacts: Sequence[RadarContact]
    x: float
    y: float

    def matches(self, time: float, contacts: Sequence[RadarContact], own_position: ArrayLike) -> bool:
        """Same time and own position, and the very same contacts object."""
        return (
            contacts is self.contacts
            and float(time) == self.time
            and float(own_position[0]) == self.x  # type: ignore[index]
            and float(own_position[1]) == self.y  # type: ignore[index]
        )


class BankSlice:
    """Craft ``offset .. offset + n - 1`` of a shared :class:`IMMTrackerBank`, used as one env's bank.

    The vector env keeps the IMM tracks of all its envs in one bank (one batched filter cycle
    per vector step, every env on its own clock: :meth:`IMMTrackerBank.update` with one time per
    craft); each env reads its own craft's tracks through its slice. :meth:`update` updates this
    env's craft alone (the lone env's path, used at an env's reset). Each craft's rows are a
    group of the filter, so its numbers are those of a bank of that craft alone.
    """

    def __init__(self, bank: IMMTrackerBank, offset: int, n: int) -> None:
        self.bank = bank
        self.offset = offset
        self.n_craft = n

    def update(
        self,
        time: float,
        contacts: Sequence[Sequence[RadarContact]],
        own_positions: ArrayLike,
        active: Sequence[bool] | NDArray[np.bool_] | None = None,
    ) -> None:
        """:meth:`IMMTrackerBank.update` of this slice's craft only."""
        total = self.bank.n_craft
        lo, n = self.offset, self.n_craft
        all_contacts: list[Sequence[RadarContact]] = [()] * total
        positions: list[object] = [None] * total
        live = [False] * total
        for i in range(n):
            all_contacts[lo + i] = contacts[i]
            positions[lo + i] = own_positions[i]  # type: ignore[index]
            live[lo + i] = True if active is None else bool(active[i])
        self.bank.update(time, all_contacts, positions, live)

    def tracks(self, craft: int) -> list[TrackEstimate]:
        """Craft ``craft``'s (index within the slice) current estimates, ordered by track id."""
        return self.bank.tracks(self.offset + craft)


class BankTracker:
    """One craft's tracker inside an :class:`IMMTrackerBank` (the ``Tracker`` protocol).

    It sees only what its craft gives it: :meth:`update` takes that craft's contacts and own
    position, :meth:`tracks` returns that craft's tracks. The numbers are bit-identical to an
    :class:`~marine_cas_env.tracking.imm.IMMTracker` of the same parameters fed the same inputs.
    """

    def __init__(self, bank: IMMTrackerBank, craft: int) -> None:
        self.bank = bank
        self.craft = craft

    def reset(self, rng: np.random.Generator) -> None:
        """Clear this craft's tracks (``rng`` is unused: the filter draws no random numbers)."""
        del rng
        self.bank.reset_craft(self.craft)

    def update(
        self, time: float, contacts: Sequence[RadarContact], own_position: NDArray[np.float64]
    ) -> None:
        """:meth:`IMMTracker.update` for this craft (see :meth:`IMMTrackerBank.prefetch`)."""
        self.bank.update_craft(self.craft, time, contacts, own_position)

    def tracks(self) -> list[TrackEstimate]:
        """This craft's current estimates, ordered by track id."""
        return self.bank.tracks(self.craft)


__all__ = ["BankSlice", "BankTracker", "IMMTrackerBank"]
