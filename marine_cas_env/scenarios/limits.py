"""Limits on scenario files and scenarios, and the pre-parse checks that enforce them cheaply.

Every limit here is documented in docs/reliability.md ("Limits"). They are far above any
mission this package models (a team of small craft on a local east-north frame) and low enough
that nothing downstream can allocate without bound: paths are sampled every metre (plots, the
CAS's path tables), the world integrates ``substeps`` sub-steps per step, and the metrics keep
one row per step.

The loader (:mod:`marine_cas_env.scenarios.io`) checks the numeric limits field by field while
it converts a file, before any object is built, so each message names the file, the field and
the limit. The structural limits (nesting depth, alias-expanded size) are checked here on the
token / event stream, before the YAML composer or the JSON decoder (both recursive) run:
a 5,000-deep ``[[[...`` or a "billion laughs" alias bomb is refused in linear time and memory.
"""

from __future__ import annotations

import re

import yaml

MAX_COORDINATE = 1.0e6
"""Largest ``|x|`` or ``|y|`` of any point in a scenario (m): 1,000 km from the origin."""

MAX_PATH_LENGTH = 1.0e6
"""Longest nominal path, the sum of its straight legs (m)."""

MAX_SPEED = 50.0
"""Largest speed of any craft or obstacle, and the mission speed (m/s; about 97 knots)."""

MAX_TURN_RATE_DEG_S = 360.0
"""Largest ``|turn rate|`` of an obstacle leg and largest craft yaw-rate limit (deg/s)."""

MAX_SIZE = 10_000.0
"""Largest radius, length or beam of a craft or obstacle, formation offset or jitter (m)."""

MAX_DECISION_PERIOD = 60.0
"""Longest env step ``dt`` (s)."""

MAX_SUBSTEPS = 1_000
"""Most integration sub-steps per env step."""

MAX_EPISODE_STEPS = 1_000_000
"""Largest ``max_steps`` (env steps per episode)."""

MAX_TIME_CONSTANT = 10_000.0
"""Largest surge / yaw time constant and radar scan period (s)."""

MAX_DECELERATION = 100.0
"""Largest braking deceleration (m/s^2)."""

MAX_RADAR_RANGE = 100_000.0
"""Largest radar range (m)."""

MAX_DELAY_STEPS = 1_000
"""Largest communication delay (decision steps)."""

MAX_NESTING = 32
"""Deepest nesting of lists and mappings in a file (a valid scenario needs 6)."""

MAX_NODES = 1_000_000
"""Most values in a parsed YAML document after alias expansion (a 1 MB file without aliases
holds at most about 500,000)."""


_EVENT_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser when PyYAML has it (about 10 times faster), else the pure-Python one."""


class LimitError(ValueError):
    """A file over a structural limit; ``problem`` is one line naming the file and the limit."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(problem)


def check_yaml_structure(text: str, source: str) -> None:
    """Refuse YAML nested deeper than :data:`MAX_NESTING` or larger than :data:`MAX_NODES` values.

    Walks PyYAML's event stream (an iterative parser, libyaml's where available; the composer
    that builds nodes is recursive, hence this pass first). Each node counts 1 plus its
    children; an alias counts the full size of the node it names, so an alias bomb is measured
    by the size it would expand to.

    Raises:
        LimitError: naming ``source``, the line and the limit. Syntax errors are left to the
            real parse (it reports them with their position).
    """
    try:
        _walk_yaml_events(text, source, _EVENT_LOADER)
    except yaml.YAMLError:
        if _EVENT_LOADER is yaml.SafeLoader:
            return
        # libyaml stops at its own nesting depth (1000) or at a syntax error before our count
        # can name the line: walk again with the pure-Python parser, which has no such limit.
        try:
            _walk_yaml_events(text, source, yaml.SafeLoader)
        except yaml.YAMLError:
            return


def _walk_yaml_events(text: str, source: str, loader: type) -> None:
    anchors: dict[str, int] = {}
    stack: list[list] = []  # [size so far, anchor] per open collection
    total = 0
    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(stack) >= MAX_NESTING:
                raise LimitError(
                    f"{source}: line {event.start_mark.line + 1}: lists and mappings nested deeper "
                    f"than {MAX_NESTING} levels; the limit is {MAX_NESTING}"
                )
            stack.append([1, event.anchor])
            continue
        if isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            size, anchor = stack.pop()
        elif isinstance(event, yaml.ScalarEvent):
            size, anchor = 1, event.anchor
        elif isinstance(event, yaml.AliasEvent):
            size, anchor = anchors.get(event.anchor, 1), None
        else:
            continue
        if anchor is not None:
            anchors[anchor] = size
        if stack:
            stack[-1][0] += size
        else:
            total += size
        if total + sum(frame[0] for frame in stack) > MAX_NODES:
            raise LimitError(
                f"{source}: line {event.start_mark.line + 1}: the document expands to more than "
                f"{MAX_NODES} values (aliases counted in full); the limit is {MAX_NODES}"
            )


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')
_JSON_BRACKET = re.compile(r"[\[\]{}]")


def check_json_structure(text: str, source: str) -> None:
    """Refuse JSON nested deeper than :data:`MAX_NESTING` (the decoder recurses per level).

    Strings are blanked first, then the running depth of ``[``/``{`` minus ``]``/``}`` is
    tracked; the first line where it passes the limit is reported.

    Raises:
        LimitError: naming ``source``, the line and the limit.
    """
    bare = _JSON_STRING.sub('""', text)
    depth = 0
    for match in _JSON_BRACKET.finditer(bare):
        if match.group() in "[{":
            depth += 1
            if depth > MAX_NESTING:
                line = bare.count("\n", 0, match.start()) + 1
                raise LimitError(
                    f"{source}: line {line}: lists and mappings nested deeper than {MAX_NESTING} "
                    f"levels; the limit is {MAX_NESTING}"
                )
        else:
            depth -= 1
