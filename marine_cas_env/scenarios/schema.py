"""The scenario file schema (version 1): every field, its type, unit, range and default.

:data:`SCENARIO_SCHEMA` mirrors the dataclasses of :mod:`marine_cas_env.scenarios.spec`
(degrees in the ``_deg`` fields). :func:`scenario_from_dict` validates a parsed mapping into a
:class:`~marine_cas_env.scenarios.spec.Scenario` and :func:`scenario_to_dict` writes one
back; :func:`scenario_json_schema` exports it as a JSON Schema (draft 2020-12) and
:func:`schema_reference` as a Markdown table. Reading and writing files is
:mod:`marine_cas_env.scenarios.io`.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from marine_cas_env.core.comms import CommsParams
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.vessel import DYNAMICS_MODELS, VesselParams
from marine_cas_env.scenarios import limits as lim
from marine_cas_env.scenarios.schema_nodes import (
    MAX_LEGS,
    MAX_OBSTACLES,
    MAX_POINTS,
    MAX_VESSELS,
    ROOT_PATH,
    SCHEMA_VERSION,
    Angle,
    Duration,
    FieldSpec,
    Integer,
    LegList,
    ListOf,
    Matrix01,
    Node,
    Nullable,
    Number,
    Obj,
    PointNode,
    ScenarioFileError,
    String,
    ValidationContext,
    describe_value,
    join_path,
)
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

# --------------------------------------------------------------------------------- the schema


def _check_vessel_params(kwargs: dict[str, Any], path: str, ctx: ValidationContext) -> bool:
    default = VesselParams()
    cruise = kwargs.get("cruise_speed", default.cruise_speed)
    top = kwargs.get("max_speed", default.max_speed)
    if cruise > top:
        ctx.fail(
            join_path(path, "cruise_speed"),
            f"value out of range: expected a number <= max_speed ({top:g} m/s), found {cruise!r}",
        )
        return False
    return True


def _check_scenario(kwargs: dict[str, Any], path: str, ctx: ValidationContext) -> bool:
    ok = True
    vessels: tuple[VesselSpec, ...] = kwargs.get("vessels", ())
    speed = kwargs.get("mission_speed", Scenario.__dataclass_fields__["mission_speed"].default)
    for i, v in enumerate(vessels):
        if speed > v.params.max_speed:
            ctx.fail(
                join_path(path, "mission_speed"),
                f"value out of range: expected a number <= vessels[{i}].params.max_speed "
                f"({v.params.max_speed:g} m/s), found {speed!r}",
            )
            ok = False
            break
    path_spec: PathSpec | None = kwargs.get("path")
    if path_spec is not None:
        w = np.asarray(path_spec.waypoints, dtype=float)
        length = float(np.hypot(*np.diff(w, axis=0).T).sum())
        if length > lim.MAX_PATH_LENGTH:
            ctx.fail(
                join_path(path, "path.waypoints"),
                f"value out of range: the path's legs add up to {length:.6g} m; "
                f"the limit is {lim.MAX_PATH_LENGTH:g} m (MAX_PATH_LENGTH)",
            )
            ok = False
    comms: CommsParams | None = kwargs.get("comms")
    if comms is not None and comms.adjacency is not None and len(comms.adjacency) != len(vessels):
        n = len(vessels)
        ctx.fail(
            join_path(path, "comms.adjacency"),
            f"expected a {n} x {n} matrix (one row per vessel), found {len(comms.adjacency)} rows",
        )
        ok = False
    return ok


_POS = {"minimum": 0.0, "exclusive_min": True}
_NONNEG = {"minimum": 0.0}
_SIZE = {**_POS, "maximum": lim.MAX_SIZE}
_SPEED = {**_POS, "maximum": lim.MAX_SPEED}
_TIME = {**_POS, "maximum": lim.MAX_TIME_CONSTANT}
_OFFSET = {"minimum": -lim.MAX_SIZE, "maximum": lim.MAX_SIZE}

VESSEL_PARAMS_SCHEMA = Obj(
    VesselParams,
    (
        FieldSpec("length", "length", Number("m", **_SIZE), "hull length (drawing)"),
        FieldSpec("beam", "beam", Number("m", **_SIZE), "hull beam (drawing)"),
        FieldSpec("radius", "radius", Number("m", **_SIZE), "collision radius R_vh"),
        FieldSpec(
            "cruise_speed", "cruise_speed", Number("m/s", **_SPEED), "nominal surge speed (<= max_speed)"
        ),
        FieldSpec("max_speed", "max_speed", Number("m/s", **_SPEED), "surge-speed limit u_max"),
        FieldSpec(
            "max_yaw_rate_deg_s",
            "max_yaw_rate",
            Angle("deg/s", **_POS, max_abs=lim.MAX_TURN_RATE_DEG_S),
            "yaw-rate limit r_max (degrees per second)",
        ),
        FieldSpec(
            "max_deceleration",
            "max_deceleration",
            Number("m/s^2", **_POS, maximum=lim.MAX_DECELERATION),
            "braking deceleration a",
        ),
        FieldSpec("surge_time_constant", "surge_time_constant", Number("s", **_TIME), "surge lag T_u"),
        FieldSpec("yaw_time_constant", "yaw_time_constant", Number("s", **_TIME), "yaw-rate lag T_r"),
        FieldSpec("dynamics", "dynamics", String(DYNAMICS_MODELS), "dynamics model"),
    ),
    doc="physical and control limits of one craft; omitted fields take the Otter-class defaults",
    check=_check_vessel_params,
)

VESSEL_SCHEMA = Obj(
    VesselSpec,
    (
        FieldSpec("params", "params", VESSEL_PARAMS_SCHEMA, "craft parameters (default: Otter-class USV)"),
        FieldSpec(
            "along_offset", "along_offset", Number("m", **_OFFSET), "formation along-track offset m_i, + ahead"
        ),
        FieldSpec(
            "lateral_offset", "lateral_offset", Number("m", **_OFFSET), "formation lateral offset d_i, + to port"
        ),
        FieldSpec(
            "start_gamma",
            "start_gamma",
            Number("m", minimum=-lim.MAX_PATH_LENGTH, maximum=lim.MAX_PATH_LENGTH),
            "path parameter of the start point",
        ),
        FieldSpec(
            "start_speed",
            "start_speed",
            Nullable(Number("m/s", **_NONNEG, maximum=lim.MAX_SPEED)),
            "initial surge speed; null = mission",
        ),
    ),
    doc="one craft of the team (agent asc_i is vessels[i])",
)

PATH_SCHEMA = Obj(
    PathSpec,
    (
        FieldSpec(
            "waypoints",
            "waypoints",
            ListOf(PointNode(), 2, MAX_POINTS, "waypoints"),
            "nominal path waypoints [x, y] (m), at least two",
            required=True,
        ),
        FieldSpec(
            "fillet_radius",
            "fillet_radius",
            Number("m", **_NONNEG, maximum=lim.MAX_PATH_LENGTH),
            "fillet radius at interior waypoints",
        ),
    ),
    doc="the nominal path p0: straight legs joined by circular fillets",
)

STATIC_SCHEMA = Obj(
    StaticObstacleSpec,
    (
        FieldSpec(
            "vertices",
            "vertices",
            ListOf(PointNode(), 3, MAX_POINTS, "vertices"),
            "polygon vertices [x, y] (m) in order; simple, possibly non-convex",
            required=True,
        ),
        FieldSpec("name", "name", String(), "label"),
    ),
    doc="a static polygon obstacle",
)

LEG_SCHEMA = Obj(
    ObstacleLeg,
    (
        FieldSpec(
            "duration",
            "duration",
            Duration(),
            "leg duration (s) or 'inf'; the last leg may omit it",
            required=True,
        ),
        FieldSpec(
            "speed",
            "speed",
            Number("m/s", **_NONNEG, maximum=lim.MAX_SPEED),
            "speed over ground v",
            required=True,
        ),
        FieldSpec(
            "turn_rate_deg_s",
            "turn_rate",
            Angle("deg/s", max_abs=lim.MAX_TURN_RATE_DEG_S),
            "turn rate omega, + counter-clockwise",
        ),
    ),
    doc="one motion leg of constant speed and turn rate",
)

DYNAMIC_SCHEMA = Obj(
    DynamicObstacleSpec,
    (
        FieldSpec("position", "position", PointNode(), "initial position [x, y] (m)", required=True),
        FieldSpec(
            "heading_deg",
            "heading",
            Angle("deg"),
            "initial heading, counter-clockwise from east",
            required=True,
        ),
        FieldSpec("radius", "radius", Number("m", **_SIZE), "collision radius R_ob", required=True),
        FieldSpec(
            "legs",
            "legs",
            LegList(LEG_SCHEMA, 1, MAX_LEGS, "legs"),
            "motion legs; the last continues",
            required=True,
        ),
        FieldSpec("name", "name", String(), "label (generated traffic: the encounter type)"),
    ),
    doc="a non-cooperative vessel on piecewise-constant (v, omega) legs",
)

RADAR_SCHEMA = Obj(
    RadarParams,
    (
        FieldSpec(
            "max_range", "max_range", Number("m", **_POS, maximum=lim.MAX_RADAR_RANGE), "detection range R_s"
        ),
        FieldSpec("period", "period", Number("s", **_TIME), "scan period"),
        FieldSpec(
            "noise_sigma",
            "noise_sigma",
            Number("m", **_NONNEG, maximum=lim.MAX_SIZE),
            "position noise std per axis (0 = exact fixes)",
        ),
        FieldSpec(
            "detection_probability",
            "detection_probability",
            Number("", minimum=0.0, maximum=1.0, exclusive_min=True),
            "probability of a fix per scan, in (0, 1]",
        ),
    ),
    doc="radar settings shared by all craft",
)

COMMS_SCHEMA = Obj(
    CommsParams,
    (
        FieldSpec("topology", "topology", String(("all_to_all", "ring", "line")), "communication graph"),
        FieldSpec(
            "adjacency",
            "adjacency",
            Nullable(Matrix01()),
            "explicit N x N 0/1 matrix (row i hears from), or null",
        ),
        FieldSpec(
            "loss_probability",
            "loss_probability",
            Number("", minimum=0.0, maximum=1.0, exclusive_max=True),
            "message loss probability, in [0, 1)",
        ),
        FieldSpec(
            "delay_steps",
            "delay_steps",
            Integer(0, "decision steps", maximum=lim.MAX_DELAY_STEPS),
            "delivery delay",
        ),
    ),
    doc="communication between team members",
)

SCENARIO_SCHEMA = Obj(
    Scenario,
    (
        FieldSpec("name", "name", String(), "scenario name", required=True),
        FieldSpec("description", "description", String(), "one paragraph for humans", default=""),
        FieldSpec("path", "path", PATH_SCHEMA, "the nominal path", required=True),
        FieldSpec(
            "vessels", "vessels", ListOf(VESSEL_SCHEMA, 1, MAX_VESSELS, "vessels"), "the team", required=True
        ),
        FieldSpec(
            "static_obstacles",
            "static_obstacles",
            ListOf(STATIC_SCHEMA, 0, MAX_OBSTACLES, "static obstacles"),
            "polygons",
        ),
        FieldSpec(
            "dynamic_obstacles",
            "dynamic_obstacles",
            ListOf(DYNAMIC_SCHEMA, 0, MAX_OBSTACLES, "dynamic obstacles"),
            "moving vessels",
        ),
        FieldSpec(
            "mission_speed", "mission_speed", Number("m/s", **_SPEED), "team speed along the path v_L"
        ),
        FieldSpec("radar", "radar", RADAR_SCHEMA, "radar settings"),
        FieldSpec("comms", "comms", COMMS_SCHEMA, "communication settings"),
        FieldSpec(
            "decision_period",
            "decision_period",
            Number("s", **_POS, maximum=lim.MAX_DECISION_PERIOD),
            "env step length dt",
        ),
        FieldSpec(
            "substeps",
            "substeps",
            Integer(1, maximum=lim.MAX_SUBSTEPS),
            "integration sub-steps per env step",
        ),
        FieldSpec(
            "max_steps",
            "max_steps",
            Integer(1, "env steps", maximum=lim.MAX_EPISODE_STEPS),
            "truncation limit",
        ),
        FieldSpec(
            "goal_tolerance", "goal_tolerance", Number("m", **_SIZE), "finish when gamma >= L - tolerance"
        ),
        FieldSpec(
            "start_position_jitter",
            "start_position_jitter",
            Number("m", **_NONNEG, maximum=lim.MAX_SIZE),
            "std of the start-position perturbation",
        ),
        FieldSpec(
            "start_heading_jitter_deg",
            "start_heading_jitter",
            Angle("deg", **_NONNEG, max_abs=180.0),
            "std of the start-heading perturbation",
        ),
        FieldSpec(
            "obstacle_position_jitter",
            "obstacle_position_jitter",
            Number("m", **_NONNEG, maximum=lim.MAX_SIZE),
            "std of the dynamic-obstacle start perturbation",
        ),
    ),
    doc="a complete mission (marine_cas_env scenario file, schema version 1)",
    check=_check_scenario,
    extra_keys=("schema_version",),
)
"""The scenario file schema: the single source of the loader, the writer and the JSON Schema."""


# ------------------------------------------------------------------------------- public functions


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Plain data (for YAML / JSON) of a scenario, every field written, angles in degrees."""
    return {"schema_version": SCHEMA_VERSION, **SCENARIO_SCHEMA.dump(scenario)}


def scenario_from_dict(data: Any, source: str = "<dict>", check_geometry: bool = True) -> Scenario:
    """Build a :class:`Scenario` from parsed file data, validating it against the schema.

    Args:
        data: the parsed document (a mapping).
        source: name used in error messages (the file name).
        check_geometry: also check what the schema cannot (path fillets, simple polygons, formation
            offsets, craft starting in contact); see :func:`geometry_problems`.

    Raises:
        ScenarioFileError: every problem found, each naming ``source`` and the field path.
    """
    ctx = ValidationContext(source)
    if isinstance(data, dict) and "schema_version" in data:
        version = data["schema_version"]
        if not (isinstance(version, int) and not isinstance(version, bool)) or version != SCHEMA_VERSION:
            ctx.fail("schema_version", f"expected {SCHEMA_VERSION}, found {describe_value(version)}")
    scenario = SCENARIO_SCHEMA.load(data, "", ctx)
    if ctx.problems:
        raise ScenarioFileError(source, ctx.problems)
    assert isinstance(scenario, Scenario)
    if check_geometry:
        problems = geometry_problems(scenario, source)
        if problems:
            raise ScenarioFileError(source, problems)
    return scenario


def geometry_problems(scenario: Scenario, source: str = "<scenario>") -> list[str]:
    """Problems that need geometry to find, each ``"<source>: <field path>: <message>"``.

    Checks that the nominal path can be built (no repeated waypoints, fillets that fit), that every
    polygon is simple with non-zero area, that each formation offset path exists (fillets larger
    than the lateral offsets), and that no craft starts in contact with an obstacle or a teammate.
    """
    from marine_cas_env.core.obstacles import StaticObstacle
    from marine_cas_env.guidance.path import WaypointPath, formation_path
    from marine_cas_env.scenarios.builder import build

    problems: list[str] = []
    for k, obstacle in enumerate(scenario.static_obstacles):
        try:
            StaticObstacle(k, np.array(obstacle.vertices, dtype=float))
        except ValueError as exc:
            problems.append(f"{source}: static_obstacles[{k}].vertices: {exc}")
    try:
        nominal = WaypointPath(np.array(scenario.path.waypoints, dtype=float), scenario.path.fillet_radius)
    except ValueError as exc:
        field = "path.fillet_radius" if "fillet" in str(exc) else "path.waypoints"
        problems.append(f"{source}: {field}: {exc}")
        return problems
    for i, v in enumerate(scenario.vessels):
        if v.along_offset or v.lateral_offset:
            try:
                formation_path(nominal, v.along_offset, v.lateral_offset)
            except ValueError as exc:
                problems.append(f"{source}: vessels[{i}]: {exc}")
    if problems:
        return problems
    try:
        built = build(scenario, np.random.default_rng(0))
        built.world.reset(built.initial_eta, built.initial_nu)
    except ValueError as exc:
        problems.append(f"{source}: {_start_contact_field(str(exc))}: {exc}")
    return problems


def _start_contact_field(message: str) -> str:
    """The field path a start-contact error of the world points at (the craft that touches)."""
    match = re.match(r"craft (\d+)", message)
    return f"vessels[{match.group(1)}]" if match else ROOT_PATH


def scenario_json_schema() -> dict[str, Any]:
    """The scenario file schema as a JSON Schema (draft 2020-12) document."""
    schema = SCENARIO_SCHEMA.json_schema()
    schema["properties"]["schema_version"] = {"const": SCHEMA_VERSION, "description": "file format version"}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://marine-cas-env/scenario.schema.json",
        "title": "marine_cas_env scenario",
        **schema,
    }


def _reference_rows(node: Node, path: str, rows: list[tuple[str, str, str, str]]) -> None:
    if isinstance(node, Nullable):
        _reference_rows(node.inner, path, rows)
    elif isinstance(node, Obj):
        for f in node.fields:
            fpath = join_path(path, f.key)
            rows.append((fpath, f.node.expected(), "yes" if f.required else "no", f.doc))
            _reference_rows(f.node, fpath, rows)
    elif isinstance(node, ListOf):
        _reference_rows(node.item, f"{path}[]", rows)


def schema_reference() -> str:
    """A Markdown table of every field of the file format: path, accepted values, required, meaning."""
    rows: list[tuple[str, str, str, str]] = [
        ("schema_version", f"the integer {SCHEMA_VERSION}", "no", "format")
    ]
    _reference_rows(SCENARIO_SCHEMA, "", rows)
    lines = ["| field | accepted values | required | meaning |", "|---|---|---|---|"]
    lines += [f"| `{p}` | {e} | {r} | {d} |" for p, e, r, d in rows]
    return "\n".join(lines) + "\n"


def schema_dataclass_coverage() -> dict[str, tuple[set[str], set[str]]]:
    """For each schema object: (dataclass fields missing from the schema, schema attrs not in the class).

    Used by the tests so that a field added to a dataclass cannot be silently dropped by the files.
    """
    out: dict[str, tuple[set[str], set[str]]] = {}

    def visit(node: Node) -> None:
        if isinstance(node, Nullable):
            visit(node.inner)
        elif isinstance(node, ListOf):
            visit(node.item)
        elif isinstance(node, Obj):
            attrs = {f.attr for f in node.fields}
            names = {f.name for f in dataclasses.fields(node.cls)}
            out[node.cls.__name__] = (names - attrs, attrs - names)
            for f in node.fields:
                visit(f.node)

    visit(SCENARIO_SCHEMA)
    return out


def scenario_schema_nodes() -> Mapping[str, Obj]:
    """The schema's object nodes by dataclass name (for documentation tools)."""
    return {
        "Scenario": SCENARIO_SCHEMA,
        "PathSpec": PATH_SCHEMA,
        "VesselSpec": VESSEL_SCHEMA,
        "VesselParams": VESSEL_PARAMS_SCHEMA,
        "StaticObstacleSpec": STATIC_SCHEMA,
        "DynamicObstacleSpec": DYNAMIC_SCHEMA,
        "ObstacleLeg": LEG_SCHEMA,
        "RadarParams": RADAR_SCHEMA,
        "CommsParams": COMMS_SCHEMA,
    }
