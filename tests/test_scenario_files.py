"""Scenario files: schema errors that name the file and field, exact round trips, safe loading."""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from marine_cas_env.core.vessel import VesselParams
from marine_cas_env.scenarios.imazu import imazu_cases, imazu_scenario
from marine_cas_env.scenarios.io import (
    MAX_FILE_BYTES,
    ScenarioFileError,
    dumps_scenario,
    file_deg_to_rad,
    load_scenario,
    rad_to_file_deg,
    save_scenario,
    scenario_from_dict,
    scenario_json_schema,
    scenario_to_dict,
    schema_dataclass_coverage,
    schema_reference,
    validate_file,
)
from marine_cas_env.scenarios.random_gen import random_scenario
from marine_cas_env.scenarios.registry import SCENARIOS, get_scenario

FORMATS = ("yaml", "json")


def write(tmp_path: Path, data: Any, fmt: str = "yaml", name: str = "scenario") -> Path:
    path = tmp_path / f"{name}.{fmt}"
    text = json.dumps(data) if fmt == "json" else yaml.safe_dump(data, sort_keys=False)
    path.write_text(text)
    return path


def fig6_dict() -> dict[str, Any]:
    return scenario_to_dict(get_scenario("paper_fig6"))


def fig1_dict() -> dict[str, Any]:
    return scenario_to_dict(get_scenario("paper_fig1"))


# ------------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_builtin_scenario_round_trips(tmp_path: Path, name: str, fmt: str) -> None:
    scenario = SCENARIOS[name]()
    path = save_scenario(scenario, tmp_path / f"{name}.{fmt}")
    loaded = load_scenario(path)
    assert loaded == scenario
    assert validate_file(path) == []
    # Written atomically: no temporary file is left beside it.
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


@pytest.mark.parametrize("fmt", FORMATS)
def test_generated_scenarios_round_trip(tmp_path: Path, fmt: str) -> None:
    scenarios = [imazu_scenario(c) for c in imazu_cases()] + [random_scenario(s) for s in range(15)]
    for s in scenarios:
        assert load_scenario(save_scenario(s, tmp_path / f"{s.name}.{fmt}")) == s, s.name


def test_angle_conversion_is_exact_for_any_double() -> None:
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [rng.uniform(-4.0, 4.0, 3000), rng.uniform(-1e-3, 1e-3, 500), [0.0, math.pi, -math.pi]]
    )
    strings = 0
    for x in values:
        deg = rad_to_file_deg(float(x))
        strings += isinstance(deg, str)
        assert file_deg_to_rad(deg) == float(x)
    assert strings > 0  # some radian values have no exact double in degrees: the string form is needed
    assert rad_to_file_deg(math.radians(10.0)) == 10.0
    assert rad_to_file_deg(math.pi / 2) == 90.0


def test_a_hand_written_minimal_file_loads_with_defaults(tmp_path: Path) -> None:
    path = tmp_path / "minimal.yaml"
    path.write_text(
        "name: crossing_demo\n"
        "path:\n  waypoints: [[0, 0], [400, 0]]\n"
        "vessels:\n- {}\n"
        "dynamic_obstacles:\n"
        "- position: [200, -200]\n  heading_deg: 90\n  radius: 5\n"
        "  legs:\n  - {duration: 60, speed: 1.5}\n  - {speed: 1.5, turn_rate_deg_s: 1.0}\n"
    )
    s = load_scenario(path)
    assert s.vessels[0].params == VesselParams()
    assert s.path.waypoints == ((0.0, 0.0), (400.0, 0.0))
    obstacle = s.dynamic_obstacles[0]
    assert obstacle.heading == math.pi / 2
    assert obstacle.legs[0].duration == 60.0 and obstacle.legs[1].duration == math.inf
    assert obstacle.legs[1].turn_rate == math.radians(1.0)
    assert s.mission_speed == 1.5 and s.static_obstacles == ()


@pytest.mark.parametrize("duration", ["inf", "INF", float("inf")])
def test_infinite_leg_duration_spellings(tmp_path: Path, duration: Any) -> None:
    d = fig6_dict()
    d["dynamic_obstacles"][0]["legs"][1]["duration"] = duration
    assert load_scenario(write(tmp_path, d)) == get_scenario("paper_fig6")
    del d["dynamic_obstacles"][0]["legs"][1]["duration"]
    assert load_scenario(write(tmp_path, d, name="omitted")) == get_scenario("paper_fig6")


def test_yaml_file_is_readable(tmp_path: Path) -> None:
    text = dumps_scenario(get_scenario("paper_fig1"))
    assert text.startswith("# marine_cas_env scenario file")
    assert "  - [0.0, 0.0]\n" in text  # points on one line
    assert "heading_deg: 90.0" in text and "max_yaw_rate_deg_s: 10.0" in text
    assert "duration: inf" in text


# ---------------------------------------------------------------------------- schema errors


def _set(d: dict[str, Any], path: str, value: Any) -> None:
    keys = re.findall(r"[^.\[\]]+", path)
    node: Any = d
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is _DELETE:
        del node[int(last) if last.isdigit() else last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value


_DELETE = object()

# (description, base, field path to change, new value, field path in the message, message fragments)
MISTAKES: list[tuple[str, Callable[[], dict[str, Any]], str, Any, str, tuple[str, ...]]] = [
    (
        "missing required field",
        fig6_dict,
        "dynamic_obstacles[0].radius",
        _DELETE,
        "dynamic_obstacles[0].radius",
        ("missing required field", "expected a finite number > 0 and <= 10000 (m)"),
    ),
    ("missing name", fig6_dict, "name", _DELETE, "name", ("missing required field", "expected a string")),
    (
        "missing duration on a leg that is not the last",
        fig6_dict,
        "dynamic_obstacles[0].legs[0].duration",
        _DELETE,
        "dynamic_obstacles[0].legs[0].duration",
        ("missing required field", "'inf'"),
    ),
    (
        "wrong type",
        fig1_dict,
        "vessels[1].params.max_speed",
        "fast",
        "vessels[1].params.max_speed",
        ("expected a finite number > 0 and <= 50 (m/s)", "found the string 'fast'"),
    ),
    (
        "boolean for a number",
        fig1_dict,
        "mission_speed",
        True,
        "mission_speed",
        ("expected a finite number > 0 and <= 50 (m/s)", "found the boolean true"),
    ),
    (
        "out-of-range value",
        fig1_dict,
        "vessels[1].params.max_speed",
        -1.0,
        "vessels[1].params.max_speed",
        ("value out of range", "> 0 and <= 50 (m/s)", "found -1.0"),
    ),
    (
        "out-of-range probability",
        fig1_dict,
        "radar.detection_probability",
        1.5,
        "radar.detection_probability",
        ("value out of range", "<= 1", "found 1.5"),
    ),
    (
        "not an integer",
        fig1_dict,
        "substeps",
        2.5,
        "substeps",
        ("expected an integer >= 1", "found 2.5"),
    ),
    (
        "not one of the choices",
        fig1_dict,
        "vessels[0].params.dynamics",
        "fossen",
        "vessels[0].params.dynamics",
        ("'kinematic', 'otter'", "found the string 'fossen'"),
    ),
    (
        "bad duration",
        fig6_dict,
        "dynamic_obstacles[0].legs[0].duration",
        "forever",
        "dynamic_obstacles[0].legs[0].duration",
        ("a number > 0 (s) or the string 'inf'", "'forever'"),
    ),
    (
        "too few waypoints",
        fig1_dict,
        "path.waypoints",
        [[0.0, 0.0]],
        "path.waypoints",
        ("too few waypoints", "at least 2", "a list of 1 item"),
    ),
    (
        "too few vertices",
        fig1_dict,
        "static_obstacles[1].vertices",
        [[0.0, 0.0], [1.0, 0.0]],
        "static_obstacles[1].vertices",
        ("too few vertices", "at least 3"),
    ),
    (
        "malformed point (three coordinates)",
        fig1_dict,
        "path.waypoints[1]",
        [350.0, 0.0, 1.0],
        "path.waypoints[1]",
        ("malformed point", "[x, y]", "a list of 3 items"),
    ),
    (
        "malformed point (a string coordinate)",
        fig1_dict,
        "static_obstacles[0].vertices[2]",
        [160.0, "north"],
        "static_obstacles[0].vertices[2][1]",
        ("malformed point", "coordinate y", "'north'"),
    ),
    (
        "malformed point (a mapping)",
        fig6_dict,
        "dynamic_obstacles[0].position",
        {"x": 1.0, "y": 2.0},
        "dynamic_obstacles[0].position",
        ("malformed point", "a mapping with keys 'x', 'y'"),
    ),
    (
        "empty team",
        fig1_dict,
        "vessels",
        [],
        "vessels",
        ("too few vessels", "at least 1"),
    ),
    (
        "mission faster than a craft can go",
        fig1_dict,
        "mission_speed",
        5.0,
        "mission_speed",
        ("value out of range", "vessels[0].params.max_speed", "found 5.0"),
    ),
    (
        "cruise speed above max speed",
        fig1_dict,
        "vessels[2].params.cruise_speed",
        3.5,
        "vessels[2].params.cruise_speed",
        ("value out of range", "<= max_speed (3 m/s)", "found 3.5"),
    ),
    (
        "adjacency of the wrong size",
        fig1_dict,
        "comms.adjacency",
        [[0, 1], [1, 0]],
        "comms.adjacency",
        ("3 x 3 matrix", "found 2 rows"),
    ),
    (
        "adjacency entry not 0/1",
        fig1_dict,
        "comms.adjacency",
        [[0, 1, 1], [1, 0, 2], [1, 1, 0]],
        "comms.adjacency[1][2]",
        ("expected 0 or 1", "found 2"),
    ),
    ("wrong schema version", fig1_dict, "schema_version", 2, "schema_version", ("expected 1", "found 2")),
    (
        "self-intersecting polygon",
        fig1_dict,
        "static_obstacles[1].vertices",
        [[372.0, 80.0], [378.0, 86.0], [378.0, 80.0], [372.0, 86.0]],
        "static_obstacles[1].vertices",
        ("not simple",),
    ),
    (
        "fillet that does not fit",
        fig1_dict,
        "path.fillet_radius",
        400.0,
        "path.fillet_radius",
        ("fillet at waypoint 1", "largest radius that fits"),
    ),
    (
        "craft starting inside an island",
        fig6_dict,
        "static_obstacles",
        [{"vertices": [[-5.0, -5.0], [5.0, -5.0], [5.0, 5.0], [-5.0, 5.0]], "name": "rock"}],
        "vessels[0]",
        ("craft 0 starts in contact with static obstacle 0",),
    ),
]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize(
    ("what", "base", "change", "value", "field", "fragments"), MISTAKES, ids=[m[0] for m in MISTAKES]
)
def test_each_kind_of_mistake_names_file_field_found_and_expected(
    tmp_path: Path,
    fmt: str,
    what: str,
    base: Callable[[], dict[str, Any]],
    change: str,
    value: Any,
    field: str,
    fragments: tuple[str, ...],
) -> None:
    d = base()
    _set(d, change, value if value is _DELETE else copy.deepcopy(value))
    path = write(tmp_path, d, fmt)
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert message.startswith(f"{path}: {field}: "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    assert validate_file(path) == info.value.problems


@pytest.mark.parametrize("fmt", FORMATS)
def test_unknown_field_lists_the_valid_ones(tmp_path: Path, fmt: str) -> None:
    d = fig1_dict()
    d["vessels"][1]["params"]["max_sped"] = 2.0
    path = write(tmp_path, d, fmt)
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: vessels[1].params.max_sped: unknown field 'max_sped'")
    assert "did you mean 'max_speed'?" in message
    assert "valid fields here: beam, cruise_speed, dynamics, length, max_deceleration, max_speed" in message


def test_all_problems_of_a_file_are_reported(tmp_path: Path) -> None:
    d = fig1_dict()
    d["vessels"][0]["params"]["radius"] = 0.0
    d["static_obstacles"][0]["colour"] = "green"
    d["radar"]["max_range"] = "far"
    path = write(tmp_path, d)
    problems = validate_file(path)
    assert len(problems) == 3
    assert [p.split(": ")[1] for p in problems] == [
        "vessels[0].params.radius",
        "static_obstacles[0].colour",
        "radar.max_range",
    ]
    with pytest.raises(ScenarioFileError, match="3 problems"):
        load_scenario(path)


def test_bad_yaml_syntax_gives_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: broken\npath:\n  waypoints: [[0, 0], [1, 0]\nvessels:\n- {}\n")
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: line ") and "bad YAML syntax" in message
    line = int(re.search(r"line (\d+)", message).group(1))
    assert line in (3, 4)
    path.write_text("name: a\n  path: b\n")
    with pytest.raises(ScenarioFileError, match=r"line 2, column \d+: bad YAML syntax"):
        load_scenario(path)


def test_bad_json_syntax_gives_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text('{\n  "name": "x",\n  "path": {"waypoints": [[0, 0], [1, 0]]},,\n}\n')
    with pytest.raises(ScenarioFileError, match=r"broken.json: line 3, column \d+: bad JSON syntax"):
        load_scenario(path)


def test_non_finite_json_numbers_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(fig6_dict()).replace('"mission_speed": 1.5', '"mission_speed": NaN'))
    with pytest.raises(ScenarioFileError, match="NaN is not allowed"):
        load_scenario(path)


def test_yaml_infinity_for_a_number_is_out_of_range(tmp_path: Path) -> None:
    d = fig6_dict()
    d["radar"]["max_range"] = float("inf")
    with pytest.raises(
        ScenarioFileError, match=r"radar.max_range: value out of range: expected a finite number"
    ):
        load_scenario(write(tmp_path, d))


def test_duplicate_keys_are_refused(tmp_path: Path) -> None:
    text = yaml.safe_dump(fig6_dict(), sort_keys=False).replace(
        "mission_speed: 1.5", "mission_speed: 1.5\nmission_speed: 2.0"
    )
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    with pytest.raises(
        ScenarioFileError, match=r"line \d+, column 1: bad YAML syntax: found duplicate key 'mission_speed'"
    ):
        load_scenario(path)
    jpath = tmp_path / "dup.json"
    jpath.write_text('{"name": "a", "name": "b"}')
    with pytest.raises(ScenarioFileError, match="duplicate key 'name'"):
        load_scenario(jpath)


def test_file_too_large_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    path.write_text(yaml.safe_dump(fig6_dict()) + "#" * (MAX_FILE_BYTES + 10) + "\n")
    with pytest.raises(
        ScenarioFileError, match=rf"huge.yaml: file too large: \d+ bytes, the limit is {MAX_FILE_BYTES}"
    ):
        load_scenario(path)


def test_too_many_items_is_refused(tmp_path: Path) -> None:
    d = fig6_dict()
    d["path"]["waypoints"] = [[float(i), 0.0] for i in range(10_001)]
    with pytest.raises(
        ScenarioFileError, match=r"path.waypoints: too many waypoints: expected at most 10000"
    ):
        scenario_from_dict(d, source="big")


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    path = write(tmp_path, [1, 2, 3])
    with pytest.raises(
        ScenarioFileError, match=r"\(top level\): expected a mapping of Scenario fields, found a list of 3"
    ):
        load_scenario(path)
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    with pytest.raises(ScenarioFileError, match="the file is empty"):
        load_scenario(empty)


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(
        ScenarioFileError, match=r"unknown file type '.txt'; expected one of .yaml, .yml, .json"
    ):
        load_scenario(tmp_path / "scenario.txt")
    with pytest.raises(ScenarioFileError, match="cannot read the file"):
        load_scenario(tmp_path / "absent.yaml")
    with pytest.raises(ScenarioFileError, match="unknown file type"):
        save_scenario(get_scenario("paper_fig6"), tmp_path / "scenario.toml")


# ------------------------------------------------------------------------------ safe loading


@pytest.mark.parametrize(
    "payload",
    [
        "!!python/object/apply:os.system ['echo pwned > {marker}']",
        "!!python/object/new:marine_cas_env.scenarios.spec.PathSpec {{args: [[[0, 0], [1, 0]]]}}",
        "!!python/name:os.system",
    ],
)
def test_python_tags_are_rejected_and_nothing_runs(tmp_path: Path, payload: str) -> None:
    marker = tmp_path / "marker"
    path = tmp_path / "evil.yaml"
    path.write_text(f"name: evil\npath: {payload.format(marker=marker)}\nvessels:\n- {{}}\n")
    with pytest.raises(ScenarioFileError) as info:
        load_scenario(path)
    assert "line 2" in str(info.value)
    assert "could not determine a constructor for the tag" in str(info.value)
    assert "only plain YAML data is allowed" in str(info.value)
    assert not marker.exists()


# ------------------------------------------------------------------------------- the schema


def test_schema_covers_every_dataclass_field() -> None:
    coverage = schema_dataclass_coverage()
    assert set(coverage) == {
        "Scenario",
        "PathSpec",
        "VesselSpec",
        "VesselParams",
        "StaticObstacleSpec",
        "DynamicObstacleSpec",
        "ObstacleLeg",
        "RadarParams",
        "CommsParams",
    }
    for cls, (missing, extra) in coverage.items():
        assert not missing, f"{cls} fields not in the file schema: {missing}"
        assert not extra, f"{cls} schema attributes not in the dataclass: {extra}"


def test_schema_reference_documents_every_field() -> None:
    text = schema_reference()
    for key in (
        "`vessels[].params.max_yaw_rate_deg_s`",
        "`dynamic_obstacles[].legs[].duration`",
        "`radar.noise_sigma`",
    ):
        assert key in text


def _json_schema_errors(instance: Any, schema: dict[str, Any], path: str = "$") -> list[str]:
    """A minimal validator for the JSON Schema keywords that scenario_json_schema uses."""
    errors: list[str] = []
    if "anyOf" in schema:
        if all(_json_schema_errors(instance, s, path) for s in schema["anyOf"]):
            errors.append(f"{path}: matches no alternative")
        return errors
    if "const" in schema and instance != schema["const"]:
        errors.append(f"{path}: != const")
    if "enum" in schema and instance not in schema["enum"]:
        errors.append(f"{path}: not in enum")
    kind = schema.get("type")
    checks = {
        "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "string": lambda v: isinstance(v, str),
        "array": lambda v: isinstance(v, list),
        "object": lambda v: isinstance(v, dict),
        "null": lambda v: v is None,
    }
    if kind is not None and not checks[kind](instance):
        return [f"{path}: not {kind}"]
    if kind in ("number", "integer"):
        for key, bad in (
            ("minimum", lambda v, b: v < b),
            ("exclusiveMinimum", lambda v, b: v <= b),
            ("maximum", lambda v, b: v > b),
            ("exclusiveMaximum", lambda v, b: v >= b),
        ):
            if key in schema and bad(instance, schema[key]):
                errors.append(f"{path}: violates {key}")
    if kind == "string":
        if "pattern" in schema and not re.search(schema["pattern"], instance):
            errors.append(f"{path}: does not match pattern")
        if len(instance) > schema.get("maxLength", math.inf):
            errors.append(f"{path}: too long")
    if kind == "array":
        if not schema.get("minItems", 0) <= len(instance) <= schema.get("maxItems", math.inf):
            errors.append(f"{path}: wrong length")
        for k, item in enumerate(instance):
            errors += _json_schema_errors(item, schema.get("items", {}), f"{path}[{k}]")
    if kind == "object":
        props = schema.get("properties", {})
        errors += [f"{path}: missing {r}" for r in schema.get("required", []) if r not in instance]
        if schema.get("additionalProperties") is False:
            errors += [f"{path}: unknown {k}" for k in instance if k not in props]
        for key, value in instance.items():
            if key in props:
                errors += _json_schema_errors(value, props[key], f"{path}.{key}")
    return errors


def test_json_schema_accepts_written_files_and_rejects_mistakes() -> None:
    schema = scenario_json_schema()
    json.dumps(schema)  # a plain JSON document
    assert schema["$schema"].endswith("2020-12/schema")
    assert schema["additionalProperties"] is False and set(schema["required"]) == {"name", "path", "vessels"}
    for s in [f() for f in SCENARIOS.values()] + [imazu_scenario(2), random_scenario(3)]:
        assert _json_schema_errors(json.loads(dumps_scenario(s, "json")), schema) == [], s.name
    d = fig1_dict()
    d["vessels"][0]["params"]["max_sped"] = 1.0
    d["path"]["waypoints"] = [[0.0, 0.0]]
    d["radar"]["detection_probability"] = 0.0
    errors = _json_schema_errors(d, schema)
    assert errors == [
        "$.path.waypoints: wrong length",
        "$.vessels[0].params: unknown max_sped",
        "$.radar.detection_probability: violates exclusiveMinimum",
    ]
