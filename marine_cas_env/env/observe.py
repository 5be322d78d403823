"""Observations of many envs at once: the rows of every craft of every env in one set of arrays.

The lone env observes with :func:`observation_rows` of itself alone, and the vector env with
all its envs, so there is one observation code (the layout is in
:mod:`marine_cas_env.env.observation`). The craft of all envs are the rows ``F = sum_b n_b``
of each block:

* own block: element-wise on the stacked per-craft state;
* teammate and obstacle slots: each craft's received broadcasts and confirmed tracks padded to
  the widest craft of the batch (padding is ``present = False``, sorted last and zeroed, so a
  craft's slots do not depend on the others');
* sectors: each ray against the edges of its own env's polygons, over (craft, edge) pairs of
  polygons whose bounding circle comes within ``sector_range + 1`` m of the craft (a farther
  edge can only be hit beyond the range, which is capped), reduced by a per-craft minimum; one
  env alone tests all its edges at once (:func:`~marine_cas_env.core.geometry.ray_segment_ranges`,
  the same per-pair arithmetic).

Every entry is element-wise per craft or a minimum, and the coordination sum is taken at the
craft's own env's width, so a craft's observation is the same bit for bit in a batch of any
size and composition.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.batch_index import block_pairs, expand_ranges
from marine_cas_env.core.geometry import ray_segment_ranges
from marine_cas_env.env.observation import (
    CURVATURE_LOOKAHEAD,
    ObservationLayout,
    obstacle_block,
    teammate_block,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

SECTOR_MARGIN = 1.0
"""Extra distance (m) beyond ``sector_range`` within which a polygon's edges are ray-tested."""


def ray_ranges_over_pairs(
    origins: FloatArray,
    directions: FloatArray,
    seg_a: FloatArray,
    seg_b: FloatArray,
    pair_row: IntArray,
    pair_edge: IntArray,
    max_range: float,
) -> FloatArray:
    """(F, S) distance along each row's rays to the nearest of its paired segments, capped at ``max_range``.

    ``origins`` (F, 2), ``directions`` (F, S, 2) unit vectors, segments ``seg_a``/``seg_b``
    (E, 2); pair ``q`` tests row ``pair_row[q]`` against segment ``pair_edge[q]`` (``pair_row``
    sorted). Per pair and ray, :func:`~marine_cas_env.core.geometry.ray_segment_ranges`'s
    solution of ``o + t d = a + s (b - a)`` (t >= 0, s in [0, 1]), the same operations.
    """
    f, s_count = directions.shape[0], directions.shape[1]
    out = np.full((f, s_count), max_range)
    if pair_row.shape[0] == 0:
        return out
    a = seg_a[pair_edge]
    e = seg_b[pair_edge] - a  # (Q, 2)
    d = directions[pair_row]  # (Q, S, 2)
    w = a - origins[pair_row]  # (Q, 2)
    ex, ey = e[:, None, 0], e[:, None, 1]
    wx, wy = w[:, None, 0], w[:, None, 1]
    denom = d[..., 0] * ey - d[..., 1] * ex  # (Q, S)
    parallel = np.abs(denom) < 1e-12
    safe = np.where(parallel, 1.0, denom)
    t = (wx * ey - wy * ex) / safe
    u = (wx * d[..., 1] - wy * d[..., 0]) / safe
    hit = ~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    t = np.where(hit, t, np.inf)
    starts = np.flatnonzero(np.concatenate(([True], pair_row[1:] != pair_row[:-1])))
    out[pair_row[starts]] = np.minimum(np.minimum.reduceat(t, starts, axis=0), max_range)
    return out


def _sector_pairs(envs: Sequence[Any], xy: FloatArray, offsets: IntArray, reach: float) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
    """Segments of every env's polygons and the (row, edge) pairs within ``reach`` of the rows.

    A craft's pairs are the edges of its own env's polygons whose bounding circle comes within
    ``reach``: ``sqrt(dx^2 + dy^2) - r_bound <= reach``; rows ascending, edges in world order.
    """
    worlds = [(b, env._world) for b, env in enumerate(envs) if env._world.static_obstacles]
    empty = np.zeros(0, dtype=np.intp)
    if not worlds:
        return np.zeros((0, 2)), np.zeros((0, 2)), empty, empty
    n = np.array([w.n for _, w in worlds], dtype=np.intp)
    polys = np.array([len(w.static_obstacles) for _, w in worlds], dtype=np.intp)
    row, poly, block = block_pairs(n, polys)
    row += (offsets[[b for b, _ in worlds]] - (np.cumsum(n) - n))[block]  # rows of the batch
    c = np.concatenate([w._static_centroids for _, w in worlds])
    radii = np.concatenate([w._static_radii for _, w in worlds])
    gap = np.sqrt((xy[row, 0] - c[poly, 0]) ** 2 + (xy[row, 1] - c[poly, 1]) ** 2) - radii[poly]
    near = np.flatnonzero(gap <= reach)
    tables = [w._static_edge_tables() for _, w in worlds]
    edges_before = np.cumsum([w._edge_a.shape[0] for _, w in worlds])
    edges_before -= np.array([w._edge_a.shape[0] for _, w in worlds])
    first = np.concatenate([t[0] for t in tables]) + np.repeat(edges_before, polys)
    count = np.concatenate([t[1] for t in tables])
    edges, pair = expand_ranges(first[poly[near]], count[poly[near]])
    seg_a = np.concatenate([w._edge_a for _, w in worlds])
    seg_b = np.concatenate([w._edge_b for _, w in worlds])
    return seg_a, seg_b, row[near][pair], edges


def _zero_beyond_env_width(block: FloatArray, counts: Sequence[int], sizes: Sequence[int]) -> None:
    """Zero (+0.0) the slots of each row beyond its env's widest craft (``counts`` per row).

    A lone env's slot arrays are as wide as its own widest craft, and the slots past that are
    ``np.zeros``; in a batch they are padding of other envs' width, so they are reset to the
    same +0.0 here (the masked product there could be -0.0).
    """
    per_env = np.maximum.reduceat(np.asarray(counts), np.concatenate([[0], np.cumsum(sizes)[:-1]]))
    width = np.repeat(per_env, sizes)
    block[width[:, None] <= np.arange(block.shape[1])[None, :]] = 0.0


def _padded_slots(
    rows: Sequence[Sequence[Any]], fields: Callable[[Any], tuple[Any, Any, float]]
) -> tuple[int, FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Each row's items (broadcasts or tracks) as padded slot arrays.

    ``fields(item)`` gives its world-frame position and velocity (2,) and one scalar. Returns
    the width (the longest row), positions and velocities (F, width, 2), scalars (F, width) and
    the mask of the slots that hold an item (F, width); padding is zeros.
    """
    width = max((len(r) for r in rows), default=0)
    pos = np.zeros((len(rows), width, 2))
    vel = np.zeros((len(rows), width, 2))
    scalar = np.zeros((len(rows), width))
    ok = np.zeros((len(rows), width), dtype=bool)
    at_row: list[int] = []
    at_slot: list[int] = []
    values: list[tuple[Any, Any, Any, Any, Any]] = []
    for i, items in enumerate(rows):
        for j, item in enumerate(items):
            p, v, c = fields(item)
            at_row.append(i)
            at_slot.append(j)
            values.append((p[0], p[1], v[0], v[1], c))
    if values:  # one float64 table of the items' numbers (exact copies), scattered at once
        table = np.array(values, dtype=float)
        pos[at_row, at_slot] = table[:, 0:2]
        vel[at_row, at_slot] = table[:, 2:4]
        scalar[at_row, at_slot] = table[:, 4]
        ok[at_row, at_slot] = True
    return width, pos, vel, scalar, ok


def _lookahead_curvature(envs: Sequence[Any], single: bool) -> list[float] | FloatArray:
    """Each craft's path curvature ``CURVATURE_LOOKAHEAD`` m ahead, at ``min(gamma + 20, L)`` (1/m).

    Craft of a batch that share a path object (envs of one fixed scenario) are evaluated in one
    call of its ``curvature`` (element-wise: the same numbers as one call per craft).
    """
    if single:
        env = envs[0]
        return [
            float(p.curvature(min(g + CURVATURE_LOOKAHEAD, p.length)))
            for p, g in zip(env.vessel_paths, env._gamma, strict=True)
        ]
    groups: dict[int, tuple[Any, list[int], list[float]]] = {}
    row = 0
    for env in envs:
        for p, g in zip(env.vessel_paths, env._gamma.tolist(), strict=True):
            entry = groups.get(id(p))
            if entry is None:
                entry = groups[id(p)] = (p, [], [])
            entry[1].append(row)
            entry[2].append(min(g + CURVATURE_LOOKAHEAD, p.length))
            row += 1
    out = np.empty(row)
    for p, rows, s in groups.values():
        out[rows] = p.curvature(np.array(s))
    return out


def _track_slots(
    envs: Sequence[Any], single: bool
) -> tuple[list[int], int, FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Every craft's confirmed tracks as padded slots: per-row counts, then :func:`_padded_slots`'s outputs.

    When the envs' trackers are slices of one shared bank (the vector env with the IMM), the
    slots are filled from the bank's arrays (:meth:`~marine_cas_env.tracking.bank.IMMTrackerBank.track_slots`,
    the same numbers as the track objects', which are then not built); otherwise from each
    craft's :class:`~marine_cas_env.tracking.base.TrackEstimate` objects.
    """
    bank = None if single else _shared_bank(envs)
    if bank is None:
        tracks = [t for env in envs for t in env._tracks]
        width, pos, vel, rad, ok = _padded_slots(tracks, lambda tr: (tr.position, tr.velocity, tr.radius))
        return [len(t) for t in tracks], width, pos, vel, rad, ok
    crafts = [env._bank.offset + i for env in envs for i in range(env._world.n)]
    counts, flat_pos, flat_vel, flat_rad = bank.track_slots(crafts)
    f = len(crafts)
    width = int(counts.max()) if f else 0
    pos = np.zeros((f, width, 2))
    vel = np.zeros((f, width, 2))
    rad = np.zeros((f, width))
    ok = np.zeros((f, width), dtype=bool)
    if flat_rad.shape[0]:
        row = np.repeat(np.arange(f), counts)
        slot = np.arange(flat_rad.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
        pos[row, slot] = flat_pos
        vel[row, slot] = flat_vel
        rad[row, slot] = flat_rad
        ok[row, slot] = True
    return counts.tolist(), width, pos, vel, rad, ok


def _shared_bank(envs: Sequence[Any]) -> Any:
    """The tracker bank every env's tracker is a slice of (``BankSlice``), or None."""
    bank = None
    for env in envs:
        view = env._bank
        owner = getattr(view, "bank", None)
        if owner is None or not hasattr(view, "offset") or (bank is not None and owner is not bank):
            return None
        bank = owner
    return bank


def observation_rows(envs: Sequence[Any]) -> list[NDArray[np.float32]]:
    """The (n_b, obs_dim) float32 observation rows of each env's craft (all envs share one layout).

    ``envs`` are :class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv` after their
    state update of this step (path state, sensing and communication done).
    """
    layout: ObservationLayout = envs[0].observation_layout
    single = len(envs) == 1
    if single:  # a lone env: its own arrays, no stacking
        env0 = envs[0]
        worlds = [env0._world]
        sizes = [env0._world.n]
        f = sizes[0]
        offsets = np.array([0, f], dtype=np.intp)
        w0 = env0._world
        eta, nu, velocities = w0.eta, w0.nu, w0.velocities()
        gamma, path_length, heading_error = env0._gamma, env0._path_length, env0._heading_error
        action, limits, cross, curv, speed_factor = (
            env0._action, env0._own_limits, env0._cross_track, env0._curvature, env0._speed_factor
        )
        mission_speed: float | FloatArray = env0.scenario.mission_speed
    else:
        worlds = [env._world for env in envs]
        sizes = [w.n for w in worlds]
        f = sum(sizes)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)

        def stack(name: str, source: Sequence[Any]) -> FloatArray:
            return np.concatenate([getattr(x, name) for x in source])

        eta, nu = stack("eta", worlds), stack("nu", worlds)
        velocities = np.concatenate([w.velocities() for w in worlds])
        gamma, path_length, heading_error = stack("_gamma", envs), stack("_path_length", envs), stack("_heading_error", envs)
        action, limits, cross, curv, speed_factor = (
            stack("_action", envs), stack("_own_limits", envs), stack("_cross_track", envs),
            stack("_curvature", envs), stack("_speed_factor", envs),
        )
        mission_speed = np.repeat([env.scenario.mission_speed for env in envs], sizes)
    xy = eta[:, :2]
    headings = eta[:, 2]
    obs = np.zeros((f, layout.size))
    own = obs[:, layout.own]
    own[:, 0:3] = nu
    own[:, 3:5] = action
    own[:, 5:8] = limits
    own[:, 8] = cross
    own[:, 9] = np.sin(heading_error)
    own[:, 10] = np.cos(heading_error)
    own[:, 11] = curv
    own[:, 12] = _lookahead_curvature(envs, single)
    own[:, 13] = path_length - gamma
    own[:, 14] = gamma / path_length
    own[:, 16] = mission_speed
    own[:, 17] = speed_factor
    # Teammates, from each craft's inbox only.
    inboxes = [list(inbox.values()) for w in worlds for inbox in w.comms.inbox[: w.n]]
    width, m_pos, m_vel, m_gam, m_ok = _padded_slots(
        inboxes,
        lambda msg: (msg.position, (msg.speed * math.cos(msg.heading), msg.speed * math.sin(msg.heading)), msg.gamma),
    )
    # Coordination error: the sum over a craft's broadcasts. numpy sums fewer than 8 terms in
    # order, so the padding's trailing zeros leave it unchanged; from 8 on it sums pairwise in
    # blocks that depend on the width, so each env's rows are then summed at its own width.
    lead = np.where(m_ok, gamma[:, None] - m_gam, 0.0)
    if single or width < 8:
        own[:, 15] = lead.sum(axis=1)
    else:
        for b in range(len(envs)):
            lo, hi = int(offsets[b]), int(offsets[b + 1])
            own_width = max((len(inboxes[i]) for i in range(lo, hi)), default=0)
            own[lo:hi, 15] = lead[lo:hi, :own_width].sum(axis=1)
    mates = teammate_block(xy, headings, velocities, gamma, m_pos, m_vel, m_gam, m_ok, layout.m)
    if not single and width:
        _zero_beyond_env_width(mates, [len(b) for b in inboxes], sizes)
    obs[:, layout.teammates] = mates.reshape(f, -1)
    # Tracked obstacles, from each craft's own tracker.
    counts, width, t_pos, t_vel, t_rad, t_ok = _track_slots(envs, single)
    slots = obstacle_block(xy, headings, velocities, t_pos, t_vel, t_rad, t_ok, layout.k)
    if not single and width:
        _zero_beyond_env_width(slots, counts, sizes)
    obs[:, layout.obstacles] = slots.reshape(f, -1)
    # Sectors: free range to the own env's polygons.
    if layout.s:
        bearings = headings[:, None] + layout.sector_angles[None, :]
        directions = np.stack([np.cos(bearings), np.sin(bearings)], axis=-1)
        if single:  # one env: every ray against all its edges (the same numbers, fewer calls)
            world = worlds[0]
            obs[:, layout.sectors] = ray_segment_ranges(xy, directions, world._edge_a, world._edge_b, layout.sector_range)
        else:
            seg_a, seg_b, rows, edges = _sector_pairs(envs, xy, offsets, layout.sector_range + SECTOR_MARGIN)
            obs[:, layout.sectors] = ray_ranges_over_pairs(
                xy, directions, seg_a, seg_b, rows, edges, layout.sector_range
            )
    obs = np.clip(obs, layout.low, layout.high).astype(np.float32)
    if single:
        return [obs]
    return [obs[int(a) : int(b)] for a, b in zip(offsets[:-1], offsets[1:], strict=True)]
