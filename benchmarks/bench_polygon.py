"""Benchmark: polygon simplicity check, shapely 2 (GEOS) against the old pure-Python O(V^2) loop.

Both run in the same process on the same star-shaped simple polygons (the worst case for the
old loop: it tests every pair of non-adjacent edges before answering "simple"). The old check
lives only here, as the reference: a double loop over edge pairs with a strict orientation
test (it also missed pinches, repeated vertices and collinear overlaps, which the new check
rejects; see docs/reliability.md). The new one is
:func:`marine_cas_env.core.geometry.polygon_simplicity_problem`. The old loop is timed once per
size up to ``--max-old`` vertices (it takes minutes past that); the new check is the median of
``--repeats`` runs.

Usage::

    python benchmarks/bench_polygon.py [--sizes 100 300 1000 10000] [--max-old 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from marine_cas_env.core.geometry import polygon_simplicity_problem


def _old_segments_self_intersect(polygon: np.ndarray) -> bool:
    """The previous check (reference only): every pair of non-adjacent edges, strict crossing."""

    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    v = np.asarray(polygon, dtype=float)
    n = len(v)
    b = np.roll(v, -1, axis=0)
    for i in range(n):
        for j in range(i + 1, n):
            if (j + 1) % n == i or (i + 1) % n == j:
                continue
            d1, d2 = orient(v[j], b[j], v[i]), orient(v[j], b[j], b[i])
            d3, d4 = orient(v[i], b[i], v[j]), orient(v[i], b[i], b[j])
            if d1 * d2 < 0.0 and d3 * d4 < 0.0:
                return True
    return False


def star_polygon(n: int) -> np.ndarray:
    """A simple, non-convex star of ``n`` vertices (radius 100 m with 30 % ripple)."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = 100.0 * (1.0 + 0.3 * np.sin(7.0 * t))
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000, 10000])
    parser.add_argument("--max-old", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| vertices | old pure-Python (s) | shapely 2 / GEOS (s) | old / new |")
    print("|---:|---:|---:|---:|")
    for n in args.sizes:
        poly = star_polygon(n)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            assert polygon_simplicity_problem(poly) is None
            times.append(time.perf_counter() - t0)
        new = statistics.median(times)
        if n <= args.max_old:
            t0 = time.perf_counter()
            assert not _old_segments_self_intersect(poly)
            old = time.perf_counter() - t0
            print(f"| {n} | {old:.3g} | {new:.3g} | {old / new:.0f} |")
        else:
            print(f"| {n} | (not run) | {new:.3g} | - |")


if __name__ == "__main__":
    main()
