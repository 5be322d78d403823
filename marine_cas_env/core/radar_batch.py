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

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.core.sensor import contact_lists, detected_fixes, near_pairs, pairs_within

FloatArray = NDArray[np.float64]


def mark_static_seen(worlds: Sequence[Any]) -> None:
    """Step 1 for every world: OR this scan's static polygons in range into ``static_seen``."""
    rows_all: list[NDArray[np.intp]] = []
    points: list[FloatArray] = []
    starts: list[NDArray[np.intp]] = []
    counts: list[NDArray[np.intp]] = []
    ranges: list[NDArray[np.float64]] = []
    edge_a: list[FloatArray] = []
    edge_b: list[FloatArray] = []
    targets: list[tuple[Any, NDArray[np.intp], NDArray[np.intp], int]] = []
    base = 0
    pairs = 0
    for world in worlds:
        if not world.static_obstacles or world.static_seen.all():
            continue
        xy = world.eta[:, :2]
        max_range = world.radar.params.max_range
        rows, polys = near_pairs(xy, world._static_centroids, world._static_radii, max_range, world.static_seen)
        if rows.shape[0] == 0:
            continue
        first, count = world._static_edge_tables()
        targets.append((world, rows, polys, pairs))
        points.append(xy[rows])
        starts.append(first[polys] + base)
        counts.append(count[polys])
        ranges.append(np.full(rows.shape[0], max_range))
        rows_all.append(rows)
        edge_a.append(world._edge_a)
        edge_b.append(world._edge_b)
        base += world._edge_a.shape[0]
        pairs += rows.shape[0]
    if not targets:
        return
    if len(targets) == 1:
        within = pairs_within(points[0], starts[0], counts[0], edge_a[0], edge_b[0], float(ranges[0][0]))
    else:
        within = pairs_within(
            np.concatenate(points),
            np.concatenate(starts),
            np.concatenate(counts),
            np.concatenate(edge_a),
            np.concatenate(edge_b),
            np.concatenate(ranges),
        )
    for world, rows, polys, lo in targets:
        world.static_seen[rows, polys] |= within[lo : lo + rows.shape[0]]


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
