"""Env configuration: every keyword of ``parallel_env(scenario, **config)`` is a field here."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

COLLISION_MODES = ("all", "agent", "none")
MISSING_ACTION_MODES = ("hold", "raise")
OUT_OF_BOUNDS_MODES = ("raise", "clip")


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
    """

    progress: float = 1.0
    cross_track: float = 0.2
    formation: float = 0.2
    schedule: float = 0.2
    collision: float = 50.0
    near_miss: float = 1.0
    control_effort: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"reward weight {f.name!r} must be a finite number >= 0, got {value!r}")

    def as_dict(self) -> dict[str, float]:
        """Name -> weight."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class EnvConfig:
    """Options of :class:`~marine_cas_env.env.parallel_env.MarineCASParallelEnv`.

    Attributes:
        tracker: obstacle tracker behind the observation's obstacle features: ``"imm"``
            (batched IMM of EKFs, SPEC 4.1, default), ``"imm_filterpy"`` (the filterpy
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

        if self.tracker not in TRACKERS:
            fail("tracker", f"one of {sorted(TRACKERS)}")
        for name in ("n_obstacle_slots", "n_teammate_slots", "n_sectors"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                fail(name, "an integer >= 0")
        if not (math.isfinite(self.sector_range) and self.sector_range > 0):
            fail("sector_range", "a number > 0 (m)")
        if self.collision_ends not in COLLISION_MODES:
            fail("collision_ends", f"one of {COLLISION_MODES}")
        if self.missing_action not in MISSING_ACTION_MODES:
            fail("missing_action", f"one of {MISSING_ACTION_MODES}")
        if self.out_of_bounds not in OUT_OF_BOUNDS_MODES:
            fail("out_of_bounds", f"one of {OUT_OF_BOUNDS_MODES}")
        if not (math.isfinite(self.near_miss_distance) and self.near_miss_distance > 0):
            fail("near_miss_distance", "a number > 0 (m)")
        if self.max_steps is not None and not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            fail("max_steps", "None or an integer >= 1")
        if self.dynamics is not None and self.dynamics not in DYNAMICS_MODELS:
            fail("dynamics", f"None or one of {DYNAMICS_MODELS}")
        if self.radar_noise_sigma is not None and not (self.radar_noise_sigma >= 0):
            fail("radar_noise_sigma", "None or a number >= 0 (m)")
        if self.radar_range is not None and not (self.radar_range > 0):
            fail("radar_range", "None or a number > 0 (m)")
        if self.detection_probability is not None and not (0 < self.detection_probability <= 1):
            fail("detection_probability", "None or a number in (0, 1]")
        if not isinstance(self.reward_weights, RewardWeights):
            fail("reward_weights", "a RewardWeights or a dict of weights")
        w, h = self.render_size
        if not (isinstance(w, int) and isinstance(h, int) and 64 <= w <= 4096 and 64 <= h <= 4096):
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
        if "render_size" in kwargs:
            kwargs["render_size"] = tuple(kwargs["render_size"])
        return cls(**kwargs)
