"""Geometry of the glyphs drawn for craft and tracks: hull outlines, covariance ellipses, arrows.

Pure numpy (no matplotlib): each function turns poses, covariances or vectors into the
vertices the renderer hands to its artists, so they are tested without drawing anything.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.rendering.style import HULL_OUTLINE

FloatArray = NDArray[np.float64]


def hull_polygons(eta: FloatArray, lengths: FloatArray, beams: FloatArray, scale: float = 1.0) -> FloatArray:
    """World-frame hull outlines (N, V, 2) of craft at poses ``eta`` (N, 3) [x, y, psi].

    ``lengths`` and ``beams`` are (N,) (m); ``scale`` enlarges every hull about its centre.
    """
    eta = np.asarray(eta, dtype=float).reshape(-1, 3)
    body = HULL_OUTLINE[None, :, :] * np.stack([lengths, beams], axis=1)[:, None, :] * scale
    c = np.cos(eta[:, 2])[:, None]
    s = np.sin(eta[:, 2])[:, None]
    x = c * body[..., 0] - s * body[..., 1] + eta[:, 0:1]
    y = s * body[..., 0] + c * body[..., 1] + eta[:, 1:2]
    return np.stack([x, y], axis=-1)


def covariance_ellipses(covs: FloatArray, n_sigma: float = 2.0) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Full axis lengths (m) and angle (deg) of the ``n_sigma`` ellipses of (K, 2, 2) covariances."""
    covs = np.asarray(covs, dtype=float).reshape(-1, 2, 2)
    if covs.shape[0] == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    sym = 0.5 * (covs + np.swapaxes(covs, 1, 2))
    vals, vecs = np.linalg.eigh(sym)
    vals = np.maximum(vals, 0.0)
    widths = 2.0 * n_sigma * np.sqrt(vals[:, 1])
    heights = 2.0 * n_sigma * np.sqrt(vals[:, 0])
    angles = np.degrees(np.arctan2(vecs[:, 1, 1], vecs[:, 0, 1]))
    return widths, heights, angles


def arrow_geometry(
    origins: FloatArray, vectors: FloatArray, head_length: float, head_width: float
) -> tuple[FloatArray, FloatArray]:
    """Shaft segments (K, 2, 2) and head triangles (K, 3, 2) of arrows from ``origins`` along ``vectors``.

    Head sizes are in data units; a head never exceeds 60 % of its arrow's length.
    """
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    vectors = np.asarray(vectors, dtype=float).reshape(-1, 2)
    length = np.linalg.norm(vectors, axis=1)
    safe = np.where(length > 1e-12, length, 1.0)
    direction = vectors / safe[:, None]
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    hl = np.minimum(head_length, 0.6 * length)
    hw = head_width * np.where(head_length > 0, hl / max(head_length, 1e-12), 0.0)
    tip = origins + vectors
    base = tip - direction * hl[:, None]
    shafts = np.stack([origins, base], axis=1)
    heads = np.stack([tip, base + normal * (0.5 * hw)[:, None], base - normal * (0.5 * hw)[:, None]], axis=1)
    return shafts, heads


def nice_length(target: float) -> float:
    """The largest 1-2-5 length not above ``target`` (m)."""
    if not (target > 0):
        return 1.0
    mag = 10.0 ** math.floor(math.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * mag <= target:
            return m * mag
    return mag
