"""Track management shared by the IMM trackers and the env's batched IMM bank (docs/design.md §4.1).

The filter arithmetic lives in :mod:`marine_cas_env.tracking.imm`; this module holds the
bookkeeping around it, written once so that one craft's :class:`~marine_cas_env.tracking.imm.IMMTracker`
and the env's :class:`~marine_cas_env.tracking.bank.IMMTrackerBank` (all craft in one filter
bank) manage tracks identically:

* :func:`check_update_inputs` and :func:`parse_fixes`: the validation of one update call (time
  strictly increasing and finite, own position and fixes finite ``[x, y]``, contact ids unique);
* :func:`collect_tentative`: tentative tracks per contact id, confirmed after
  ``init_fixes`` fixes by :func:`~marine_cas_env.tracking.initiation.least_squares_init`, dropped when
  older than ``max_unseen`` (s) or farther than ``sensor_range`` (m) from the own craft;
* :func:`stale_rows`: confirmed tracks to delete, ``t - last_seen > max_unseen`` or
  ``|p_hat - p_own| > sensor_range``;
* :func:`make_estimates`: :class:`~marine_cas_env.tracking.base.TrackEstimate` objects from the
  combined IMM outputs, velocity ``v (cos theta, sin theta)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.tracking.base import TrackEstimate
from marine_cas_env.tracking.initiation import least_squares_init

FloatArray = NDArray[np.float64]

TentativeHistory = list[tuple[float, FloatArray, float]]
"""Fixes ``(time (s), position (2,) (m), radius (m))`` of a contact not yet confirmed."""


@dataclass(frozen=True)
class NewTrack:
    """A track confirmed by :func:`collect_tentative`.

    Attributes:
        contact_id: the contact it follows.
        x0: initial state ``[x, y, theta, v]`` (4,) at the last fix.
        P0: its covariance (4, 4).
        radius: the contact's radius at the last fix (m).
    """

    contact_id: int
    x0: FloatArray
    P0: FloatArray
    radius: float


def _finite_xy(value: object) -> bool:
    """True if ``value`` is a float64 array of shape (2,) with finite entries (the fast path)."""
    return (
        type(value) is np.ndarray
        and value.shape == (2,)
        and value.dtype == np.float64
        and math.isfinite(value[0])
        and math.isfinite(value[1])
    )


def check_update_inputs(
    time: float, last_time: float | None, own_position: object
) -> tuple[float, FloatArray]:
    """Validated ``(t, own)`` of an update at ``time`` after ``last_time`` (None: the first one).

    Raises:
        ValueError: a non-finite time, ``time <= last_time``, or an own position that is not a
            finite ``[x, y]``.
    """
    t = float(time)
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {time!r}")
    if last_time is not None and t <= last_time:
        raise ValueError(f"repeated or decreasing timestamp: time {t} after {last_time} (dt must be > 0)")
    if _finite_xy(own_position):
        return t, own_position  # type: ignore[return-value]
    own = np.asarray(own_position, dtype=float)
    if own.shape != (2,) or not np.all(np.isfinite(own)):
        raise ValueError(f"own_position must be a finite [x, y], got {own_position!r}")
    return t, own


def parse_fixes(t: float, contacts: Sequence[RadarContact]) -> dict[int, RadarContact]:
    """The contacts of one scan by id, after checking each fix is a finite ``[x, y]``.

    Raises:
        ValueError: a non-finite or misshapen fix, or two contacts with the same id.
    """
    fixes: dict[int, RadarContact] = {}
    for c in contacts:
        if not _finite_xy(c.position):
            pos = np.asarray(c.position, dtype=float)
            if pos.shape != (2,) or not np.all(np.isfinite(pos)):
                raise ValueError(
                    f"contact {c.contact_id}: position fix must be a finite [x, y], got {c.position!r}"
                )
        if c.contact_id in fixes:
            raise ValueError(f"two contacts with id {c.contact_id} at time {t}")
        fixes[c.contact_id] = c
    return fixes


def collect_tentative(
    tentative: dict[int, TentativeHistory],
    fixes: dict[int, RadarContact],
    confirmed: set[int],
    t: float,
    own: FloatArray,
    sigma: float,
    init_fixes: int,
    max_unseen: float,
    sensor_range: float,
    init_inflation: float = 1.0,
) -> list[NewTrack]:
    """Collect the fixes of unconfirmed contacts; confirm after ``init_fixes``; drop stale ones.

    ``tentative`` is updated in place. A gap longer than ``max_unseen`` (s) restarts a
    contact's collection; a tentative track whose last fix is older than ``max_unseen`` or
    farther than ``sensor_range`` (m) from ``own`` is dropped. Confirmed tracks start from
    :func:`~marine_cas_env.tracking.initiation.least_squares_init` of the collected fixes with
    ``sigma`` (m) and ``init_inflation`` (its ``inflation``); they are returned in the order
    of ``fixes``.
    """
    out: list[NewTrack] = []
    for cid, c in fixes.items():
        if cid in confirmed:
            continue
        hist = tentative.setdefault(cid, [])
        if hist and t - hist[-1][0] > max_unseen:
            hist.clear()
        hist.append((t, np.asarray(c.position, dtype=float).copy(), float(c.radius)))
        if len(hist) >= init_fixes:
            times = np.array([h[0] for h in hist])
            pos = np.array([h[1] for h in hist])
            x0, p0 = least_squares_init(times, pos, sigma, init_inflation)
            out.append(NewTrack(cid, x0, p0, hist[-1][2]))
            del tentative[cid]
    for cid in list(tentative):
        last_t, last_pos, _ = tentative[cid][-1]
        too_old = t - last_t > max_unseen
        too_far = math.hypot(last_pos[0] - own[0], last_pos[1] - own[1]) > sensor_range
        if too_old or too_far:
            del tentative[cid]
    return out


def stale_rows(
    t: float | FloatArray,
    last_seen: Sequence[float],
    x: FloatArray,
    own: FloatArray,
    max_unseen: float,
    sensor_range: float | FloatArray,
) -> NDArray[np.bool_]:
    """Tracks to delete (T,): unseen for longer than ``max_unseen`` (s), or with the estimated
    position ``x[:, :2]`` (T, 4) beyond ``sensor_range`` (m) of ``own`` ([x, y], or (2, T) rows
    of one own position per track). ``t`` and ``sensor_range`` may be given per track (T,)."""
    unseen = t - np.asarray(last_seen) > max_unseen
    far = np.hypot(x[:, 0] - own[0], x[:, 1] - own[1]) > sensor_range
    return unseen | far


def make_estimates(
    rows: Sequence[int],
    ids: Sequence[int],
    time: float,
    radius: Sequence[float],
    last_seen: Sequence[float],
    estimates: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    omega_grid: FloatArray,
) -> list[TrackEstimate]:
    """:class:`TrackEstimate` of the tracks ``rows`` of a filter bank, ordered by track id.

    ``estimates`` are the combined state ``x`` (T, 4) ``[x, y, theta, v]``, covariance ``P``
    (T, 4, 4), mode probabilities (T, M) and turn rate ``omega_hat`` (T,) of the bank;
    ``ids``, ``radius`` and ``last_seen`` are indexed by row as well. The velocity is
    ``v (cos theta, sin theta)`` (m/s).
    """
    x, p, mu, omega_hat = estimates
    order = sorted(rows, key=ids.__getitem__)  # stable: equal ids keep their order
    # One copy of each output array; each estimate gets its own row (a view). A bank holding
    # many other craft's rows (the vector env's) copies only these rows; a small one all of them.
    if 4 * len(order) >= x.shape[0]:
        slot = order
        positions = x[:, :2].copy()
        position_covs = p[:, :2, :2].copy()
        state_covs = p.copy()
        mus = mu.copy()
        heading_speed = x[:, 2:4].tolist()
        turn_rates = omega_hat.tolist()
    else:
        slot = list(range(len(order)))
        pick = np.array(order, dtype=np.intp)
        positions = x[pick, :2]
        position_covs = p[pick, :2, :2]
        state_covs = p[pick]
        mus = mu[pick]
        heading_speed = x[pick, 2:4].tolist()
        turn_rates = omega_hat[pick].tolist()
    out = []
    for j, k in zip(slot, order, strict=True):
        th, v = heading_speed[j]
        out.append(
            TrackEstimate(
                track_id=ids[k],
                time=time,
                position=positions[j],
                velocity=np.array([v * math.cos(th), v * math.sin(th)]),
                position_cov=position_covs[j],
                radius=radius[k],
                turn_rate=turn_rates[j],
                last_seen=last_seen[k],
                extras={
                    "mode_probabilities": mus[j],
                    "omega_grid": omega_grid.copy(),
                    "speed": v,
                    "heading": th,
                    "state_cov": state_covs[j],
                },
            )
        )
    return out


__all__ = [
    "NewTrack",
    "TentativeHistory",
    "check_update_inputs",
    "collect_tentative",
    "make_estimates",
    "parse_fixes",
    "stale_rows",
]
