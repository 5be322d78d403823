"""Many worlds stepped as one set of arrays: the batched world step (docs/vector_env.md §5).

:class:`WorldBatch` lays the craft of B worlds out as the rows of one flat craft axis
(``F = sum_b n_b`` rows, world b owning rows ``offset_b .. offset_b + n_b - 1``) and their
dynamic obstacles and static polygon edges the same way. One :meth:`WorldBatch.step` then
advances every craft of every world with one call per dynamics model, evaluates every dynamic
obstacle at every sub-step time in one call, and runs the exact collision tests of
:class:`~marine_cas_env.core.world.World` over *pair lists* that never cross a world boundary:

* craft-obstacle pairs ``(i, k)`` with ``i`` and ``k`` in the same world, craft-major;
* ordered craft-craft pairs ``(i, j)``, ``i != j``, same world, craft-major;
* craft-edge pairs for the polygons whose bounding circle a craft can reach this step
  (``|p_i - c_s| - r_s <= u_max dt + R_i + 1``), craft-major, edges in their world order.

Per craft, the clearance is the minimum over its pairs and the nearest object the first pair
that reaches it (the lowest index, as ``argmin`` over the lone world's dense arrays). Every
operation is elementwise or a minimum, and the travelled distance is summed sequentially over
the sub-steps, so a world's report is the same, bit for bit, whether it is stepped alone
(:meth:`World.step` is a batch of one) or inside a batch of any size and composition.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.dynamics import Dynamics, make_dynamics
from marine_cas_env.core.geometry import point_segment_distance
from marine_cas_env.core.obstacles import fleet_states

World = Any
"""A :class:`marine_cas_env.core.world.World` (not imported: ``world`` imports this module)."""

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class StepReport:
    """What happened during one decision step.

    Attributes:
        collided_obstacle: (N,) craft that touched a dynamic obstacle this step.
        collided_static: (N,) craft that touched a static polygon this step.
        collided_vessel: (N,) craft that touched another craft this step.
        clearance_obstacle: (N,) minimum clearance to any dynamic obstacle over the step (m; inf if none).
        clearance_static: (N,) minimum clearance to any static polygon over the step (m; inf if none).
        clearance_vessel: (N,) minimum clearance to any other active craft over the step (m; inf if none).
        distance_travelled: (N,) path length sailed during the step (m).
        nearest_obstacle: (N,) index of the dynamic obstacle nearest to each craft over the
            step (the one that gives ``clearance_obstacle``; -1 if none).
        nearest_static: (N,) index of the static polygon nearest to each craft over the step
            (-1 if none within reach this step).
        nearest_vessel: (N,) index of the other craft nearest to each craft over the step (-1
            if none). With the ``collided_*`` flags these name what a craft hit.
    """

    collided_obstacle: BoolArray
    collided_static: BoolArray
    collided_vessel: BoolArray
    clearance_obstacle: FloatArray
    clearance_static: FloatArray
    clearance_vessel: FloatArray
    distance_travelled: FloatArray
    nearest_obstacle: NDArray[np.int64] | None = None
    nearest_static: NDArray[np.int64] | None = None
    nearest_vessel: NDArray[np.int64] | None = None

    @property
    def collided(self) -> BoolArray:
        """(N,) craft that collided with anything this step."""
        return self.collided_obstacle | self.collided_static | self.collided_vessel


@lru_cache(maxsize=1024)
def _local_pairs(na: int, nb: int, distinct: bool) -> tuple[IntArray, IntArray]:
    """All pairs ``(a, b)``, ``a < na``, ``b < nb``, a-major (without ``a == b`` if ``distinct``); read-only."""
    ia, ib = np.meshgrid(np.arange(na, dtype=np.intp), np.arange(nb, dtype=np.intp), indexing="ij")
    keep = (ia != ib) if distinct else np.ones(ia.shape, dtype=bool)
    first, second = ia[keep], ib[keep]
    first.flags.writeable = False
    second.flags.writeable = False
    return first, second


def _pairs(sizes_a: Sequence[int], sizes_b: Sequence[int], distinct: bool) -> tuple[IntArray, IntArray]:
    """Row pairs ``(a, b)`` within each world: world w's ``a`` rows times its ``b`` rows.

    Rows are global (offset by the earlier worlds' sizes); pairs are ``a``-major, ``b``
    ascending. ``distinct`` drops ``a == b`` (craft-craft pairs, where both lists are the same).
    """
    local = [_local_pairs(na, nb, distinct) for na, nb in zip(sizes_a, sizes_b, strict=True)]
    if not local:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    counts = [len(f) for f, _ in local]
    off_a = np.repeat(np.concatenate([[0], np.cumsum(sizes_a)[:-1]]).astype(np.intp), counts)
    off_b = np.repeat(np.concatenate([[0], np.cumsum(sizes_b)[:-1]]).astype(np.intp), counts)
    return np.concatenate([f for f, _ in local]) + off_a, np.concatenate([g for _, g in local]) + off_b


def _slots(world_of_row: IntArray, counts: Sequence[int], width: int) -> tuple[IntArray, NDArray[np.bool_]]:
    """(F, width) global rows of the items of each row's world, and which slots hold one.

    ``counts[b]`` items belong to world b, stored contiguously in world order; row i's slot j
    is item j of its world (padding slots point at row 0 of the items and are marked invalid).
    """
    counts_arr = np.asarray(counts, dtype=np.intp)
    first = np.concatenate([[0], np.cumsum(counts_arr)[:-1]]).astype(np.intp)[world_of_row]
    j = np.arange(width, dtype=np.intp)[None, :]
    valid = j < counts_arr[world_of_row][:, None]
    return np.where(valid, first[:, None] + j, 0), valid


def _group_min(
    values: FloatArray, owner: IntArray, n_rows: int
) -> tuple[FloatArray, IntArray]:
    """Per row ``r``: ``min(values[owner == r])`` (inf if none) and the first pair index reaching it (-1).

    ``owner`` is sorted (pairs are row-major), so each row's pairs are one contiguous run.
    """
    out = np.full(n_rows, np.inf)
    first = np.full(n_rows, -1, dtype=np.intp)
    if values.shape[0] == 0:
        return out, first
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    rows = owner[starts]
    group_min = np.minimum.reduceat(values, starts)
    counts = np.diff(np.r_[starts, values.shape[0]])
    hit = values == np.repeat(group_min, counts)
    position = np.where(hit, np.arange(values.shape[0]), values.shape[0])
    out[rows] = group_min
    first[rows] = np.minimum.reduceat(position, starts)
    return out, first


class WorldBatch:
    """The craft, obstacles and polygons of several worlds as flat arrays (see the module docstring).

    The worlds must share the decision period ``dt`` and the number of sub-steps (group them
    first: :func:`step_worlds` does). The layout is fixed at construction; the worlds' state
    (poses, velocities, actuator states, activity, clocks) is read at every :meth:`step` and
    written back into the worlds' own arrays, so each world stays a complete lone world.
    """

    def __init__(self, worlds: Sequence[World]) -> None:
        self.worlds = tuple(worlds)
        if not self.worlds:
            raise ValueError("a WorldBatch needs at least one world")
        first = self.worlds[0]
        self.dt = first.dt
        self.substeps = first.substeps
        for w in self.worlds:
            if w.dt != self.dt or w.substeps != self.substeps:
                raise ValueError(
                    f"worlds of one batch share dt and substeps: got ({w.dt}, {w.substeps}) and "
                    f"({self.dt}, {self.substeps}); step_worlds() groups them"
                )
        sizes = [w.n for w in self.worlds]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
        self.slices = [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:], strict=True)]
        self.n_rows = int(self.offsets[-1])
        self.world_of_row = np.repeat(np.arange(len(self.worlds)), sizes)
        self.radii = np.concatenate([w.radii for w in self.worlds])
        self.max_speed = np.concatenate([w.max_speed for w in self.worlds])
        self.max_yaw_rate = np.concatenate([w.max_yaw_rate for w in self.worlds])
        # Dynamics: one model object per name over the rows of every world that uses it.
        by_name: dict[str, list[tuple[int, int, IntArray]]] = {}
        for b, w in enumerate(self.worlds):
            for g, (idx, dyn) in enumerate(w._groups):
                by_name.setdefault(dyn.name, []).append((b, g, idx))
        self._groups: list[tuple[IntArray, Dynamics, list[tuple[int, int, IntArray]]]] = []
        for name, members in sorted(by_name.items()):
            rows = np.concatenate([idx + self.offsets[b] for b, _, idx in members]).astype(np.intp)
            params = [self.worlds[b].vessel_params[i] for b, _, idx in members for i in idx]
            self._groups.append((rows, make_dynamics(name, params), members))
        # Dynamic obstacles: the fleets' leg tables stacked (legs padded with never-active legs).
        counts = [w.fleet.count for w in self.worlds]
        self.n_obstacles = int(sum(counts))
        self.world_of_obstacle = np.repeat(np.arange(len(self.worlds)), counts)
        if self.n_obstacles:
            legs = max(w.fleet._t_start.shape[1] for w in self.worlds if w.fleet.count)
            self._t_start = np.full((self.n_obstacles, legs), np.inf)
            self._pose_start = np.zeros((self.n_obstacles, legs, 3))
            self._speed = np.zeros((self.n_obstacles, legs))
            self._omega = np.zeros((self.n_obstacles, legs))
            row = 0
            for w in self.worlds:
                f = w.fleet
                if f.count:
                    k = f._t_start.shape[1]
                    self._t_start[row : row + f.count, :k] = f._t_start
                    self._pose_start[row : row + f.count, :k] = f._pose_start
                    self._speed[row : row + f.count, :k] = f._speed
                    self._omega[row : row + f.count, :k] = f._omega
                    row += f.count
            self.obstacle_radii = np.concatenate([w.fleet.radii for w in self.worlds])
        # Slot tables: row i's slot j is obstacle j / craft j of row i's world (padding where
        # the world has fewer), so per-row minima are plain min / argmin over the slot axis and
        # the argmin is the world-local id. A lone world's tables are its dense (N, D) and (N, N).
        self._obs_slots, self._obs_valid = _slots(self.world_of_row, counts, max(counts))
        self._ves_slots, ves_valid = _slots(self.world_of_row, sizes, max(sizes))
        ves_valid[np.arange(self.n_rows), np.arange(self.n_rows) - self.offsets[self.world_of_row]] = False
        self._ves_valid = ves_valid
        self._single = len(self.worlds) == 1
        # Static polygons: global polygon rows, their edges, and the craft-polygon candidate pairs.
        # (the worlds' own concatenated edge arrays, World._edge_a / _edge_b / _edge_owner).
        n_polys = [len(w.static_obstacles) for w in self.worlds]
        with_polys = [w for w in self.worlds if w.static_obstacles]
        edge_count = (
            np.concatenate([np.bincount(w._edge_owner, minlength=len(w.static_obstacles)) for w in with_polys])
            if with_polys
            else np.zeros(0, dtype=np.intp)
        )
        edge_a = [w._edge_a for w in with_polys]
        edge_b = [w._edge_b for w in with_polys]
        centroids = [w._static_centroids for w in with_polys]
        poly_radii = [w._static_radii for w in with_polys]
        self._poly_offset = np.repeat(np.concatenate([[0], np.cumsum(n_polys)[:-1]]), n_polys).astype(np.intp)
        self._edge_count = edge_count.astype(np.intp)
        self._edge_start = np.concatenate([[0], np.cumsum(self._edge_count)[:-1]]).astype(np.intp)
        self._edge_a = np.concatenate(edge_a) if edge_a else np.zeros((0, 2))
        self._edge_b = np.concatenate(edge_b) if edge_b else np.zeros((0, 2))
        self._centroids = np.concatenate(centroids) if centroids else np.zeros((0, 2))
        self._poly_radii = np.concatenate(poly_radii) if poly_radii else np.zeros(0)
        self._sta_craft, self._sta_poly = _pairs(sizes, n_polys, distinct=False)
        self._poly_local = np.arange(len(edge_count), dtype=np.intp) - self._poly_offset

    # ------------------------------------------------------------------ state gather / scatter
    def obstacle_states(self, times: FloatArray) -> FloatArray:
        """All dynamic obstacles at per-world times ``times`` (K, B): (K, D_total, 5)."""
        t = times if self._single else times[:, self.world_of_obstacle]
        return fleet_states(self._t_start, self._pose_start, self._speed, self._omega, t)

    def step(self, u_refs: Sequence[FloatArray], r_refs: Sequence[FloatArray]) -> list[StepReport]:
        """Advance every world one decision step (``World.step`` of each; see its docstring).

        Args:
            u_refs, r_refs: per world, the (n_b,) surge-speed (m/s) and yaw-rate (rad/s)
                references.

        Returns:
            One :class:`~marine_cas_env.core.world.StepReport` per world, in order.
        """
        worlds = self.worlds
        k_sub = self.substeps
        u_ref = np.concatenate(u_refs) if len(worlds) > 1 else np.asarray(u_refs[0], dtype=float)
        r_ref = np.concatenate(r_refs) if len(worlds) > 1 else np.asarray(r_refs[0], dtype=float)
        eta = np.concatenate([w.eta for w in worlds]) if len(worlds) > 1 else worlds[0].eta
        nu = np.concatenate([w.nu for w in worlds]) if len(worlds) > 1 else worlds[0].nu
        active = np.concatenate([w.active for w in worlds]) if len(worlds) > 1 else worlds[0].active
        # Saturation (np.minimum/maximum: np.clip's values, without its call overhead).
        u_ref = np.minimum(np.maximum(u_ref, 0.0), self.max_speed)
        r_ref = np.minimum(np.maximum(r_ref, -self.max_yaw_rate), self.max_yaw_rate)
        h = self.dt / k_sub
        samples = np.empty((k_sub + 1, self.n_rows, 2))
        new_eta = np.empty_like(eta)  # every row belongs to one dynamics group
        new_nu = np.empty_like(nu)
        for rows, dyn, members in self._groups:
            internal = (
                np.concatenate([worlds[b]._internal[g] for b, g, _ in members])
                if len(members) > 1
                else worlds[members[0][0]]._internal[members[0][1]]
            )
            e, v, internal, group_samples = dyn.advance(eta[rows], nu[rows], internal, u_ref[rows], r_ref[rows], h, k_sub)
            new_eta[rows] = e
            new_nu[rows] = v
            samples[:, rows] = group_samples
            row = 0
            for b, g, idx in members:
                worlds[b]._internal[g] = internal[row : row + len(idx)]
                row += len(idx)
        frozen = ~active
        if frozen.any():
            new_eta[frozen] = eta[frozen]
            new_nu[frozen] = 0.0
            samples[:, frozen] = eta[frozen, :2]
        if self._single:
            times = (worlds[0].time + h * np.arange(k_sub + 1))[:, None]  # (K + 1, 1)
        else:
            t0 = np.array([w.time for w in worlds])
            times = t0[None, :] + (h * np.arange(k_sub + 1))[:, None]  # (K + 1, B): t0 + h k per world
        reports = self._collisions(samples, times, active)
        if self._single:
            w = worlds[0]
            w.eta[...] = new_eta
            w.nu[...] = new_nu
            w.time = w.time + self.dt
            w._trail.append(samples[-1].copy())
            return reports
        for b, (w, sl) in enumerate(zip(worlds, self.slices, strict=True)):
            w.eta[...] = new_eta[sl]
            w.nu[...] = new_nu[sl]
            w.time = float(t0[b]) + self.dt
            w._trail.append(samples[-1, sl].copy())
        return reports

    # ------------------------------------------------------------------ exact collision tests
    def _collisions(self, samples: FloatArray, times: FloatArray, active: NDArray[np.bool_]) -> list[StepReport]:
        """Exact clearances of every world over the sub-step samples (K, F, 2) at ``times`` (K, B)."""
        f = self.n_rows
        steps = np.diff(samples, axis=0)
        # Sequential sum over the sub-steps (cumsum), the same for any number of rows.
        travelled = np.sqrt(steps[..., 0] ** 2 + steps[..., 1] ** 2).cumsum(axis=0)[-1]
        inf = np.full(f, np.inf)
        none = np.full(f, -1, dtype=np.int64)
        # Dynamic obstacles: min over time of the centre distance, then subtract the radii.
        clearance_obs = inf
        near_obs = none
        if self.n_obstacles:
            obs = self.obstacle_states(times)  # (K, D, 5)
            if self._single:  # dense (N, D), no gather
                ox, oy, r_obs = obs[:, None, :, 0], obs[:, None, :, 1], self.obstacle_radii[None, :]
            else:
                slots = self._obs_slots
                ox, oy, r_obs = obs[:, slots, 0], obs[:, slots, 1], self.obstacle_radii[slots]
            dx = samples[:, :, None, 0] - ox  # (K, F, slots)
            dy = samples[:, :, None, 1] - oy
            surface = np.sqrt((dx * dx + dy * dy).min(axis=0)) - r_obs
            if not self._single:
                surface = np.where(self._obs_valid, surface, np.inf)
            near_obs = surface.argmin(axis=1).astype(np.int64)
            if not self._single:
                near_obs = np.where(self._obs_valid[:, 0], near_obs, -1)
            clearance_obs = surface.min(axis=1) - self.radii
        # Other craft of the same world.
        clearance_ves = inf
        near_ves = none
        if self._ves_slots.shape[1] > 1:
            if self._single:
                jx, jy, r_j = samples[:, None, :, 0], samples[:, None, :, 1], self.radii[None, :]
            else:
                slots = self._ves_slots
                jx, jy, r_j = samples[:, slots, 0], samples[:, slots, 1], self.radii[slots]
            dx = samples[:, :, None, 0] - jx  # (K, F, slots)
            dy = samples[:, :, None, 1] - jy
            gap = np.sqrt((dx * dx + dy * dy).min(axis=0)) - self.radii[:, None] - r_j
            pair_ok = self._ves_valid & active[:, None] & (active[None, :] if self._single else active[self._ves_slots])
            gap = np.where(pair_ok, gap, np.inf)
            clearance_ves = gap.min(axis=1)
            near_ves = np.where(np.isfinite(clearance_ves), gap.argmin(axis=1), -1).astype(np.int64)
        # Static polygons: only the edges of polygons that can be reached this step.
        clearance_sta = inf
        near_sta = none
        if self._single and self._edge_a.shape[0]:
            # One world: its dense (craft, edge) arrays, the same per-pair arithmetic.
            w = self.worlds[0]
            reach = self.max_speed * self.dt + self.radii + 1.0
            cx = samples[0, :, None, 0] - w._static_centroids[None, :, 0]
            cy = samples[0, :, None, 1] - w._static_centroids[None, :, 1]
            near = np.sqrt(cx * cx + cy * cy) - w._static_radii[None] <= reach[:, None]  # (N, S)
            if near.any():
                edge_mask = near[:, w._edge_owner]  # (N, E)
                d = point_segment_distance(samples[:, :, None, :], w._edge_a[None, None], w._edge_b[None, None])
                d = np.where(edge_mask[None], d, np.inf).min(axis=0)  # (N, E)
                clearance_sta = d.min(axis=1) - self.radii
                owner = w._edge_owner[d.argmin(axis=1)]
                near_sta = np.where(np.isfinite(clearance_sta), owner, -1).astype(np.int64)
        elif self._sta_craft.shape[0]:
            sc, sp = self._sta_craft, self._sta_poly
            reach = self.max_speed * self.dt + self.radii + 1.0
            cx = samples[0, sc, 0] - self._centroids[sp, 0]
            cy = samples[0, sc, 1] - self._centroids[sp, 1]
            near = np.sqrt(cx * cx + cy * cy) - self._poly_radii[sp] <= reach[sc]
            if near.any():
                craft, poly = sc[near], sp[near]
                counts = self._edge_count[poly]
                total = int(counts.sum())
                run_start = np.repeat(np.cumsum(counts) - counts, counts)
                edge = np.repeat(self._edge_start[poly], counts) + (np.arange(total) - run_start)
                edge_craft = np.repeat(craft, counts)
                d = point_segment_distance(
                    samples[:, edge_craft, :], self._edge_a[edge][None], self._edge_b[edge][None]
                ).min(axis=0)
                best, first = _group_min(d, edge_craft, f)
                clearance_sta = best - self.radii
                owner = np.repeat(poly, counts)[np.where(first >= 0, first, 0)]
                local = self._poly_local[owner]
                near_sta = np.where(np.isfinite(clearance_sta), local, -1).astype(np.int64)
        if not active.all():
            clearance_obs = np.where(active, clearance_obs, np.inf)
            clearance_sta = np.where(active, clearance_sta, np.inf)
            clearance_ves = np.where(active, clearance_ves, np.inf)
            travelled = np.where(active, travelled, 0.0)
        hit_obs = clearance_obs <= 0.0
        hit_sta = clearance_sta <= 0.0
        hit_ves = clearance_ves <= 0.0
        if self._single:
            return [
                StepReport(
                    hit_obs, hit_sta, hit_ves, clearance_obs, clearance_sta, clearance_ves, travelled,
                    near_obs, near_sta, near_ves,
                )
            ]
        return [
            StepReport(
                collided_obstacle=hit_obs[sl],
                collided_static=hit_sta[sl],
                collided_vessel=hit_ves[sl],
                clearance_obstacle=clearance_obs[sl],
                clearance_static=clearance_sta[sl],
                clearance_vessel=clearance_ves[sl],
                distance_travelled=travelled[sl],
                nearest_obstacle=near_obs[sl],
                nearest_static=near_sta[sl],
                nearest_vessel=near_ves[sl],
            )
            for sl in self.slices
        ]

    def refresh_obstacle_memos(self) -> None:
        """Evaluate every world's dynamic obstacles at its current time in one call and memoise them.

        The radar and metrics of each world then read :meth:`World.obstacle_states` from the memo.
        """
        if not self.n_obstacles:
            return
        now = np.array([[w.time for w in self.worlds]])
        states = self.obstacle_states(now)[0]
        row = 0
        for w in self.worlds:
            c = w.fleet.count
            w._obstacle_memo = (w.fleet, w.time, states[row : row + c].copy())
            row += c


def step_worlds(
    worlds: Sequence[World],
    u_refs: Sequence[FloatArray],
    r_refs: Sequence[FloatArray],
    cache: dict[tuple[int, ...], WorldBatch] | None = None,
) -> list[StepReport]:
    """:meth:`World.step` of every world in ``worlds``, batched (one :class:`WorldBatch` per (dt, substeps)).

    ``cache`` (optional) keeps the batches between calls, keyed by the worlds' identities, so
    a batch whose worlds did not change is not laid out again.
    """
    groups: dict[tuple[float, int], list[int]] = {}
    for b, w in enumerate(worlds):
        groups.setdefault((w.dt, w.substeps), []).append(b)
    reports: list[StepReport | None] = [None] * len(worlds)
    live_keys = set()
    for members in groups.values():
        key = tuple(id(worlds[b]) for b in members)
        live_keys.add(key)
        batch = cache.get(key) if cache is not None else None
        if batch is None or any(x is not y for x, y in zip(batch.worlds, (worlds[b] for b in members), strict=True)):
            batch = WorldBatch([worlds[b] for b in members])
            if cache is not None:
                cache[key] = batch
        for b, report in zip(members, batch.step([u_refs[b] for b in members], [r_refs[b] for b in members]), strict=True):
            reports[b] = report
        batch.refresh_obstacle_memos()
    if cache is not None:
        for key in [k for k in cache if k not in live_keys]:
            del cache[key]
    return [r for r in reports if r is not None]
