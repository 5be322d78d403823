"""Heading-risk features (docs/observation_features.md): analytic cases, a brute-force check,
bad input, and the training / checkpoint plumbing that carries them to ``ppo:PATH``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import marine_cas_env
from marine_cas_env.env.heading_risk import HeadingRisk
from marine_cas_env.env.observation import ObservationLayout
from training.obs_features import FEATURES_JSON, ObservationFeatures, ObservationPipeline

LAYOUT = ObservationLayout(5, 3, 16, 100.0)
REPO = Path(__file__).resolve().parents[1]


def _obs(
    u: float = 1.5,
    radius: float = 2.0,
    mission_speed: float = 1.5,
    obstacles: tuple[tuple[float, float, float, float, float], ...] = (),
    mates: tuple[tuple[float, float, float, float], ...] = (),
) -> np.ndarray:
    """One observation row: own surge ``u``, radius, mission speed (speed factor 1) and slots
    ``(x_b, y_b, vx_rel, vy_rel, R_ob)`` / teammates ``(x_b, y_b, vx_rel, vy_rel)``."""
    x = np.zeros(LAYOUT.size, dtype=np.float32)
    x[LAYOUT.index("own.u")] = u
    x[LAYOUT.index("own.radius")] = radius
    x[LAYOUT.index("own.mission_speed")] = mission_speed
    x[LAYOUT.index("own.speed_factor")] = 1.0
    for k, (px, py, vx, vy, r) in enumerate(obstacles):
        for name, value in (("x_b", px), ("y_b", py), ("vx_b", vx), ("vy_b", vy), ("radius", r), ("present", 1.0)):
            x[LAYOUT.index(f"obstacle[{k}].{name}")] = value
    for k, (px, py, vx, vy) in enumerate(mates):
        for name, value in (("x_b", px), ("y_b", py), ("vx_b", vx), ("vy_b", vy), ("present", 1.0)):
            x[LAYOUT.index(f"teammate[{k}].{name}")] = value
    return x[None, :]


def test_head_on_vessel_analytic() -> None:
    # Vessel 100 m ahead sailing at 1.5 m/s towards the craft (relative -3 m/s); R = 2 + 3 + 5.
    risk = HeadingRisk(n_headings=4, horizon_s=90.0, margin_m=5.0)
    f = risk.features(_obs(obstacles=((100.0, 0.0, -3.0, 0.0, 3.0),)), LAYOUT)[0]
    # Ahead: closing at 3 m/s from 100 m to 10 m: 30 s -> urgency 1 - 30/90.
    assert f[0] == pytest.approx(1.0 - 30.0 / 90.0, abs=1e-12)
    # Astern: the same speed as the vessel, never closer.
    assert f[2] == 0.0
    # Port / starboard: relative velocity (-1.5, -+1.5) from (100, 0) misses by 100/sqrt(2) > 10 m.
    assert f[1] == 0.0 and f[3] == 0.0


def test_contact_empty_and_teammate() -> None:
    risk = HeadingRisk()
    inside = risk.features(_obs(obstacles=((5.0, 0.0, 0.0, 0.0, 3.0),)), LAYOUT)[0]
    assert np.all(inside == 1.0)
    assert np.all(risk.features(np.zeros((3, LAYOUT.size), np.float32), LAYOUT) == 0.0)
    # A teammate's contact radius is twice the craft's own: 20 m ahead at rest relative to the
    # world, radius 2 -> R = 2 + 2 + 5 = 9; sailing at 1.5 m/s ahead meets it after 11/1.5 s.
    f = risk.features(_obs(mates=((20.0, 0.0, -1.5, 0.0),)), LAYOUT)[0]
    assert f[0] == pytest.approx(1.0 - (11.0 / 1.5) / 90.0, abs=1e-12)


def test_matches_brute_force_first_contact() -> None:
    rng = np.random.default_rng(11)
    risk = HeadingRisk(n_headings=8, horizon_s=60.0, margin_m=2.0, speed_factors=(0.5, 1.0, 1.75))
    t_grid = np.linspace(0.0, 60.0, 60001)
    for _ in range(40):
        p = rng.uniform(-150, 150, 2)
        v_rel = rng.uniform(-4, 4, 2)
        r_ob = rng.uniform(1, 10)
        x = _obs(u=1.0, radius=2.0, mission_speed=1.2, obstacles=((p[0], p[1], v_rel[0], v_rel[1], r_ob),))
        x32 = x.astype(np.float32).astype(np.float64)[0]
        p32 = x32[LAYOUT.obstacles][0:2]
        v_abs = x32[LAYOUT.obstacles][2:4] + np.array([x32[0], x32[1]])
        reach = 2.0 + float(x32[LAYOUT.obstacles][4]) + 2.0
        f = risk.features(x, LAYOUT)[0]
        assert f.shape == (24,)
        for lf, factor in enumerate(risk.speed_factors):
            for k, a in enumerate(risk.angles):
                w = factor * 1.2 * np.array([math.cos(a), math.sin(a)])
                d = p32[None, :] + (v_abs - w)[None, :] * t_grid[:, None]
                hit = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) <= reach)
                expected = 0.0 if hit.size == 0 else 1.0 - t_grid[hit[0]] / 60.0
                # factor-major order: the H headings of each speed factor in turn
                assert f[lf * 8 + k] == pytest.approx(expected, abs=2e-4), (p, v_rel, factor, k)


def test_nominal_speed_factor_is_the_default_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate(
        [
            _obs(obstacles=tuple(tuple(rng.uniform(-80, 80, 4)) + (3.0,) for _ in range(3)), mates=((30.0, 5.0, -1.0, 0.2),))
            for _ in range(6)
        ]
    )
    plain = HeadingRisk().features(x, LAYOUT)
    assert np.array_equal(HeadingRisk(speed_factors=(1.0,)).features(x, LAYOUT), plain)
    both = HeadingRisk(speed_factors=(0.5, 1.0)).features(x, LAYOUT)
    assert both.shape == (6, 32) and np.array_equal(both[:, 16:], plain)
    # Slower candidate speeds meet a vessel dead ahead later (or not at all): lower urgency.
    ahead = _obs(obstacles=((60.0, 0.0, -1.5, 0.0, 3.0),))
    slow, nominal = HeadingRisk(speed_factors=(0.5, 1.0)).features(ahead, LAYOUT)[0, [0, 16]]
    assert 0.0 < slow < nominal
    # features.json of a nominal-speed policy does not change; other factors round-trip.
    assert "speed_factors" not in HeadingRisk().to_json()
    risk = HeadingRisk(speed_factors=(0.5, 1.0, 1.5))
    assert HeadingRisk.from_json(json.loads(json.dumps(risk.to_json()))) == risk
    assert ObservationFeatures(risk).size == 48


@pytest.mark.parametrize(
    "raw, match",
    [
        ({"n_headings": 0}, "n_headings"),
        ({"n_headings": 2.5}, "n_headings"),
        ({"horizon_s": 0.0}, "horizon_s"),
        ({"horizon_s": float("nan")}, "horizon_s"),
        ({"margin_m": -1.0}, "margin_m"),
        ({"margin": 1.0}, "unknown heading_risk keys"),
        ({"speed_factors": []}, "speed_factors"),
        ({"speed_factors": [0.0]}, "speed_factors"),
        ({"speed_factors": [1.0, 1.0]}, "speed_factors"),
        ({"speed_factors": [3.5]}, "speed_factors"),
        ({"speed_factors": [True]}, "speed_factors"),
        ({"speed_factors": 1.0}, "speed_factors"),
        ({"speed_factors": [float("inf")]}, "speed_factors"),
        ({"speed_factors": [0.2 * (i + 1) for i in range(9)]}, "speed_factors"),
    ],
)
def test_bad_parameters_are_refused(raw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        HeadingRisk.from_json(raw)


def test_bad_feature_config_and_shape() -> None:
    with pytest.raises(ValueError, match="unknown observation_features"):
        ObservationFeatures.from_raw({"lidar": {}})
    with pytest.raises(ValueError, match="expected"):
        HeadingRisk().features(np.zeros((1, LAYOUT.size + 1)), LAYOUT)


def test_pipeline_and_policy_shape_check() -> None:
    from training.ppo_policy import ObservationNormalizer, policy_from_model

    features = ObservationFeatures(HeadingRisk())
    env = marine_cas_env.parallel_env("imazu_05")
    obs, _ = env.reset(seed=0)
    dim = env.observation_space("asc_0").shape[0]
    norm = ObservationNormalizer(np.full(dim + 16, 0.5), np.full(dim + 16, 4.0), 10.0, 1e-8)
    pipe = ObservationPipeline(features, env.observation_layout, norm)
    x = obs["asc_0"]
    expected = norm(features.augment(x[None, :], env.observation_layout)[0])
    assert np.array_equal(pipe(x), expected)

    class Model:
        observation_shape = (dim,)

    with pytest.raises(ValueError, match="observation features"):
        policy_from_model(Model(), None, "ppo:test", env, features=features)
    Model.observation_shape = (dim + 16,)
    policy_from_model(Model(), None, "ppo:test", env, features=features)


def test_training_with_features_writes_and_loads_them(tmp_path: Path) -> None:
    from training.ppo_policy import load_ppo_policy
    from training.train import train

    raw = yaml.safe_load((REPO / "training" / "configs" / "smoke.yaml").read_text())
    raw["observation_features"] = {"heading_risk": {"n_headings": 8, "horizon_s": 30.0}}
    raw.pop("evaluation", None)
    config = tmp_path / "features.yaml"
    config.write_text(yaml.safe_dump(raw))
    train(config, tmp_path / "run", progress=False)
    final = tmp_path / "run" / "final"
    assert json.loads((final / FEATURES_JSON).read_text()) == {
        "heading_risk": {"n_headings": 8, "horizon_s": 30.0, "margin_m": 5.0}
    }
    policy_json = json.loads((final / "policy.json").read_text())
    env = marine_cas_env.parallel_env("imazu_05")
    assert policy_json["architecture"]["obs_dim"] == env.observation_space("asc_0").shape[0] + 8
    obs, infos = env.reset(seed=1)
    policy = load_ppo_policy(str(final), env)
    policy.reset(1)
    for _ in range(5):
        actions = policy.act(obs, infos)
        assert all(np.all(np.abs(a) <= 1.0) for a in actions.values())
        obs, _, _, _, infos = env.step(actions)


def test_features_and_imitation_are_refused_together() -> None:
    from training.train_config import TrainConfig

    raw = yaml.safe_load((REPO / "training" / "configs" / "ppo_dagger.yaml").read_text())
    raw["observation_features"] = {"heading_risk": {}}
    with pytest.raises(ValueError, match="imitation"):
        TrainConfig.from_dict(raw)


def test_feature_vec_env_extends_observations_and_terminal_observations() -> None:
    from training.vec_env import CurriculumStage, FeatureVecEnv, MultiAgentVecEnv, ScenarioSampler

    sampler = ScenarioSampler(
        seed_range=(3_000_000, 3_100_000),
        generator={"team_size": [1, 2], "path_length": [200, 300], "static_count": [0, 1]},
        curriculum=(CurriculumStage(1.0, (2.0, 4.0)),),
        env_config={"tracker": "kf", "max_steps": 4},
    )
    features = ObservationFeatures(HeadingRisk(n_headings=8))
    base = MultiAgentVecEnv(sampler, n_envs=2, max_agents=2, seed=5)
    venv = FeatureVecEnv(base, features, sampler.observation_layout())
    try:
        dim = base.observation_space.shape[0]
        assert venv.observation_space.shape == (dim + 8,)
        obs = venv.reset()
        assert obs.shape == (4, dim + 8) and obs.dtype == np.float32
        assert np.array_equal(obs[:, dim:], features.heading_risk.features(obs[:, :dim], sampler.observation_layout()).astype(np.float32))
        actions = np.zeros((4, 2), dtype=np.float32)
        ended = 0
        for _ in range(4):
            obs, _, dones, infos = venv.step(actions)
            assert venv.observation_space.contains(obs[0])
            for slot in np.flatnonzero(dones):
                term = infos[slot].get("terminal_observation")
                if term is not None:
                    assert term.shape == (dim + 8,)
                    ended += 1
        assert ended >= 1
    finally:
        venv.close()
    with pytest.raises(ValueError, match="do not match"):
        FeatureVecEnv(base, features, ObservationLayout(5, 3, 8, 100.0))
