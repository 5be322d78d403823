"""Benchmark: the harmonic potential field (panel method) and its streamlines (docs/design.md §4.4).

Scene: three round obstacles (regular 16-gons of radius 4 m, so 16 panels each, 48 in all)
between a start and a goal 60 m apart. Rows:

* panel geometry: :func:`build_panels` (union clipping, thickness rule) for the 3 polygons;
* panel solve: assembling the 48 x 48 influence matrix and solving it for the automatic
  ``V_i`` (two right-hand sides) on fixed panels, without leak refinement;
* full field build: :class:`HarmonicField` with the defaults (geometry, solve, leak rounds);
* field velocity at 1 and at 1000 points;
* one streamline from the start to the goal (RK2, 0.5 m step, resampled);
* 100 streamlines integrated as one batch;
* :func:`plan_local_path`: goal search on the path, field build and streamline;
* polygon operations as the CAS runs them (``cas/polygon_ops.py``: the offsets as a GEOS union
  of pieces with circumscribed chords, the convex hull by GEOS, the union boundary of
  overlapping obstacles hand-written) against the plain shapely 2 call for the same job in the
  same run, with their ratio: inflating a concave polygon, sweeping a disk along a predicted
  track, the union boundary of overlapping obstacles, a convex hull. Shapely is called as the
  hot path would call it (from vertex arrays to vertex arrays).

Each figure is the median over ``--repeats`` timings of ``--number`` calls. BLAS runs on one
thread (``OPENBLAS_NUM_THREADS=1`` etc., set before numpy loads unless already set): the CAS
solves one small system per craft and re-plan, and multi-threaded OpenBLAS on a busy machine
makes a 126 x 126 solve 100x slower.

Usage::

    python benchmarks/bench_cas_field.py [--repeats 15] [--number 20]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import timeit  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from marine_cas_env.cas.polygon_ops import (  # noqa: E402
    convex_hull_points,
    inflate_polygon,
    swept_disk_polygon,
    union_pieces,
)
from marine_cas_env.cas.potential_field import (  # noqa: E402
    FieldParams,
    HarmonicField,
    build_panels,
    plan_local_path,
    streamline,
    streamlines,
)


def scene() -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Three 16-gons (radius 4 m), a goal and a start 60 m west of it."""
    ang = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    centres = [(-12.0, 1.0), (2.0, 7.0), (6.0, -8.0)]
    obstacles = [np.column_stack([cx + 4.0 * np.cos(ang), cy + 4.0 * np.sin(ang)]) for cx, cy in centres]
    return obstacles, np.array([30.0, 0.0]), np.array([-30.0, 0.5])


def median_seconds(fn: Callable[[], object], repeats: int, number: int) -> float:
    """Median seconds per call over ``repeats`` timings of ``number`` calls."""
    fn()
    return statistics.median(t / number for t in timeit.repeat(fn, repeat=repeats, number=number))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--number", type=int, default=20)
    args = parser.parse_args()
    obstacles, goal, start = scene()
    panels = build_panels(obstacles)
    bare = FieldParams(leak_refinements=0)
    field = HarmonicField(obstacles, goal)
    rng = np.random.default_rng(0)
    many = rng.uniform([-40.0, -30.0], [40.0, 30.0], (1000, 2))
    starts = rng.uniform([-40.0, -30.0], [-20.0, 30.0], (100, 2))
    path = np.array([[-40.0, 0.0], [40.0, 0.0]])
    gammas = np.array([0.0, 80.0])
    one = streamline(field, start)
    r, n = args.repeats, args.number
    rows = [
        (f"panel geometry ({panels.count} panels)", median_seconds(lambda: build_panels(obstacles), r, n)),
        (
            f"panel solve ({panels.count} panels)",
            median_seconds(lambda: HarmonicField(obstacles, goal, bare, panels=panels), r, n),
        ),
        (
            f"full field build ({field.panels.count} panels after leak refinement)",
            median_seconds(lambda: HarmonicField(obstacles, goal), r, n),
        ),
        ("field velocity, 1 point", median_seconds(lambda: field.velocity(start), r, 10 * n)),
        ("field velocity, 1000 points", median_seconds(lambda: field.velocity(many), r, n)),
        (
            f"one streamline ({one.length:.0f} m, {len(one.points)} points)",
            median_seconds(lambda: streamline(field, start), r, max(1, n // 4)),
        ),
        ("100 streamlines, one batch", median_seconds(lambda: streamlines(field, starts), max(3, r // 3), 1)),
        (
            "plan_local_path (goal search + build + streamline)",
            median_seconds(
                lambda: plan_local_path(start, 0.0, path, gammas, 70.0, obstacles), r, max(1, n // 4)
            ),
        ),
    ]
    print("| case | median time |")
    print("|---|---:|")
    for label, sec in rows:
        print(f"| {label} | {sec * 1e3:.3f} ms |")
    print()
    print("| polygon operation | marine_cas_env | plain shapely 2 call | shapely / marine_cas_env |")
    print("|---|---:|---:|---:|")
    for label, ours, theirs in polygon_rows(obstacles, r, n):
        print(f"| {label} | {ours * 1e3:.3f} ms | {theirs * 1e3:.3f} ms | {theirs / ours:.3f} |")


def polygon_rows(obstacles: list[np.ndarray], r: int, n: int) -> list[tuple[str, float, float]]:
    """(operation, hand-written seconds, shapely seconds): each pair does the same job.

    The round joins use the same angular step (pi / 8, ``quad_segs=4``). The package's
    offsets put their chords tangent to the circles, so they contain every point within the
    margin; GEOS's buffer puts its vertices on the circle, so its chords cut up to
    ``margin (1 - cos(pi / 16))`` (2 % of the margin) inside it (docs/architecture.md §4).
    """
    import shapely

    concave = np.array(
        [
            [0.0, 0.0],
            [30.0, 0.0],
            [30.0, 20.0],
            [18.0, 20.0],
            [18.0, 6.0],
            [12.0, 6.0],
            [12.0, 20.0],
            [0.0, 20.0],
        ]
    )
    t = np.linspace(0.0, 60.0, 61)
    track = np.column_stack([t, 8.0 * np.sin(t / 15.0)])
    overlapping = [*obstacles, obstacles[1] + np.array([3.0, -2.0])]
    cloud = np.random.default_rng(1).normal(size=(200, 2)) * 10.0

    def shapely_inflate() -> np.ndarray:
        return shapely.get_coordinates(shapely.Polygon(concave).buffer(4.0, quad_segs=4).exterior)

    def shapely_swept() -> np.ndarray:
        return shapely.get_coordinates(shapely.LineString(track).buffer(5.0, quad_segs=4).exterior)

    def shapely_union() -> np.ndarray:
        return shapely.get_coordinates(shapely.boundary(shapely.union_all(shapely.polygons(overlapping))))

    def shapely_hull() -> np.ndarray:
        return shapely.get_coordinates(shapely.convex_hull(shapely.multipoints(cloud)))

    return [
        (
            "inflate a concave 8-gon by 4 m",
            median_seconds(lambda: inflate_polygon(concave, 4.0), r, n),
            median_seconds(shapely_inflate, r, n),
        ),
        (
            "disk of 5 m swept along a 61-point track",
            median_seconds(lambda: swept_disk_polygon(track, 5.0), r, n),
            median_seconds(shapely_swept, r, n),
        ),
        (
            f"union boundary of {len(overlapping)} overlapping 16-gons",
            median_seconds(lambda: union_pieces(overlapping), r, n),
            median_seconds(shapely_union, r, n),
        ),
        (
            "convex hull of 200 points",
            median_seconds(lambda: convex_hull_points(cloud), r, n),
            median_seconds(shapely_hull, r, n),
        ),
    ]


if __name__ == "__main__":
    main()
