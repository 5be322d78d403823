"""Tracker selection by name, as the env config does it (``tracker="kf"``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from marine_cas_env.tracking.base import Tracker
from marine_cas_env.tracking.kalman_cv import CVKalmanTracker
from marine_cas_env.tracking.truth import TruthSource, TruthTracker

if TYPE_CHECKING:
    from marine_cas_env.tracking.bank import IMMTrackerBank


MIN_FILTER_SIGMA = 0.1
"""Smallest fix noise a filter assumes (m): a radar with ``noise_sigma = 0`` (exact fixes) is
tracked as if its noise were this, which keeps the Kalman gains and covariances well
conditioned (docs/reliability.md, "radar_noise_sigma = 0"). The CAS baseline floors its own
IMM the same way."""


@dataclass(frozen=True)
class TrackerContext:
    """What a tracker factory may use to build the tracker of one craft.

    Attributes:
        sensor_range: radar range (m).
        measurement_sigma: radar position noise std per axis (m).
        truth: true obstacle states by time; only the ``"truth"`` ablation may read it.
    """

    sensor_range: float
    measurement_sigma: float
    truth: TruthSource

    @property
    def filter_sigma(self) -> float:
        """The noise the filters assume: ``max(measurement_sigma, MIN_FILTER_SIGMA)`` (m)."""
        return max(float(self.measurement_sigma), MIN_FILTER_SIGMA)


TrackerFactory = Callable[[TrackerContext], Tracker]


def _imm(ctx: TrackerContext) -> Tracker:
    from marine_cas_env.tracking.imm import IMMTracker

    return IMMTracker(ctx.sensor_range, ctx.filter_sigma)


def _imm_filterpy(ctx: TrackerContext) -> Tracker:
    from marine_cas_env.tracking.imm_filterpy import FilterpyIMMTracker

    return FilterpyIMMTracker(ctx.sensor_range, ctx.filter_sigma)


TRACKERS: dict[str, TrackerFactory] = {
    "imm": _imm,
    "imm_filterpy": _imm_filterpy,
    "kf": lambda ctx: CVKalmanTracker(ctx.sensor_range, ctx.filter_sigma),
    "truth": lambda ctx: TruthTracker(ctx.truth, ctx.sensor_range),
}
"""Trackers by name: ``imm`` (batched IMM of EKFs, docs/design.md §4.1, the default), ``imm_filterpy``
(the same IMM on filterpy 2.0, the reference; needs ``pip install filterpy``), ``kf``
(constant-velocity Kalman filter), ``truth`` (ablation: exact states of detected obstacles)."""


def make_tracker(name: str, context: TrackerContext) -> Tracker:
    """Build the tracker ``name`` for one craft.

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    try:
        factory = TRACKERS[name]
    except KeyError:
        raise ValueError(f"unknown tracker {name!r}; expected one of {sorted(TRACKERS)}") from None
    return factory(context)


def _imm_bank(ctx: TrackerContext, n_craft: int) -> IMMTrackerBank:
    from marine_cas_env.tracking.bank import IMMTrackerBank

    return IMMTrackerBank(n_craft, ctx.sensor_range, ctx.filter_sigma)


BANKS: dict[str, Callable[[TrackerContext, int], IMMTrackerBank]] = {"imm": _imm_bank}
"""Trackers that also exist as one filter bank for all craft of an env (same tracks, one
batched filter call per step): ``imm`` (:class:`~marine_cas_env.tracking.bank.IMMTrackerBank`)."""


def make_tracker_bank(name: str, context: TrackerContext, n_craft: int) -> IMMTrackerBank | None:
    """The batched bank of ``n_craft`` trackers ``name``, or None if ``name`` has none."""
    factory = BANKS.get(name)
    return None if factory is None else factory(context, n_craft)
