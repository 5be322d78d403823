"""Named reward terms (unweighted), computed for all craft at once.

For craft i over one step of length dt (s):

* ``progress = (min(gamma_i, gamma_s)(t+dt) - min(gamma_i, gamma_s)(t)) / (v_L dt)``: progress
  rewarded up to the coordinated schedule ``gamma_s(t) = gamma_s(0) + v_L t`` and not beyond, so
  it is 1 per step when advancing at mission speed on schedule, less when late, and nothing is
  gained by running ahead (a craft that fell behind earns it back by catching up).
* ``schedule = -min(|gamma_i - gamma_s|, 50 m) / 10 m``: distance to the schedule, early or late.
* ``cross_track = -min(|e_i|, 50 m) / 10 m``: distance to its own path.
* ``formation = -min(mean_j |gamma_i - gamma_j|, 50 m) / 10 m``: along-path spread to the
  teammates (0 for a single craft).
* ``collision = -1`` if the craft collided during the step, else 0.
* ``near_miss = -(1 - c / d_nm)`` for clearance ``c`` to anything (obstacle, polygon,
  teammate) below ``d_nm``, clipped to [-1, 0].
* ``control_effort = -|a_t - a_{t-1}|^2 / 8`` in normalised action units (in [-1, 0]).
* ``clearance_polygon = -(1 - c_p / d_c)^2``, ``clearance_vessel = -(1 - c_v / d_c)^2`` and
  ``clearance_teammate = -(1 - c_t / d_c)^2`` for the clearance ``c_p`` to the nearest static
  polygon, ``c_v`` to the nearest non-team vessel and ``c_t`` to the nearest teammate (m, the
  smallest over the step) below the shaping distance ``d_c`` (``EnvConfig.clearance_distance``,
  30 m by default), else 0; each in [-1, 0]. Unlike ``near_miss`` (one zone for everything,
  linear) these start far enough out to reward keeping room before a near miss, and each kind
  has its own weight (all 0 by default: docs/rewards.md).
* ``speed = -min(|dgamma_i/dt - v_L| / v_L, 1)``: the craft's speed along the path against the
  mission speed, in [-1, 0] (0 by default: docs/rewards.md). Unlike ``schedule``, which stops
  growing 50 m from the schedule, it tells a craft far ahead or behind which way to change speed.

The reward is ``sum_k w_k term_k`` with the weights of
:class:`~marine_cas_env.env.config.RewardWeights`; ``infos[agent]["reward_<term>"]`` holds
each weighted term.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from marine_cas_env.env.config import RewardWeights

FloatArray = NDArray[np.float64]

REWARD_TERMS = (
    "progress",
    "cross_track",
    "formation",
    "schedule",
    "collision",
    "near_miss",
    "control_effort",
    "clearance_polygon",
    "clearance_vessel",
    "clearance_teammate",
    "speed",
)


def reward_terms(
    gamma_before: FloatArray,
    gamma_after: FloatArray,
    cross_track: FloatArray,
    collided: NDArray[np.bool_],
    clearance: FloatArray,
    action: FloatArray,
    previous_action: FloatArray,
    active: NDArray[np.bool_],
    mission_speed: float | FloatArray,
    dt: float | FloatArray,
    near_miss_distance: float,
    schedule_before: FloatArray,
    schedule_after: FloatArray,
    clearance_polygon: FloatArray | None = None,
    clearance_vessel: FloatArray | None = None,
    clearance_teammate: FloatArray | None = None,
    clearance_distance: float = 30.0,
    team_sizes: Sequence[int] | None = None,
) -> dict[str, FloatArray]:
    """Unweighted terms, each (N,). ``active`` selects the craft counted in the formation spread.

    ``schedule_before`` / ``schedule_after``: the coordinated schedule ``gamma_s`` at the start
    and end of the step (m), ``gamma_s(t) = gamma_s(0) + v_L t``. ``clearance_polygon``,
    ``clearance_vessel``, ``clearance_teammate``: (N,) clearance to each kind over the step (m,
    inf where there is none; None = none at all), shaped below ``clearance_distance`` (m).

    Several envs at once (the vector env): the rows are the craft of consecutive teams of
    ``team_sizes`` (default: one team), and ``mission_speed`` and ``dt`` may be given per row.
    Every term is element-wise per craft except the formation spread, which is taken per team
    (:func:`formation_spread`), so a craft's terms do not depend on the other teams.
    """
    n = gamma_after.shape[0]
    progress = (np.minimum(gamma_after, schedule_after) - np.minimum(gamma_before, schedule_before)) / (
        mission_speed * dt
    )
    schedule = -np.minimum(np.abs(gamma_after - schedule_after), 50.0) / 10.0
    cross = -np.minimum(np.abs(cross_track), 50.0) / 10.0
    formation = formation_spread(gamma_after, active, [n] if team_sizes is None else team_sizes)
    collision = -collided.astype(float)
    near = -np.clip(1.0 - clearance / near_miss_distance, 0.0, 1.0)
    effort = -np.sum((action - previous_action) ** 2, axis=1) / 8.0
    by_kind = {
        "clearance_polygon": clearance_polygon,
        "clearance_vessel": clearance_vessel,
        "clearance_teammate": clearance_teammate,
    }
    shaped = {name: clearance_shaping(c, clearance_distance, n) for name, c in by_kind.items()}
    gamma_rate = (gamma_after - gamma_before) / dt
    speed = -np.minimum(np.abs(gamma_rate - mission_speed) / mission_speed, 1.0)
    return {
        "progress": progress,
        "cross_track": cross,
        "formation": formation,
        "schedule": schedule,
        "collision": collision,
        "near_miss": near,
        "control_effort": effort,
        **shaped,
        "speed": speed,
    }


def formation_spread(gamma: FloatArray, active: NDArray[np.bool_], team_sizes: Sequence[int]) -> FloatArray:
    """``-min(mean_j |gamma_i - gamma_j|, 50 m) / 10 m`` over each craft's active teammates (0 alone).

    ``gamma`` and ``active`` (F,) hold consecutive teams of ``team_sizes``. The teams are padded
    to the largest as (teams, n, n) arrays; the padding adds zeros after a craft's own terms,
    which leaves its sum unchanged (numpy sums fewer than 8 terms in order; from 8 on it sums
    pairwise, in blocks that would depend on the padding, so teams are then summed one at a time).
    """
    sizes = list(team_sizes)
    width = max(sizes)
    out = np.zeros(gamma.shape[0])
    if width < 2:
        return out
    if width >= 8 and len(sizes) > 1:  # pairwise summation blocks would depend on the padding
        lo = 0
        for size in sizes:
            out[lo : lo + size] = formation_spread(gamma[lo : lo + size], active[lo : lo + size], [size])
            lo += size
        return out
    if len(sizes) == 1:  # one team: the (n, n) form of the padded arrays below
        others = active.sum()
        if others <= 1:
            return out
        diff = np.abs(gamma[:, None] - gamma[None, :])
        diff = np.where(active[None, :], diff, 0.0)
        return -np.minimum(diff.sum(axis=1) / (others - 1), 50.0) / 10.0
    else:
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        slot = np.arange(width)[None, :]
        valid = slot < np.asarray(sizes)[:, None]  # (teams, width)
        index = np.where(valid, offsets[:, None] + slot, 0)
        g = gamma[index]
        live = active[index] & valid
    diff = np.abs(g[:, :, None] - g[:, None, :])  # (teams, i, j)
    diff = np.where(live[:, None, :], diff, 0.0)
    others = live.sum(axis=1)  # (teams,)
    spread = -np.minimum(diff.sum(axis=2) / np.maximum(others - 1, 1)[:, None], 50.0) / 10.0
    spread = np.where((others > 1)[:, None], spread, 0.0)
    return spread[valid]


def clearance_shaping(clearance: FloatArray | None, distance: float, n: int) -> FloatArray:
    """``-(1 - c / d)^2`` for clearance ``c < d`` (m), else 0; (n,) zeros when ``clearance`` is None.

    A collision (``c <= 0``) gives -1, the floor; ``inf`` (nothing of that kind) gives 0.
    """
    if clearance is None:
        return np.zeros(n)
    gap = np.clip(1.0 - np.asarray(clearance, dtype=float) / distance, 0.0, 1.0)
    return -(gap**2)


def weighted_terms(terms: dict[str, FloatArray], weights: RewardWeights) -> dict[str, FloatArray]:
    """Each term times its weight."""
    w = weights.as_dict()
    return {name: w[name] * value for name, value in terms.items()}


@dataclass(slots=True)
class RewardInputs:
    """One env's arguments of :func:`reward_terms` for one step (see it for the meaning and units)."""

    gamma_before: FloatArray
    gamma_after: FloatArray
    cross_track: FloatArray
    collided: NDArray[np.bool_]
    clearance: FloatArray
    action: FloatArray
    previous_action: FloatArray
    active: NDArray[np.bool_]
    mission_speed: float
    dt: float
    near_miss_distance: float
    schedule_before: FloatArray
    schedule_after: FloatArray
    clearance_polygon: FloatArray
    clearance_vessel: FloatArray
    clearance_teammate: FloatArray
    clearance_distance: float


_PER_CRAFT = tuple(
    f.name
    for f in fields(RewardInputs)
    if f.name not in ("mission_speed", "dt", "near_miss_distance", "clearance_distance")
)


def weighted_reward_terms(
    inputs: Sequence[RewardInputs], weights: RewardWeights
) -> list[tuple[dict[str, FloatArray], FloatArray]]:
    """Weighted terms and their sum ``sum_k w_k term_k`` of several envs in one pass.

    The per-craft arrays of all envs are stacked, :func:`reward_terms` runs once over the rows
    (with each env's team for the formation spread and its mission speed and ``dt`` per row),
    and each env gets its own rows back: the numbers of a lone :func:`reward_terms` call, bit
    for bit (every term is element-wise per craft; the formation spread is per team). The
    envs must share ``near_miss_distance`` and ``clearance_distance`` (one env config).
    """
    first = inputs[0]
    if len(inputs) == 1:
        stacked = {name: getattr(first, name) for name in _PER_CRAFT}
        speed: float | FloatArray = first.mission_speed
        dt: float | FloatArray = first.dt
        sizes = [first.gamma_after.shape[0]]
    else:
        stacked = {name: np.concatenate([getattr(x, name) for x in inputs]) for name in _PER_CRAFT}
        sizes = [x.gamma_after.shape[0] for x in inputs]
        speed = np.repeat([x.mission_speed for x in inputs], sizes)
        dt = np.repeat([x.dt for x in inputs], sizes)
    terms = weighted_terms(
        reward_terms(
            stacked["gamma_before"],
            stacked["gamma_after"],
            stacked["cross_track"],
            stacked["collided"],
            stacked["clearance"],
            stacked["action"],
            stacked["previous_action"],
            stacked["active"],
            speed,
            dt,
            first.near_miss_distance,
            stacked["schedule_before"],
            stacked["schedule_after"],
            clearance_polygon=stacked["clearance_polygon"],
            clearance_vessel=stacked["clearance_vessel"],
            clearance_teammate=stacked["clearance_teammate"],
            clearance_distance=first.clearance_distance,
            team_sizes=sizes,
        ),
        weights,
    )
    total = sum(terms.values())
    if len(inputs) == 1:
        return [(terms, total)]  # type: ignore[list-item]
    out = []
    lo = 0
    for size in sizes:
        out.append(({k: v[lo : lo + size] for k, v in terms.items()}, total[lo : lo + size]))  # type: ignore[index]
        lo += size
    return out
