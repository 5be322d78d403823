"""The batched IMM bank: bit-identical to one IMMTracker per craft (env and CAS use it)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import marine_cas_env
from baselines import make_policy
from baselines.cas import CASController
from marine_cas_env.core.contacts import RadarContact
from marine_cas_env.env.info import contacts_from_info, info_view, tracks_array
from marine_cas_env.tracking.bank import BankTracker, IMMTrackerBank
from marine_cas_env.tracking.base import Tracker, TrackEstimate
from marine_cas_env.tracking.imm import IMMParams, IMMTracker
from marine_cas_env.tracking.imm_ct import make_imm

SIGMA = 2.0
RANGE = 300.0

#: The model sets the bank must reproduce exactly: the turn-rate grid, the two CT sets and the
#: variable-structure grid (whose per-track modes, counters and fix buffers must follow the rows).
PARAM_SETS = pytest.mark.parametrize(
    "params",
    [IMMParams(), IMMParams.cv_ct(), IMMParams(model_set="cv_ct_manoeuvre"), IMMParams.vs_grid(), IMMParams.vs_grid_fast()],
    ids=["turn_grid", "cv_ct", "cv_ct_manoeuvre", "vs_grid", "vs_grid_fast"],
)


def assert_tracks_identical(a: list[TrackEstimate], b: list[TrackEstimate]) -> None:
    assert [t.track_id for t in a] == [t.track_id for t in b]
    for x, y in zip(a, b, strict=True):
        assert x.time == y.time and x.radius == y.radius and x.last_seen == y.last_seen
        assert x.turn_rate == y.turn_rate
        for name in ("position", "velocity", "position_cov"):
            assert np.array_equal(getattr(x, name), getattr(y, name)), name
        assert x.extras.keys() == y.extras.keys()
        for key, value in x.extras.items():
            assert np.array_equal(value, y.extras[key]), key


def _scan(rng: np.random.Generator, t: float, n_craft: int) -> tuple[list[list[RadarContact]], np.ndarray]:
    """Contacts of 4 targets (one circling through +-pi, one that leaves range, an outlier now
    and then, missed detections) seen by ``n_craft`` moving craft."""
    own = np.array([[2.0 * t, 10.0 * i] for i in range(n_craft)])
    targets = {
        1: (50.0 + 1.5 * t, 20.0),  # straight east
        2: (80.0 + 30.0 * math.cos(0.05 * t), 30.0 * math.sin(0.05 * t)),  # circle: heading wraps
        3: (-40.0 - 4.0 * t, -30.0),  # leaves the radar range
        4: (20.0, 60.0 - 1.0 * t),  # straight south
    }
    out = []
    for i in range(n_craft):
        seen = []
        for cid, (x, y) in targets.items():
            if math.hypot(x - own[i, 0], y - own[i, 1]) > RANGE or rng.uniform() < 0.15:
                continue
            fix = np.array([x, y]) + rng.normal(0.0, SIGMA, 2)
            if rng.uniform() < 0.03:
                fix += 80.0  # gated outlier
            seen.append(RadarContact(cid, t, fix, SIGMA, 3.0 + cid))
        out.append(seen)
    return out, own


@PARAM_SETS
def test_batched_imm_groups_match_separate_banks_bit_for_bit(params: IMMParams) -> None:
    rng = np.random.default_rng(3)
    groups = np.array([0, 0, 1, 2, 2, 2])
    n = len(groups)
    x0 = np.column_stack(
        [rng.normal(size=n) * 50, rng.normal(size=n) * 50, rng.uniform(-3.1, 3.1, n), rng.uniform(0.5, 2, n)]
    )
    x0[0, 2] = 3.12  # a heading at +-pi: the grouped wraps must run
    p0 = np.stack([np.diag([4.0, 4.0, 0.1, 0.1])] * n)
    params = dataclasses.replace(params, measurement_sigma=SIGMA)
    big = make_imm(params)
    big.add_tracks(x0, p0, group=groups)
    parts = []
    for g in range(3):
        rows = groups == g
        bank = make_imm(params)
        bank.add_tracks(x0[rows], p0[rows])
        parts.append((rows, bank))
    top_heading = 0.0
    for step in range(200):
        top_heading = max(top_heading, float(np.abs(big.x[..., 2]).max()))
        z = big.x[:, 0, :2] + rng.normal(size=(n, 2)) * (5.0 if step % 17 else 60.0)
        has_fix = rng.uniform(size=n) > 0.3
        big.predict(1.0)
        accepted = big.update(z, has_fix)
        estimates = big.estimates()
        for rows, bank in parts:
            bank.predict(1.0)
            assert np.array_equal(bank.update(z[rows], has_fix[rows]), accepted[rows])
            for mine, theirs in zip(estimates, bank.estimates(), strict=True):
                assert np.array_equal(mine[rows], theirs)
            assert np.array_equal(big.x[rows], bank.x) and np.array_equal(big.P[rows], bank.P)
            for name in big._extra_rows:  # the variable-structure IMM's per-track state
                assert np.array_equal(getattr(big, name)[rows], getattr(bank, name)), name
    assert top_heading > 3.0  # headings went near +-pi: the grouped wraps ran


@PARAM_SETS
def test_bank_equals_one_tracker_per_craft(params: IMMParams) -> None:
    n_craft = 3
    rng = np.random.default_rng(7)
    bank = IMMTrackerBank(n_craft, RANGE, SIGMA, params)
    trackers = [IMMTracker(RANGE, SIGMA, params) for _ in range(n_craft)]
    for tr in trackers:
        tr.reset(np.random.default_rng(0))
    n_tracks = []
    for k in range(120):
        t = float(k)
        contacts, own = _scan(rng, t, n_craft)
        active = [True, k < 80, True]  # craft 1 stops updating (as a dead craft does in the env)
        bank.update(t, contacts, own, active)
        for i, tr in enumerate(trackers):
            if active[i]:
                tr.update(t, contacts[i], own[i])
            assert_tracks_identical(bank.tracks(i), tr.tracks())
        n_tracks.append(bank.n_tracks)
    assert max(n_tracks) >= 9 and min(n_tracks[10:]) < max(n_tracks)  # tracks start and end


def test_bank_views_and_prefetch_match_separate_trackers() -> None:
    rng = np.random.default_rng(11)
    bank = IMMTrackerBank(0, RANGE, SIGMA)
    views = [bank.view(bank.add_craft()) for _ in range(3)]
    assert all(isinstance(v, Tracker) and isinstance(v, BankTracker) for v in views)
    trackers = [IMMTracker(RANGE, SIGMA) for _ in range(3)]
    for v, tr in zip(views, trackers, strict=True):
        v.reset(np.random.default_rng(0))
        tr.reset(np.random.default_rng(0))
    for k in range(60):
        t = float(k)
        contacts, own = _scan(rng, t, 3)
        if k % 5:  # batched, then each view takes its result
            bank.prefetch({i: (t, contacts[i], own[i]) for i in range(3)})
        for i, (v, tr) in enumerate(zip(views, trackers, strict=True)):
            v.update(t, contacts[i], own[i])
            tr.update(t, contacts[i], own[i])
            assert_tracks_identical(v.tracks(), tr.tracks())
        if k == 30:
            views[2].reset(np.random.default_rng(1))
            trackers[2].reset(np.random.default_rng(1))
    with pytest.raises(ValueError, match="repeated or decreasing"):
        views[0].update(59.0, [], own[0])


def test_cas_policy_shares_one_bank_and_acts_as_separate_controllers() -> None:
    """The team's bank gives each controller exactly the tracks of its own IMMTracker."""
    env = marine_cas_env.parallel_env("paper_fig1")
    policy = make_policy("cas", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    solo: dict[str, CASController] = {}
    for step in range(170):
        actions = policy.act(obs, infos)
        for agent in actions:
            ctrl = solo.get(agent)
            if ctrl is None:
                ctrl = solo[agent] = CASController(info_view(infos[agent])["mission"])
                ctrl.reset(0 * 1009 + int(agent.rsplit("_", 1)[-1]))
            assert isinstance(ctrl.tracker, IMMTracker)
            assert np.array_equal(ctrl.act(obs[agent], infos[agent]), actions[agent]), (step, agent)
            team = policy.controller(agent)
            assert isinstance(team, CASController) and isinstance(team.tracker, BankTracker)
            assert_tracks_identical(team.tracker.tracks(), ctrl.tracker.tracks())
        obs, _, _, _, infos = env.step(actions)
    banks = {id(policy.controller(a).tracker.bank) for a in env.possible_agents}  # type: ignore[union-attr]
    assert len(banks) == 1


def test_env_bank_tracks_equal_per_craft_trackers() -> None:
    """The env's bank ("imm") gives the tracks one IMMTracker per craft would give."""
    env = marine_cas_env.parallel_env("paper_fig1")
    obs, infos = env.reset(seed=1)
    trackers = {
        a: IMMTracker(env.scenario.radar.max_range, env.scenario.radar.noise_sigma) for a in env.agents
    }
    policy = make_policy("path_following", env)
    policy.reset(1)
    seen = 0
    for _ in range(200):
        for a in env.agents:
            info = infos[a]
            trackers[a].update(info["time"], contacts_from_info(info), info["own_state"][:2])
            assert_tracks_identical(env.tracks(a), trackers[a].tracks())
            # The info's padded array carries the same numbers.
            np.testing.assert_array_equal(tracks_array(env.tracks(a), len(info["tracks"])), info["tracks"])
            seen += len(env.tracks(a))
        if not env.agents:
            break
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    assert seen > 0


@PARAM_SETS
def test_slices_with_their_own_radar_and_clock_equal_separate_banks(params: IMMParams) -> None:
    """The vector env's shared bank: craft of several envs, each env on its own clock and with its
    own radar (range, fix sigma), give the tracks of one bank per env, bit for bit."""
    radars = [(RANGE, SIGMA), (150.0, 1.0), (400.0, 3.5)]
    separate = [IMMTrackerBank(2, r, s, params) for r, s in radars]
    shared = IMMTrackerBank(6, RANGE, SIGMA, params)
    views = [shared.slice(2 * k, 2, r, s) for k, (r, s) in enumerate(radars)]
    rng = np.random.default_rng(5)
    clocks = [0.0, 3.0, 7.5]  # each env on its own clock
    seen = 0
    for step in range(70):
        times, contacts, positions = [], [], []
        for k in range(3):
            c, own = _scan(rng, clocks[k] + step, 2)
            separate[k].update(clocks[k] + step, c, own)
            times += [clocks[k] + step] * 2
            contacts += list(c)
            positions += list(own)
        shared.update(times, contacts, positions)
        for k in range(3):
            for i in range(2):
                assert_tracks_identical(views[k].tracks(i), separate[k].tracks(i))
                seen += len(separate[k].tracks(i))
    assert seen > 500
    assert shared.imm.measurement_variances is not None  # the tracks carry their radar's sigma^2
