"""Index tables for rows of many worlds stacked in one array (docs/vector_env.md §5)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.intp]


def block_pairs(sizes_a: Sequence[int] | IntArray, sizes_b: Sequence[int] | IntArray) -> tuple[IntArray, IntArray, IntArray]:
    """Every pair ``(a, b)`` of rows within each block: block w's ``a`` rows times its ``b`` rows.

    Rows are global (offset by the earlier blocks' sizes); pairs are ordered by block, then
    ``a``, then ``b`` (the row-major order of each block's ``(n_a, n_b)`` table). Returns the
    ``a`` rows, the ``b`` rows and the block of each pair.
    """
    na = np.asarray(sizes_a, dtype=np.intp)
    nb = np.asarray(sizes_b, dtype=np.intp)
    total = na * nb
    block = np.repeat(np.arange(na.shape[0], dtype=np.intp), total)
    k = np.arange(int(total.sum()), dtype=np.intp) - np.repeat(np.cumsum(total) - total, total)
    width = nb[block]
    a = k // width + (np.cumsum(na) - na)[block]
    b = k % width + (np.cumsum(nb) - nb)[block]
    return a, b, block


def expand_ranges(starts: IntArray, counts: IntArray) -> tuple[IntArray, IntArray]:
    """Rows ``starts[q] .. starts[q] + counts[q] - 1`` of each item q, concatenated in order;
    returns those rows and the item of each."""
    item = np.repeat(np.arange(counts.shape[0], dtype=np.intp), counts)
    first = np.cumsum(counts) - counts
    rows = np.repeat(starts - first, counts) + np.arange(int(counts.sum()), dtype=np.intp)
    return rows, item
