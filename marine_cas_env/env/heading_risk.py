"""Heading-risk features: how soon each candidate heading would bring a craft into contact.

For learned policies (docs/observation_features.md). The features are a fixed function of one
craft's observation vector (:mod:`marine_cas_env.env.observation`), so they add no information
the craft does not already have; they put the tracked obstacles and the teammates' broadcasts
into the form a collision-avoidance decision needs, one number per direction, aligned with the
static-obstacle sectors.

For candidate heading ``a_k = 2 pi k / H`` counter-clockwise from the bow (body frame) and
candidate speed factor ``f_l`` (``speed_factors``, 1 by default), the craft is assumed to sail
at ``f_l s`` with ``s = v_L h_i`` its nominal speed (mission speed times its path speed factor),
so its candidate velocity is ``w_kl = f_l s (cos a_k, sin a_k)``. A slot ``j`` (a
tracked obstacle or a teammate) at body-frame position ``p_j`` with velocity ``v_j`` (its
observed velocity relative to the craft plus the craft's own ``(u, v)``) and contact radius
``R_j`` (own radius + its radius + ``margin_m``; a teammate's radius is taken equal to the
craft's own) is first met at the smallest ``t >= 0`` with ``|p_j + (v_j - w_kl) t| = R_j``:

    q = v_j - w_kl,  c = |p_j|^2 - R_j^2,  b = p_j . q,  D = b^2 - |q|^2 c
    t = 0 if c <= 0;  t = c / (-b + sqrt(D)) if b < 0 and D >= 0;  no contact otherwise.

The feature is the urgency ``max_j clip(1 - t_jkl / horizon_s, 0, 1)``: 0 when no slot is met
within the horizon along heading ``k`` at speed factor ``f_l``, 1 when already in contact. The
``H L`` features are ordered speed factor first: the ``H`` headings of ``f_0``, then those of
``f_1``, ... An empty observation (all zeros, as a padded training slot) gives all zeros.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.env.observation import OBSTACLE_FIELDS, OWN_FIELDS, TEAMMATE_FIELDS, ObservationLayout

FloatArray = NDArray[np.float64]

def _positions(table: tuple[tuple[str, str, str, float, float], ...]) -> dict[str, int]:
    """Field name -> position within its block, from the layout's own field tables."""
    return {row[0]: k for k, row in enumerate(table)}


_OWN, _OBST, _MATE = _positions(OWN_FIELDS), _positions(OBSTACLE_FIELDS), _positions(TEAMMATE_FIELDS)
MIN_NOMINAL_SPEED = 0.1
"""Floor of the nominal speed ``s`` (m/s), so a craft at rest still sees what comes at it."""
MAX_SPEED_FACTORS = 8
"""Most candidate speed factors a :class:`HeadingRisk` may have."""


@dataclass(frozen=True)
class HeadingRisk:
    """Parameters of the heading-risk features.

    Attributes:
        n_headings: H, number of candidate headings, evenly spaced from the bow.
        horizon_s: look-ahead of the contact time (s).
        margin_m: added to the contact radius (m).
        speed_factors: candidate speeds as multiples of the nominal speed (each in (0, 3], at
            most 8 of them, no repeats); ``(1.0,)``, the nominal speed alone, by default.
    """

    n_headings: int = 16
    horizon_s: float = 90.0
    margin_m: float = 5.0
    speed_factors: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        if not (isinstance(self.n_headings, int) and not isinstance(self.n_headings, bool) and 1 <= self.n_headings <= 360):
            raise ValueError(f"heading_risk n_headings must be an integer in [1, 360], got {self.n_headings!r}")
        for name, ok, allowed in (
            ("horizon_s", lambda x: x > 0, "a finite number > 0 (s)"),
            ("margin_m", lambda x: x >= 0, "a finite number >= 0 (m)"),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                raise ValueError(f"heading_risk {name} must be {allowed}, got {value!r}")
        factors = self.speed_factors
        if (
            not isinstance(factors, tuple)
            or not 1 <= len(factors) <= MAX_SPEED_FACTORS
            or len(set(factors)) != len(factors)
            or not all(
                not isinstance(f, bool) and isinstance(f, (int, float)) and math.isfinite(f) and 0.0 < f <= 3.0
                for f in factors
            )
        ):
            raise ValueError(
                f"heading_risk speed_factors must be 1-{MAX_SPEED_FACTORS} distinct numbers in (0, 3], got {factors!r}"
            )

    @classmethod
    def from_json(cls, raw: Any) -> HeadingRisk:
        """Parse ``{"n_headings": ..., "horizon_s": ..., "margin_m": ..., "speed_factors": [...]}``
        (missing keys: defaults)."""
        if not isinstance(raw, dict):
            raise ValueError(f"heading_risk must be a mapping, got {type(raw).__name__}")
        allowed = {"n_headings", "horizon_s", "margin_m", "speed_factors"}
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise ValueError(f"unknown heading_risk keys {unknown}; allowed: {sorted(allowed)}")
        raw = dict(raw)
        if "speed_factors" in raw:
            factors = raw["speed_factors"]
            if not isinstance(factors, list):
                raise ValueError(f"heading_risk speed_factors must be a list of numbers, got {factors!r}")
            raw["speed_factors"] = tuple(factors)
        return cls(**raw)

    def to_json(self) -> dict[str, Any]:
        """The parameters as a JSON object (``speed_factors`` only when not the default, so the
        ``features.json`` of a nominal-speed policy is what it was before the key existed)."""
        out: dict[str, Any] = {
            "n_headings": self.n_headings,
            "horizon_s": float(self.horizon_s),
            "margin_m": float(self.margin_m),
        }
        if self.speed_factors != (1.0,):
            out["speed_factors"] = [float(f) for f in self.speed_factors]
        return out

    @property
    def size(self) -> int:
        """Number of features, ``H L``."""
        return self.n_headings * len(self.speed_factors)

    @property
    def angles(self) -> FloatArray:
        """Candidate headings from the bow, counter-clockwise (rad)."""
        return 2.0 * math.pi * np.arange(self.n_headings) / self.n_headings

    def features(self, obs: NDArray[Any], layout: ObservationLayout) -> FloatArray:
        """(n, H L) urgencies in [0, 1] of observations ``obs`` (n, layout.size) (module docstring)."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != layout.size:
            raise ValueError(f"observations have shape {obs.shape}; expected (n, {layout.size})")
        n = obs.shape[0]
        own = obs[:, layout.own]
        own_v = own[:, [_OWN["u"], _OWN["v"]]]
        own_r = own[:, _OWN["radius"]]
        speed = np.maximum(own[:, _OWN["mission_speed"]] * own[:, _OWN["speed_factor"]], MIN_NOMINAL_SPEED)
        slots_p, slots_v, slots_r, slots_ok = [], [], [], []
        if layout.k:
            o = obs[:, layout.obstacles].reshape(n, layout.k, len(OBSTACLE_FIELDS))
            slots_p.append(o[..., [_OBST["x_b"], _OBST["y_b"]]])
            slots_v.append(o[..., [_OBST["vx_b"], _OBST["vy_b"]]])
            slots_r.append(o[..., _OBST["radius"]])
            slots_ok.append(o[..., _OBST["present"]] > 0.5)
        if layout.m:
            m = obs[:, layout.teammates].reshape(n, layout.m, len(TEAMMATE_FIELDS))
            slots_p.append(m[..., [_MATE["x_b"], _MATE["y_b"]]])
            slots_v.append(m[..., [_MATE["vx_b"], _MATE["vy_b"]]])
            slots_r.append(np.broadcast_to(own_r[:, None], (n, layout.m)))
            slots_ok.append(m[..., _MATE["present"]] > 0.5)
        if not slots_p:
            return np.zeros((n, self.size))
        p = np.concatenate(slots_p, axis=1)  # (n, J, 2)
        v = np.concatenate(slots_v, axis=1) + own_v[:, None, :]  # absolute, body frame
        radius = np.concatenate(slots_r, axis=1) + own_r[:, None] + self.margin_m
        ok = np.concatenate(slots_ok, axis=1)
        factors = np.asarray(self.speed_factors, dtype=np.float64)
        directions = np.stack([np.cos(self.angles), np.sin(self.angles)], axis=-1)  # (H, 2)
        # (n, L H, 2): factor-major, so that the nominal speed alone gives the (n, H, 2) of before.
        w = (speed[:, None, None, None] * factors[None, :, None, None] * directions[None, None]).reshape(n, -1, 2)
        q = v[:, None, :, :] - w[:, :, None, :]  # (n, L H, J, 2)
        c = (p[..., 0] ** 2 + p[..., 1] ** 2 - radius**2)[:, None, :]  # (n, 1, J)
        b = q[..., 0] * p[:, None, :, 0] + q[..., 1] * p[:, None, :, 1]
        a = q[..., 0] ** 2 + q[..., 1] ** 2
        disc = b * b - a * c
        meets = (b < 0.0) & (disc >= 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(meets, c / (-b + np.sqrt(np.maximum(disc, 0.0))), np.inf)
        t = np.where(c <= 0.0, 0.0, t)
        t = np.where(ok[:, None, :], t, np.inf)
        urgency = np.clip(1.0 - t / self.horizon_s, 0.0, 1.0)
        return urgency.max(axis=2)

    def augment(self, obs: NDArray[Any], layout: ObservationLayout) -> NDArray[np.float32]:
        """``obs`` (n, D) with its (n, H L) features appended, float32."""
        obs = np.asarray(obs)
        return np.concatenate([obs.astype(np.float32), self.features(obs, layout).astype(np.float32)], axis=1)

