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

import abc
import dataclasses
import difflib
import json
import math
import os
import re
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation, localcontext
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from marine_cas_env.core.comms import CommsParams
from marine_cas_env.core.obstacles import ObstacleLeg
from marine_cas_env.core.sensor import RadarParams
from marine_cas_env.core.vessel import DYNAMICS_MODELS, VesselParams
from marine_cas_env.scenarios import limits as lim
from marine_cas_env.scenarios.spec import (
    DynamicObstacleSpec,
    PathSpec,
    Scenario,
    StaticObstacleSpec,
    VesselSpec,
)

SCHEMA_VERSION = 1
"""Version of the file format written by :func:`save_scenario` (``schema_version`` key)."""

MAX_FILE_BYTES = 1_000_000
"""Largest scenario file :func:`load_scenario` reads (bytes)."""

MAX_POINTS = 10_000
"""Most points in one point list (waypoints, polygon vertices)."""

MAX_VESSELS = 64
"""Most craft in a team."""

MAX_OBSTACLES = 2_000
"""Most static or dynamic obstacles (each kind)."""

MAX_LEGS = 1_000
"""Most motion legs of one dynamic obstacle."""

MAX_STRING = 10_000
"""Longest string field (characters)."""

YAML_SUFFIXES = (".yaml", ".yml")
JSON_SUFFIXES = (".json",)

_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
_DECIMAL_PRECISION = 60
_ROOT = "(top level)"


class ScenarioFileError(ValueError):
    """A scenario file (or dict) that does not match the schema.

    Attributes:
        source: the file name (or ``"<dict>"``).
        problems: one line per mistake, each ``"<source>: <field path>: <what was wrong>"``.
    """

    def __init__(self, source: str, problems: Sequence[str]) -> None:
        self.source = source
        self.problems = list(problems)
        if len(self.problems) == 1:
            message = self.problems[0]
        else:
            message = f"{source}: {len(self.problems)} problems:\n" + "\n".join(
                f"  {p}" for p in self.problems
            )
        super().__init__(message)


# ---------------------------------------------------------------------------------------- helpers


def describe_value(value: Any) -> str:
    """A short, safe description of a parsed value for error messages (never expands big data)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {text!r}"
    if isinstance(value, list):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, dict):
        keys = ", ".join(repr(k) for k in list(value)[:5]) + (", ..." if len(value) > 5 else "")
        return f"a mapping with keys {keys}" if value else "an empty mapping"
    return f"a value of type {type(value).__name__}"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def rad_to_file_deg(angle: float) -> float | str:
    """Degrees to write for a radian value so that :func:`file_deg_to_rad` gives it back exactly.

    Returns the double nearest ``math.degrees(angle)`` (searching a few ulps either way, shortest
    repr first) for which ``math.radians`` is exact; when no double does (``math.radians`` skips
    some doubles), a decimal string with enough digits for an exact high-precision conversion.
    """
    x = float(angle)
    if not math.isfinite(x):
        raise ValueError(f"angle must be finite, got {angle!r}")
    d0 = math.degrees(x)
    if math.radians(d0) == x:
        candidates = [d0]
    else:
        candidates = []
    lo = hi = d0
    for _ in range(8):
        lo = math.nextafter(lo, -math.inf)
        hi = math.nextafter(hi, math.inf)
        candidates += [d for d in (lo, hi) if math.radians(d) == x]
    if candidates:
        # Prefer the shortest decimal repr (10.0 rather than 10.000000000000002).
        return min(candidates, key=lambda d: (len(repr(d)), abs(d - d0)))
    with localcontext() as ctx:
        ctx.prec = _DECIMAL_PRECISION
        deg = Decimal(x) * 180 / _PI
        text = format(deg, ".30g")
    if float(_decimal_deg_to_rad(text)) != x:  # pragma: no cover - the precision makes this exact
        raise ValueError(f"cannot represent angle {x!r} rad exactly in degrees")
    return text


def _decimal_deg_to_rad(text: str) -> float:
    with localcontext() as ctx:
        ctx.prec = _DECIMAL_PRECISION
        return float(Decimal(text) * _PI / 180)


def file_deg_to_rad(value: float | str) -> float:
    """Radians of a file angle: ``math.radians`` of a number, exact conversion of a decimal string."""
    if isinstance(value, str):
        return _decimal_deg_to_rad(value)
    return math.radians(float(value))


@dataclass
class _Context:
    """Where problems are collected while one document is converted."""

    source: str
    problems: list[str] = dataclasses.field(default_factory=list)

    def fail(self, path: str, message: str) -> _Fail:
        self.problems.append(f"{self.source}: {path or _ROOT}: {message}")
        return FAIL


class _Fail:
    """Marker returned by a node that could not convert its value (the problem is recorded)."""

    def __repr__(self) -> str:
        return "FAIL"


FAIL = _Fail()


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


# ------------------------------------------------------------------------------------ schema nodes


class Node(abc.ABC):
    """One kind of value in a scenario file: converts file data to dataclass values and back."""

    @abc.abstractmethod
    def expected(self) -> str:
        """Human description of the accepted values (used in error messages)."""

    @abc.abstractmethod
    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        """Convert a parsed file value to the dataclass value, or record a problem and return FAIL."""

    @abc.abstractmethod
    def dump(self, value: Any) -> Any:
        """Convert a dataclass value to plain data (dict / list / str / float / int / None)."""

    @abc.abstractmethod
    def json_schema(self) -> dict[str, Any]:
        """JSON Schema (draft 2020-12) of the accepted values."""

    def wrong(self, value: Any, path: str, ctx: _Context) -> _Fail:
        """Record "expected ..., found ..."."""
        return ctx.fail(path, f"expected {self.expected()}, found {describe_value(value)}")


def _range_text(
    minimum: float | None, maximum: float | None, exclusive_min: bool, exclusive_max: bool
) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if exclusive_min else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if exclusive_max else '<='} {maximum:g}")
    return " and ".join(parts)


def _in_range(
    x: float, minimum: float | None, maximum: float | None, exclusive_min: bool, exclusive_max: bool
) -> bool:
    if minimum is not None and (x <= minimum if exclusive_min else x < minimum):
        return False
    return not (maximum is not None and (x >= maximum if exclusive_max else x > maximum))


def _bounds_schema(
    minimum: float | None, maximum: float | None, exclusive_min: bool, exclusive_max: bool
) -> dict[str, float]:
    out: dict[str, float] = {}
    if minimum is not None:
        out["exclusiveMinimum" if exclusive_min else "minimum"] = minimum
    if maximum is not None:
        out["exclusiveMaximum" if exclusive_max else "maximum"] = maximum
    return out


@dataclass(frozen=True)
class Number(Node):
    """A finite real number (int or float in the file, float in the dataclass)."""

    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_min: bool = False
    exclusive_max: bool = False

    def expected(self) -> str:
        rng = _range_text(self.minimum, self.maximum, self.exclusive_min, self.exclusive_max)
        text = "a finite number" + (f" {rng}" if rng else "")
        return text + (f" ({self.unit})" if self.unit else "")

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not _is_number(value):
            return self.wrong(value, path, ctx)
        x = float(value)
        if not math.isfinite(x) or not _in_range(
            x, self.minimum, self.maximum, self.exclusive_min, self.exclusive_max
        ):
            return ctx.fail(
                path, f"value out of range: expected {self.expected()}, found {describe_value(value)}"
            )
        return x

    def dump(self, value: Any) -> Any:
        return float(value)

    def json_schema(self) -> dict[str, Any]:
        return {
            "type": "number",
            **_bounds_schema(self.minimum, self.maximum, self.exclusive_min, self.exclusive_max),
        }


_DECIMAL_PATTERN = r"^[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][-+]?[0-9]+)?$"


@dataclass(frozen=True)
class Angle(Node):
    """An angle or angular rate: degrees in the file (number or decimal string), radians in the dataclass."""

    unit: str = "deg"
    minimum: float | None = None
    exclusive_min: bool = False
    max_abs: float | None = None

    def expected(self) -> str:
        rng = _range_text(self.minimum, None, self.exclusive_min, False)
        if self.max_abs is not None:
            rng = (rng + " and " if rng else "") + f"|value| <= {self.max_abs:g}"
        return "a finite number" + (f" {rng}" if rng else "") + f" ({self.unit})"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if isinstance(value, str):
            try:
                deg = float(Decimal(value.strip()))
            except InvalidOperation:
                return self.wrong(value, path, ctx)
        elif _is_number(value):
            deg = float(value)
        else:
            return self.wrong(value, path, ctx)
        if (
            not math.isfinite(deg)
            or not _in_range(deg, self.minimum, None, self.exclusive_min, False)
            or (self.max_abs is not None and abs(deg) > self.max_abs)
        ):
            return ctx.fail(
                path, f"value out of range: expected {self.expected()}, found {describe_value(value)}"
            )
        return file_deg_to_rad(value.strip() if isinstance(value, str) else value)

    def dump(self, value: Any) -> Any:
        return rad_to_file_deg(float(value))

    def json_schema(self) -> dict[str, Any]:
        return {
            "anyOf": [
                {
                    "type": "number",
                    **_bounds_schema(self.minimum, None, self.exclusive_min, False),
                    **(
                        {"minimum": -self.max_abs, "maximum": self.max_abs}
                        if self.max_abs is not None and self.minimum is None
                        else {"maximum": self.max_abs} if self.max_abs is not None else {}
                    ),
                },
                {"type": "string", "pattern": _DECIMAL_PATTERN},
            ]
        }


@dataclass(frozen=True)
class Integer(Node):
    """An integer (booleans and floats are refused)."""

    minimum: int | None = None
    unit: str = ""
    maximum: int | None = None

    def expected(self) -> str:
        text = "an integer" + (f" >= {self.minimum}" if self.minimum is not None else "")
        if self.maximum is not None:
            text += (" and" if self.minimum is not None else "") + f" <= {self.maximum}"
        return text + (f" ({self.unit})" if self.unit else "")

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, int) or isinstance(value, bool):
            return self.wrong(value, path, ctx)
        if (self.minimum is not None and value < self.minimum) or (
            self.maximum is not None and value > self.maximum
        ):
            return ctx.fail(path, f"value out of range: expected {self.expected()}, found {value!r}")
        return int(value)

    def dump(self, value: Any) -> Any:
        return int(value)

    def json_schema(self) -> dict[str, Any]:
        out: dict[str, Any] = {"type": "integer"}
        if self.minimum is not None:
            out["minimum"] = self.minimum
        if self.maximum is not None:
            out["maximum"] = self.maximum
        return out


@dataclass(frozen=True)
class String(Node):
    """A string, optionally one of a fixed set."""

    choices: tuple[str, ...] | None = None
    max_length: int = MAX_STRING

    def expected(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        return f"a string of at most {self.max_length} characters"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, str):
            return self.wrong(value, path, ctx)
        if self.choices is not None and value not in self.choices:
            return ctx.fail(
                path, f"value out of range: expected {self.expected()}, found {describe_value(value)}"
            )
        if len(value) > self.max_length:
            return ctx.fail(path, f"expected {self.expected()}, found a string of {len(value)} characters")
        return value

    def dump(self, value: Any) -> Any:
        return str(value)

    def json_schema(self) -> dict[str, Any]:
        if self.choices:
            return {"type": "string", "enum": list(self.choices)}
        return {"type": "string", "maxLength": self.max_length}


@dataclass(frozen=True)
class Duration(Node):
    """A leg duration: a number > 0 (s) or the string ``"inf"`` (forever)."""

    def expected(self) -> str:
        return "a number > 0 (s) or the string 'inf'"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if isinstance(value, str):
            if value.strip().lower() == "inf":
                return math.inf
            return self.wrong(value, path, ctx)
        if not _is_number(value):
            return self.wrong(value, path, ctx)
        x = float(value)
        if math.isnan(x) or x <= 0.0:
            return ctx.fail(
                path, f"value out of range: expected {self.expected()}, found {describe_value(value)}"
            )
        return x

    def dump(self, value: Any) -> Any:
        return "inf" if math.isinf(value) else float(value)

    def json_schema(self) -> dict[str, Any]:
        return {"anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "inf"}]}


@dataclass(frozen=True)
class PointNode(Node):
    """A point ``[x, y]`` of two finite numbers (m), a tuple in the dataclass."""

    def expected(self) -> str:
        return f"a point [x, y] of two finite numbers with |x|, |y| <= {lim.MAX_COORDINATE:g} (m)"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, list) or len(value) != 2:
            return ctx.fail(
                path, f"malformed point: expected {self.expected()}, found {describe_value(value)}"
            )
        out = []
        for k, c in enumerate(value):
            if not _is_number(c) or not math.isfinite(float(c)):
                return ctx.fail(
                    f"{path}[{k}]",
                    f"malformed point: expected a finite number (coordinate {'xy'[k]}, m), "
                    f"found {describe_value(c)}",
                )
            if abs(float(c)) > lim.MAX_COORDINATE:
                return ctx.fail(
                    f"{path}[{k}]",
                    f"value out of range: coordinate {'xy'[k]} must satisfy |{'xy'[k]}| <= "
                    f"{lim.MAX_COORDINATE:g} m (the coordinate limit), found {describe_value(c)}",
                )
            out.append(float(c))
        return (out[0], out[1])

    def dump(self, value: Any) -> Any:
        return [float(value[0]), float(value[1])]

    def json_schema(self) -> dict[str, Any]:
        item = {"type": "number", "minimum": -lim.MAX_COORDINATE, "maximum": lim.MAX_COORDINATE}
        return {"type": "array", "items": item, "minItems": 2, "maxItems": 2}


@dataclass(frozen=True)
class ListOf(Node):
    """A list with a minimum and maximum length; a tuple in the dataclass."""

    item: Node
    min_items: int = 0
    max_items: int = MAX_POINTS
    what: str = "items"

    def expected(self) -> str:
        return f"a list of {self.min_items} to {self.max_items} {self.what}"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, list):
            return self.wrong(value, path, ctx)
        if len(value) < self.min_items:
            return ctx.fail(
                path,
                f"too few {self.what}: expected at least {self.min_items} {self.what}, "
                f"found {describe_value(value)}",
            )
        if len(value) > self.max_items:
            return ctx.fail(
                path,
                f"too many {self.what}: expected at most {self.max_items} {self.what}, "
                f"found {describe_value(value)}",
            )
        items = [self.load_item(v, f"{path}[{k}]", ctx, k, len(value)) for k, v in enumerate(value)]
        if any(item is FAIL for item in items):
            return FAIL
        return tuple(items)

    def load_item(self, value: Any, path: str, ctx: _Context, index: int, count: int) -> Any:
        """Convert one item (subclasses use the index, e.g. the last leg may omit its duration)."""
        return self.item.load(value, path, ctx)

    def dump(self, value: Any) -> Any:
        return [self.item.dump(v) for v in value]

    def json_schema(self) -> dict[str, Any]:
        return {
            "type": "array",
            "items": self.item.json_schema(),
            "minItems": self.min_items,
            "maxItems": self.max_items,
        }


@dataclass(frozen=True)
class Nullable(Node):
    """``null`` (None) or a value of the inner node."""

    inner: Node

    def expected(self) -> str:
        return f"null or {self.inner.expected()}"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if value is None:
            return None
        return self.inner.load(value, path, ctx)

    def dump(self, value: Any) -> Any:
        return None if value is None else self.inner.dump(value)

    def json_schema(self) -> dict[str, Any]:
        return {"anyOf": [self.inner.json_schema(), {"type": "null"}]}


@dataclass(frozen=True)
class Matrix01(Node):
    """A square 0/1 matrix as a list of rows (the comms adjacency), a tuple of tuples of ints."""

    max_size: int = MAX_VESSELS

    def expected(self) -> str:
        return f"a square matrix (list of rows) of 0/1 integers, at most {self.max_size} x {self.max_size}"

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, list) or not value or len(value) > self.max_size:
            return self.wrong(value, path, ctx)
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != len(value):
                return ctx.fail(
                    f"{path}[{i}]",
                    f"expected a row of {len(value)} 0/1 integers, found {describe_value(row)}",
                )
            for j, c in enumerate(row):
                if not (isinstance(c, int) and c in (0, 1)):
                    return ctx.fail(f"{path}[{i}][{j}]", f"expected 0 or 1, found {describe_value(c)}")
            rows.append(tuple(int(c) for c in row))
        return tuple(rows)

    def dump(self, value: Any) -> Any:
        return [[int(c) for c in row] for row in value]

    def json_schema(self) -> dict[str, Any]:
        row = {"type": "array", "items": {"enum": [0, 1]}, "maxItems": self.max_size}
        return {"type": "array", "items": row, "minItems": 1, "maxItems": self.max_size}


@dataclass(frozen=True)
class FieldSpec:
    """One field of an object in the file.

    Attributes:
        key: the name in the file.
        attr: the dataclass attribute it fills.
        node: its kind of value.
        doc: one line for the schema reference.
        required: whether the file must give it.
        default: value used when an optional field is omitted and the dataclass has no default
            (None: use the dataclass default).
    """

    key: str
    attr: str
    node: Node
    doc: str
    required: bool = False
    default: Any = None


@dataclass(frozen=True)
class Obj(Node):
    """A mapping converted to a dataclass ``cls``; unknown keys are errors.

    Attributes:
        cls: the dataclass built.
        fields: the accepted keys, in the order they are written.
        doc: one line for the schema reference.
        check: optional cross-field check ``(kwargs, path, ctx) -> ok`` run before construction.
        extra_keys: keys accepted and ignored (e.g. ``schema_version``, checked separately).
    """

    cls: type
    fields: tuple[FieldSpec, ...]
    doc: str = ""
    check: Callable[[dict[str, Any], str, _Context], bool] | None = None
    extra_keys: tuple[str, ...] = ()

    def expected(self) -> str:
        return f"a mapping of {self.cls.__name__} fields"

    def field_names(self) -> list[str]:
        """The keys accepted in the file."""
        return [f.key for f in self.fields] + list(self.extra_keys)

    def load(self, value: Any, path: str, ctx: _Context) -> Any:
        if not isinstance(value, dict):
            return self.wrong(value, path, ctx)
        ok = True
        valid = self.field_names()
        for key in value:
            if key not in valid:
                hint = difflib.get_close_matches(str(key), valid, n=1)
                did_you_mean = f" (did you mean {hint[0]!r}?)" if hint else ""
                ctx.fail(
                    _join(path, str(key)),
                    f"unknown field {key!r}{did_you_mean}; valid fields here: {', '.join(sorted(valid))}",
                )
                ok = False
        kwargs: dict[str, Any] = {}
        for f in self.fields:
            fpath = _join(path, f.key)
            if f.key not in value:
                if f.required:
                    ctx.fail(fpath, f"missing required field; expected {f.node.expected()}")
                    ok = False
                elif f.default is not None:
                    kwargs[f.attr] = f.default
                continue
            converted = f.node.load(value[f.key], fpath, ctx)
            if converted is FAIL:
                ok = False
            else:
                kwargs[f.attr] = converted
        if not ok:
            return FAIL
        if self.check is not None and not self.check(kwargs, path, ctx):
            return FAIL
        try:
            return self.cls(**kwargs)
        except (ValueError, TypeError) as exc:
            return ctx.fail(path, f"invalid {self.cls.__name__}: {exc}")

    def dump(self, value: Any) -> Any:
        return {f.key: f.node.dump(getattr(value, f.attr)) for f in self.fields}

    def json_schema(self) -> dict[str, Any]:
        props = {f.key: {**f.node.json_schema(), "description": f.doc} for f in self.fields}
        for key in self.extra_keys:
            props[key] = {"description": "accepted for compatibility; see the top-level schema"}
        out: dict[str, Any] = {
            "type": "object",
            "properties": props,
            "required": [f.key for f in self.fields if f.required],
            "additionalProperties": False,
        }
        if self.doc:
            out["description"] = self.doc
        return out


@dataclass(frozen=True)
class LegList(ListOf):
    """Motion legs: every leg but the last needs a duration; the last may omit it (= forever)."""

    def load_item(self, value: Any, path: str, ctx: _Context, index: int, count: int) -> Any:
        assert isinstance(self.item, Obj)
        if index == count - 1 and isinstance(value, dict) and "duration" not in value:
            value = {**value, "duration": "inf"}
        return self.item.load(value, path, ctx)


# --------------------------------------------------------------------------------- the schema


def _check_vessel_params(kwargs: dict[str, Any], path: str, ctx: _Context) -> bool:
    default = VesselParams()
    cruise = kwargs.get("cruise_speed", default.cruise_speed)
    top = kwargs.get("max_speed", default.max_speed)
    if cruise > top:
        ctx.fail(
            _join(path, "cruise_speed"),
            f"value out of range: expected a number <= max_speed ({top:g} m/s), found {cruise!r}",
        )
        return False
    return True


def _check_scenario(kwargs: dict[str, Any], path: str, ctx: _Context) -> bool:
    ok = True
    vessels: tuple[VesselSpec, ...] = kwargs.get("vessels", ())
    speed = kwargs.get("mission_speed", Scenario.__dataclass_fields__["mission_speed"].default)
    for i, v in enumerate(vessels):
        if speed > v.params.max_speed:
            ctx.fail(
                _join(path, "mission_speed"),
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
                _join(path, "path.waypoints"),
                f"value out of range: the path's legs add up to {length:.6g} m; "
                f"the limit is {lim.MAX_PATH_LENGTH:g} m (MAX_PATH_LENGTH)",
            )
            ok = False
    comms: CommsParams | None = kwargs.get("comms")
    if comms is not None and comms.adjacency is not None and len(comms.adjacency) != len(vessels):
        n = len(vessels)
        ctx.fail(
            _join(path, "comms.adjacency"),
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
    ctx = _Context(source)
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
    return f"vessels[{match.group(1)}]" if match else _ROOT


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
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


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
            source, [f"{source}: {_ROOT}: the file is empty; expected a mapping of scenario fields"]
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
            fpath = _join(path, f.key)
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
