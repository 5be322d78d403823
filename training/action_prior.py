"""A learned residual on the cooperative path follower (docs/training.md §4.6).

A training config may ask for it::

    action_prior: {kind: los_follower, residual_scale: 2.0}

The policy's action ``a`` in ``[-1, 1]^2`` is then a *correction* of the action that cooperative
path following (``baselines/path_following.py``: gamma coordination plus LOS guidance) would
take, and the env executes::

    a_env = clip( a_prior(o) + s * a , -1, 1 )          s = residual_scale

and, with ``surge_gain_max_mps`` set to ``g``, the surge part is first capped at the follower's
surge plus ``g`` (``a_env,u <= a_prior,u + 2 g / u_max``): the policy may slow down and turn
freely but never sail more than ``g`` m/s faster than the coordinated speed ``u_d``, which
already speeds up a craft behind its schedule (by up to ``k_c``). Sailing faster than the
schedule meets fewer of the encounters the scenarios time for a team on schedule
(RESULTS.md), so without the cap a residual policy learns to be early (docs/training.md §4.6).

With ``a = 0`` the craft follows its formation path at the coordinated speed, so the policy
only has to learn when and how far to deviate from it: avoidance, not path following. This is
residual policy learning (Silver et al., "Residual Policy Learning", 2018; Johannink et al.,
"Residual Reinforcement Learning for Robot Control", ICRA 2019) with a base controller that
does no collision avoidance at all: every avoidance manoeuvre is learnt.

The prior is a fixed function of the craft's own observation (docs/observation_features.md
lists the fields; names from :data:`marine_cas_env.env.observation.OWN_FIELDS`), the follower's
equations with its default gains (:class:`~marine_cas_env.guidance.follower.FollowerParams`)::

    v_c    = -k_c tanh( E / gamma_s )                  E: own.coordination_error (m)
    u_d    = clip( h (v_L + v_c), 0, u_max )           h: own.speed_factor, v_L: own.mission_speed
    dpsi   = atan2( sin_heading_error, cos_heading_error )     heading - path heading
    r_d    = clip( k_psi wrap(-dpsi - atan(e / Delta)) + u kappa, -r_max, r_max )
    a_prior = [ 2 u_d / u_max - 1 , r_d / r_max ]      (the env's action scaling, env/actions.py)

It equals ``path_following``'s action wherever the observation is not clipped (the cross-track
error beyond +-200 m, where ``atan(e / Delta)`` differs from its limit by < 0.04 rad); the test
``tests/test_action_prior.py`` checks this on rollouts. Nothing of the env changes: training
applies the prior in :class:`training.vec_env.ActionPriorVecEnv`, the checkpoint records it in
``action_prior.json``, and ``ppo:PATH`` applies it to each craft's decision. This module does
not import stable-baselines3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.atomic_io import read_json_file, write_json_atomic
from marine_cas_env.env.observation import OWN_FIELDS
from marine_cas_env.guidance.follower import FollowerParams

ACTION_PRIOR_JSON = "action_prior.json"
"""The checkpoint file naming the action prior a policy was trained with (absent: none)."""

KINDS = ("los_follower",)

_OWN_INDEX = {name: i for i, (name, *_rest) in enumerate(OWN_FIELDS)}
"""Index of each own-craft field; the own block opens every observation."""

_DEFAULTS = FollowerParams()


def _per_limit(value: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """``value / limit`` where the craft's limit is > 0, else 0 (a padded slot's zeros have none)."""
    positive = limit > 0.0
    return np.where(positive, value / np.where(positive, limit, 1.0), 0.0)


@dataclass(frozen=True)
class ActionPrior:
    """The path follower a learned residual corrects (see the module docstring).

    Attributes:
        kind: ``"los_follower"`` (the only prior).
        residual_scale: ``s``, the policy's action is multiplied by it before it is added (>= 1 lets
            the policy cancel a saturated prior; 2 lets it reach every action from any prior).
        lookahead_m: LOS lookahead ``Delta`` (m) > 0.
        heading_gain: LOS gain ``k_psi`` (1/s) > 0.
        curvature_feedforward: add ``u kappa`` to the yaw-rate reference.
        coordination_gain: ``k_c`` (m/s) >= 0.
        coordination_error_scale: ``gamma_s`` (m) > 0.
        surge_gain_max_mps: the most (m/s, >= 0) the executed surge reference may exceed the
            follower's ``u_d``; None: no cap.
    """

    kind: str = "los_follower"
    residual_scale: float = 2.0
    lookahead_m: float = _DEFAULTS.los.lookahead
    heading_gain: float = _DEFAULTS.los.heading_gain
    curvature_feedforward: bool = _DEFAULTS.los.curvature_feedforward
    coordination_gain: float = _DEFAULTS.coordination.gain
    coordination_error_scale: float = _DEFAULTS.coordination.error_scale
    surge_gain_max_mps: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"action_prior.kind {self.kind!r} is not supported; allowed: {list(KINDS)}")
        if not isinstance(self.curvature_feedforward, bool):
            raise ValueError(
                f"action_prior.curvature_feedforward must be true or false, got {self.curvature_feedforward!r}"
            )
        positive = ("residual_scale", "lookahead_m", "heading_gain", "coordination_error_scale")
        for f in fields(self):
            if f.name in ("kind", "curvature_feedforward"):
                continue
            value = getattr(self, f.name)
            if f.name == "surge_gain_max_mps" and value is None:
                continue
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if not ok or value < 0.0 or (f.name in positive and value == 0.0):
                bound = "> 0" if f.name in positive else ">= 0"
                raise ValueError(f"action_prior.{f.name} must be a finite number {bound}, got {value!r}")

    @classmethod
    def from_raw(cls, raw: Any) -> ActionPrior | None:
        """Parse the ``action_prior`` mapping of a config or ``action_prior.json`` (None: no prior)."""
        if raw is None:
            return None
        if not isinstance(raw, Mapping):
            raise ValueError(f"action_prior must be a mapping, got {type(raw).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValueError(f"unknown action_prior key(s) {unknown}; valid: {sorted(known)}")
        if "kind" not in raw:
            raise ValueError(f"action_prior needs a 'kind'; allowed: {list(KINDS)}")
        values = {k: (float(v) if isinstance(v, int) and not isinstance(v, bool) else v) for k, v in raw.items()}
        return cls(**values)

    def to_json(self) -> dict[str, Any]:
        """The mapping :meth:`from_raw` reads (every field, so the file is complete)."""
        return asdict(self)

    def prior(self, obs: NDArray[Any]) -> NDArray[np.float64]:
        """The path follower's normalised actions ``a_prior`` (n, 2) from observations (n, >= 18).

        Computed in float64 from the float32 observation. Rows of zeros (padded slots) give
        ``[-1, 0]``: no limits to scale by, so the surge term is taken as 0.
        """
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] < len(OWN_FIELDS):
            raise ValueError(
                f"observations must be (n, >= {len(OWN_FIELDS)}) with the own block first, got shape {o.shape}"
            )
        col = {name: o[:, i] for name, i in _OWN_INDEX.items()}
        u_max, r_max = col["u_max"], col["r_max"]
        v_c = -self.coordination_gain * np.tanh(col["coordination_error"] / self.coordination_error_scale)
        u_d = np.clip(col["speed_factor"] * (col["mission_speed"] + v_c), 0.0, u_max)
        heading_error = np.arctan2(col["sin_heading_error"], col["cos_heading_error"])
        course_error = -heading_error - np.arctan(col["cross_track"] / self.lookahead_m)
        r = self.heading_gain * ((course_error + math.pi) % (2.0 * math.pi) - math.pi)
        if self.curvature_feedforward:
            r = r + col["u"] * col["curvature"]
        r = np.clip(r, -r_max, r_max)
        a_u = _per_limit(2.0 * u_d, u_max) - 1.0
        a_r = _per_limit(r, r_max)
        return np.clip(np.stack([a_u, a_r], axis=1), -1.0, 1.0)

    def apply(self, obs: NDArray[Any], residual: NDArray[Any]) -> NDArray[np.float32]:
        """The executed actions ``clip(a_prior(obs) + s * clip(residual, -1, 1), -1, 1)`` (n, 2), float32,
        with the surge cap of ``surge_gain_max_mps`` when it is set."""
        o = np.asarray(obs, dtype=np.float64)
        res = np.clip(np.asarray(residual, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
        prior = self.prior(o)
        out = prior + self.residual_scale * res
        if self.surge_gain_max_mps is not None:
            gain = _per_limit(np.full(len(o), 2.0 * self.surge_gain_max_mps), o[:, _OWN_INDEX["u_max"]])
            out[:, 0] = np.minimum(out[:, 0], prior[:, 0] + gain)
        return np.clip(out, -1.0, 1.0).astype(np.float32)

    def write(self, folder: Path) -> None:
        """Write ``action_prior.json`` into ``folder`` atomically."""
        write_json_atomic(Path(folder) / ACTION_PRIOR_JSON, self.to_json())

    @classmethod
    def read(cls, folder: Path) -> ActionPrior | None:
        """``folder/action_prior.json`` (no file: no prior)."""
        path = Path(folder) / ACTION_PRIOR_JSON
        return read_json_file(path, cls.from_raw) if path.is_file() else None
