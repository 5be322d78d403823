"""Sensor output types shared by the radar (producer) and the trackers (consumers)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class RadarContact:
    """One radar position fix of a dynamic obstacle.

    Attributes:
        contact_id: persistent id of the contact (perfect association by default).
        time: time of the fix (s, simulation clock).
        position: measured position [x, y] in the world frame (m), truth plus Gaussian noise.
        sigma: standard deviation of the position noise per axis (m).
        radius: reported extent of the contact (m), the obstacle's collision radius.
    """

    contact_id: int
    time: float
    position: NDArray[np.float64]
    sigma: float
    radius: float
