"""The action space shared by every agent and policy, and its scaling to physical references.

``action = [a_u, a_r]`` in ``Box(-1, 1, (2,))``:
``u_ref = (a_u + 1) / 2 * u_max`` (surge-speed reference, m/s, in [0, u_max]) and
``r_ref = a_r * r_max`` (yaw-rate reference, rad/s, counter-clockwise positive), scaled to
each craft's own limits. Scripted policies use :func:`encode_action` to act through the same
space as learned ones.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from marine_cas_env.core.vessel import VesselParams

FloatArray = NDArray[np.float64]


def action_space() -> spaces.Box:
    """``Box(-1, 1, (2,), float32)``."""
    return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)


def decode_actions(
    actions: FloatArray, max_speed: FloatArray, max_yaw_rate: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(N, 2) normalised actions -> (u_ref, r_ref), each (N,), in m/s and rad/s."""
    a = np.minimum(np.maximum(actions, -1.0), 1.0)  # = np.clip(actions, -1, 1), less overhead
    return 0.5 * (a[:, 0] + 1.0) * max_speed, a[:, 1] * max_yaw_rate


def encode_action(params: VesselParams, u_ref: float, r_ref: float) -> NDArray[np.float32]:
    """Physical references -> a normalised action in the env's space (saturated)."""
    a_u = 2.0 * float(u_ref) / params.max_speed - 1.0
    a_r = float(r_ref) / params.max_yaw_rate
    # Saturate to [-1, 1] then round to float32 (= rounding then clipping: +-1 are exact in float32).
    return np.array([min(max(a_u, -1.0), 1.0), min(max(a_r, -1.0), 1.0)], dtype=np.float32)


def non_real_problem(value: Any) -> str | None:
    """What makes ``value`` (an action, or a batch of them) not an array of real numbers; None when it is one.

    numpy would silently turn ``True`` into 1.0, ``"0.5"`` into 0.5 and drop the imaginary part
    of a complex, so these are refused before any conversion (docs/reliability.md). Nested
    lists and tuples are searched to any depth; a ragged nesting is reported as such.
    """
    if isinstance(value, (str, bytes)):
        return f"a {type(value).__name__} ({value!r})"
    if isinstance(value, (list, tuple)):
        stack = list(reversed(value))  # depth first, in reading order: the first bad item is named
        while stack:
            v = stack.pop()
            if isinstance(v, (list, tuple)):
                stack.extend(reversed(v))
            elif isinstance(v, (bool, np.bool_, str, bytes, complex, np.complexfloating)) or v is None:
                return f"the {type(v).__name__} {v!r}"
    try:
        kind = np.asarray(value).dtype.kind
    except (ValueError, TypeError) as exc:  # ragged nested lists
        return f"not a rectangular array ({exc})"
    if kind not in "iuf":
        names = {"b": "bool", "c": "complex", "U": "str", "S": "bytes", "O": "object"}
        return f"an array of dtype {names.get(kind, kind)}"
    return None
