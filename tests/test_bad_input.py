"""Bad input gets a clear error that says what was wrong and what was expected."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from marine_cas_env import parallel_env
from marine_cas_env.core.obstacles import ObstacleLeg, StaticObstacle
from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.scenarios.spec import PathSpec, Scenario, VesselSpec


def zeros(env) -> dict:
    return {a: np.zeros(2, dtype=np.float32) for a in env.agents}


@pytest.fixture
def env():
    e = parallel_env("paper_fig1")
    e.reset(seed=0)
    return e


def test_step_before_reset() -> None:
    with pytest.raises(RuntimeError, match="before reset"):
        parallel_env("paper_fig1").step({})


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((2, 2)), np.zeros(1), 0.5, "go"])
def test_wrong_action_shape(env, bad) -> None:
    with pytest.raises(ValueError, match=r"expected shape \(2,\)"):
        env.step({**zeros(env), "asc_0": bad})


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_or_inf_action(env, value) -> None:
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step({**zeros(env), "asc_1": np.array([0.0, value])})


def test_out_of_bounds_action_raises_by_default_and_clips_on_request(env) -> None:
    with pytest.raises(ValueError, match=r"outside the action space \[-1, 1\]"):
        env.step({**zeros(env), "asc_0": np.array([1.5, 0.0])})
    clipping = parallel_env("paper_fig1", out_of_bounds="clip")
    clipping.reset(seed=0)
    clipping.step({**zeros(clipping), "asc_0": np.array([1.5, 0.0])})
    assert clipping.world.nu[0, 0] > 1.5  # full surge reference applied


def test_unknown_agent(env) -> None:
    with pytest.raises(ValueError, match="unknown agent 'asc_9'"):
        env.step({**zeros(env), "asc_9": np.zeros(2)})


def test_action_for_dead_agent() -> None:
    env = parallel_env("paper_fig1", collision_ends="agent")
    env.reset(seed=0)
    env.agents.remove("asc_2")  # as if it had been terminated
    with pytest.raises(ValueError, match="no longer live"):
        env.step({a: np.zeros(2) for a in env.possible_agents})


def test_missing_action_holds_previous_reference(env) -> None:
    env.step({"asc_0": np.array([1.0, 0.0]), "asc_1": np.array([1.0, 0.0]), "asc_2": np.array([1.0, 0.0])})
    for _ in range(10):
        env.step({"asc_0": np.array([1.0, 0.0]), "asc_1": np.array([1.0, 0.0])})  # asc_2 missing
    assert env.world.nu[2, 0] == pytest.approx(env.world.nu[0, 0], rel=1e-6)  # still at full surge


def test_missing_action_raises_when_asked() -> None:
    env = parallel_env("paper_fig1", missing_action="raise")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['asc_2'\]"):
        env.step({"asc_0": np.zeros(2), "asc_1": np.zeros(2)})


def test_actions_not_a_dict(env) -> None:
    with pytest.raises(TypeError, match="actions must be a dict"):
        env.step([np.zeros(2)] * 3)


def test_step_after_episode_end() -> None:
    env = parallel_env("paper_fig1", max_steps=2)
    env.reset(seed=0)
    env.step(zeros(env))
    env.step(zeros(env))
    assert env.agents == []
    assert env.step({}) == ({}, {}, {}, {}, {})  # a no-op, as PettingZoo's converted envs do
    with pytest.raises(ValueError, match="call reset"):
        env.step({"asc_0": np.zeros(2, dtype=np.float32)})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tracker": "magic"}, "invalid config tracker='magic'"),
        ({"n_obstacle_slots": -1}, "n_obstacle_slots"),
        ({"collision_ends": "sometimes"}, "collision_ends"),
        ({"near_miss_distance": 0.0}, "near_miss_distance"),
        ({"max_steps": 0}, "max_steps"),
        ({"dynamics": "hovercraft"}, "dynamics"),
        ({"detection_probability": 1.5}, "detection_probability"),
        ({"render_size": (10, 10)}, "render_size"),
        ({"reward_weights": {"progress": -1.0}}, "reward weight 'progress'"),
    ],
)
def test_invalid_config_value(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        parallel_env("paper_fig1", **kwargs)


def test_unknown_config_key_and_scenario() -> None:
    with pytest.raises(TypeError, match="unknown env config option"):
        parallel_env("paper_fig1", trackr="kf")
    with pytest.raises(TypeError, match="unknown reward weight"):
        parallel_env("paper_fig1", reward_weights={"sped": 1.0})
    with pytest.raises(ValueError, match="unknown scenario 'nowhere'; expected one of"):
        parallel_env("nowhere")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("paper_fig1", render_mode="ascii-art")
    with pytest.raises(ValueError, match="unknown agent"):
        parallel_env("paper_fig1").observation_space("boat")


def test_impossible_parameters() -> None:
    with pytest.raises(ValueError, match="max_speed"):
        VesselParams(max_speed=-1.0)
    with pytest.raises(ValueError, match="cruise_speed"):
        VesselParams(cruise_speed=5.0, max_speed=3.0)
    with pytest.raises(ValueError, match="not simple"):
        StaticObstacle(0, [(0, 0), (10, 10), (10, 0), (0, 10)])
    with pytest.raises(ValueError, match="speed"):
        ObstacleLeg(duration=10.0, speed=-1.0)
    with pytest.raises(ValueError, match="mission_speed"):
        Scenario(
            name="fast",
            description="",
            path=PathSpec(((0.0, 0.0), (100.0, 0.0))),
            vessels=(VesselSpec(),),
            mission_speed=4.0,
        )
    with pytest.raises(ValueError, match="start in contact"):
        parallel_env(
            Scenario(
                name="crowded",
                description="",
                path=PathSpec(((0.0, 0.0), (100.0, 0.0))),
                vessels=(VesselSpec(), VesselSpec(lateral_offset=1.0)),
            )
        ).reset(seed=0)


# ---- issue 14: bounded inputs (docs/reliability.md has the table of these cases) -------------


@pytest.mark.parametrize(
    ("vertices", "match"),
    [
        ([[80, 20], [100, 20], [90, 30], [100, 40], [80, 40], [90, 30]], r"touches itself at \[90(\.0)?, 30"),
        ([[0, 0], [10, 0], [10, 0], [10, 10], [0, 10]], "vertex 2 repeats vertex 1"),
        ([[0, 0], [10, 0], [5, 0], [5, 5]], "crosses or touches itself"),  # a spike back along itself
        ([[0, 0], [10, 0], [10, 10], [10, 5], [0, 5]], "crosses or touches itself"),  # collinear overlap
        ([[0, 0], [10, 10], [10, 0], [0, 10]], "crosses or touches itself"),  # a bow tie
    ],
)
def test_non_simple_polygons_are_refused(vertices, match) -> None:
    with pytest.raises(ValueError, match=match):
        StaticObstacle(0, vertices)


def test_collinear_vertices_in_a_row_are_fine() -> None:
    assert StaticObstacle(0, [[0, 0], [5, 0], [10, 0], [10, 10], [0, 10]]).vertices.shape == (5, 2)


def _fig1_dict() -> dict:
    import json

    from marine_cas_env.scenarios import get_scenario
    from marine_cas_env.scenarios.io import scenario_to_dict

    return json.loads(json.dumps(scenario_to_dict(get_scenario("paper_fig1"))))


def _write(tmp_path, data, name="s.json") -> str:
    import json

    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


@pytest.mark.timeout(120)
def test_ten_thousand_vertex_polygon_validates(tmp_path) -> None:
    from marine_cas_env.scenarios.io import MAX_POINTS, validate_file

    data = _fig1_dict()
    t = np.linspace(0.0, 2.0 * np.pi, MAX_POINTS, endpoint=False)
    r = 30.0 * (1.0 + 0.3 * np.sin(7.0 * t))
    data["static_obstacles"][0]["vertices"] = np.column_stack([600 + r * np.cos(t), 600 + r * np.sin(t)]).tolist()
    assert validate_file(_write(tmp_path, data)) == []  # took minutes with the O(V^2) check
    data["static_obstacles"][0]["vertices"][5000] = data["static_obstacles"][0]["vertices"][7]  # pinch
    (problem,) = validate_file(_write(tmp_path, data))
    assert "static_obstacles[0].vertices" in problem and "not simple" in problem


@pytest.mark.parametrize(
    ("mutate", "field", "fragment"),
    [
        (lambda d: d["path"]["waypoints"].__setitem__(1, [1e15, 0.0]), "path.waypoints[1][0]", "|x| <= 1e+06 m"),
        (lambda d: d.__setitem__("substeps", 10**9), "substeps", "<= 1000"),
        (lambda d: d.__setitem__("max_steps", 10**9), "max_steps", "<= 1000000"),
        (lambda d: d["dynamic_obstacles"][0].__setitem__("position", [1e308, 0.0]), "dynamic_obstacles[0].position[0]", "|x| <= 1e+06 m"),
        (lambda d: d["static_obstacles"][0]["vertices"].__setitem__(0, [0.0, -2e6]), "static_obstacles[0].vertices[0][1]", "|y| <= 1e+06 m"),
        (lambda d: d["dynamic_obstacles"][0]["legs"][0].__setitem__("speed", 1e6), "dynamic_obstacles[0].legs[0].speed", "<= 50 (m/s)"),
        (lambda d: d["dynamic_obstacles"][0]["legs"][0].__setitem__("turn_rate_deg_s", -1e4), "dynamic_obstacles[0].legs[0].turn_rate_deg_s", "|value| <= 360"),
        (lambda d: d["vessels"][0]["params"].__setitem__("max_speed", 1e9), "vessels[0].params.max_speed", "<= 50 (m/s)"),
        (lambda d: d["vessels"][0]["params"].__setitem__("radius", 1e9), "vessels[0].params.radius", "<= 10000 (m)"),
        (lambda d: d.__setitem__("decision_period", 1e6), "decision_period", "<= 60 (s)"),
        (lambda d: d["radar"].__setitem__("max_range", 1e12), "radar.max_range", "<= 100000 (m)"),
        (lambda d: d["comms"].__setitem__("delay_steps", 10**8), "comms.delay_steps", "<= 1000"),
        (lambda d: d["path"].__setitem__("waypoints", [[-9e5, 0.0], [9e5, 0.0], [-9e5, 1.0]]), "path.waypoints", "the limit is 1e+06 m"),
        (lambda d: d.__setitem__("max_steps", True), "max_steps", "found the boolean true"),
    ],
)
def test_magnitude_limits_name_file_field_and_limit(tmp_path, mutate, field, fragment) -> None:
    from marine_cas_env.scenarios.io import ScenarioFileError, load_scenario, validate_file

    data = _fig1_dict()
    mutate(data)
    path = _write(tmp_path, data)
    problems = validate_file(path)
    assert any(p.startswith(f"{path}: {field}: ") and fragment in p for p in problems), problems
    with pytest.raises(ScenarioFileError):
        load_scenario(path)


@pytest.mark.parametrize(
    ("name", "text", "fragment"),
    [
        ("deep.yaml", "name: " + "[" * 5000 + "]" * 5000 + "\n", "nested deeper than 32 levels"),
        ("deep.json", '{"name": ' + "[" * 5000 + "]" * 5000 + "}", "nested deeper than 32 levels"),
        ("deep_map.yaml", "".join("  " * k + f"k{k}:\n" for k in range(200)) + "  " * 200 + "x: 1\n", "nested deeper"),
        (
            "bomb.yaml",
            "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n"
            + "".join(f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 10) + "]\n" for i in range(9)),
            "expands to more than 1000000 values",
        ),
    ],
)
def test_structure_limits_before_parsing(tmp_path, name, text, fragment) -> None:
    import subprocess
    import sys

    from marine_cas_env.scenarios.io import validate_file

    path = _write(tmp_path, text, name)
    (problem,) = validate_file(path)
    assert problem.startswith(f"{path}: line ") and fragment in problem and "the limit is" in problem
    # The CLI gives one line, no RecursionError traceback, for validate and run alike.
    for args in (["validate", path], ["run", "--scenario", path, "--out", str(tmp_path / "run")]):
        proc = subprocess.run(
            [sys.executable, "-m", "marine_cas_env.cli", *args], capture_output=True, text=True, timeout=120
        )
        assert proc.returncode != 0 and "Traceback" not in proc.stderr and "RecursionError" not in proc.stderr
        assert fragment in proc.stdout + proc.stderr


def test_programmatic_scenarios_obey_the_limits_too() -> None:
    base = Scenario(name="ok", description="", path=PathSpec(((0.0, 0.0), (100.0, 0.0))), vessels=(VesselSpec(),))
    import dataclasses

    with pytest.raises(ValueError, match=r"substeps must be an integer in \[1, 1000\]"):
        dataclasses.replace(base, substeps=10**9)
    with pytest.raises(ValueError, match="substeps"):
        dataclasses.replace(base, substeps=True)
    with pytest.raises(ValueError, match=r"path.waypoints: every coordinate must be finite with \|x\|, \|y\| <= 1e\+06"):
        dataclasses.replace(base, path=PathSpec(((0.0, 0.0), (1e15, 0.0))))


@pytest.mark.parametrize("tracker", ["imm", "imm_filterpy", "kf", "truth"])
def test_radar_noise_sigma_zero_works(tracker) -> None:
    env = parallel_env("paper_fig1", radar_noise_sigma=0.0, tracker=tracker)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(zeros(env))
    assert all(np.isfinite(o).all() for o in obs.values())
    assert env.scenario.radar.noise_sigma == 0.0  # the radar is exact; the filters assume 0.1 m


@pytest.mark.parametrize(
    ("bad", "what"),
    [
        (np.array([True, False]), "dtype bool"),
        ([True, 0.5], "the bool True"),
        (np.array([0.5 + 1j, 0.0]), "dtype complex"),
        ([0.5, 1j], "the complex 1j"),
        (["0.5", "0.1"], "the str '0.5'"),
        (np.array(["0.5", "0.1"]), "dtype str"),
        ("0.5", "a str"),
        ([None, 0.5], "the NoneType None"),
    ],
)
def test_actions_of_the_wrong_type_are_refused(env, bad, what) -> None:
    with pytest.raises(ValueError, match=rf"action for 'asc_0' holds .*{re.escape(what)}.*not bool, str or complex"):
        env.step({**zeros(env), "asc_0": bad})


def test_integer_and_numpy_actions_are_fine(env) -> None:
    env.step({"asc_0": [1, 0], "asc_1": np.array([0, -1], dtype=np.int64), "asc_2": np.float32([0.5, 0.5])})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_steps": True}, "invalid config max_steps=True"),
        ({"n_sectors": True}, "invalid config n_sectors=True"),
        ({"reward_weights": {"progress": True}}, "reward weight 'progress'"),
        ({"reward_weights": 3}, "invalid config reward_weights=3"),
        ({"sector_range": "100"}, "invalid config sector_range='100'"),
        ({"sector_range": True}, "invalid config sector_range=True"),
        ({"near_miss_distance": 1j}, "invalid config near_miss_distance=1j"),
        ({"render_size": 5}, "invalid config render_size=5"),
        ({"render_size": (640.0, 640)}, r"invalid config render_size=\(640.0, 640\)"),
        ({"tracker": ["imm"]}, r"invalid config tracker=\['imm'\]"),
        ({"dynamics": ["otter"]}, r"invalid config dynamics=\['otter'\]"),
        ({"radar_noise_sigma": "1"}, "invalid config radar_noise_sigma='1'"),
        ({"radar_noise_sigma": -1.0}, "invalid config radar_noise_sigma=-1.0"),
        ({"detection_probability": False}, "invalid config detection_probability=False"),
    ],
)
def test_config_type_errors_name_the_option(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        parallel_env("paper_fig1", **kwargs)
