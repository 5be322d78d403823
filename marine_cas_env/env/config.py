"""Env configuration: every keyword of ``parallel_env(scenario, **config)`` is a field here."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

COLLISION_MODES = ("all", "agent", "none")
MISSING_ACTION_MODES = ("hold", "raise")
OUT_OF_BOUNDS_MODES = ("raise", "clip")


def _is_real(value: Any) -> bool:
    """A real number: int, float or a numpy scalar of those; not bool, str, complex or None."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _is_int(value: Any) -> bool:
    """An integer (Python or numpy), not a bool."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms; the reward is ``sum_k weight_k * term_k``.

    Terms (per agent, per step; see :mod:`marine_cas_env.env.rewards`):
        progress: gamma advance this step, counted only up to the coordinated schedule
            ``gamma_s(t) = gamma_s(0) + v_L t``, divided by ``v_L * dt`` (1 at mission speed on
            schedule; running ahead of the schedule earns nothing).
        cross_track: ``-|e| / 10 m`` (cross-track error to the craft's own path).
        formation: ``-mean_j |gamma_i - gamma_j| / 10 m`` over teammates.
        schedule: ``-|gamma_i - gamma_s| / 10 m`` (clipped at 50 m): early or late on the schedule.
        collision: ``-1`` on a step with a collision.
        near_miss: ``-(1 - clearance / d_nm)`` when the clearance to anything is below ``d_nm``.
        control_effort: ``-|a_t - a_{t-1}|^2 / 8`` (action change, in normalised units).
        clearance_polygon, clearance_vessel, clearance_teammate: ``-(1 - c / d_c)^2`` for the
            clearance ``c`` to the nearest polygon / non-team vessel / teammate below
            ``d_c = EnvConfig.clearance_distance``; shaping terms, 0 by default (docs/rewards.md).
        speed: ``-min(|dgamma/dt - v_L| / v_L, 1)``: speed along the path against the mission
            speed; a shaping term, 0 by default (docs/rewards.md).
    """

    progress: float = 1.0
    cross_track: float = 0.2
    formation: float = 0.2
    schedule: float = 0.2
    collision: float = 50.0
    near_miss: float = 1.0
    control_effort: float = 0.05
    clearance_polygon: float = 0.0
    clearance_vessel: float = 0.0
    clearance_teammate: float = 0.0
    speed: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (_is_real(value) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"reward weight {f.name!r} must be a finite number >= 0, got {value!r}")

    def as_dict(self) -> dict[str, float]:
        """Name -> weight."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class EnvConfig:
    """Options of :class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv`.

    Attributes:
        tracker: obstacle tracker behind the observation's obstacle features: ``"imm"``
            (batched IMM of EKFs, docs/design.md §4.1, default), ``"imm_filterpy"`` (the filterpy
            reference backend), ``"kf"`` (constant-velocity Kalman filter), ``"truth"``
            (ablation), or any name registered in :mod:`marine_cas_env.tracking.registry`.
        n_obstacle_slots: K, number of nearest tracked obstacles in the observation.
        n_teammate_slots: number of nearest teammates in the observation.
        n_sectors: number of static-obstacle range sectors around the craft.
        sector_range: maximum range of the static-obstacle sectors (m).
        collision_ends: ``"all"`` (a collision ends the episode for everyone, default),
            ``"agent"`` (only the colliding craft is terminated and removed), ``"none"``
            (collisions are counted and penalised, nothing ends).
        missing_action: what happens to a live agent with no action in ``step``: ``"hold"``
            (its previous references are held; at the start, mission speed and zero yaw
            rate) or ``"raise"``.
        out_of_bounds: finite actions outside [-1, 1]: ``"raise"`` (default) or ``"clip"``.
        near_miss_distance: clearance below which the near-miss penalty applies (m).
        clearance_distance: clearance below which the ``clearance_*`` shaping terms apply (m).
        max_steps: truncation limit; None = the scenario's.
        dynamics: force every craft's dynamics model (``"kinematic"`` or ``"otter"``); None
            keeps the scenario's.
        radar_noise_sigma, radar_range, detection_probability: override the scenario's radar.
        reward_weights: weights of the reward terms.
        render_size: (width, height) of rendered frames in pixels.
    """

    tracker: str = "imm"
    n_obstacle_slots: int = 5
    n_teammate_slots: int = 3
    n_sectors: int = 16
    sector_range: float = 100.0
    collision_ends: str = "all"
    missing_action: str = "hold"
    out_of_bounds: str = "raise"
    near_miss_distance: float = 10.0
    clearance_distance: float = 30.0
    max_steps: int | None = None
    dynamics: str | None = None
    radar_noise_sigma: float | None = None
    radar_range: float | None = None
    detection_probability: float | None = None
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    render_size: tuple[int, int] = (640, 640)

    def __post_init__(self) -> None:
        from marine_cas_env.core.vessel import DYNAMICS_MODELS
        from marine_cas_env.tracking.registry import TRACKERS

        def fail(name: str, expected: str) -> None:
            raise ValueError(f"invalid config {name}={getattr(self, name)!r}: expected {expected}")

        def number(name: str, ok: Any, expected: str, optional: bool = False) -> None:
            # A real number (bool, str, complex refused) for which ``ok(value)`` holds.
            value = getattr(self, name)
            if optional and value is None:
                return
            if not (_is_real(value) and math.isfinite(value) and ok(float(value))):
                fail(name, ("None or " if optional else "") + expected)

        def choice(name: str, choices: Any, optional: bool = False) -> None:
            value = getattr(self, name)
            if optional and value is None:
                return
            if not (isinstance(value, str) and value in choices):
                fail(name, ("None or " if optional else "") + f"one of {sorted(choices)}")

        choice("tracker", TRACKERS)
        for name in ("n_obstacle_slots", "n_teammate_slots", "n_sectors"):
            value = getattr(self, name)
            if not (_is_int(value) and value >= 0):
                fail(name, "an integer >= 0")
        number("sector_range", lambda x: x > 0, "a number > 0 (m)")
        choice("collision_ends", COLLISION_MODES)
        choice("missing_action", MISSING_ACTION_MODES)
        choice("out_of_bounds", OUT_OF_BOUNDS_MODES)
        number("near_miss_distance", lambda x: x > 0, "a number > 0 (m)")
        number("clearance_distance", lambda x: x > 0, "a number > 0 (m)")
        if self.max_steps is not None and not (_is_int(self.max_steps) and self.max_steps >= 1):
            fail("max_steps", "None or an integer >= 1")
        choice("dynamics", DYNAMICS_MODELS, optional=True)
        number("radar_noise_sigma", lambda x: x >= 0, "a number >= 0 (m)", optional=True)
        number("radar_range", lambda x: x > 0, "a number > 0 (m)", optional=True)
        number("detection_probability", lambda x: 0 < x <= 1, "a number in (0, 1]", optional=True)
        if not isinstance(self.reward_weights, RewardWeights):
            fail("reward_weights", "a RewardWeights or a dict of weights")
        size = self.render_size
        if not (
            isinstance(size, tuple)
            and len(size) == 2
            and all(_is_int(v) and 64 <= v <= 4096 for v in size)
        ):
            fail("render_size", "(width, height) integers in [64, 4096]")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments, with a clear error for unknown keys.

        ``reward_weights`` may be a dict of weights (missing ones keep their defaults).
        ``max_cycles`` is accepted as PettingZoo's name for ``max_steps``.
        """
        if "max_cycles" in kwargs:
            cycles = kwargs.pop("max_cycles")
            if kwargs.get("max_steps") is not None and kwargs["max_steps"] != cycles:
                raise TypeError(
                    f"max_cycles={cycles!r} and max_steps={kwargs['max_steps']!r} disagree: give one of them "
                    "(max_cycles is PettingZoo's name for max_steps)"
                )
            kwargs["max_steps"] = cycles
        valid = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - valid)
        if unknown:
            raise TypeError(f"unknown env config option(s) {unknown}; valid options are {sorted(valid)}")
        weights = kwargs.get("reward_weights")
        if isinstance(weights, dict):
            valid_w = {f.name for f in fields(RewardWeights)}
            bad = sorted(set(weights) - valid_w)
            if bad:
                raise TypeError(f"unknown reward weight(s) {bad}; valid terms are {sorted(valid_w)}")
            kwargs["reward_weights"] = replace(RewardWeights(), **weights)
        elif weights is not None and not isinstance(weights, RewardWeights):
            raise ValueError(
                f"invalid config reward_weights={weights!r}: expected a RewardWeights or a dict of weights"
            )
        size = kwargs.get("render_size")
        if isinstance(size, (list, tuple, np.ndarray)):
            kwargs["render_size"] = tuple(int(v) if isinstance(v, np.integer) else v for v in size)
        return cls(**kwargs)
