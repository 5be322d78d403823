"""The building blocks of the scenario file schema: typed nodes that check and convert values.

Each :class:`Node` turns one parsed value (from YAML, JSON or a dict) into what the
dataclasses hold, or records a problem naming the field path, what was found and what is
allowed (:class:`ScenarioFileError` collects them all). Angles are degrees in files and
radians in the dataclasses (:func:`file_deg_to_rad`, :func:`rad_to_file_deg`, exact both
ways); every number and list length has a documented range (docs/reliability.md).
The schema itself is assembled from these nodes in :mod:`marine_cas_env.scenarios.schema`.
"""

from __future__ import annotations

import abc
import dataclasses
import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation, localcontext
from typing import Any

from marine_cas_env.scenarios import limits as lim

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

_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
_DECIMAL_PRECISION = 60
ROOT_PATH = "(top level)"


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
class ValidationContext:
    """Where problems are collected while one document is converted."""

    source: str
    problems: list[str] = dataclasses.field(default_factory=list)

    def fail(self, path: str, message: str) -> _Fail:
        self.problems.append(f"{self.source}: {path or ROOT_PATH}: {message}")
        return FAIL


class _Fail:
    """Marker returned by a node that could not convert its value (the problem is recorded)."""

    def __repr__(self) -> str:
        return "FAIL"


FAIL = _Fail()


def join_path(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


# ------------------------------------------------------------------------------------ schema nodes


class Node(abc.ABC):
    """One kind of value in a scenario file: converts file data to dataclass values and back."""

    @abc.abstractmethod
    def expected(self) -> str:
        """Human description of the accepted values (used in error messages)."""

    @abc.abstractmethod
    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
        """Convert a parsed file value to the dataclass value, or record a problem and return FAIL."""

    @abc.abstractmethod
    def dump(self, value: Any) -> Any:
        """Convert a dataclass value to plain data (dict / list / str / float / int / None)."""

    @abc.abstractmethod
    def json_schema(self) -> dict[str, Any]:
        """JSON Schema (draft 2020-12) of the accepted values."""

    def wrong(self, value: Any, path: str, ctx: ValidationContext) -> _Fail:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load_item(self, value: Any, path: str, ctx: ValidationContext, index: int, count: int) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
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
    check: Callable[[dict[str, Any], str, ValidationContext], bool] | None = None
    extra_keys: tuple[str, ...] = ()

    def expected(self) -> str:
        return f"a mapping of {self.cls.__name__} fields"

    def field_names(self) -> list[str]:
        """The keys accepted in the file."""
        return [f.key for f in self.fields] + list(self.extra_keys)

    def load(self, value: Any, path: str, ctx: ValidationContext) -> Any:
        if not isinstance(value, dict):
            return self.wrong(value, path, ctx)
        ok = True
        valid = self.field_names()
        for key in value:
            if key not in valid:
                hint = difflib.get_close_matches(str(key), valid, n=1)
                did_you_mean = f" (did you mean {hint[0]!r}?)" if hint else ""
                ctx.fail(
                    join_path(path, str(key)),
                    f"unknown field {key!r}{did_you_mean}; valid fields here: {', '.join(sorted(valid))}",
                )
                ok = False
        kwargs: dict[str, Any] = {}
        for f in self.fields:
            fpath = join_path(path, f.key)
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

    def load_item(self, value: Any, path: str, ctx: ValidationContext, index: int, count: int) -> Any:
        assert isinstance(self.item, Obj)
        if index == count - 1 and isinstance(value, dict) and "duration" not in value:
            value = {**value, "duration": "inf"}
        return self.item.load(value, path, ctx)
