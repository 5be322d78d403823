"""Colours and sizes of the env's drawings, shared by the frame renderer and the static plots.

Colour-blind-safe agent colours (cycled by agent index), land, water, obstacle and text
colours, the hull outline in body coordinates, and the two sizes that make craft visible in
scenes of hundreds of metres: hulls are drawn at least ``MIN_HULL_PX`` pixels long, and
velocity arrows show ``ARROW_SECONDS`` of motion. matplotlib is imported inside :func:`rgba` only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


AGENT_COLOURS: tuple[str, ...] = (
    "#1f77b4",  # blue
    "#2ca02c",  # green
    "#8e44ad",  # purple
    "#e377c2",  # pink
    "#17becf",  # cyan
    "#8c564b",  # brown
    "#bcbd22",  # olive
    "#34495e",  # slate
)
"""Craft colours, in agent order (cycled); reds and oranges are kept for obstacles and overlays."""

OBSTACLE_COLOUR = "#c0392b"
OBSTACLE_EDGE = "#7b241c"
LAND_FACE = "#e8dcb5"
LAND_EDGE = "#9c8555"
WATER_COLOUR = "#f3f8fc"
GRID_COLOUR = "#e0e8f0"
NOMINAL_COLOUR = "#8e969e"
SENSOR_COLOUR = "#4f7fa8"
TEXT_COLOUR = "#24303b"
MUTED_TEXT = "#5b6773"
HULL_EDGE = "#17202a"
COLLISION_COLOUR = "#e3342f"

MIN_HULL_PX = 13.0
"""Smallest hull length drawn in the main view (pixels); hulls are enlarged to reach it."""

ARROW_SECONDS = 10.0
"""Velocity arrows show this many seconds of motion."""

HULL_OUTLINE = np.array(
    [
        [-0.50, -0.40],
        [-0.44, -0.50],
        [0.02, -0.50],
        [0.30, -0.30],
        [0.50, 0.00],
        [0.30, 0.30],
        [0.02, 0.50],
        [-0.44, 0.50],
        [-0.50, 0.40],
    ]
)
"""Hull outline in body coordinates (x bow, y port) per unit length and unit beam."""


def agent_colour(index: int) -> str:
    """The colour of agent ``index`` (cycling through :data:`AGENT_COLOURS`)."""
    return AGENT_COLOURS[index % len(AGENT_COLOURS)]


def rgba(colour: str, alpha: float) -> tuple[float, float, float, float]:
    from matplotlib.colors import to_rgba

    return to_rgba(colour, alpha)
