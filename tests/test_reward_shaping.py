"""The clearance shaping terms: analytical values, defaults that change nothing, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from marine_cas_env import parallel_env
from marine_cas_env.env.config import RewardWeights
from marine_cas_env.env.rewards import REWARD_TERMS, clearance_shaping, reward_terms


def _terms(**kw: object) -> dict[str, np.ndarray]:
    n = 3
    base = dict(
        gamma_before=np.zeros(n),
        gamma_after=np.full(n, 1.5),
        cross_track=np.zeros(n),
        collided=np.zeros(n, bool),
        clearance=np.full(n, np.inf),
        action=np.zeros((n, 2)),
        previous_action=np.zeros((n, 2)),
        active=np.ones(n, bool),
        mission_speed=1.5,
        dt=1.0,
        near_miss_distance=10.0,
        schedule_before=np.zeros(n),
        schedule_after=np.full(n, 1.5),
    )
    base.update(kw)
    return reward_terms(**base)  # type: ignore[arg-type]


def test_clearance_shaping_values() -> None:
    c = np.array([0.0, -1.0, 15.0, 30.0, 45.0, np.inf])
    np.testing.assert_allclose(clearance_shaping(c, 30.0, 6), [-1.0, -1.0, -0.25, 0.0, 0.0, 0.0])
    assert not clearance_shaping(None, 30.0, 4).any()


def test_each_kind_reads_its_own_clearance() -> None:
    t = _terms(
        clearance_polygon=np.array([10.0, np.inf, np.inf]),
        clearance_vessel=np.array([np.inf, 20.0, np.inf]),
        clearance_teammate=np.array([np.inf, np.inf, 0.0]),
        clearance_distance=40.0,
    )
    np.testing.assert_allclose(t["clearance_polygon"], [-(0.75**2), 0.0, 0.0])
    np.testing.assert_allclose(t["clearance_vessel"], [0.0, -0.25, 0.0])
    np.testing.assert_allclose(t["clearance_teammate"], [0.0, 0.0, -1.0])
    assert set(t) == set(REWARD_TERMS)


def test_default_weights_leave_the_reward_unchanged() -> None:
    assert RewardWeights().clearance_polygon == RewardWeights().clearance_vessel == 0.0
    assert RewardWeights().clearance_teammate == 0.0
    rewards = []
    for weights in ({}, {"clearance_polygon": 0.0}):
        env = parallel_env("paper_fig1", reward_weights=weights)
        env.reset(seed=3)
        total = []
        for _ in range(40):
            _, r, _, _, infos = env.step({a: np.array([0.3, 0.0], np.float32) for a in env.agents})
            total.append([r[a] for a in sorted(r)])
            assert all(infos[a]["reward_clearance_teammate"] == 0.0 for a in infos)
        rewards.append(np.array(total))
    np.testing.assert_array_equal(rewards[0], rewards[1])


def test_weighted_clearance_terms_reach_the_reward() -> None:
    # paper_fig1's craft sail 12-25 m apart in formation: teammate clearance is under 40 m.
    env = parallel_env(
        "paper_fig1", clearance_distance=40.0, reward_weights={"clearance_teammate": 1.0}
    )
    env.reset(seed=0)
    _, rewards, _, _, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert any(infos[a]["reward_clearance_teammate"] < 0.0 for a in infos)
    for a, r in rewards.items():
        total = sum(infos[a][f"reward_{t}"] for t in REWARD_TERMS)
        assert r == pytest.approx(total)


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), "30"])
def test_bad_clearance_distance(bad: object) -> None:
    with pytest.raises(ValueError, match="clearance_distance"):
        parallel_env("paper_fig1", clearance_distance=bad)


def test_bad_clearance_weight() -> None:
    with pytest.raises(ValueError, match="clearance_vessel"):
        parallel_env("paper_fig1", reward_weights={"clearance_vessel": -1.0})


def test_speed_term_values() -> None:
    # v_L = 1.5 m/s, dt = 1 s: on speed 0, twice the speed or stopped -1, half speed -0.5.
    t = _terms(gamma_before=np.zeros(3), gamma_after=np.array([1.5, 3.0, 0.75]))
    np.testing.assert_allclose(t["speed"], [0.0, -1.0, -0.5])
    t = _terms(gamma_before=np.zeros(3), gamma_after=np.array([0.0, 6.0, -1.0]))
    np.testing.assert_allclose(t["speed"], [-1.0, -1.0, -1.0])
