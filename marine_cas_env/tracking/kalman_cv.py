"""The ``"kf"`` tracker: a constant-velocity Kalman filter per contact, batched over tracks.

State per track ``s = [x, y, vx, vy]`` (m, m/s). Process model over a step of ``dt`` seconds
(white-noise acceleration of spectral density ``q``, m^2/s^3):
``F = [[I, dt I], [0, I]]``, ``Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]``.
Measurement ``z = [x, y] + n``, ``n ~ N(0, sigma^2 I)``, ``H = [I 0]``.
A track starts from two fixes (position from the last, velocity from the difference) and is
deleted after ``max_unseen`` seconds without a fix or when it leaves the sensor range.
Fixes whose normalised innovation exceeds ``gate`` (chi-square, 2 dof) are treated as misses.
This is the simple baseline filter; the IMM (docs/design.md §4.1) plugs into the same interface.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import TrackEstimate

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CVKalmanParams:
    """Constant-velocity Kalman filter settings.

    Attributes:
        accel_psd: white-noise acceleration spectral density q (m^2/s^3).
        gate: chi-square gate on the normalised innovation (2 dof; 13.8 = 99.9 %).
        max_unseen: delete a track unseen for longer than this (s).
        init_speed_std: initial velocity std when a track starts (m/s).
    """

    accel_psd: float = 0.05
    gate: float = 13.8
    max_unseen: float = 10.0
    init_speed_std: float = 1.0

    def __post_init__(self) -> None:
        for name in ("accel_psd", "gate", "max_unseen", "init_speed_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"CVKalmanParams.{name} must be a finite number > 0, got {value!r}")


class CVKalmanTracker:
    """Batched constant-velocity Kalman tracker of one craft."""

    def __init__(
        self, sensor_range: float, measurement_sigma: float, params: CVKalmanParams | None = None
    ) -> None:
        self.params = params or CVKalmanParams()
        self.sensor_range = sensor_range
        self.sigma = max(measurement_sigma, 1e-3)
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        """Forget all tracks (no randomness is used)."""
        self._ids: list[int] = []
        self._x = np.zeros((0, 4))
        self._P = np.zeros((0, 4, 4))
        self._last_seen = np.zeros(0)
        self._radius = np.zeros(0)
        self._time = 0.0
        self._pending: dict[int, RadarContact] = {}

    def update(self, time: float, contacts: Sequence[RadarContact], own_position: FloatArray) -> None:
        """Predict all tracks to ``time``, fuse this step's fixes, start and delete tracks."""
        dt = time - self._time
        if dt < 0.0:
            raise ValueError(f"tracker time went backwards: {self._time} -> {time}")
        self._time = time
        if dt > 0.0 and self._ids:
            self._predict(dt)
        by_id = {c.contact_id: c for c in contacts}
        if self._ids and by_id:
            self._fuse(by_id)
        for cid, c in by_id.items():
            if cid in self._ids:
                continue
            first = self._pending.get(cid)
            if first is None or c.time <= first.time:
                self._pending[cid] = c
                continue
            self._start(cid, first, c)
            del self._pending[cid]
        self._delete_stale(own_position)

    def _predict(self, dt: float) -> None:
        q = self.params.accel_psd
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
        Q[2, 2] = Q[3, 3] = q * dt
        self._x = self._x @ F.T
        self._P = F @ self._P @ F.T + Q

    def _fuse(self, by_id: dict[int, RadarContact]) -> None:
        rows = [k for k, tid in enumerate(self._ids) if tid in by_id]
        if not rows:
            return
        idx = np.array(rows)
        z = np.array([by_id[self._ids[k]].position for k in rows])
        x = self._x[idx]
        P = self._P[idx]
        nu = z - x[:, :2]
        S = P[:, :2, :2] + (self.sigma**2) * np.eye(2)
        S_inv = np.linalg.inv(S)
        nis = np.einsum("ti,tij,tj->t", nu, S_inv, nu)
        ok = nis <= self.params.gate
        K = P[:, :, :2] @ S_inv  # (T, 4, 2)
        x_new = x + np.einsum("tij,tj->ti", K, nu)
        I_KH = np.eye(4)[None] - np.concatenate([K, np.zeros_like(K)], axis=2)
        R = (self.sigma**2) * np.eye(2)
        P_new = I_KH @ P @ np.swapaxes(I_KH, 1, 2) + K @ R @ np.swapaxes(K, 1, 2)  # Joseph form
        P_new = 0.5 * (P_new + np.swapaxes(P_new, 1, 2))
        self._x[idx[ok]] = x_new[ok]
        self._P[idx[ok]] = P_new[ok]
        for k, accepted in zip(rows, ok, strict=True):
            if accepted:
                self._last_seen[k] = self._time
                self._radius[k] = by_id[self._ids[k]].radius

    def _start(self, cid: int, first: RadarContact, second: RadarContact) -> None:
        dt = second.time - first.time
        vel = (second.position - first.position) / dt
        s2 = self.sigma**2
        P = np.zeros((4, 4))
        P[0, 0] = P[1, 1] = s2
        vv = 2.0 * s2 / dt**2 + self.params.init_speed_std**2
        P[2, 2] = P[3, 3] = vv
        P[0, 2] = P[2, 0] = P[1, 3] = P[3, 1] = s2 / dt
        self._ids.append(cid)
        self._x = np.vstack([self._x, np.concatenate([second.position, vel])[None]])
        self._P = np.concatenate([self._P, P[None]])
        self._last_seen = np.append(self._last_seen, second.time)
        self._radius = np.append(self._radius, second.radius)

    def _delete_stale(self, own_position: FloatArray) -> None:
        if not self._ids:
            return
        far = np.linalg.norm(self._x[:, :2] - own_position, axis=1) > self.sensor_range
        stale = (self._time - self._last_seen) > self.params.max_unseen
        keep = ~(far | stale)
        if keep.all():
            return
        self._ids = [tid for tid, k in zip(self._ids, keep, strict=True) if k]
        self._x = self._x[keep]
        self._P = self._P[keep]
        self._last_seen = self._last_seen[keep]
        self._radius = self._radius[keep]

    def tracks(self) -> list[TrackEstimate]:
        """Current estimates, ordered by track id."""
        order = sorted(range(len(self._ids)), key=lambda k: self._ids[k])
        return [
            TrackEstimate(
                track_id=self._ids[k],
                time=self._time,
                position=self._x[k, :2].copy(),
                velocity=self._x[k, 2:].copy(),
                position_cov=self._P[k, :2, :2].copy(),
                radius=float(self._radius[k]),
                turn_rate=0.0,
                last_seen=float(self._last_seen[k]),
            )
            for k in order
        ]
