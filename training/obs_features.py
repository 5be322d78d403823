"""Features a learned policy computes from its own observation (docs/observation_features.md).

A training config may ask for them::

    observation_features:
      heading_risk: {n_headings: 16, horizon_s: 60.0, margin_m: 5.0}

Training then appends them to every slot's observation (:class:`training.vec_env.FeatureVecEnv`, before the
normaliser, so they are normalised like the rest), the checkpoint records them in
``features.json``, and ``ppo:PATH`` appends the same features to each craft's observation before
normalising it (:class:`ObservationPipeline`). The env and its observation space are unchanged:
the features are a fixed function of the observation (:mod:`marine_cas_env.env.heading_risk`).
This module does not import stable-baselines3 (the safe checkpoint path stays free of it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from marine_cas_env.atomic_io import read_json_file, write_json_atomic
from marine_cas_env.env.heading_risk import HeadingRisk
from marine_cas_env.env.observation import ObservationLayout

FEATURES_JSON = "features.json"
"""The checkpoint file naming the observation features a policy was trained with."""

KINDS = ("heading_risk",)


@dataclass(frozen=True)
class ObservationFeatures:
    """The features appended to the observation (only ``heading_risk`` today; None = none)."""

    heading_risk: HeadingRisk | None = None

    @classmethod
    def from_raw(cls, raw: Any) -> ObservationFeatures:
        """Parse the ``observation_features`` mapping of a config or ``features.json``."""
        if raw is None:
            return cls()
        if not isinstance(raw, Mapping):
            raise ValueError(f"observation_features must be a mapping, got {type(raw).__name__}")
        unknown = sorted(set(raw) - set(KINDS))
        if unknown:
            raise ValueError(f"unknown observation_features {unknown}; allowed: {list(KINDS)}")
        risk = raw.get("heading_risk")
        return cls(heading_risk=None if risk is None else HeadingRisk.from_json(dict(risk)))

    def to_json(self) -> dict[str, Any]:
        """The mapping :meth:`from_raw` reads."""
        return {} if self.heading_risk is None else {"heading_risk": self.heading_risk.to_json()}

    @property
    def size(self) -> int:
        """Number of values appended."""
        return 0 if self.heading_risk is None else self.heading_risk.size

    def __bool__(self) -> bool:
        return self.size > 0

    def augment(self, obs: NDArray[Any], layout: ObservationLayout) -> NDArray[np.float32]:
        """``obs`` (n, layout.size) with the features appended (float32)."""
        if self.heading_risk is None:
            return np.asarray(obs, dtype=np.float32)
        return self.heading_risk.augment(obs, layout)

    def space(self, base: spaces.Box) -> spaces.Box:
        """``base`` extended by the features' bounds (urgencies lie in [0, 1])."""
        if not self:
            return base
        low = np.concatenate([base.low, np.zeros(self.size, dtype=np.float32)])
        high = np.concatenate([base.high, np.ones(self.size, dtype=np.float32)])
        return spaces.Box(low=low, high=high, dtype=np.float32)

    def write(self, folder: Path) -> None:
        """Write ``features.json`` into ``folder`` atomically (nothing when there are no features)."""
        if self:
            write_json_atomic(folder / FEATURES_JSON, self.to_json())

    @classmethod
    def read(cls, folder: Path) -> ObservationFeatures:
        """``folder/features.json`` (no file: no features)."""
        path = folder / FEATURES_JSON
        return read_json_file(path, cls.from_raw) if path.is_file() else cls()


class ObservationPipeline:
    """One craft's observation as its policy reads it: features appended, then normalised.

    Args:
        features: the features to append.
        layout: the env's observation layout.
        normalizer: the observation normaliser (None: none).
    """

    def __init__(self, features: ObservationFeatures, layout: ObservationLayout, normalizer: Any) -> None:
        self.features = features
        self.layout = layout
        self.normalizer = normalizer

    def __call__(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        x = self.features.augment(np.asarray(obs).reshape(1, -1), self.layout)[0]
        return x if self.normalizer is None else self.normalizer(x)

