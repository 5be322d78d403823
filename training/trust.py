"""The explicit opt-in to loading checkpoint files that are unpickled (SB3 ``model.zip``).

stable-baselines3 unpickles parts of a ``model.zip`` (its ``data`` entry holds cloudpickled
objects), and unpickling runs whatever code the file names. Learned policies are therefore
loaded from the safe format (``docs/checkpoints.md``) unless the user says they trust the
file, in one of two ways:

* ``trust_checkpoint=True`` where a loader takes it (``load_ppo_policy``, ``evaluate``), or
  ``--trust-checkpoint`` on ``marine-cas run`` / ``marine-cas evaluate``;
* the environment variable :data:`TRUST_ENV_VAR` set to ``1`` (``true``, ``yes``, ``on``).
  Worker processes inherit it: spawned processes copy the parent's environment, and the
  evaluation harness also passes the flag to every episode task (Ray workers included), which
  sets the variable around building the policy (:func:`trusting`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

TRUST_ENV_VAR = "MARINE_CAS_TRUST_CHECKPOINT"
"""Environment variable that opts in to loading pickled checkpoints (``1`` / ``0``)."""

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("", "0", "false", "no", "off")


def trust_from_env() -> bool:
    """Whether :data:`TRUST_ENV_VAR` opts in.

    Raises:
        ValueError: a value other than ``1/true/yes/on`` or ``0/false/no/off`` (or empty).
    """
    raw = os.environ.get(TRUST_ENV_VAR, "").strip().lower()
    if raw in _TRUE:
        return True
    if raw in _FALSE:
        return False
    raise ValueError(
        f"environment variable {TRUST_ENV_VAR}={os.environ[TRUST_ENV_VAR]!r} is not understood; "
        f"use one of {', '.join(_TRUE)} to trust pickled checkpoints or {', '.join(v for v in _FALSE if v)} not to"
    )


def trust_requested(trust_checkpoint: bool | None = None) -> bool:
    """The effective opt-in: ``trust_checkpoint`` if given, else :func:`trust_from_env`.

    Raises:
        TypeError: ``trust_checkpoint`` is neither a bool nor None.
    """
    if trust_checkpoint is None:
        return trust_from_env()
    if not isinstance(trust_checkpoint, bool):
        raise TypeError(f"trust_checkpoint must be True, False or None, got {trust_checkpoint!r}")
    return trust_checkpoint


@contextmanager
def trusting(enabled: bool = True) -> Iterator[None]:
    """Set :data:`TRUST_ENV_VAR` to ``1`` inside the block when ``enabled`` (restored after).

    With ``enabled=False`` the environment is left as it is (a variable set by the user still
    counts).
    """
    if not enabled:
        yield
        return
    previous = os.environ.get(TRUST_ENV_VAR)
    os.environ[TRUST_ENV_VAR] = "1"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop(TRUST_ENV_VAR, None)
        else:
            os.environ[TRUST_ENV_VAR] = previous
