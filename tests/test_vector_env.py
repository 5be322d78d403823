"""The vector env: exactness against the lone env, auto-reset, padding, bad input, fuzz."""

from __future__ import annotations

import numpy as np
import pytest

import marine_cas_env
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from marine_cas_env.vector import RandomScenarioSampler, ScenarioListSampler
from marine_cas_env.vector.vector_env import AGENT_BOOL_KEYS, AGENT_FLOAT_KEYS, AGENT_INT_KEYS

SMALL = RandomScenarioParams(team_size=(1, 4), path_length=(200, 400))


def _mixed_batch() -> list:
    """paper_fig1, an Imazu case and 10 random scenarios with mixed team sizes."""
    scenarios = ["paper_fig1", "imazu_07"] + [random_scenario(100 + k, SMALL) for k in range(10)]
    sizes = {marine_cas_env.parallel_env(s).max_num_agents for s in scenarios}
    assert len(sizes) >= 3, f"the batch should mix team sizes, got {sizes}"
    return scenarios


def _compare(scenarios: list, seed: int, steps: int, **config) -> int:
    """Step a batch and its lone twins with the same actions; assert bit-identical results.

    Returns the number of auto-resets seen (so a test can check that it covered them).
    """
    venv = marine_cas_env.vector_env(scenarios, num_envs=len(scenarios), **config)
    lone = [marine_cas_env.parallel_env(s, **config) for s in scenarios]
    obs, _ = venv.reset(seed=seed)
    for b, env in enumerate(lone):
        o, _ = env.reset(seed=seed + b)
        for a, row in o.items():
            np.testing.assert_array_equal(obs[b, env._index[a]], row)
        assert venv.agent_mask[b].sum() == len(o)
        assert not obs[b, len(o) :].any(), "padded rows must be zero"
    rng = np.random.default_rng(seed + 7)
    resets = 0
    for t in range(steps):
        act = rng.uniform(-1, 1, (venv.num_envs, venv.num_agents, 2)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(act)
        for b, env in enumerate(lone):
            o, r, te, tr, linfo = env.step({a: act[b, env._index[a]] for a in env.agents})
            ended = not env.agents
            got_obs = vinfo["final_obs"][b] if ended else vobs[b]
            got_info = vinfo["final_info"] if ended else vinfo
            for a, info in linfo.items():
                i = env._index[a]
                for key in (*AGENT_FLOAT_KEYS, *AGENT_BOOL_KEYS, *AGENT_INT_KEYS):
                    assert got_info[key][b, i] == info[key], f"step {t}, env {b}, {a}: info {key}"
                assert np.array_equal(got_info["own_state"][b, i], info["own_state"])
                assert got_info["time"][b] == info["time"]
                assert got_info["mission_completed"][b] == info["mission_completed"]
            assert vinfo["_final_obs"][b] == ended, f"step {t}, env {b}: auto-reset flag"
            for a in o:
                i = env._index[a]
                assert got_obs[i].tobytes() == o[a].tobytes(), f"step {t}, env {b}, {a}: obs differ"
                assert vrew[b, i] == r[a], f"step {t}, env {b}, {a}: reward {vrew[b, i]!r} != {r[a]!r}"
                assert vterm[b, i] == te[a] and vtrunc[b, i] == tr[a], f"step {t}, env {b}, {a}: ends differ"
            rows = [env._index[a] for a in o]
            others = np.setdiff1d(np.arange(venv.num_agents), rows)
            assert not vrew[b, others].any() and not vterm[b, others].any() and not vtrunc[b, others].any()
            if ended:
                resets += 1
                o, _ = env.reset()
                for a, row in o.items():
                    assert np.array_equal(vobs[b, env._index[a]], row), f"step {t}, env {b}: first obs after reset"
            live = np.zeros(venv.num_agents, dtype=bool)
            live[[env._index[a] for a in env.agents]] = True
            assert np.array_equal(venv.agent_mask[b], live), f"step {t}, env {b}: agent_mask"
    venv.close()
    return resets


def test_exact_against_lone_envs_imm() -> None:
    resets = _compare(_mixed_batch(), seed=11, steps=45, tracker="imm", max_steps=20)
    assert resets >= 12, "every env should have auto-reset at least once"


def test_exact_with_a_large_team_beside_small_ones() -> None:
    """Teams of 8+ craft sum pairwise in numpy: their rows must not change with the batch's padding."""
    large = RandomScenarioParams(team_size=(9, 9), path_length=(200, 400))
    six = RandomScenarioParams(team_size=(6, 6), path_length=(200, 400))
    # Rows of the 6-craft team are padded to the 9-craft team's width (8 broadcasts, 9 mates).
    scenarios = [random_scenario(7, large), random_scenario(5, six), "paper_fig1", random_scenario(3, SMALL)]
    assert _compare(scenarios, seed=2, steps=25, tracker="imm", max_steps=12) >= 4


@pytest.mark.parametrize("tracker", ["kf", "truth"])
def test_exact_against_lone_envs_other_trackers(tracker: str) -> None:
    scenarios = _mixed_batch()[::2]
    assert _compare(scenarios, seed=3, steps=30, tracker=tracker, max_steps=12, collision_ends="agent") >= 6


def test_exact_with_sampler_against_lone_envs() -> None:
    """Env b of a sampled batch is the lone env of the scenario its generator draws."""
    sampler = RandomScenarioSampler(SMALL, seed_range=(0, 10_000))
    venv = marine_cas_env.vector_env(sampler, num_envs=3, tracker="kf", max_steps=8)
    obs, _ = venv.reset(seed=5)
    rng = np.random.default_rng(1)
    for b in range(3):
        gen = np.random.default_rng([5 + b, 1])
        env = marine_cas_env.parallel_env(sampler.sample(gen), tracker="kf", max_steps=8)
        o, _ = env.reset(seed=5 + b)
        assert all(np.array_equal(obs[b, env._index[a]], v) for a, v in o.items())
    for _ in range(10):
        venv.step(rng.uniform(-1, 1, (3, venv.num_agents, 2)))
    assert (venv.episode_counts == 2).all()
    assert venv.num_agents == 4


def test_reproducible_and_seed_list() -> None:
    def run(seed):
        venv = marine_cas_env.vector_env("paper_fig1", num_envs=3, tracker="kf", max_steps=6)
        out = [venv.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for _ in range(9):
            out.append(venv.step(rng.uniform(-1, 1, (3, 3, 2)))[0])
        return np.stack(out)

    a, b = run(4), run([4, 5, 6])
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 0], a[:, 1]), "envs of a batch must get different seeds"


def test_spaces_masks_and_infos() -> None:
    venv = marine_cas_env.vector_env(["paper_fig1", random_scenario(3, SMALL)], num_envs=2, tracker="kf")
    obs, infos = venv.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (2, venv.num_agents, venv.obs_dim)
    assert venv.observation_space.shape == (venv.obs_dim,) and venv.action_space.shape == (2,)
    assert infos["gamma"].shape == (2, venv.num_agents) and infos["time"].shape == (2,)
    _, rew, term, trunc, infos = venv.step(np.zeros((2, venv.num_agents, 2)))
    assert rew.shape == term.shape == trunc.shape == (2, venv.num_agents)
    assert infos["final_obs"].shape == obs.shape and infos["_final_obs"].shape == (2,)
    assert np.array_equal(infos["acted"], venv.agent_mask)
    total = sum(infos[f"reward_{t}"] for t in marine_cas_env.env.rewards.REWARD_TERMS)
    np.testing.assert_allclose(total, rew, rtol=1e-12)
    venv.close()


def test_list_sampler_and_files(tmp_path) -> None:
    from marine_cas_env.scenarios.io import save_scenario

    path = save_scenario(random_scenario(9, SMALL), tmp_path / "s.yaml")
    venv = marine_cas_env.vector_env(ScenarioListSampler([str(path), "imazu_01"]), num_envs=2, tracker="kf")
    obs, _ = venv.reset(seed=0)
    assert obs.shape[0] == 2
    venv2 = marine_cas_env.vector_env(str(path), num_envs=2, tracker="kf")
    assert venv2.reset(seed=0)[0].shape[0] == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2.5}, "num_envs"),
        ({"scenario": "no_such_scenario"}, "unknown scenario"),
        ({"scenario": 42}, "scenario must be"),
        ({"scenario": []}, "empty"),
        ({"tracker": "nope"}, "tracker"),
        ({"max_agents": 1}, "max_agents"),
        ({"scenario": ScenarioListSampler(["paper_fig1"]), "max_agents": 2}, "max_agents"),
    ],
)
def test_bad_construction(kwargs, match) -> None:
    kwargs = {"scenario": "paper_fig1", "num_envs": 2, **kwargs}
    with pytest.raises((ValueError, TypeError), match=match):
        marine_cas_env.vector_env(**kwargs)


def test_plain_callable_sampler() -> None:
    """A callable rng -> Scenario works; N defaults to 6; a larger team is a clear error."""
    venv = marine_cas_env.vector_env(lambda rng: random_scenario(int(rng.integers(0, 1000)), SMALL), num_envs=2, tracker="kf")
    assert venv.num_agents == 6
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 6, venv.obs_dim)
    big = RandomScenarioParams(team_size=(3, 3))
    venv = marine_cas_env.vector_env(lambda rng: random_scenario(1, big), num_envs=1, max_agents=2)
    with pytest.raises(ValueError, match="max_agents"):
        venv.reset(seed=0)
    named = marine_cas_env.vector_env(lambda rng: "imazu_03", num_envs=1, tracker="kf")
    assert named.reset(seed=0)[0].shape[0] == 1
    bad = marine_cas_env.vector_env(lambda rng: 42, num_envs=1)
    with pytest.raises(TypeError, match="Scenario"):
        bad.reset(seed=0)


def test_bad_actions_and_calls() -> None:
    venv = marine_cas_env.vector_env("paper_fig1", num_envs=2, tracker="kf")
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((2, 3, 2)))
    venv.reset(seed=0)
    for bad, match in [
        (np.zeros((2, 3)), "shape"),
        (np.zeros((3, 3, 2)), "shape"),
        (np.full((2, 3, 2), np.nan), "NaN"),
        (np.full((2, 3, 2), 2.0), "outside"),
        (np.zeros((2, 3, 2), dtype=bool), "bool"),
        ("a", "str"),
    ]:
        with pytest.raises(ValueError, match=match):
            venv.step(bad)
    mixed = marine_cas_env.vector_env(["paper_fig1", random_scenario(3, RandomScenarioParams(team_size=(1, 1)))], num_envs=2, tracker="kf")
    mixed.reset(seed=0)
    act = np.zeros((2, 3, 2))
    act[1, 1:] = np.nan  # padded rows are ignored
    mixed.step(act)
    act[1, 0] = np.nan
    with pytest.raises(ValueError, match="env 1, row 0"):
        mixed.step(act)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=-1)
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    venv.close()
    with pytest.raises(RuntimeError, match="closed"):
        venv.reset(seed=0)


def test_batched_fuzz() -> None:
    """Random scenarios, trackers and actions (also out of bounds, clipped): invariants hold."""
    rng = np.random.default_rng(2024)
    for tracker, ends in (("kf", "agent"), ("truth", "all"), ("imm", "none")):
        venv = marine_cas_env.vector_env(
            RandomScenarioSampler(SMALL), num_envs=4, tracker=tracker, collision_ends=ends,
            out_of_bounds="clip", max_steps=10,
        )
        obs, _ = venv.reset(seed=int(rng.integers(0, 1000)))
        for _ in range(15):
            act = rng.normal(0, 1.5, (4, venv.num_agents, 2))
            obs, rew, term, trunc, infos = venv.step(act)
            assert np.isfinite(obs).all() and np.isfinite(rew).all()
            assert not (obs[~venv.agent_mask] != 0).any() or infos["_final_obs"].any() or ends == "agent"
            assert not (term & trunc).any()
            assert (rew[~infos["acted"]] == 0).all()
            assert (venv.agent_mask.sum(axis=1) > 0).all(), "every env has live craft after auto-reset"
        venv.close()
