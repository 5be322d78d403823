"""What a streamline integration returns, and the arc-length resampler of its points; shared by
the batched integrator (:mod:`marine_cas_env.cas.streamlines`) and the one-start one
(:mod:`marine_cas_env.cas.streamline_one`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Streamline:
    """A streamline path.

    Attributes:
        points: (P, 2) resampled by arc length (the first is the start, the last the goal if
            reached, else where integration stopped).
        reached: whether the goal was reached within the goal tolerance and the length budget.
        reason: what happened, in words.
        length: arc length (m) of the integrated path.
        perturbations: how many times it was pushed off a stagnation point.
    """

    points: FloatArray
    reached: bool
    reason: str
    length: float
    perturbations: int


def resample_polyline(points: FloatArray, spacing: float) -> FloatArray:
    """Polyline resampled at (nearly) uniform arc-length spacing, end points kept exactly."""
    seg = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-12])
    pts = points[keep]
    if len(pts) < 2:
        return pts.copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    n = max(1, int(math.ceil(s[-1] / spacing - 1e-9)))
    s_new = np.linspace(0.0, s[-1], n + 1)
    out = np.column_stack([np.interp(s_new, s, pts[:, 0]), np.interp(s_new, s, pts[:, 1])])
    out[0] = pts[0]
    out[-1] = pts[-1]
    return out
