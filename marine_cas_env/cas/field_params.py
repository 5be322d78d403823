"""Parameters of the harmonic potential field, its panels, its streamlines and the local planner
(docs/design.md §4.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class FieldParams:
    """Parameters of the harmonic field, its streamlines and the local planner (SI units).

    Field:
        sink_strength: ``lambda_g`` (m^2/s), < 0. Only ratios matter to the path; it may be
            strengthened automatically (see the module docstring).
        kappa: target ratio ``sum lambda_j L_j / (-lambda_g)`` in (0, 1); docs/design.md §4.4: 0.2 to 0.5.
        stream_speed: ``U`` (m/s) >= 0 of the optional uniform stream; keep 0 or small.
        stream_angle: ``alpha`` (rad, CCW from +x); None points the stream from the start to
            the goal (the start must then be given to the field).
        max_panel_length: longest panel (m).
        min_panel_length: floor (m) on the panel length that the thickness rule may ask for.
        thickness_factor: panels are no longer than this times the local body thickness / gap.
        max_panels: refuse to build systems larger than this (ValueError).
        leak_refinements: rounds of halving the panels where the solved field flows into the
            obstacle between control points (near panel joints); 0 disables.
        leak_tolerance: inflow stretches (m) shorter than this are accepted.
        min_normal_speed_fraction: ``f``, floor on ``c`` as a fraction of
            ``kappa (-lambda_g) / s_1`` (its value for a far goal and no stream).

    Streamlines:
        step: integration step (m), about 0.5 m (docs/design.md §4.4); also the default resampling spacing.
        min_step_fraction: smallest local step as a fraction of ``step``.
        max_turn_per_step: direction change (rad) within one step above which it is halved.
        length_budget_factor, length_budget_margin: a streamline may be at most
            ``factor |goal - start| + margin`` (m) long before it is declared unreachable.
        goal_tolerance: the goal is reached within this distance (m); at least ``step``.
        stagnation_speed_fraction: ``|v|`` below this times the sink speed at the start,
            ``|lambda_g| / (2 pi |start - goal|)``, counts as stagnation.
        stagnation_perturbation: sideways push (m) off a stagnation point (to starboard).
        max_perturbations: pushes allowed per streamline before giving up.
        resample_spacing: arc-length spacing (m) of the returned points; None: ``step``.

    Local planner:
        goal_clearance: a rejoin goal must be at least this far (m) outside every obstacle;
            otherwise it is moved further along the path.
        goal_search_step: arc-length step (m) of that search along the path.
        start_clearance: a start inside an obstacle is moved this far (m) outside its nearest
            boundary before integrating.
    """

    sink_strength: float = -10.0
    kappa: float = 0.3
    stream_speed: float = 0.0
    stream_angle: float | None = None
    max_panel_length: float = 2.0
    min_panel_length: float = 0.05
    thickness_factor: float = 1.0
    max_panels: int = 1500
    leak_refinements: int = 6
    leak_tolerance: float = 0.1
    min_normal_speed_fraction: float = 0.05
    step: float = 0.5
    min_step_fraction: float = 1.0 / 16.0
    max_turn_per_step: float = math.radians(30.0)
    length_budget_factor: float = 3.0
    length_budget_margin: float = 10.0
    goal_tolerance: float = 1.0
    stagnation_speed_fraction: float = 1e-3
    stagnation_perturbation: float = 1.0
    max_perturbations: int = 3
    resample_spacing: float | None = None
    goal_clearance: float = 1.0
    goal_search_step: float = 0.5
    start_clearance: float = 0.5

    def __post_init__(self) -> None:
        def finite(name: str) -> float:
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"FieldParams.{name} must be finite, got {value!r}")
            return value

        if finite("sink_strength") >= 0.0:
            raise ValueError("FieldParams.sink_strength (lambda_g) must be < 0 (a sink)")
        if not 0.0 < finite("kappa") < 1.0:
            raise ValueError("FieldParams.kappa must lie in (0, 1) for condition (8)")
        if finite("stream_speed") < 0.0:
            raise ValueError("FieldParams.stream_speed (U) must be >= 0")
        if self.stream_angle is not None:
            finite("stream_angle")
        positive = (
            "max_panel_length",
            "min_panel_length",
            "thickness_factor",
            "step",
            "max_turn_per_step",
            "length_budget_factor",
            "goal_tolerance",
            "stagnation_perturbation",
            "goal_search_step",
            "start_clearance",
            "leak_tolerance",
        )
        for name in positive:
            if finite(name) <= 0.0:
                raise ValueError(f"FieldParams.{name} must be > 0")
        if self.min_panel_length > self.max_panel_length:
            raise ValueError("FieldParams.min_panel_length must not exceed max_panel_length")
        if not 0.0 < finite("min_step_fraction") <= 1.0:
            raise ValueError("FieldParams.min_step_fraction must lie in (0, 1]")
        if not 0.0 < finite("min_normal_speed_fraction") < 1.0:
            raise ValueError("FieldParams.min_normal_speed_fraction must lie in (0, 1)")
        if not 0.0 < finite("stagnation_speed_fraction") < 1.0:
            raise ValueError("FieldParams.stagnation_speed_fraction must lie in (0, 1)")
        for name in ("length_budget_margin", "goal_clearance"):
            if finite(name) < 0.0:
                raise ValueError(f"FieldParams.{name} must be >= 0")
        if self.max_turn_per_step >= math.pi:
            raise ValueError("FieldParams.max_turn_per_step must be < pi")
        for name, least in (("max_panels", 1), ("max_perturbations", 0), ("leak_refinements", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
                raise ValueError(f"FieldParams.{name} must be an integer >= {least}")
        if self.resample_spacing is not None and finite("resample_spacing") <= 0.0:
            raise ValueError("FieldParams.resample_spacing must be > 0 or None")

    @property
    def spacing(self) -> float:
        """Arc-length spacing (m) of returned paths."""
        return self.step if self.resample_spacing is None else float(self.resample_spacing)
