"""The committed escape of ``cas`` (``escape_commit``, docs/cas_additions.md, "Committed escape").

Scenes are built here, outside every suite: the escape is flown in closed loop on a kinematic
craft (the first-order surge and yaw-rate lags of the env's kinematic model) against
constant-velocity vessels that it sees as tracks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.cas_escape import CommittedEscape, EscapeParams, manoeuvre_samples
from marine_cas_env.tracking.base import TrackEstimate
from tests.helpers import unit_mission


def _fly(escape, mission, own, vessels, steps, desired=(1.5, 0.0), statics=None):
    """Closed loop: the escape's command each 1 s step on a kinematic craft (the first-order
    surge and yaw-rate lags of the env's kinematic model); returns the least clearance to each vessel's contact
    radius (m), the chosen courses (rad) and the craft's states."""
    vessel = mission.vessel
    state = np.array(own, dtype=float)
    clearance = np.full(len(vessels), np.inf)
    courses, states = [], []
    for k in range(steps):
        t = float(k)
        tracks = [
            TrackEstimate(
                j, t, np.asarray(p) + np.asarray(v) * t, np.asarray(v, dtype=float), np.eye(2) * 0.04, r
            )
            for j, (p, v, r) in enumerate(vessels)
        ]
        surge, yaw = escape.command(state, t, tracks, {}, statics or {}, desired)
        courses.append(escape.last_choice.course)
        for sub in range(10):
            dt = 0.1
            state[3] += (surge - state[3]) * (1.0 - math.exp(-dt / vessel.surge_time_constant))
            state[5] += (yaw - state[5]) * (1.0 - math.exp(-dt / vessel.yaw_time_constant))
            state[2] += state[5] * dt
            state[0] += state[3] * math.cos(state[2]) * dt
            state[1] += state[3] * math.sin(state[2]) * dt
            tt = t + (sub + 1) * dt
            for j, (p, v, r) in enumerate(vessels):
                q = np.asarray(p) + np.asarray(v) * tt
                clearance[j] = min(clearance[j], math.hypot(*(state[:2] - q)) - r - vessel.radius)
        states.append(state.copy())
    return clearance, np.array(courses), np.array(states)


def test_three_vessels_converging_keep_one_escape_side() -> None:
    """Three vessels converge on the craft at once, from ahead, from starboard and from port
    astern: the escape commits to one way out, never flips its course by more than a small
    change once committed, and keeps clear of all three."""
    mission = unit_mission()
    vessels = [
        ((40.0, 0.0), (-1.5, 0.0), 4.0),  # head-on
        ((20.0, -30.0), (-0.5, 1.5), 4.0),  # crossing from starboard
        ((-20.0, 18.0), (1.2, -0.6), 4.0),  # from port astern
    ]
    esc = CommittedEscape(mission, EscapeParams(horizon=24.0))
    clearance, courses, _ = _fly(esc, mission, [0.0, 0.0, 0.0, 1.5, 0.0, 0.0], vessels, 30)
    assert np.all(clearance > 0.0), clearance
    jumps = np.abs(np.angle(np.exp(1j * np.diff(courses))))
    # The committed course does not swing from one side to the other (a one-step choice does).
    assert np.max(jumps) < math.radians(100.0), np.degrees(jumps)
    assert np.count_nonzero(jumps > math.radians(25.0)) <= 2, np.degrees(jumps)


def test_escape_runs_clear_rather_than_stopping_in_a_vessels_way() -> None:
    """A large vessel (radius 10 m) comes straight at a craft that heads towards it: stopping
    only delays the contact, and running across its course avoids it. The escape runs."""
    mission = unit_mission()
    vessels = [((0.0, -24.0), (0.0, 0.76), 10.0)]
    own = [0.0, 0.0, -0.5 * math.pi - 0.3, 1.2, 0.0, 0.0]
    esc = CommittedEscape(mission, EscapeParams(horizon=24.0))
    clearance, _, states = _fly(esc, mission, own, vessels, 30, desired=(1.2, -0.5 * math.pi))
    assert clearance[0] > 0.0
    assert esc.last_choice is not None and esc.last_choice.speed > 0.0
    assert abs(states[-1][0]) > 12.0  # out of the vessel's lane


def test_commitment_is_kept_while_free_and_dropped_when_unsafe() -> None:
    """A free escape course is kept over the following steps (kept=True) as the craft flies it;
    when a new vessel makes it unsafe it is re-chosen at once."""
    mission = unit_mission()
    esc = CommittedEscape(mission, EscapeParams(horizon=24.0, hold=6.0))
    kept = []
    original = esc.command

    def spy(*args, **kwargs):
        out = original(*args, **kwargs)
        kept.append(esc.last_choice.kept)
        return out

    esc.command = spy  # type: ignore[method-assign]
    vessels = [((30.0, 0.0), (-1.5, 0.0), 4.0)]
    _, courses, states = _fly(esc, mission, [0.0, 0.0, 0.0, 1.5, 0.0, 0.0], vessels, 6)
    assert not kept[0] and all(kept[1:]), kept
    assert np.allclose(courses, courses[0])
    # A vessel appears on the committed course, 12 m ahead of the craft: the commitment is dropped.
    c, own, t = float(courses[-1]), states[-1], 6.0
    head_on = TrackEstimate(0, t, np.array([30.0 - 1.5 * t, 0.0]), np.array([-1.5, 0.0]), np.eye(2) * 0.04, 4.0)
    ahead = own[:2] + 12.0 * np.array([math.cos(c), math.sin(c)])
    blocker = TrackEstimate(1, t, ahead, np.zeros(2), np.eye(2) * 0.04, 4.0)
    original(own, t, [head_on, blocker], {}, {}, (1.5, 0.0))
    assert not esc.last_choice.kept
    assert abs(math.remainder(esc.last_choice.course - c, 2 * math.pi)) > math.radians(10.0)


def replace_time(track: TrackEstimate, t: float) -> TrackEstimate:
    return TrackEstimate(
        track.track_id,
        t,
        track.position + track.velocity * (t - track.time),
        track.velocity,
        track.position_cov,
        track.radius,
    )


def test_escape_never_enters_a_known_polygon() -> None:
    """A coast 6 m ahead and a vessel closing from astern: every moving candidate enters the
    coast within the static horizon, so the escape stops (the stop is never excluded)."""
    mission = unit_mission()
    wall = {0: np.array([[6.0, -60.0], [60.0, -60.0], [60.0, 60.0], [6.0, 60.0]])}
    esc = CommittedEscape(mission, EscapeParams(horizon=24.0))
    own = np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0])
    astern = TrackEstimate(0, 0.0, np.array([-30.0, 0.0]), np.array([2.0, 0.0]), np.eye(2) * 0.04, 2.0)
    u, _ = esc.command(own, 0.0, [astern], {}, wall, (1.5, 0.0))
    assert u == 0.0


def test_manoeuvre_samples_turn_then_run() -> None:
    """Without lags and with a high gain, a 90 deg port turn at 10 deg/s from 1.5 m/s runs on a
    circle of radius u / r = 8.6 m for 9 s, then straight north. With the craft's lags, a stop
    from 1.5 m/s runs out ``u_0 T_u`` = 1.65 m, and a craft turning to starboard at full rate
    first has to stop that turn: it goes on turning starboard for a while before turning port."""
    r = math.radians(10.0)
    pts = manoeuvre_samples(
        np.zeros(2), 0.0, 1.5, r, np.array([0.5 * math.pi]), np.array([1.5]), r, 1e3, 1e-6, 1e-6, 0.05, 400
    )
    rho = 1.5 / r
    assert pts[0, 180] == pytest.approx([rho, rho], abs=0.15)
    assert pts[0, -1, 0] == pytest.approx(rho, abs=0.15)
    stop = manoeuvre_samples(np.zeros(2), 0.0, 1.5, 0.0, np.array([0.0]), np.array([0.0]), r, 0.8, 1.1, 1.0, 0.5, 60)
    assert stop[0, -1] == pytest.approx([1.5 * 1.1, 0.0], abs=0.02)
    lagged = manoeuvre_samples(
        np.zeros(2), 0.0, 1.5, -r, np.array([0.5 * math.pi]), np.array([1.5]), r, 0.8, 1.1, 1.0, 0.5, 4
    )
    assert lagged[0, 2, 1] < 0.0  # still drifting to starboard after 1 s


def test_bad_escape_params_are_rejected() -> None:
    with pytest.raises(ValueError, match="horizon"):
        EscapeParams(horizon=0.0)
    with pytest.raises(ValueError, match="speed_fractions"):
        EscapeParams(speed_fractions=(0.0, 1.5))
    with pytest.raises(ValueError, match="hold"):
        EscapeParams(hold=-1.0)
