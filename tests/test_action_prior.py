"""The action prior: a learned residual on cooperative path following (training/action_prior.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import marine_cas_env
from baselines.registry import make_policy
from marine_cas_env.scenarios.random_gen import RandomScenarioParams, random_scenario
from training.action_prior import ACTION_PRIOR_JSON, ActionPrior

REPO = Path(__file__).resolve().parents[1]


def _path_following_pairs(env: object, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(observations, path_following's actions) of every live craft over an episode.

    The env executes path following's action plus uniform noise of +-0.7 (seeded), so the craft
    leave their paths, turn and change speed, and the follower's commands vary; the follower is
    asked every step, so its projection hint stays current.
    """
    policy = make_policy("path_following", env)
    rng = np.random.default_rng(seed)
    obs, infos = env.reset(seed=seed)
    policy.reset(seed)
    observations, actions = [], []
    while env.agents:
        act = policy.act(obs, infos)
        observations += [obs[a] for a in env.agents]
        actions += [act[a] for a in env.agents]
        noisy = {a: np.clip(act[a] + rng.uniform(-0.7, 0.7, 2), -1, 1).astype(np.float32) for a in act}
        obs, _, _, _, infos = env.step(noisy)
    return np.stack(observations), np.stack(actions)


@pytest.mark.parametrize(
    "scenario",
    ["paper_fig1", "imazu_05", random_scenario(3_900_123, RandomScenarioParams(team_size=(3, 3)), name="team")],
    ids=["paper_fig1", "imazu_05", "random_team_of_3"],
)
def test_prior_is_the_path_followers_action(scenario: object) -> None:
    """The prior computed from the observation alone equals ``path_following``'s action."""
    env = marine_cas_env.parallel_env(scenario)
    observations, actions = _path_following_pairs(env, seed=4)
    assert len(observations) > 50
    inside = np.abs(observations[:, 8]) < 200.0  # cross-track error not clipped
    assert inside.mean() > 0.9
    prior = ActionPrior().prior(observations)
    # path_following rounds its action to float32; the prior is float64 from float32 inputs.
    np.testing.assert_allclose(prior[inside], actions[inside], rtol=0, atol=2e-6)
    # The noise makes the follower turn both ways (not a check on constants), and in a team
    # correct its speed to the teammates' gammas.
    assert np.ptp(actions[:, 1]) > 1.0
    if len(env.possible_agents) > 1:
        assert np.ptp(actions[:, 0]) > 0.05


def test_apply_adds_the_scaled_residual_and_saturates() -> None:
    prior = ActionPrior(residual_scale=2.0)
    env = marine_cas_env.parallel_env("paper_fig1")
    obs, _ = env.reset(seed=0)
    o = np.stack([obs[a] for a in env.agents])
    base = prior.prior(o)
    assert np.allclose(prior.apply(o, np.zeros((len(o), 2))), base.astype(np.float32))
    # Scale 2: from any prior, residuals of +-1 reach both ends of the action range.
    assert np.all(prior.apply(o, np.ones((len(o), 2))) == 1.0)
    assert np.all(prior.apply(o, -np.ones((len(o), 2))) == -1.0)
    half = prior.apply(o, np.full((len(o), 2), 0.1))
    np.testing.assert_allclose(half, np.clip(base + 0.2, -1, 1), atol=1e-6)
    # Residuals outside [-1, 1] are clipped first, like SB3 clips sampled actions.
    assert np.array_equal(prior.apply(o, np.full((len(o), 2), 7.0)), prior.apply(o, np.ones((len(o), 2))))
    # A padded slot (zeros) has no limits: surge -1 (stop), yaw 0.
    assert np.array_equal(prior.prior(np.zeros((1, o.shape[1]))), np.array([[-1.0, 0.0]]))


def test_surge_cap_keeps_the_craft_at_or_below_the_coordinated_speed() -> None:
    env = marine_cas_env.parallel_env("paper_fig1")
    obs, _ = env.reset(seed=0)
    o = np.stack([obs[a] for a in env.agents])
    u_max = o[:, 5].astype(np.float64)
    base = ActionPrior().prior(o)
    capped = ActionPrior(surge_gain_max_mps=0.0)
    up = capped.apply(o, np.ones((len(o), 2)))
    np.testing.assert_allclose(up[:, 0], base[:, 0], atol=1e-6)  # no faster than u_d
    assert np.all(up[:, 1] == 1.0)  # turning is not capped
    assert np.all(capped.apply(o, -np.ones((len(o), 2)))[:, 0] == -1.0)  # slowing down is free
    margin = ActionPrior(surge_gain_max_mps=0.3).apply(o, np.ones((len(o), 2)))
    np.testing.assert_allclose(margin[:, 0], np.minimum(base[:, 0] + 0.6 / u_max, 1.0), atol=1e-6)
    # In m/s: the executed surge reference exceeds u_d by at most the cap.
    u_exec = (margin[:, 0] + 1.0) / 2.0 * u_max
    u_d = (base[:, 0] + 1.0) / 2.0 * u_max
    assert np.all(u_exec - u_d <= 0.3 + 1e-6)


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"kind": "potential_field"}, "not supported"),
        ({"residual_scale": 2.0}, "needs a 'kind'"),
        ({"kind": "los_follower", "gain": 1.0}, "unknown action_prior key"),
        ({"kind": "los_follower", "residual_scale": 0.0}, "residual_scale must be a finite number > 0"),
        ({"kind": "los_follower", "residual_scale": float("nan")}, "residual_scale"),
        ({"kind": "los_follower", "residual_scale": True}, "residual_scale"),
        ({"kind": "los_follower", "lookahead_m": -8.0}, "lookahead_m"),
        ({"kind": "los_follower", "coordination_gain": -0.1}, "coordination_gain must be a finite number >= 0"),
        ({"kind": "los_follower", "curvature_feedforward": 1}, "curvature_feedforward must be true or false"),
        ({"kind": "los_follower", "surge_gain_max_mps": -0.1}, "surge_gain_max_mps must be a finite number >= 0"),
        ([1, 2], "must be a mapping"),
    ],
)
def test_bad_priors_are_refused(raw: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ActionPrior.from_raw(raw)


def test_prior_file_round_trip_and_bad_files(tmp_path: Path) -> None:
    assert ActionPrior.read(tmp_path) is None
    prior = ActionPrior(residual_scale=1.5, lookahead_m=10.0)
    prior.write(tmp_path)
    assert ActionPrior.read(tmp_path) == prior
    assert json.loads((tmp_path / ACTION_PRIOR_JSON).read_text())["residual_scale"] == 1.5
    (tmp_path / ACTION_PRIOR_JSON).write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        ActionPrior.read(tmp_path)
    (tmp_path / ACTION_PRIOR_JSON).write_text(json.dumps({"kind": "los_follower", "residual_scale": -1}))
    with pytest.raises(ValueError, match=ACTION_PRIOR_JSON):
        ActionPrior.read(tmp_path)
    (tmp_path / ACTION_PRIOR_JSON).write_text(" " * 70_000)
    with pytest.raises(ValueError, match="at most 65536 bytes"):
        ActionPrior.read(tmp_path)
    with pytest.raises(ValueError, match="own block first"):
        prior.prior(np.zeros((2, 5)))


def test_prior_vec_env_executes_the_residual_on_the_prior() -> None:
    """The env receives ``prior(last observation) + 2 a``: its next observation's previous action shows it."""
    from training.vec_env import ActionPriorVecEnv, CurriculumStage, MultiAgentVecEnv, ScenarioSampler

    sampler = ScenarioSampler(
        seed_range=(3_000_000, 3_100_000),
        generator={"team_size": [1, 3], "path_length": [200, 300], "static_count": [0, 1]},
        curriculum=(CurriculumStage(1.0, (1.0, 3.0)),),
        env_config={"tracker": "kf", "max_steps": 6},
    )
    prior = ActionPrior()
    venv = ActionPriorVecEnv(MultiAgentVecEnv(sampler, n_envs=2, max_agents=3, seed=9), prior)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step_async(np.zeros((venv.num_envs, 2), dtype=np.float32))
    obs = venv.reset()
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(12):
        residual = rng.uniform(-0.4, 0.4, size=(venv.num_envs, 2)).astype(np.float32)
        executed = prior.apply(obs, residual)
        venv.step_async(residual)
        new_obs, _, dones, infos = venv.step_wait()
        for slot, info in enumerate(infos):
            if not (info.get("acted") and info.get("active")) or dones[slot]:
                continue
            # own.a_u_prev, own.a_r_prev: the action the env executed last step.
            np.testing.assert_allclose(new_obs[slot, 3:5], executed[slot], atol=1e-6)
            checked += 1
        obs = new_obs
    venv.close()
    assert checked > 20


def test_training_with_a_prior_writes_it_and_ppo_applies_it(tmp_path: Path) -> None:
    from training.ppo_policy import load_ppo_policy, load_safe_model
    from training.train import export_run, train
    from training.train_config import TrainConfig

    raw = yaml.safe_load((REPO / "training" / "configs" / "smoke.yaml").read_text())
    raw["action_prior"] = {"kind": "los_follower", "residual_scale": 2.0}
    raw["weight_average"] = {"half_life_agent_steps": 500}
    raw.pop("evaluation", None)
    config = tmp_path / "prior.yaml"
    config.write_text(yaml.safe_dump(raw))
    train(config, tmp_path / "run", progress=False)
    final = tmp_path / "run" / "final"
    for folder in (final, final / "ema"):
        assert ActionPrior.read(folder) == ActionPrior(residual_scale=2.0)
    shipped = export_run(tmp_path / "run", tmp_path / "shipped", episodes=(), source="final/ema")
    assert ActionPrior.read(shipped) == ActionPrior(residual_scale=2.0)

    env = marine_cas_env.parallel_env("imazu_05")
    obs, infos = env.reset(seed=1)
    policy = load_ppo_policy(str(final), env, trust_checkpoint=False)
    policy.reset(1)
    actor, normalizer = load_safe_model(final)
    for _ in range(5):
        actions = policy.act(obs, infos)
        for agent, action in actions.items():
            residual, _ = actor.predict(normalizer(obs[agent]), deterministic=True)
            expected = ActionPrior(residual_scale=2.0).apply(obs[agent][None, :], np.clip(residual, -1, 1))[0]
            assert np.array_equal(action, expected)
        obs, _, _, _, infos = env.step(actions)

    raw["init_from"] = {"checkpoint": str(final)}
    with pytest.raises(ValueError, match="action_prior cannot be combined"):
        TrainConfig.from_dict(raw)
