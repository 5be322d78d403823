"""The radar scans of many worlds at once (docs/vector_env.md §5).

:meth:`World.scan_radar <marine_cas_env.core.world.World.scan_radar>` is :func:`scan_worlds`
of that world alone, and the vector env scans all its envs' worlds with one call, so there is
one radar code. Per world, in the lone order:

1. static polygons: the (craft, polygon) pairs not yet seen whose bounding circle comes within
   the radar range are tested exactly (signed polygon distance ``<= max_range``,
   :func:`~marine_cas_env.core.sensor.pairs_within`) and marked seen;
2. dynamic obstacles: the world's true obstacle states at its clock; if a scan is due, its own
   generator draws ``n d 2`` standard normals then ``n d`` uniforms
   (:meth:`~marine_cas_env.core.sensor.Radar.draw`), exactly as a lone scan;
3. the fixes ``z = p + sigma n`` of the pairs in range and detected
   (:func:`~marine_cas_env.core.sensor.detected_fixes`), one :class:`RadarContact` per fix, in
   (craft, obstacle id) order; craft that are gone get none.

Steps 1 and 3 run over the stacked pairs of all worlds; every operation is element-wise per
pair or a minimum / integer count per pair, so a world's contacts are bit for bit those of its
lone scan whatever the other worlds are.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.batch_index import block_pairs
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.sensor import contact_lists, detected_fixes, near_pairs, pairs_within

FloatArray = NDArray[np.float64]


def mark_static_seen(worlds: Sequence[Any]) -> None:
    """Step 1 for every world: OR this scan's static polygons in range into ``static_seen``."""
    todo = [w for w in worlds if w.static_obstacles and not w.static_seen.all()]
    if not todo:
        return
    if len(todo) == 1:
        world = todo[0]
        xy = world.eta[:, :2]
        max_range = world.radar.params.max_range
        rows, polys = near_pairs(xy, world._static_centroids, world._static_radii, max_range, world.static_seen)
        if rows.shape[0]:
            first, count = world._static_edge_tables()
            world.static_seen[rows, polys] |= pairs_within(
                xy[rows], first[polys], count[polys], world._edge_a, world._edge_b, max_range
            )
        return
    # All worlds' (craft, polygon) pairs: the bounding-circle gate of near_pairs, then the
    # exact test of pairs_within, over the stacked pairs.
    n = np.array([w.n for w in todo], dtype=np.intp)
    polys = np.array([len(w.static_obstacles) for w in todo], dtype=np.intp)
    row, poly, block = block_pairs(n, polys)
    xy = np.concatenate([w.eta[:, :2] for w in todo])
    max_range = np.array([w.radar.params.max_range for w in todo])[block]
    gap = np.linalg.norm(
        xy[row] - np.concatenate([w._static_centroids for w in todo])[poly], axis=1
    ) - np.concatenate([w._static_radii for w in todo])[poly]
    known = np.concatenate([w.static_seen.reshape(-1) for w in todo])
    near = np.flatnonzero((gap <= max_range) & ~known)
    if near.shape[0] == 0:
        return
    tables = [w._static_edge_tables() for w in todo]
    edge_counts = np.array([w._edge_a.shape[0] for w in todo], dtype=np.intp)
    first = np.concatenate([t[0] for t in tables]) + np.repeat(np.cumsum(edge_counts) - edge_counts, polys)
    count = np.concatenate([t[1] for t in tables])
    q = poly[near]
    within = pairs_within(
        xy[row[near]], first[q], count[q],
        np.concatenate([w._edge_a for w in todo]), np.concatenate([w._edge_b for w in todo]), max_range[near],
    )
    seen = near[within]
    if seen.shape[0]:
        row_base = (np.cumsum(n) - n)[block[seen]]
        poly_base = (np.cumsum(polys) - polys)[block[seen]]
        for w, i, k in zip(block[seen].tolist(), (row[seen] - row_base).tolist(), (poly[seen] - poly_base).tolist(), strict=True):
            todo[w].static_seen[i, k] = True


def scan_worlds(worlds: Sequence[Any], rngs: Sequence[np.random.Generator]) -> list[list[list[RadarContact]]]:
    """Every world's radar contacts at its current time: per world, one list per craft."""
    mark_static_seen(worlds)
    out: list[list[list[RadarContact]]] = []
    craft_xy: list[FloatArray] = []
    obstacle_xy: list[FloatArray] = []
    normals: list[FloatArray] = []
    draws: list[FloatArray] = []
    craft_of: list[NDArray[np.intp]] = []
    obstacle_of: list[NDArray[np.intp]] = []
    parts: list[tuple[int, int, int]] = []  # (world, first pair, first craft row)
    rows = 0
    obstacles_seen = 0
    pairs = 0
    for w, (world, rng) in enumerate(zip(worlds, rngs, strict=True)):
        n = world.n
        out.append([[] for _ in range(n)])
        states = world.obstacle_states()
        d = states.shape[0]
        drawn = world.radar.draw(world.time, n, d, rng)
        if drawn is None:
            continue
        craft, obstacle = world._radar_pairs(d)
        parts.append((w, pairs, rows))
        craft_xy.append(world.eta[:, :2])
        obstacle_xy.append(states[:, :2])
        normals.append(drawn[0])
        draws.append(drawn[1])
        craft_of.append(craft + rows)
        obstacle_of.append(obstacle + obstacles_seen)
        rows += n
        obstacles_seen += d
        pairs += n * d
    if not parts:
        return out
    if len(parts) == 1:
        world = worlds[parts[0][0]]
        params = world.radar.params
        found, fixes = detected_fixes(
            craft_xy[0][craft_of[0]], obstacle_xy[0][obstacle_of[0]], normals[0], draws[0],
            params.noise_sigma, params.max_range**2, params.detection_probability,
        )
        lists = out[parts[0][0]]
        craft_ids = craft_of[0][found].tolist()
        contact_lists(lists, craft_ids, obstacle_of[0][found].tolist(), fixes, float(world.time),
                      params.noise_sigma, world.fleet.radii.tolist())
        _drop_inactive(world, lists)
        return out
    pair_craft = np.concatenate(craft_of)
    pair_obstacle = np.concatenate(obstacle_of)
    sizes = np.diff([p[1] for p in parts] + [pairs])
    owner = np.repeat(np.arange(len(parts)), sizes)
    sigma = np.array([worlds[w].radar.params.noise_sigma for w, _, _ in parts])
    range_sq = np.array([worlds[w].radar.params.max_range ** 2 for w, _, _ in parts])
    p_detect = np.array([worlds[w].radar.params.detection_probability for w, _, _ in parts])
    found, fixes = detected_fixes(
        np.concatenate(craft_xy)[pair_craft],
        np.concatenate(obstacle_xy)[pair_obstacle],
        np.concatenate(normals),
        np.concatenate(draws),
        sigma[owner][:, None],
        range_sq[owner],
        p_detect[owner],
    )
    if found.shape[0] == 0:
        return out
    part_of = owner[found]
    part_first_row = np.array([p[2] for p in parts])
    part_first_obstacle = np.cumsum([0] + [a.shape[0] for a in obstacle_xy])[:-1]
    local_craft = (pair_craft[found] - part_first_row[part_of]).tolist()
    local_obstacle = (pair_obstacle[found] - part_first_obstacle[part_of]).tolist()
    radii = np.concatenate([worlds[w].fleet.radii for w, _, _ in parts])[pair_obstacle[found]].tolist()
    times = [float(worlds[w].time) for w, _, _ in parts]
    sigmas = sigma.tolist()
    bounds = np.searchsorted(part_of, np.arange(len(parts) + 1)).tolist()
    for k, (w, _, _) in enumerate(parts):
        lo, hi = bounds[k], bounds[k + 1]
        if lo == hi:
            continue
        lists = out[w]
        contact_lists(
            lists, local_craft[lo:hi], local_obstacle[lo:hi], fixes[lo:hi],
            [times[k]] * (hi - lo), [sigmas[k]] * (hi - lo), radii[lo:hi],
        )
        _drop_inactive(worlds[w], lists)
    return out


def _drop_inactive(world: Any, lists: list[list[RadarContact]]) -> None:
    """Craft that are gone get no contacts (their draws were made, as in a lone scan)."""
    active = world.active
    if not active.all():
        for i in np.flatnonzero(~active).tolist():
            lists[i] = []
