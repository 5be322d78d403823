"""Benchmark fairness: progress is rewarded up to the coordinated schedule and not beyond, the
schedule term measures early or late, and every episode record carries the speed and time
ratios, so a policy that sails fast to dodge encounters is visible."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import make_policy
from marine_cas_env import parallel_env
from marine_cas_env.env.config import RewardWeights
from marine_cas_env.env.rewards import reward_terms


def _terms(g0, g1, s0, s1, v=1.5, dt=1.0):  # type: ignore[no-untyped-def]
    n = len(g0)
    return reward_terms(
        np.array(g0, float),
        np.array(g1, float),
        np.zeros(n),
        np.zeros(n, bool),
        np.full(n, np.inf),
        np.zeros((n, 2)),
        np.zeros((n, 2)),
        np.ones(n, bool),
        v,
        dt,
        10.0,
        np.array(s0, float),
        np.array(s1, float),
    )


def test_progress_counts_only_up_to_the_schedule() -> None:
    # on schedule at mission speed: 1; twice as fast from on schedule: still 1 (the schedule moved 1.5 m)
    t = _terms([0.0, 0.0], [1.5, 3.0], [0.0, 0.0], [1.5, 1.5])
    np.testing.assert_allclose(t["progress"], [1.0, 1.0])
    # already 10 m ahead and sprinting: progress only as much as the schedule advanced (1, not 2),
    # and the schedule term charges the 10 m lead
    t = _terms([10.0], [13.0], [0.0], [1.5])
    assert t["progress"][0] == pytest.approx(1.0) and t["schedule"][0] == pytest.approx(-(13.0 - 1.5) / 10.0)
    # 10 m late and catching up at twice the mission speed: the whole advance counts
    t = _terms([0.0], [3.0], [10.0], [11.5])
    assert t["progress"][0] == pytest.approx(2.0) and t["schedule"][0] == pytest.approx(-0.85)


def test_schedule_and_formation_terms_are_in_the_default_reward() -> None:
    w = RewardWeights()
    assert w.schedule > 0 and w.formation > 0


def test_running_ahead_earns_less_than_keeping_the_schedule() -> None:
    def episode_return(surge_action: float) -> float:
        env = parallel_env("paper_fig1_no_obstacles", collision_ends="none", max_steps=120)
        env.reset(seed=0)
        total = 0.0
        while env.agents:
            _, rewards, _, _, _ = env.step({a: np.array([surge_action, 0.0], np.float32) for a in env.agents})
            total += sum(rewards.values())
        return total

    # a_u = 0 is 1.5 m/s (mission speed, half of u_max = 3 m/s); a_u = 1 is 3 m/s
    assert episode_return(0.0) > episode_return(1.0)


def test_records_carry_speed_and_time_ratios() -> None:
    env = parallel_env("paper_fig1_no_obstacles")
    policy = make_policy("path_following", env)
    obs, infos = env.reset(seed=0)
    policy.reset(0)
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    m = env.metrics.summary()
    assert m["mission_completed"]
    assert 0.9 <= m["mean_speed_ratio"] <= 1.15
    assert 0.9 <= m["completion_time_ratio"] <= 1.1
    assert m["time_ratio"] == pytest.approx(m["completion_time_ratio"], rel=0.02)
    assert m["nominal_time_s"] > 0 and "n_risk_encounters" in m
