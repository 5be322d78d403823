"""Policy registry: ``make_policy(name, env)`` and ``list_policies()``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from baselines.base import Policy
from baselines.path_following import make_path_following

POLICIES: dict[str, Callable[[Any], Policy]] = {
    "path_following": make_path_following,
}


def list_policies() -> list[str]:
    """Names of the available policies, sorted."""
    return sorted(POLICIES)


def make_policy(name: str, env: Any) -> Policy:
    """Build the policy ``name`` for ``env``.

    Raises:
        ValueError: unknown name (the message lists the valid ones).
    """
    try:
        factory = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; expected one of {list_policies()}") from None
    return factory(env)
