"""COLREG side bias for the harmonic-field re-plan: a virtual barrier on the port side (docs/design.md §4.6).

Beyond the paper (docs/design.md §4.6 allows it as an option): the paper's re-plan goes around the static
virtual obstacle on whichever side the harmonic field's streamline takes, which is the port
side about half of the time. COLREG asks the give-way craft to alter course to starboard in a
head-on situation (rule 14, pass port to port) and, when crossing, to keep out of the way of a
vessel on its starboard side by passing astern of it, never altering to port (rules 15, 16).

Both come down to "pass the obstacle's predicted sweep on its starboard end": in a head-on the
sweep lies along the own path and its starboard side is the craft's starboard; in a crossing
from starboard the target moves to port during the conflict, so the starboard end of its sweep
is where the target already was, i.e. astern of it. The bias adds a thin virtual obstacle, a
*barrier*, that closes the port side:

* ``n`` = left (port) unit normal of the own path at the conflict, ``t`` its tangent;
* the anchor ``a`` is the sweep point furthest to port, ``a = argmax_k (s_k - c) . n`` with ``c``
  the path point at the conflict;
* the barrier is the rectangle ``{a + u n + w t : -overlap <= u <= length, |w| <= half_width}``
  (overlap into the sweep so that the two touch, in metres).

Since the field's obstacles may overlap (the panel method handles unions), the streamline from
the craft to its rejoin point can then only pass on the starboard side. With a static polygon
or a teammate blocking that side the re-plan may fail; the CAS then falls back to speed
correction as usual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from marine_cas_env.cas import dense

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BarrierParams:
    """Size of the port-side barrier.

    Attributes:
        length: how far the barrier reaches to port beyond the sweep (m).
        half_width: half thickness of the barrier along the path (m).
        overlap: how far it reaches back into the sweep (m), so that they touch.
    """

    length: float = 60.0
    half_width: float = 2.0
    overlap: float = 2.0

    def __post_init__(self) -> None:
        for name in ("length", "half_width", "overlap"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"BarrierParams.{name} must be a number > 0 (m), got {value!r}")


def port_barrier(
    sweep: ArrayLike,
    path_point: ArrayLike,
    path_tangent: ArrayLike,
    params: BarrierParams | None = None,
) -> FloatArray:
    """The barrier polygon (4, 2), counter-clockwise (see the module docstring).

    Args:
        sweep: the obstacle's predicted positions over the conflict (K, 2) (m), or the vertices
            of its swept-disk polygon: the port-most point is taken.
        path_point: own path point ``c`` at the conflict (2,) (m).
        path_tangent: own path direction at the conflict (2,) (any length > 0).
        params: barrier size.

    Raises:
        ValueError: empty or non-finite sweep, zero tangent.
    """
    params = BarrierParams() if params is None else params
    pts = np.atleast_2d(np.asarray(sweep, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise ValueError("sweep must be a finite (K, 2) array with K >= 1")
    c = np.asarray(path_point, dtype=float).reshape(2)
    t = np.asarray(path_tangent, dtype=float).reshape(2)
    norm = float(np.hypot(*t))
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError(f"path_tangent must be a finite non-zero vector, got {t.tolist()}")
    t = t / norm
    n = np.array([-t[1], t[0]])  # port (left) normal
    anchor = pts[int(np.argmax(dense.matvec(pts - c, n)))]
    near = anchor - params.overlap * n
    far = anchor + params.length * n
    w = params.half_width * t
    # Counter-clockwise: with n = t rotated +90 deg, (near - w, near + w, far + w, far - w) turns left.
    return np.array([near - w, near + w, far + w, far - w])
