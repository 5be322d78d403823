"""Scenario files: YAML or JSON in, :class:`~marine_cas_env.scenarios.spec.Scenario` out, and back.

File format (schema version 1)
------------------------------
A scenario file is one mapping whose keys mirror the dataclass fields of
:mod:`marine_cas_env.scenarios.spec`, with SI units, except that **angles are degrees** in the
fields whose names end in ``_deg`` (``heading_deg``, ``turn_rate_deg_s``,
``max_yaw_rate_deg_s``, ``start_heading_jitter_deg``); the dataclasses hold radians. World
frame: x east, y north, headings counter-clockwise from +x (east = 0, north = 90 deg). Example::

    schema_version: 1
    name: crossing_demo
    description: One ASC meets a vessel crossing from starboard.
    path:
      waypoints:
      - [0.0, 0.0]
      - [400.0, 0.0]
      fillet_radius: 0.0
    vessels:
    - along_offset: 0.0          # params omitted: the default Otter-class craft
    dynamic_obstacles:
    - position: [200.0, -200.0]
      heading_deg: 90.0
      radius: 5.0
      legs:
      - {duration: 60.0, speed: 1.5}
      - {speed: 1.5, turn_rate_deg_s: 1.0}   # the last leg may omit its duration (= forever)
    mission_speed: 1.5

Every field, its type, unit, range and default is in :data:`SCENARIO_SCHEMA` (a Python
structure), printed as a table by :func:`schema_reference` and exported as a JSON Schema
(draft 2020-12) by :func:`scenario_json_schema`. Leg durations are a number > 0 (s) or the
string ``"inf"``; the last leg may omit it (it then lasts forever). An angle may also be a decimal
string (e.g. ``"57.2957795130823208767981548"``): the writer uses that form only for the rare
radian values that no double-precision degree value converts back to exactly, so that every
scenario survives ``save_scenario`` -> ``load_scenario`` bit for bit.

Safety and limits
-----------------
YAML is parsed with a :class:`yaml.SafeLoader` subclass (plain data only: a ``!!python/object``
tag or any other non-standard tag is an error, nothing is ever unpickled or imported; duplicate
keys are an error) and JSON with :func:`json.loads` (``NaN`` / ``Infinity`` rejected). Files over
:data:`MAX_FILE_BYTES` are refused before parsing, and every list has a maximum length. Files
nested deeper than :data:`~marine_cas_env.scenarios.limits.MAX_NESTING` levels, or YAML whose
aliases expand past :data:`~marine_cas_env.scenarios.limits.MAX_NODES` values, are refused
before they are built; every number has a documented range (coordinates, speeds, sizes,
sub-steps, ...: :mod:`marine_cas_env.scenarios.limits`, docs/reliability.md).

Errors
------
Every mistake is reported as a :class:`ScenarioFileError` (a ``ValueError``) whose message names
the file, the field path (``vessels[1].params.max_speed``), what was found and what was
expected. All problems of a file are collected (``err.problems``), so one run of
``marine-cas validate FILE`` (:func:`validate_file`) lists them all.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import yaml

from marine_cas_env.atomic_io import write_text_atomic
from marine_cas_env.scenarios import limits as lim
from marine_cas_env.scenarios.schema import (
    COMMS_SCHEMA,
    DYNAMIC_SCHEMA,
    LEG_SCHEMA,
    PATH_SCHEMA,
    RADAR_SCHEMA,
    SCENARIO_SCHEMA,
    STATIC_SCHEMA,
    VESSEL_PARAMS_SCHEMA,
    VESSEL_SCHEMA,
    geometry_problems,
    scenario_from_dict,
    scenario_json_schema,
    scenario_schema_nodes,
    scenario_to_dict,
    schema_dataclass_coverage,
    schema_reference,
)
from marine_cas_env.scenarios.schema_nodes import (
    MAX_FILE_BYTES,
    MAX_LEGS,
    MAX_OBSTACLES,
    MAX_POINTS,
    MAX_STRING,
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
    describe_value,
    file_deg_to_rad,
    rad_to_file_deg,
)
from marine_cas_env.scenarios.spec import (
    Scenario,
)

YAML_SUFFIXES = (".yaml", ".yml")
JSON_SUFFIXES = (".json",)


def _format_for(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        return "yaml"
    if suffix in JSON_SUFFIXES:
        return "json"
    raise ScenarioFileError(
        str(path),
        [
            f"{path}: unknown file type {path.suffix!r}; "
            f"expected one of {', '.join(YAML_SUFFIXES + JSON_SUFFIXES)}"
        ],
    )


class _FlowListDumper(yaml.SafeDumper):
    """Safe dumper: block mappings, lists of scalars on one line (``[x, y]``)."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = all(not isinstance(v, (list, dict)) for v in data) and len(data) <= 16
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_FlowListDumper.add_representer(list, _represent_list)


def dumps_scenario(scenario: Scenario, fmt: str = "yaml") -> str:
    """The text of a scenario file, ``fmt`` ``"yaml"`` or ``"json"``."""
    data = scenario_to_dict(scenario)
    if fmt == "json":
        return json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    if fmt != "yaml":
        raise ValueError(f"fmt must be 'yaml' or 'json', got {fmt!r}")
    header = (
        f"# marine_cas_env scenario file (schema version {SCHEMA_VERSION}).\n"
        "# SI units; x east, y north; angles in degrees (fields *_deg), counter-clockwise from east.\n"
    )
    body = yaml.dump(
        data, Dumper=_FlowListDumper, sort_keys=False, allow_unicode=True, default_flow_style=False, width=100
    )
    return header + body


def save_scenario(scenario: Scenario, path: str | os.PathLike[str]) -> Path:
    """Write ``scenario`` to ``path`` (YAML for ``.yaml`` / ``.yml``, JSON for ``.json``), atomically.

    The text goes to a temporary file in the same folder, then :func:`os.replace` puts it in place,
    so a reader never sees a half-written file. Returns the path written.
    """
    target = Path(path)
    text = dumps_scenario(scenario, _format_for(target))
    return write_text_atomic(target, text)


class _StrictSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (plain data only) that also refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        self.flatten_mapping(node)
        seen: dict[Any, yaml.Node] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                duplicate = False
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"found duplicate key {key!r} (first given on line {seen[key].start_mark.line + 1})",
                    key_node.start_mark,
                )
            try:
                seen[key] = key_node
            except TypeError:
                pass
        return super().construct_mapping(node, deep=deep)


def _parse_yaml(text: str, source: str) -> Any:
    try:
        return yaml.load(text, Loader=_StrictSafeLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "unknown position"
        problem = exc.problem or "malformed YAML"
        if isinstance(exc, yaml.constructor.ConstructorError) and "constructor for the tag" in problem:
            problem += " (only plain YAML data is allowed: no tags that build Python objects)"
        raise ScenarioFileError(source, [f"{source}: {where}: bad YAML syntax: {problem}"]) from None
    except yaml.YAMLError as exc:
        raise ScenarioFileError(source, [f"{source}: bad YAML: {exc}"]) from None


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed (numbers must be finite)")


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _parse_json(text: str, source: str) -> Any:
    try:
        return json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_pairs)
    except json.JSONDecodeError as exc:
        raise ScenarioFileError(
            source, [f"{source}: line {exc.lineno}, column {exc.colno}: bad JSON syntax: {exc.msg}"]
        ) from None
    except ValueError as exc:
        raise ScenarioFileError(source, [f"{source}: bad JSON: {exc}"]) from None


def read_scenario_data(path: str | os.PathLike[str]) -> Any:
    """Read and parse a scenario file (size-limited, safe parsers) without converting it.

    Raises:
        ScenarioFileError: missing or unreadable file, unknown suffix, too large, not UTF-8, bad syntax.
    """
    p = Path(path)
    source = str(p)
    fmt = _format_for(p)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioFileError(
                source, [f"{source}: file too large: {size} bytes, the limit is {MAX_FILE_BYTES} bytes"]
            )
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioFileError(source, [f"{source}: cannot read the file: {exc.strerror or exc}"]) from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioFileError(
            source,
            [
                f"{source}: file too large: more than {MAX_FILE_BYTES} bytes, "
                f"the limit is {MAX_FILE_BYTES} bytes"
            ],
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioFileError(source, [f"{source}: not UTF-8 text (byte {exc.start})"]) from None
    try:
        (lim.check_yaml_structure if fmt == "yaml" else lim.check_json_structure)(text, source)
        data = _parse_yaml(text, source) if fmt == "yaml" else _parse_json(text, source)
    except lim.LimitError as exc:
        raise ScenarioFileError(source, [exc.problem]) from None
    except RecursionError:  # pragma: no cover - the structure check refuses deep nesting first
        raise ScenarioFileError(
            source, [f"{source}: nested too deeply; the limit is {lim.MAX_NESTING} levels"]
        ) from None
    if data is None:
        raise ScenarioFileError(
            source, [f"{source}: {ROOT_PATH}: the file is empty; expected a mapping of scenario fields"]
        )
    return data


def load_scenario(path: str | os.PathLike[str], check_geometry: bool = True) -> Scenario:
    """Load a YAML or JSON scenario file (by suffix), validated; see the module docstring.

    Raises:
        ScenarioFileError: every problem found, each naming the file and the field path.
    """
    data = read_scenario_data(path)
    return scenario_from_dict(data, source=str(path), check_geometry=check_geometry)


def validate_file(path: str | os.PathLike[str]) -> list[str]:
    """Problems of a scenario file, one line each (empty when the file is valid).

    This is ``marine-cas validate FILE``: exit 0 when the list is empty, else print it and fail.
    """
    try:
        load_scenario(path, check_geometry=True)
    except ScenarioFileError as exc:
        return list(exc.problems)
    return []


__all__ = [
    "Angle",
    "COMMS_SCHEMA",
    "DYNAMIC_SCHEMA",
    "Duration",
    "FieldSpec",
    "Integer",
    "JSON_SUFFIXES",
    "LEG_SCHEMA",
    "LegList",
    "ListOf",
    "MAX_FILE_BYTES",
    "MAX_LEGS",
    "MAX_OBSTACLES",
    "MAX_POINTS",
    "MAX_STRING",
    "MAX_VESSELS",
    "Matrix01",
    "Node",
    "Nullable",
    "Number",
    "Obj",
    "PATH_SCHEMA",
    "PointNode",
    "RADAR_SCHEMA",
    "SCENARIO_SCHEMA",
    "SCHEMA_VERSION",
    "STATIC_SCHEMA",
    "ScenarioFileError",
    "String",
    "VESSEL_PARAMS_SCHEMA",
    "VESSEL_SCHEMA",
    "YAML_SUFFIXES",
    "describe_value",
    "dumps_scenario",
    "file_deg_to_rad",
    "geometry_problems",
    "load_scenario",
    "rad_to_file_deg",
    "read_scenario_data",
    "save_scenario",
    "scenario_from_dict",
    "scenario_json_schema",
    "scenario_schema_nodes",
    "scenario_to_dict",
    "schema_dataclass_coverage",
    "schema_reference",
    "validate_file",
]
"""The public names: reading and writing here, and, re-exported, the schema and its errors."""
